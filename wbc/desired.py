"""The seed's desired values: PD laws that turn tracking errors into desired accelerations.

Frames: every vector is in the world frame. The orientation error ``(ln(R_d R_cur^T))^vee`` is a
world-frame rotation vector (the error rotation multiplies ``R_cur`` from the left), so the angular
velocities it is compared with are world-frame too (``omega_world = R_body_to_world @ gyro``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc._checks import as_array, as_gain, as_rotation
from wbc.jit import njit
from wbc.so3 import orientation_error


def desired_com_acceleration(
    k_xp: ArrayLike,
    k_xd: ArrayLike,
    p_com_world_m: ArrayLike,
    v_com_world_mps: ArrayLike,
    p_com_desired_world_m: ArrayLike,
    v_com_desired_world_mps: ArrayLike,
    a_com_feedforward_world_mps2: ArrayLike = (0.0, 0.0, 0.0),
) -> NDArray[np.float64]:
    """Desired CoM acceleration (m/s^2, world): the seed's position PD law plus a feed-forward.

    ``xdd_d = K_xp (x_d - x) + K_xd (xd_d - xd) + a_ff``

    The feed-forward ``a_ff`` is how a learned policy (or a planner) drives the controller; with
    ``a_ff = 0`` this is exactly the seed's law. Gains are a scalar, a diagonal or a 3x3 matrix.
    Validates its inputs, then runs the kernel the controller runs (:func:`pd_law`).
    """
    out = np.empty(3)
    pd_law(as_gain("k_xp", k_xp), as_gain("k_xd", k_xd),
           as_array("p_com_desired_world_m", p_com_desired_world_m, (3,))
           - as_array("p_com_world_m", p_com_world_m, (3,)),
           as_array("v_com_desired_world_mps", v_com_desired_world_mps, (3,))
           - as_array("v_com_world_mps", v_com_world_mps, (3,)),
           as_array("a_com_feedforward_world_mps2", a_com_feedforward_world_mps2, (3,)), out)
    return out


def desired_angular_acceleration(
    k_wp: ArrayLike,
    k_wd: ArrayLike,
    R_body_to_world: ArrayLike,
    omega_world_radps: ArrayLike,
    R_desired_body_to_world: ArrayLike,
    omega_desired_world_radps: ArrayLike,
    omegadot_feedforward_world_radps2: ArrayLike = (0.0, 0.0, 0.0),
) -> NDArray[np.float64]:
    """Desired angular acceleration (rad/s^2, world): the seed's orientation PD law.

    ``omegadot_d = K_wp (ln(R_d R_cur^T))^vee + K_wd (omega_d - omega) + omegadot_ff``

    Validates its inputs, then runs the kernels the controller runs (:func:`orientation_error`,
    :func:`pd_law`).
    """
    error = np.empty(3)
    orientation_error(as_rotation("R_desired_body_to_world", R_desired_body_to_world),
                      as_rotation("R_body_to_world", R_body_to_world), error)
    out = np.empty(3)
    pd_law(as_gain("k_wp", k_wp), as_gain("k_wd", k_wd), error,
           as_array("omega_desired_world_radps", omega_desired_world_radps, (3,))
           - as_array("omega_world_radps", omega_world_radps, (3,)),
           as_array("omegadot_feedforward_world_radps2", omegadot_feedforward_world_radps2,
                    (3,)), out)
    return out


@njit
def pd_law(gain_p: NDArray[np.float64], gain_d: NDArray[np.float64], error: NDArray[np.float64],
           error_rate: NDArray[np.float64], feedforward: NDArray[np.float64],
           out: NDArray[np.float64]) -> None:
    """``out = K_p e + K_d e_dot + ff`` (3,) with 3x3 gains: both of the seed's PD laws."""
    for i in range(3):
        p = gain_p[i, 0] * error[0] + gain_p[i, 1] * error[1] + gain_p[i, 2] * error[2]
        d = (gain_d[i, 0] * error_rate[0] + gain_d[i, 1] * error_rate[1]
             + gain_d[i, 2] * error_rate[2])
        out[i] = p + d + feedforward[i]
