"""The whole robot's centre of mass from the encoders: where it is and how fast it moves
relative to the base."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wbc.jit import njit
from wbc.kinematics import leg_link_points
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
