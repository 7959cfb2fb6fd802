"""Forward kinematics and foot Jacobian of one Bonnie leg, in the base frame.

The leg is the serial chain of ``models/bonnie.xml``:

    base --hip_yaw (z)--> hip yaw link --hip_roll (x)--> hip roll link --hip_pitch (y)--> thigh
         --knee (y)--> shank --ankle (y)--> foot --(fixed offset)--> foot site (sole point)

Frames
------
- Base frame: the MJCF body ``base``; x forward, y left, z up, origin at the pelvis.
- Each link frame sits on the axis of the joint that moves it and equals its parent's frame,
  translated, when that joint is at 0. So the chain is fully given by one offset per link
  (:class:`LegGeometry`) and the fixed joint axes above.
- The foot site is the sole point straight below the ankle axis (MJCF site ``{side}_foot``).

Joint angles are in radians, ordered as :data:`LEG_JOINT_NAMES`; positive pitch (about +y) swings
the distal segment backward. Both legs use the same axes, so the left leg mirrors the right one at
joint angles ``MIRRORED_JOINT_SIGNS * q``.

To world frame: a vector in the base frame maps to the world by ``R_base_to_world``, so
``p_foot_world = p_base_world + R_base_to_world @ p_foot_base`` and each 3-row block of the
Jacobian maps the same way, ``J_world = blockdiag(R_base_to_world, R_base_to_world) @ J_base``
(this is what ``mujoco.mj_jacSite`` returns for the leg's columns).

The public functions check their inputs once and call the compiled kernel
:func:`leg_kinematics`, which the action layer's tick calls directly (numba; its ``py_func`` is
the same source run as Python). Rotations are written out element by element rather than composed
from generic helpers, which compiles to a few dozen flops.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc._checks import as_array, as_scalar
from wbc.exceptions import InvalidInput
from wbc.jit import njit

#: Joint order of ``q_leg_rad`` (MJCF joint names are ``{side}_{name}``).
LEG_JOINT_NAMES: tuple[str, ...] = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle")

#: Joint-angle signs that mirror a leg configuration through the base's x-z plane: the leg of the
#: other side at ``MIRRORED_JOINT_SIGNS * q`` puts its foot at the mirror image (y -> -y). Yaw
#: and roll change sign because both legs share the same joint axes.
MIRRORED_JOINT_SIGNS: NDArray[np.float64] = np.array([-1.0, -1.0, 1.0, 1.0, 1.0])
MIRRORED_JOINT_SIGNS.setflags(write=False)

_NUM_JOINTS = 5

_OFFSET_FIELDS = (
    "p_hip_yaw_base_m",
    "p_hip_roll_yaw_m",
    "p_hip_pitch_roll_m",
    "p_knee_thigh_m",
    "p_ankle_shank_m",
    "p_site_foot_m",
)


@dataclasses.dataclass(frozen=True, eq=False)
class LegGeometry:
    """Link offsets of one leg (m), each in the frame of the link that carries it.

    Immutable and validated on construction; the vectors are stored as read-only float arrays.
    Use :meth:`bonnie_right` / :meth:`bonnie_left` for the values of ``models/bonnie.xml``, or
    ``dataclasses.replace`` to derive a variant (it is validated again).

    Attributes
    ----------
    p_hip_yaw_base_m
        Hip yaw joint (origin of the hip yaw link frame) in the base frame. Bonnie right leg
        ``(0, -0.09, -0.05)``.
    p_hip_roll_yaw_m
        Hip roll joint in the hip yaw link frame. Bonnie ``(0, 0, -0.03)``.
    p_hip_pitch_roll_m
        Hip pitch joint in the hip roll link frame. Bonnie ``(0, 0, -0.03)``.
    p_knee_thigh_m
        Knee joint in the thigh frame: the thigh vector, hip pitch axis to knee axis. Bonnie
        ``(0, 0, -0.22)``.
    p_ankle_shank_m
        Ankle joint in the shank frame: the shank vector, knee axis to ankle axis. Bonnie
        ``(0, 0, -0.22)``.
    p_site_foot_m
        Foot site (sole point) in the foot frame, whose origin is on the ankle axis. Bonnie
        ``(0, 0, -0.04)``.
    """

    p_hip_yaw_base_m: NDArray[np.float64]
    p_hip_roll_yaw_m: NDArray[np.float64]
    p_hip_pitch_roll_m: NDArray[np.float64]
    p_knee_thigh_m: NDArray[np.float64]
    p_ankle_shank_m: NDArray[np.float64]
    p_site_foot_m: NDArray[np.float64]

    #: The six offsets stacked in chain order (6, 3), read-only: what :func:`leg_kinematics`
    #: takes.
    offsets: NDArray[np.float64] = dataclasses.field(init=False, repr=False)

    def __post_init__(self) -> None:
        for name in _OFFSET_FIELDS:
            vector = as_array(name, getattr(self, name), (3,)).copy()
            vector.setflags(write=False)
            object.__setattr__(self, name, vector)
        offsets = np.array([getattr(self, name) for name in _OFFSET_FIELDS])
        offsets.setflags(write=False)
        object.__setattr__(self, "offsets", offsets)

    @classmethod
    def bonnie(
        cls,
        side: Literal["right", "left"],
        *,
        hip_lateral_m: float = 0.09,
        hip_drop_m: float = 0.05,
        hip_roll_drop_m: float = 0.03,
        hip_pitch_drop_m: float = 0.03,
        thigh_length_m: float = 0.22,
        shank_length_m: float = 0.22,
        sole_depth_m: float = 0.04,
    ) -> LegGeometry:
        """Geometry of one leg of ``models/bonnie.xml``; every dimension can be overridden.

        Parameters
        ----------
        side
            ``"right"`` (hip at ``y = -hip_lateral_m``) or ``"left"`` (``y = +hip_lateral_m``).
        hip_lateral_m
            Lateral distance of the hip yaw axis from the base's x-z plane (m).
        hip_drop_m
            Height of the base origin above the hip yaw joint (m).
        hip_roll_drop_m, hip_pitch_drop_m
            Drop from the hip yaw joint to the hip roll axis, and from there to the hip pitch
            axis (m).
        thigh_length_m, shank_length_m
            Hip pitch axis to knee axis, and knee axis to ankle axis, along -z in the zero pose (m).
        sole_depth_m
            Depth of the sole point below the ankle axis (m).
        """
        if side == "right":
            y_sign = -1.0
        elif side == "left":
            y_sign = 1.0
        else:
            raise InvalidInput(f"side: expected 'right' or 'left', got {side!r}")
        lengths = {
            name: as_scalar(name, value)
            for name, value in (
                ("hip_lateral_m", hip_lateral_m),
                ("hip_drop_m", hip_drop_m),
                ("hip_roll_drop_m", hip_roll_drop_m),
                ("hip_pitch_drop_m", hip_pitch_drop_m),
                ("thigh_length_m", thigh_length_m),
                ("shank_length_m", shank_length_m),
                ("sole_depth_m", sole_depth_m),
            )
        }
        return cls(
            p_hip_yaw_base_m=np.array(
                [0.0, y_sign * lengths["hip_lateral_m"], -lengths["hip_drop_m"]]
            ),
            p_hip_roll_yaw_m=np.array([0.0, 0.0, -lengths["hip_roll_drop_m"]]),
            p_hip_pitch_roll_m=np.array([0.0, 0.0, -lengths["hip_pitch_drop_m"]]),
            p_knee_thigh_m=np.array([0.0, 0.0, -lengths["thigh_length_m"]]),
            p_ankle_shank_m=np.array([0.0, 0.0, -lengths["shank_length_m"]]),
            p_site_foot_m=np.array([0.0, 0.0, -lengths["sole_depth_m"]]),
        )

    @classmethod
    def bonnie_right(cls, **dimensions: float) -> LegGeometry:
        """Bonnie's right leg; keyword overrides as in :meth:`bonnie`."""
        return cls.bonnie("right", **dimensions)

    @classmethod
    def bonnie_left(cls, **dimensions: float) -> LegGeometry:
        """Bonnie's left leg; keyword overrides as in :meth:`bonnie`."""
        return cls.bonnie("left", **dimensions)

    def mirrored(self) -> LegGeometry:
        """The same leg reflected through the base's x-z plane (every offset's y negated).

        With the shared joint axes, ``foot_pose(g.mirrored(), MIRRORED_JOINT_SIGNS * q)`` is the
        mirror image of ``foot_pose(g, q)``.
        """
        flip = np.array([1.0, -1.0, 1.0])
        return LegGeometry(**{name: flip * getattr(self, name) for name in _OFFSET_FIELDS})


