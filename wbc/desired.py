"""The seed's desired values: PD laws that turn tracking errors into desired accelerations.

Frames: every vector is in the world frame. The orientation error ``(ln(R_d R_cur^T))^vee`` is a
world-frame rotation vector (the error rotation multiplies ``R_cur`` from the left), so the angular
velocities it is compared with are world-frame too (``omega_world = R_body_to_world @ gyro``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc import so3
from wbc._checks import as_array, as_gain, as_rotation
from wbc._linalg3 import Mat3, Vec3, mat_mat_t, mat_vec, sub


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
    """
    return np.array(_pd_law(
        as_gain("k_xp", k_xp).ravel().tolist(),
        as_gain("k_xd", k_xd).ravel().tolist(),
        sub(as_array("p_com_desired_world_m", p_com_desired_world_m, (3,)).tolist(),
            as_array("p_com_world_m", p_com_world_m, (3,)).tolist()),
        sub(as_array("v_com_desired_world_mps", v_com_desired_world_mps, (3,)).tolist(),
            as_array("v_com_world_mps", v_com_world_mps, (3,)).tolist()),
        as_array("a_com_feedforward_world_mps2", a_com_feedforward_world_mps2, (3,)).tolist(),
    ))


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
    """
    return np.array(_pd_law(
        as_gain("k_wp", k_wp).ravel().tolist(),
        as_gain("k_wd", k_wd).ravel().tolist(),
        orientation_error9(
            as_rotation("R_desired_body_to_world", R_desired_body_to_world).ravel().tolist(),
            as_rotation("R_body_to_world", R_body_to_world).ravel().tolist(),
        ),
        sub(as_array("omega_desired_world_radps", omega_desired_world_radps, (3,)).tolist(),
            as_array("omega_world_radps", omega_world_radps, (3,)).tolist()),
        as_array("omegadot_feedforward_world_radps2", omegadot_feedforward_world_radps2,
                 (3,)).tolist(),
    ))


def orientation_error9(r_desired: Mat3, r_current: Mat3) -> Vec3:
    """``(ln(R_d R_cur^T))^vee`` (rad, world) from row-major entries."""
    product = np.array(mat_mat_t(r_desired, r_current)).reshape(3, 3)
    return so3._log(product).tolist()


def _pd_law(k_p: Mat3, k_d: Mat3, error: Vec3, error_rate: Vec3, feedforward: Vec3) -> Vec3:
    """``K_p e + K_d e_dot + ff`` on Python floats; shared by both PD laws and the controller."""
    if k_p[1] == k_p[2] == k_p[3] == k_p[5] == k_p[6] == k_p[7] == 0.0 and (
        k_d[1] == k_d[2] == k_d[3] == k_d[5] == k_d[6] == k_d[7] == 0.0
    ):
        # Diagonal gains, the usual case: a third of the arithmetic.
        return [k_p[0] * error[0] + k_d[0] * error_rate[0] + feedforward[0],
                k_p[4] * error[1] + k_d[4] * error_rate[1] + feedforward[1],
                k_p[8] * error[2] + k_d[8] * error_rate[2] + feedforward[2]]
    p = mat_vec(k_p, error)
    d = mat_vec(k_d, error_rate)
    return [p[0] + d[0] + feedforward[0], p[1] + d[1] + feedforward[1],
            p[2] + d[2] + feedforward[2]]
