"""A stance leg: ``tau = -J^T w`` on the hip and knee, and the ankle strategy on the ankle.

The QP's wrench has no pitch moment (the seed's 4-component wrench on a line foot), so without an
ankle law the sagittal plane is an inverted pendulum on a line contact. The released ankle puts
the centre of pressure where the CoM's error says: ``cop = k_p (x_com - x_support) + k_d (v_com -
v_command)`` along the heading, and ``tau_ankle = f_z cop``, clipped so that the centre of
pressure stays on the foot (``-e f_z heel <= tau_ankle <= e f_z toe``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from wbc.jit import njit
from wbc.joint_torques import wrench_joint_torques
from wbc.locomotion.records import LocomotionGains, RobotRecord


@njit
def clip_keep_nan(value: float, low: float, high: float) -> float:
    """``value`` clipped to ``[low, high]``, NaN kept: ``min(high, max(low, nan))`` would give
    ``low``, a finite torque made of garbage, where the caller must see the NaN."""
    if value != value:
        return value
    return min(high, max(low, value))


@njit
def ankle_centre_of_pressure(gains: LocomotionGains, heading_rad: float,
                             contact: NDArray[np.float64], p_com_world_m: NDArray[np.float64],
                             v_com_world_mps: NDArray[np.float64],
                             p_foot_world_m: NDArray[np.float64],
                             v_command_world: NDArray[np.float64]) -> float:
    """Where the ankle strategy puts the centre of pressure, ahead of the ankle (m).

    The support point is the middle of the feet in double support, else the stance foot.
    """
    ch, sh = math.cos(heading_rad), math.sin(heading_rad)
    if contact[0] != 0.0 and contact[1] != 0.0:
        sx = 0.5 * (p_foot_world_m[0, 0] + p_foot_world_m[1, 0])
        sy = 0.5 * (p_foot_world_m[0, 1] + p_foot_world_m[1, 1])
    else:
        k = 0 if contact[0] != 0.0 else 1
        sx, sy = p_foot_world_m[k, 0], p_foot_world_m[k, 1]
    com_error_x = ch * (p_com_world_m[0] - sx) + sh * (p_com_world_m[1] - sy)
    com_rate_x = ch * (v_com_world_mps[0] - v_command_world[0]) \
        + sh * (v_com_world_mps[1] - v_command_world[1])
    return gains.cop_kp * com_error_x + gains.cop_kd_s * com_rate_x


@njit
def stance_torques(side: int, gains: LocomotionGains, robot: RobotRecord,
                   u: NDArray[np.float64], jacobian_world: NDArray[np.float64], cop_m: float,
                   ankle_pitch_nm: float, torque: NDArray[np.float64]) -> None:
    """Torques of stance leg ``side`` (0 right, 1 left) into ``torque[5 side : 5 side + 5]``.

    Hip yaw, hip roll, hip pitch and knee: ``tau = -J^T w`` with the sole's world Jacobian rows
    ``[v; omega_z]`` and the wrench ``w = (f_x, f_y, f_z, tau_z)`` the ground exerts on the foot.
    Ankle: ``f_z cop`` plus the optional trunk-pitch term ``ankle_pitch_nm``, clipped to the foot.
    """
    j0, w0 = 5 * side, 4 * side
    fz = u[w0 + 2]
    wrench_joint_torques(jacobian_world[:, 0:4], u[w0:w0 + 4], torque[j0:j0 + 4])
    edge = gains.cop_edge_fraction * fz
    torque[j0 + 4] = clip_keep_nan(ankle_pitch_nm + fz * cop_m, -edge * robot.heel_m,
                                   edge * robot.toe_m)
