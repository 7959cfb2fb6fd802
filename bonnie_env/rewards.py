"""Reward terms: each a small function of the step's quantities; signs live in the weights.

The environment multiplies each raw term by its weight (a keyword argument ``reward_weights``),
reports every weighted term in ``info`` as ``reward_<name>``, and returns their sum.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

#: Default weights. Positive terms are rewards, negative weights make penalties.
DEFAULT_WEIGHTS: dict[str, float] = {
    "tracking_lin_vel": 1.0,
    "tracking_ang_vel": 0.5,
    "alive": 0.5,
    "upright": -1.0,
    "height": -10.0,
    "energy": -2e-4,
    "action_rate": -0.02,
    "foot_slip": -0.2,
    "wbc_residual": -0.2,
    "fall": -10.0,
}


#: Widths of the tracking kernels: speed error (m/s) and yaw-rate error (rad/s) at which the
#: reward has fallen to 1/e.
LIN_VEL_SIGMA_MPS = 0.25
ANG_VEL_SIGMA_RADPS = 0.5


def tracking_lin_vel(command_xy: NDArray[np.float64], velocity_xy: NDArray[np.float64],
                     sigma_mps: float = LIN_VEL_SIGMA_MPS) -> float:
    """``exp(-|v_cmd - v|^2 / sigma^2)`` on the heading-frame horizontal velocity, in (0, 1]."""
    error = command_xy - velocity_xy
    return math.exp(-float(error @ error) / sigma_mps**2)


def tracking_ang_vel(command_wz: float, wz: float,
                     sigma_radps: float = ANG_VEL_SIGMA_RADPS) -> float:
    """``exp(-(w_cmd - w)^2 / sigma^2)`` on the yaw rate, in (0, 1]."""
    return math.exp(-((command_wz - wz) ** 2) / sigma_radps**2)


def upright(gravity_body: NDArray[np.float64]) -> float:
    """``|g_xy|^2`` of the unit gravity direction in the base frame: 0 when level."""
    return float(gravity_body[0] ** 2 + gravity_body[1] ** 2)


def height(com_z_m: float, target_m: float) -> float:
    """Squared CoM height error (m^2)."""
    return (com_z_m - target_m) ** 2


def energy(torque_nm: NDArray[np.float64], joint_velocity_radps: NDArray[np.float64]) -> float:
    """Mechanical power drawn, ``sum |tau qdot|`` (W)."""
    return float(np.abs(torque_nm * joint_velocity_radps).sum())


def action_rate(action: NDArray[np.float64], previous: NDArray[np.float64]) -> float:
    """``|a - a_prev|^2`` of the normalised action."""
    delta = action - previous
    return float(delta @ delta)


def foot_slip(foot_velocity_xy: NDArray[np.float64], in_contact: NDArray[np.bool_]) -> float:
    """Squared horizontal speed of the feet that touch the ground ((m/s)^2)."""
    return float((foot_velocity_xy[in_contact] ** 2).sum())


def wbc_residual(residual: NDArray[np.float64], weight_n: float) -> float:
    """``|A u - b_d|`` relative to the robot's weight: how far the QP fell short.

    Called on every control tick: ``sqrt(r @ r)`` is several times cheaper than
    ``np.linalg.norm`` on a 6-vector.
    """
    return math.sqrt(float(residual @ residual)) / weight_n
