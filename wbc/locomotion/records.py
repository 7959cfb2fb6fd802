"""The named records at the compiled boundary of the action layer.

Every input and output of the compiled tick is a field of a ``typing.NamedTuple``: numba compiles
attribute access on them to a plain load, and a field inserted in one of them cannot silently
shift the others (the tick reads ``gains.cop_kp``, never ``gains[2]``). Immutable records hold
constants and the per-policy-step command; :class:`Memory`, :class:`State` and :class:`Outputs`
hold arrays whose contents the tick (or the caller) updates in place.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray


class LocomotionGains(NamedTuple):
    """Gains of the action layer outside the QP (documented choices).

    Attributes
    ----------
    ankle_kp_nm_per_rad, ankle_kd_nms_per_rad
        The seed prototype's ankle strategy on trunk pitch, per stance foot (N m/rad,
        N m s/rad). Off by default: on Bonnie it fell within 2 s at 40 and 3 (README).
    cop_kp, cop_kd_s
        The default ankle strategy: the centre of pressure moves ``cop_kp`` (m per m) with the
        CoM's horizontal offset from the support point and ``cop_kd_s`` (s) with its velocity
        error, along the heading; ``tau_ankle = f_z * cop``. 2.0 and 0.5 stand and survive
        3 N s pushes from all four sides.
    cop_edge_fraction
        How far towards toe and heel the centre of pressure may go (fraction of the foot's toe
        and heel lengths). 0.95 survives the largest sagittal push of those tried; 1.0 would let
        the foot start to roll.
    swing_kp_n_per_m, swing_kd_ns_per_m
        Task-space PD of a swing sole (N/m, N s/m): about 19 rad/s (3 Hz), critically damped
        within a factor 1.4, on Bonnie's 1.7 kg leg.
    swing_gravity_n
        Upward feed-forward on a swing sole (N): the weight of thigh, shank and foot.
    hip_yaw_kp, hip_yaw_kd
        Swing hip-yaw joint PD (N m/rad, N m s/rad).
    swing_ankle_kp, swing_ankle_kd
        Swing ankle joint PD that keeps the foot level (N m/rad, N m s/rad).
    raibert_gain_s
        Velocity-error gain of the foothold heuristic (s).
    com_height_m
        CoM height target (m) above the ground; about Bonnie's standing keyframe.
    touchdown_progress
        Swing progress from which a foot sensed on the ground ends its swing early
        (:mod:`wbc.locomotion.ground`); above 1 never (the v1 behaviour).
    ground_from_feet
        1.0: the ground's height follows the feet sensed on it (uneven ground); 0.0: it stays
        at its reset height (the v1 behaviour, flat ground).
    ground_time_constant_s
        Time constant (s) of the first-order filter from a stance foot's height to the
        ground's: a foot that lands on a bump or on its toe moves the CoM target smoothly.
    swing_yaw_world
        In [0, 1]: what a swing leg's hip yaw holds
        (:func:`wbc.locomotion.swing.swing_hip_yaw_target`): 0 the joint at zero, the foot
        turning with the trunk (v1, v2); 1 the foot at the commanded heading in the world (v3, v4).
    swing_clearance
        0, or in [0.05, 0.4]: the fraction of a swing at each of its ends in which the foot
        only rises (after lift-off) or only descends (before touch-down), at full swing height
        in between (:func:`wbc.locomotion.swing.swing_path`). 0: ``height sin(pi x)`` over the
        whole swing, the horizontal motion spread over all of it (layers v1-v4); 0.15 in v5.
    """

    ankle_kp_nm_per_rad: float = 0.0
    ankle_kd_nms_per_rad: float = 0.0
    cop_kp: float = 2.0
    cop_kd_s: float = 0.5
    cop_edge_fraction: float = 0.95
    swing_kp_n_per_m: float = 600.0
    swing_kd_ns_per_m: float = 25.0
    swing_gravity_n: float = 17.0
    hip_yaw_kp: float = 30.0
    hip_yaw_kd: float = 1.0
    swing_ankle_kp: float = 15.0
    swing_ankle_kd: float = 0.5
    raibert_gain_s: float = 0.25
    com_height_m: float = 0.50
    touchdown_progress: float = 0.5
    ground_from_feet: float = 1.0
    ground_time_constant_s: float = 0.3
    swing_yaw_world: float = 0.0
    swing_clearance: float = 0.0


class Command(NamedTuple):
    """What the policy (or a script) asks of the action layer for one policy step.

    Attributes
    ----------
    a_com_feedforward_mps2
        (3,) added to the WBC's CoM PD law (m/s^2), heading frame (x forward, y left, z up).
    roll_rad, pitch_rad
        Desired trunk roll and pitch (rad).
    yaw_offset_rad
        Desired yaw relative to the commanded heading (rad).
    period_s
        Gait cycle period (s): one step of each leg.
    duty
        Fraction of the cycle each foot is in stance, in [0.5, 1]; 1 means stand.
    foothold_offset_m
        (2,) added to the Raibert foothold (m, heading frame x, y); the left foot's y is
        mirrored.
    swing_height_m
        Apex of the swing foot above the ground (m).
    velocity_command
        (3,) commanded forward and lateral speed (m/s, heading frame) and yaw rate (rad/s).
    """

    a_com_feedforward_mps2: NDArray[np.float64]
    roll_rad: float
    pitch_rad: float
    yaw_offset_rad: float
    period_s: float
    duty: float
    foothold_offset_m: NDArray[np.float64]
    swing_height_m: float
    velocity_command: NDArray[np.float64]


class Memory(NamedTuple):
    """What the action layer carries from one tick to the next (arrays, updated in place).

    Attributes
    ----------
    heading_rad
        (1,) commanded heading (world yaw), integrated from the yaw-rate command.
    phase
        (1,) gait clock in [0, 1): the right leg's phase; the left leg runs half a cycle behind.
    was_stance
        (2,) 1.0 where a leg was in stance at the last tick (a swing starts on the change).
    liftoff_world_m
        (2, 3) where each sole left the ground (m, world): the start of its swing path.
    u_prev
        (8,) the last wrenches sent, for the seed's ``beta`` term.
    ground_z_m
        (2,) the sole height (m, world z) where each foot last stood, sensed on the ground
        (:mod:`wbc.locomotion.ground`).
    """

    heading_rad: NDArray[np.float64]
    phase: NDArray[np.float64]
    was_stance: NDArray[np.float64]
    liftoff_world_m: NDArray[np.float64]
    u_prev: NDArray[np.float64]
    ground_z_m: NDArray[np.float64]


def new_memory() -> Memory:
    """Zeroed :class:`Memory` (call :meth:`LocomotionController.reset` before use)."""
    return Memory(np.zeros(1), np.zeros(1), np.ones(2), np.zeros((2, 3)), np.zeros(8),
                  np.zeros(2))


class State(NamedTuple):
    """What the robot measures (or estimates) at a tick: the action layer's input besides the
    command (the contact schedule is the gait clock's; measured contact feeds the estimator and
    the observation).

    Attributes
    ----------
    R_body_to_world
        (3, 3) base orientation (IMU).
    gyro_body_radps
        (3,) base angular velocity in the base frame (IMU gyro).
    q_rad, qd_radps
        (10,) joint positions and velocities (encoders), right leg then left, each hip yaw,
        hip roll, hip pitch, knee, ankle.
    p_base_world_m, v_base_world_mps
        (3,) base (pelvis) origin and its velocity (m, m/s, world): from the simulator or a
        state estimator.
    p_com_world_m, v_com_world_mps
        (3,) whole-robot CoM and its velocity (m, m/s, world): the same sources.
    foot_contact
        (2,) 1.0 where a foot's contact sensor reports the ground, right then left (zeros on a
        robot without foot sensors): touch-down detection and the ground's height
        (:mod:`wbc.locomotion.ground`).
    """

    R_body_to_world: NDArray[np.float64]
    gyro_body_radps: NDArray[np.float64]
    q_rad: NDArray[np.float64]
    qd_radps: NDArray[np.float64]
    p_base_world_m: NDArray[np.float64]
    v_base_world_mps: NDArray[np.float64]
    p_com_world_m: NDArray[np.float64]
    v_com_world_mps: NDArray[np.float64]
    foot_contact: NDArray[np.float64]


class RobotRecord(NamedTuple):
    """The robot's constants as the compiled tick reads them (from
    :class:`wbc.locomotion.RobotDescription`).

    Attributes
    ----------
    leg_offsets
        (2, 6, 3) each leg's :attr:`wbc.kinematics.LegGeometry.offsets` (m), right then left.
    toe_m, heel_m
        Sole point to toe and to heel along the foot (m).
    torque_limit_nm
        (10,) symmetric torque limit of each joint (N m).
    trunk_mass_kg, trunk_com_base_m, trunk_inertia_kgm2, link_masses_kg, link_coms_m, \
    link_inertias_kgm2
        The mass distribution (:class:`wbc.locomotion.RobotDescription`).
    sole_radius_m
        Radius of the line foot's rounded sole (m).
    """

    leg_offsets: NDArray[np.float64]
    toe_m: float
    heel_m: float
    torque_limit_nm: NDArray[np.float64]
    trunk_mass_kg: float
    trunk_com_base_m: NDArray[np.float64]
    trunk_inertia_kgm2: NDArray[np.float64]
    link_masses_kg: NDArray[np.float64]
    link_coms_m: NDArray[np.float64]
    link_inertias_kgm2: NDArray[np.float64]
    sole_radius_m: float


class Outputs(NamedTuple):
    """What a tick computed besides the torques (arrays, overwritten by each tick).

    Attributes
    ----------
    contact
        (2,) the contact schedule: 1.0 where a leg is in stance.
    progress
        (2,) each swing's progress from lift-off (0) to touch-down (1); 0 in stance.
    status
        (1,) the WBC status: 1 solved, negative for a fallback (``wbc.kernels`` codes).
    residual_n
        (1,) ``|A u - b_d|`` (N).
    u
        (8,) the wrenches the ground exerts on the feet (N, N m, world).
    b_d, residual
        (6,) the seed's ``b_d`` and ``A u - b_d``.
    desired
        (4, 3) the feed-forwards (rows 0-1) and the PD laws' desired CoM and angular
        accelerations (rows 2-3), as :func:`wbc.kernels.wbc_solve` fills them.
    reference
        (6, 3) the WBC reference in :func:`wbc.kernels.wbc_solve`'s layout: CoM position and
        velocity targets, ``R_desired`` (rows 2-4), desired angular velocity.
    v_command_world
        (3,) the velocity command in the world frame (m/s), for the swing legs and the ankle.
    omega_world_radps
        (3,) the base's angular velocity in the world frame, ``R gyro`` (rad/s): computed once
        per tick for the QP, the ankle and the swing legs.
    p_foot_world_m
        (2, 3) sole points (m, world), from the leg kinematics.
    jacobian_world
        (2, 6, 5) each sole point's world Jacobian over its leg's joints (linear rows first).
    """

    contact: NDArray[np.float64]
    progress: NDArray[np.float64]
    status: NDArray[np.float64]
    residual_n: NDArray[np.float64]
    u: NDArray[np.float64]
    b_d: NDArray[np.float64]
    residual: NDArray[np.float64]
    desired: NDArray[np.float64]
    reference: NDArray[np.float64]
    v_command_world: NDArray[np.float64]
    omega_world_radps: NDArray[np.float64]
    p_foot_world_m: NDArray[np.float64]
    jacobian_world: NDArray[np.float64]


def new_outputs() -> Outputs:
    """Zeroed :class:`Outputs`."""
    return Outputs(np.ones(2), np.zeros(2), np.ones(1), np.zeros(1), np.zeros(8), np.zeros(6),
                   np.zeros(6), np.zeros((4, 3)), np.zeros((6, 3)), np.zeros(3), np.zeros(3),
                   np.zeros((2, 3)), np.zeros((2, 6, 5)))
