"""The WBC reference built from the velocity command and the policy's action."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from wbc.jit import njit
from wbc.locomotion.records import Command


@njit
def rpy_to_rotation(roll_rad: float, pitch_rad: float, yaw_rad: float,
                    out: NDArray[np.float64]) -> None:
    """``out = Rz(yaw) Ry(pitch) Rx(roll)`` (3, 3)."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    out[0, 0], out[0, 1], out[0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    out[1, 0], out[1, 1], out[1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    out[2, 0], out[2, 1], out[2, 2] = -sp, cp * sr, cp * cr


@njit
def wbc_reference(command: Command, heading_rad: float, com_height_m: float,
                  p_com_world_m: NDArray[np.float64], p_foot_world_m: NDArray[np.float64],
                  reference: NDArray[np.float64], desired: NDArray[np.float64],
                  v_command_world: NDArray[np.float64]) -> None:
    """The seed's targets for one tick, in the layout of :func:`wbc.kernels.wbc_solve`.

    - CoM position: with a speed commanded, the measured CoM (only the velocity is tracked);
      standing or stepping in place (zero speed), the middle of the feet; height
      ``com_height_m``.
    - CoM velocity: the command rotated from the heading frame into the world
      (``v_command_world``, also written out for the swing legs and the ankle strategy).
    - Orientation: ``Rz(heading + yaw_offset) Ry(pitch) Rx(roll)``; angular velocity
      ``(0, 0, yaw rate)``.
    - Feed-forwards (``desired`` rows 0-1): the action's CoM acceleration rotated into the world;
      no angular acceleration feed-forward.
    """
    ch, sh = math.cos(heading_rad), math.sin(heading_rad)
    vx, vy, wz = command.velocity_command[0], command.velocity_command[1], \
        command.velocity_command[2]
    v_command_world[0], v_command_world[1], v_command_world[2] = \
        ch * vx - sh * vy, sh * vx + ch * vy, 0.0
    px, py = p_com_world_m[0], p_com_world_m[1]
    if vx == 0.0 and vy == 0.0:
        px = 0.5 * (p_foot_world_m[0, 0] + p_foot_world_m[1, 0])
        py = 0.5 * (p_foot_world_m[0, 1] + p_foot_world_m[1, 1])
    reference[0, 0], reference[0, 1], reference[0, 2] = px, py, com_height_m
    reference[1, :] = v_command_world
    rpy_to_rotation(command.roll_rad, command.pitch_rad, heading_rad + command.yaw_offset_rad,
                    reference[2:5])
    reference[5, 0], reference[5, 1], reference[5, 2] = 0.0, 0.0, wz
    a = command.a_com_feedforward_mps2
    desired[0, 0], desired[0, 1], desired[0, 2] = ch * a[0] - sh * a[1], sh * a[0] + ch * a[1], \
        a[2]
    desired[1, :] = 0.0
