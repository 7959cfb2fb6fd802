"""The whole robot's mass properties from the encoders: its centre of mass (where it is and how
fast it moves relative to the base) and its rotational inertia about it."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wbc.jit import njit
from wbc.kinematics import leg_link_frames, leg_link_points
from wbc.locomotion.records import RobotRecord

#: Time step of the directional derivative of the CoM along the joint velocities (s).
_RATE_STEP_S = 1e-4


@njit
def com_in_base(robot: RobotRecord, q: NDArray[np.float64], out: NDArray[np.float64]) -> None:
    """The CoM in the base frame (m): ``(m_trunk c_trunk + sum_k m_k c_k(q)) / M`` over the
    trunk and the ten leg links, each link's CoM placed by
    :func:`wbc.kinematics.leg_link_points`."""
    points = np.empty((5, 3))
    total = robot.trunk_mass_kg
    for i in range(3):
        out[i] = robot.trunk_mass_kg * robot.trunk_com_base_m[i]
    for side in range(2):
        leg_link_points(robot.leg_offsets[side], robot.link_coms_m[side],
                        q[5 * side:5 * side + 5], points)
        for k in range(5):
            mass = robot.link_masses_kg[side, k]
            total += mass
            for i in range(3):
                out[i] += mass * points[k, i]
    for i in range(3):
        out[i] /= total


@njit
def com_rate_in_base(robot: RobotRecord, q: NDArray[np.float64], qd: NDArray[np.float64],
                     out: NDArray[np.float64]) -> None:
    """``d/dt`` of :func:`com_in_base` at joint rates ``qd`` (m/s, base frame): the central
    difference of the CoM along ``qd`` over +-0.1 ms, exact to ~1e-10 m/s at walking rates."""
    ahead, behind = np.empty(3), np.empty(3)
    step = _RATE_STEP_S * qd
    com_in_base(robot, q + step, ahead)
    com_in_base(robot, q - step, behind)
    for i in range(3):
        out[i] = (ahead[i] - behind[i]) / (2.0 * _RATE_STEP_S)


@njit
def composite_inertia_base(robot: RobotRecord, q: NDArray[np.float64],
                           out: NDArray[np.float64]) -> None:
    """The whole robot's rotational inertia about its CoM, in the base frame (kg m^2) (3, 3):
    ``sum_b R_b I_b R_b^T + m_b (|r_b|^2 E - r_b r_b^T)`` over the trunk and the leg links,
    ``I_b`` each body's principal inertia (diagonal in its frame), ``r_b`` its CoM relative to
    the whole CoM (parallel-axis theorem). What the single rigid body of the seed takes as
    ``I_b`` at the standing pose."""
    com = np.empty(3)
    com_in_base(robot, q, com)
    out[:, :] = 0.0
    _add_body(robot.trunk_mass_kg, robot.trunk_inertia_kgm2, np.eye(3),
              robot.trunk_com_base_m - com, out)
    origins, rotations, points = np.empty((5, 3)), np.empty((5, 3, 3)), np.empty((5, 3))
    for side in range(2):
        q_leg = q[5 * side:5 * side + 5]
        leg_link_frames(robot.leg_offsets[side], q_leg, origins, rotations)
        leg_link_points(robot.leg_offsets[side], robot.link_coms_m[side], q_leg, points)
        for k in range(5):
            _add_body(robot.link_masses_kg[side, k], robot.link_inertias_kgm2[side, k],
                      rotations[k], points[k] - com, out)


@njit
def _add_body(mass: float, principal: NDArray[np.float64], rotation: NDArray[np.float64],
              offset: NDArray[np.float64], out: NDArray[np.float64]) -> None:
    """``out += R diag(principal) R^T + m (|r|^2 E - r r^T)``."""
    r_sq = offset[0] ** 2 + offset[1] ** 2 + offset[2] ** 2
    for i in range(3):
        for j in range(3):
            value = 0.0
            for k in range(3):
                value += rotation[i, k] * principal[k] * rotation[j, k]
            value -= mass * offset[i] * offset[j]
            if i == j:
                value += mass * r_sq
            out[i, j] += value