def foot_pose(
    geometry: LegGeometry, q_leg_rad: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Position and orientation of the foot site in the base frame.

    With the link rotations ``R_yaw = Rz(q_yaw)``, ``R_roll = R_yaw Rx(q_roll)``,
    ``R_thigh = R_roll Ry(q_pitch)``, ``R_shank = R_roll Ry(q_pitch + q_knee)`` and
    ``R_foot = R_roll Ry(q_pitch + q_knee + q_ankle)``, and the offsets of :class:`LegGeometry`::

        p_foot = p_hip_yaw_base + R_yaw p_hip_roll_yaw + R_roll p_hip_pitch_roll
                 + R_thigh p_knee_thigh + R_shank p_ankle_shank + R_foot p_site_foot

    Parameters
    ----------
    geometry
        Link offsets of the leg.
    q_leg_rad
        Joint angles (rad), shape ``(5,)``, ordered hip_yaw, hip_roll, hip_pitch, knee, ankle.

    Returns
    -------
    p_foot_base_m
        Foot site position in the base frame (m), shape ``(3,)``.
    R_foot_to_base
        Rotation from the foot frame to the base frame, shape ``(3, 3)``.

    Raises
    ------
    wbc.exceptions.InvalidInput
        (a ``ValueError``) if ``q_leg_rad`` is not a finite array of shape ``(5,)``.
    """
    p_foot_base_m, R_foot_to_base, _ = _leg_kinematics(
        geometry, as_array("q_leg_rad", q_leg_rad, (_NUM_JOINTS,)), jacobian=False
    )
    return p_foot_base_m, R_foot_to_base


def foot_jacobian(geometry: LegGeometry, q_leg_rad: ArrayLike) -> NDArray[np.float64]:
    """Geometric Jacobian of the foot site in the base frame, shape ``(6, 5)``.

    ``[v_foot_base; omega_foot_base] = J @ qd_leg``: rows 0-2 map joint rates (rad/s) to the
    linear velocity of the foot site (m/s), rows 3-5 to the angular velocity of the foot (rad/s),
    both in the base frame with the base held still; columns follow :data:`LEG_JOINT_NAMES`.
    Column ``i`` is ``[a_i x (p_foot - o_i); a_i]`` for joint axis ``a_i`` through point ``o_i``,
    the convention of ``mujoco.mj_jacSite`` (``jacp`` stacked on ``jacr``). In the world frame,
    rotate each 3-row block by ``R_base_to_world``.

    Parameters
    ----------
    geometry
        Link offsets of the leg.
    q_leg_rad
        Joint angles (rad), shape ``(5,)``.

    Raises
    ------
    wbc.exceptions.InvalidInput
        (a ``ValueError``) if ``q_leg_rad`` is not a finite array of shape ``(5,)``.
    """
    _, _, jacobian = _leg_kinematics(
        geometry, as_array("q_leg_rad", q_leg_rad, (_NUM_JOINTS,)), jacobian=True
    )
    return jacobian


def foot_pose_and_jacobian(
    geometry: LegGeometry, q_leg_rad: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """:func:`foot_pose` and :func:`foot_jacobian` from one pass along the chain.

    For a control tick that needs both: it costs about as much as either one alone.

    Returns
    -------
    p_foot_base_m, R_foot_to_base, J_foot_base
        As returned by :func:`foot_pose` and :func:`foot_jacobian`.
    """
    return _leg_kinematics(
        geometry, as_array("q_leg_rad", q_leg_rad, (_NUM_JOINTS,)), jacobian=True
    )


def _leg_kinematics(
    geometry: LegGeometry, q: NDArray[np.float64], *, jacobian: bool
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None]:
    """:func:`leg_kinematics` into new arrays, for the public functions."""
    p_foot, R_foot, J = np.empty(3), np.empty((3, 3)), np.empty((6, 5))
    leg_kinematics(geometry.offsets, q, p_foot, R_foot, J)
    return p_foot, R_foot, (J if jacobian else None)


@njit
def leg_kinematics(
    offsets: NDArray[np.float64],
    q: NDArray[np.float64],
    p_foot: NDArray[np.float64],
    R_foot: NDArray[np.float64],
    J: NDArray[np.float64],
) -> None:
    """Walk the chain once: foot position, orientation and Jacobian in the base frame.

    The kernel behind :func:`foot_pose` and :func:`foot_jacobian`, and what the compiled action
    layer (:mod:`wbc.locomotion`) calls at every tick. ``offsets`` is
    :attr:`LegGeometry.offsets` (6, 3), ``q`` the leg's five angles (rad); the results go to
    ``p_foot`` (3,), ``R_foot`` (3, 3) and ``J`` (6, 5). No input is checked here.

    The three pitch joints share the hip roll link's y axis, so everything below the hip pitch
    joint is a planar chain in the roll link's x-z plane: a rotation by ``theta`` about y maps
    ``(x, y, z)`` to ``(x c + z s, y, z c - x s)``. The chain is solved in roll-link
    coordinates and rotated into the base frame once, by ``R_roll = Rz(q_yaw) Rx(q_roll)``, whose
    columns are the roll link's axes ``e_x, e_y, e_z`` in the base frame.
    """
    hip, roll_in_yaw, pitch_in_roll = offsets[0], offsets[1], offsets[2]
    c0, s0 = math.cos(q[0]), math.sin(q[0])
    c1, s1 = math.cos(q[1]), math.sin(q[1])
    # R_roll = [e_x e_y e_z]; e_x is also the yaw link's x axis, the hip roll axis.
    exx, exy, exz = c0, s0, 0.0
    eyx, eyy, eyz = -s0 * c1, c0 * c1, s1
    ezx, ezy, ezz = s0 * s1, -c0 * s1, c1

    # Planar chain in roll-link coordinates, origin at the hip pitch joint.
    theta_thigh = q[2]
    theta_shank = theta_thigh + q[3]
    theta_foot = theta_shank + q[4]
    knee_x, knee_y, knee_z = _rotate_about_y(theta_thigh, offsets[3])
    dx, dy, dz = _rotate_about_y(theta_shank, offsets[4])
    ankle_x, ankle_y, ankle_z = knee_x + dx, knee_y + dy, knee_z + dz
    dx, dy, dz = _rotate_about_y(theta_foot, offsets[5])
    foot_x, foot_y, foot_z = ankle_x + dx, ankle_y + dy, ankle_z + dz
    # Foot site relative to the hip roll joint, still in roll-link coordinates.
    fr_x = pitch_in_roll[0] + foot_x
    fr_y = pitch_in_roll[1] + foot_y
    fr_z = pitch_in_roll[2] + foot_z

    # Hip roll joint in the base frame: hip yaw joint plus Rz(q_yaw) times its offset.
    roll_x = hip[0] + c0 * roll_in_yaw[0] - s0 * roll_in_yaw[1]
    roll_y = hip[1] + s0 * roll_in_yaw[0] + c0 * roll_in_yaw[1]
    roll_z = hip[2] + roll_in_yaw[2]
    p_x = roll_x + exx * fr_x + eyx * fr_y + ezx * fr_z
    p_y = roll_y + exy * fr_x + eyy * fr_y + ezy * fr_z
    p_z = roll_z + exz * fr_x + eyz * fr_y + ezz * fr_z
    p_foot[0], p_foot[1], p_foot[2] = p_x, p_y, p_z

    # R_foot = R_roll Ry(theta_foot) = [e_x c - e_z s, e_y, e_x s + e_z c].
    c4, s4 = math.cos(theta_foot), math.sin(theta_foot)
    R_foot[0, 0], R_foot[0, 1], R_foot[0, 2] = exx * c4 - ezx * s4, eyx, exx * s4 + ezx * c4
    R_foot[1, 0], R_foot[1, 1], R_foot[1, 2] = exy * c4 - ezy * s4, eyy, exy * s4 + ezy * c4
    R_foot[2, 0], R_foot[2, 1], R_foot[2, 2] = exz * c4 - ezz * s4, eyz, exz * s4 + ezz * c4

    # Linear columns a_i x (p_foot - o_i). Yaw: a = base z, lever taken in the base frame.
    # The others in roll-link coordinates (u, v, w), then rotated by R_roll:
    #   roll, a = e_x: (1, 0, 0) x r = (0, -r_z, r_y), r = foot relative to the roll joint;
    #   pitch joints, a = e_y: (0, 1, 0) x r = (r_z, 0, -r_x), r = foot relative to the joint.
    J[0, 0], J[1, 0], J[2, 0] = -(p_y - hip[1]), p_x - hip[0], 0.0
    J[3, 0], J[4, 0], J[5, 0] = 0.0, 0.0, 1.0
    for k in range(1, 5):
        if k == 1:
            u, v, w = 0.0, -fr_z, fr_y
        elif k == 2:
            u, v, w = foot_z, 0.0, -foot_x
        elif k == 3:
            u, v, w = foot_z - knee_z, 0.0, knee_x - foot_x
        else:
            u, v, w = foot_z - ankle_z, 0.0, ankle_x - foot_x
        J[0, k] = exx * u + eyx * v + ezx * w
        J[1, k] = exy * u + eyy * v + ezy * w
        J[2, k] = exz * u + eyz * v + ezz * w
        # Angular columns: the roll axis e_x, then the shared pitch axis e_y.
        J[3, k], J[4, k], J[5, k] = (exx, exy, exz) if k == 1 else (eyx, eyy, eyz)


@njit
def _rotate_about_y(angle_rad: float, vector: NDArray[np.float64]) -> tuple[float, float, float]:
    """``Ry(angle_rad) @ vector``."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    x, y, z = vector[0], vector[1], vector[2]
    return x * c + z * s, y, z * c - x * s


@njit
def leg_link_frames(offsets: NDArray[np.float64], q: NDArray[np.float64],
                    origins: NDArray[np.float64], rotations: NDArray[np.float64]) -> None:
    """The leg's five link frames in the base frame: origins (5, 3) (m) and rotations
    (5, 3, 3), hip yaw link, hip roll link, thigh, shank, foot.

    The frames of :func:`foot_pose`: origin ``o_k = o_{k-1} + R_{k-1} offset_k``, orientation
    ``R_yaw = Rz(q_yaw)``, ``R_roll = R_yaw Rx(q_roll)`` and the pitch links
    ``R_roll Ry(theta)`` with ``theta`` the sum of the pitch angles above them.
    """
    c0, s0 = math.cos(q[0]), math.sin(q[0])
    c1, s1 = math.cos(q[1]), math.sin(q[1])
    rotations[0] = 0.0
    rotations[0, 0, 0], rotations[0, 0, 1] = c0, -s0
    rotations[0, 1, 0], rotations[0, 1, 1] = s0, c0
    rotations[0, 2, 2] = 1.0
    origins[0] = offsets[0]
    roll = rotations[1]  # R_roll = [e_x e_y e_z]
    roll[0, 0], roll[1, 0], roll[2, 0] = c0, s0, 0.0
    roll[0, 1], roll[1, 1], roll[2, 1] = -s0 * c1, c0 * c1, s1
    roll[0, 2], roll[1, 2], roll[2, 2] = s0 * s1, -c0 * s1, c1
    theta = 0.0
    for k in range(1, 5):
        parent = rotations[k - 1]
        for i in range(3):
            origins[k, i] = origins[k - 1, i] + (parent[i, 0] * offsets[k, 0]
                                                 + parent[i, 1] * offsets[k, 1]
                                                 + parent[i, 2] * offsets[k, 2])
        if k == 1:
            continue
        theta += q[k]
        c, s = math.cos(theta), math.sin(theta)
        for i in range(3):  # R_roll Ry(theta) = [e_x c - e_z s, e_y, e_x s + e_z c]
            rotations[k, i, 0] = roll[i, 0] * c - roll[i, 2] * s
            rotations[k, i, 1] = roll[i, 1]
            rotations[k, i, 2] = roll[i, 0] * s + roll[i, 2] * c


@njit
def leg_link_points(offsets: NDArray[np.float64], points_local: NDArray[np.float64],
                    q: NDArray[np.float64], out: NDArray[np.float64]) -> None:
    """Points fixed in each of the leg's five links, in the base frame (m).

    ``points_local`` (5, 3) holds one point per link (hip yaw link, hip roll link, thigh, shank,
    foot) in that link's frame (:func:`leg_link_frames`), such as its centre of mass; ``out``
    (5, 3) receives them in the base frame.
    """
    origins, rotations = np.empty((5, 3)), np.empty((5, 3, 3))
    leg_link_frames(offsets, q, origins, rotations)
    for k in range(5):
        for i in range(3):
            out[k, i] = origins[k, i] + (rotations[k, i, 0] * points_local[k, 0]
                                         + rotations[k, i, 1] * points_local[k, 1]
                                         + rotations[k, i, 2] * points_local[k, 2])
