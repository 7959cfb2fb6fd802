"""The action layer's control tick as one compiled kernel (numba, through ``wbc._jit``).

:func:`control_tick` is :meth:`bonnie_env.low_level.LowLevelController.step` for the ``native``
WBC solver: gait clock, WBC reference, the seed's QP (:func:`wbc.kernels.wbc_solve`, inlined),
stance torques with the ankle strategy, swing-leg control, torque limits. It reads MuJoCo's
arrays in place and writes the torques straight into ``ctrl``, so a tick is one call from
Python. At 500 ticks per simulated second the Python version cost more than the physics it
controls (about 110 us per tick against two 21 us ``mj_step``); this one costs a few
microseconds. The tests hold the two versions to each other tick by tick.

Packed inputs (built by ``LowLevelController``):

- ``command`` (14,): CoM acceleration feed-forward (3, heading frame), roll, pitch, yaw offset,
  period, duty, foothold offset (2), swing height, velocity command (vx, vy, wz).
- ``gains`` (14,): the fields of :class:`~bonnie_env.low_level.LowLevelGains`, in order.
- ``memory`` (24,, slots below): heading (rad), clock phase, stance-last-tick flags (2),
  lift-off points (2 x 3, m), ``u_prev`` (8), then outputs of the last tick: contact flags
  (2), swing progress (2), WBC status, residual norm ``|A u - b_d|`` (N).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from bonnie_env import mujoco_c
from wbc._jit import njit
from wbc.kernels import INVALID_INPUT, wbc_solve

#: Slots of ``memory``.
HEADING, PHASE, WAS_STANCE, LIFTOFF, U_PREV = 0, 1, 2, 4, 10
CONTACT, PROGRESS, STATUS, RESIDUAL = 18, 20, 22, 23
MEMORY_SIZE = 24
class TickViews(NamedTuple):
    """:func:`control_tick`'s state inputs, from ``qpos`` to ``torque_limit``, by name (see its
    docstring); also read by :func:`bonnie_env.observe.observe`."""

    qpos: NDArray[np.float64]
    qvel: NDArray[np.float64]
    rotation: NDArray[np.float64]
    p_com: NDArray[np.float64]
    v_com: NDArray[np.float64]
    feet: NDArray[np.float64]
    base_position: NDArray[np.float64]
    joint_anchor: NDArray[np.float64]
    joint_axis: NDArray[np.float64]
    leg_joints: NDArray[np.int64]
    jacobians: NDArray[np.float64]
    joint_qpos: NDArray[np.int64]
    leg_dof_start: NDArray[np.int64]
    torque_limit: NDArray[np.float64]


#: Return codes of :func:`control_tick` besides the WBC status.
NON_FINITE_TORQUE = -20


@njit
def control_tick(
    command: NDArray[np.float64],
    gains: NDArray[np.float64],
    memory: NDArray[np.float64],
    wbc_arrays: tuple,
    hip_offsets: NDArray[np.float64],
    foot_geometry: NDArray[np.float64],
    qpos: NDArray[np.float64],
    qvel: NDArray[np.float64],
    rotation: NDArray[np.float64],
    p_com: NDArray[np.float64],
    v_com: NDArray[np.float64],
    feet: NDArray[np.float64],
    base_position: NDArray[np.float64],
    joint_anchor: NDArray[np.float64],
    joint_axis: NDArray[np.float64],
    leg_joints: NDArray[np.int64],
    jacobians: NDArray[np.float64],
    joint_qpos: NDArray[np.int64],
    leg_dof_start: NDArray[np.int64],
    torque_limit: NDArray[np.float64],
    dt_s: float,
    u: NDArray[np.float64],
    b_d: NDArray[np.float64],
    residual: NDArray[np.float64],
    desired: NDArray[np.float64],
    torque: NDArray[np.float64],
) -> int:
    """One control tick; the joint torques (N m, ``JOINT_NAMES`` order) go to ``torque``.

    ``rotation`` is the base's ``R_body_to_world`` (3, 3), ``feet`` the sole points (2, 3);
    ``base_position``, ``joint_anchor`` and ``joint_axis`` are MuJoCo's ``xpos[base]``,
    ``xanchor`` and ``xaxis``, ``leg_joints`` (2, 5) each leg's joint ids, from which the soles'
    world Jacobians are computed into ``jacobians`` (2, 6, nv), linear rows first (what
    ``mj_jacSite`` gives: the tests hold them to it). ``foot_geometry`` is (toe, heel) in m.
    Returns the WBC status (1 solved, negative for a fallback),
    :data:`wbc.kernels.INVALID_INPUT` for a non-finite state, or :data:`NON_FINITE_TORQUE`;
    ``torque`` is left at zero in those two cases.
    """
    scalars, gravity, inertia, wbc_gains, weight_s, regulariser, beta_w_p = wbc_arrays
    for i in range(torque.shape[0]):
        torque[i] = 0.0
    vx, vy, wz = command[11], command[12], command[13]
    period, duty = command[6], command[7]
    memory[HEADING] += wz * dt_s
    memory[PHASE] = (memory[PHASE] + dt_s / period) % 1.0
    heading = memory[HEADING]
    # Contact schedule (bonnie_env.gait.GaitClock.schedule).
    swing_fraction = 1.0 - duty
    stance = np.empty(2, dtype=np.bool_)
    for side in range(2):
        phi = (memory[PHASE] + 0.5 * side) % 1.0
        if swing_fraction > 1e-6 and phi < swing_fraction:
            stance[side] = False
            memory[PROGRESS + side] = phi / swing_fraction
        else:
            stance[side] = True
            memory[PROGRESS + side] = 0.0
        memory[CONTACT + side] = 1.0 if stance[side] else 0.0
    ch, sh = math.cos(heading), math.sin(heading)

    # The WBC reference (LowLevelController.step).
    reference = np.empty((6, 3))
    v_cmd = np.array([ch * vx - sh * vy, sh * vx + ch * vy, 0.0])
    px, py = p_com[0], p_com[1]
    if vx == 0.0 and vy == 0.0:
        px, py = 0.5 * (feet[0, 0] + feet[1, 0]), 0.5 * (feet[0, 1] + feet[1, 1])
    reference[0, 0], reference[0, 1], reference[0, 2] = px, py, gains[13]
    reference[1, :] = v_cmd
    roll, pitch_cmd, yaw = command[3], command[4], heading + command[5]
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch_cmd), math.sin(pitch_cmd)
    cy, sy = math.cos(yaw), math.sin(yaw)
    reference[2, 0], reference[2, 1], reference[2, 2] = cy * cp, cy * sp * sr - sy * cr, \
        cy * sp * cr + sy * sr
    reference[3, 0], reference[3, 1], reference[3, 2] = sy * cp, sy * sp * sr + cy * cr, \
        sy * sp * cr - cy * sr
    reference[4, 0], reference[4, 1], reference[4, 2] = -sp, cp * sr, cp * cr
    reference[5, 0], reference[5, 1], reference[5, 2] = 0.0, 0.0, wz
    ax, ay, az = command[0], command[1], command[2]
    desired[0, 0], desired[0, 1], desired[0, 2] = ch * ax - sh * ay, sh * ax + ch * ay, az
    desired[1, :] = 0.0
    u_prev = memory[U_PREV:U_PREV + 8]  # read by wbc_solve before u is copied back below
    omega = _omega_world(rotation, qvel)
    status = wbc_solve(scalars, gravity, inertia, wbc_gains, weight_s, regulariser, beta_w_p,
                       p_com, v_com, rotation, omega, feet, reference, stance[0], stance[1],
                       u_prev, u, b_d, residual, desired)
    memory[STATUS] = status
    if status == INVALID_INPUT:
        return status
    memory[U_PREV:U_PREV + 8] = u
    memory[RESIDUAL] = math.sqrt(residual[0] ** 2 + residual[1] ** 2 + residual[2] ** 2
                                 + residual[3] ** 2 + residual[4] ** 2 + residual[5] ** 2)

    # Ankle strategy inputs: trunk pitch in the heading frame and the CoM's error and rate.
    pitch = math.atan2(-rotation[2, 0], rotation[0, 0] * ch + rotation[1, 0] * sh)
    pitch_error = pitch - pitch_cmd
    pitch_rate = -sh * omega[0] + ch * omega[1]
    if stance[0] and stance[1]:
        sx, sy_ = 0.5 * (feet[0, 0] + feet[1, 0]), 0.5 * (feet[0, 1] + feet[1, 1])
    else:
        k = 0 if stance[0] else 1
        sx, sy_ = feet[k, 0], feet[k, 1]
    com_error_x = ch * (p_com[0] - sx) + sh * (p_com[1] - sy_)
    com_rate_x = ch * (v_com[0] - v_cmd[0]) + sh * (v_com[1] - v_cmd[1])
    ankle_stance = gains[0] * pitch_error + gains[1] * pitch_rate
    toe, heel = foot_geometry[0], foot_geometry[1]
    nv = qvel.shape[0]
    for side in range(2):
        jac = jacobians[side]
        _site_jacobian(feet[side], base_position, rotation, joint_anchor, joint_axis,
                       leg_joints[side], leg_dof_start[side], jac)
        d0 = leg_dof_start[side]
        j0 = 5 * side
        if stance[side]:
            # tau = -J^T w on hip yaw, hip roll, hip pitch and knee (rows [v; omega_z]).
            fz = u[4 * side + 2]
            for j in range(4):
                col = d0 + j
                torque[j0 + j] = -(jac[0, col] * u[4 * side] + jac[1, col] * u[4 * side + 1]
                                   + jac[2, col] * fz + jac[5, col] * u[4 * side + 3])
            cop = gains[2] * com_error_x + gains[3] * com_rate_x
            ankle = ankle_stance + fz * cop
            edge = gains[4] * fz
            torque[j0 + 4] = _clip(ankle, -edge * heel, edge * toe)
            memory[WAS_STANCE + side] = 1.0
            continue
        # Swing: sole on its path to the Raibert foothold, hip yaw held, foot level.
        lift = LIFTOFF + 3 * side
        if memory[WAS_STANCE + side] != 0.0:
            memory[lift:lift + 3] = feet[side]
            memory[WAS_STANCE + side] = 0.0
        p_hip = np.empty(3)
        for i in range(3):
            p_hip[i] = qpos[i] + (rotation[i, 0] * hip_offsets[side, 0]
                                  + rotation[i, 1] * hip_offsets[side, 1]
                                  + rotation[i, 2] * hip_offsets[side, 2])
        ox = command[8]
        oy = command[9] * (1.0 if side else -1.0)
        stance_time = duty * period
        swing_time = max((1.0 - duty) * period, 1e-3)
        target = np.empty(3)
        target[0] = (p_hip[0] + 0.5 * stance_time * v_com[0] + gains[12] * (v_com[0] - v_cmd[0])
                     + (ch * ox - sh * oy))
        target[1] = (p_hip[1] + 0.5 * stance_time * v_com[1] + gains[12] * (v_com[1] - v_cmd[1])
                     + (sh * ox + ch * oy))
        target[2] = 0.0
        x = min(max(memory[PROGRESS + side], 0.0), 1.0)
        s = x * x * (3.0 - 2.0 * x)
        ds = 6.0 * x * (1.0 - x) / swing_time
        height = command[10]
        force = np.empty(3)
        for i in range(3):
            delta = target[i] - memory[lift + i]
            p_ref = memory[lift + i] + s * delta
            v_ref = ds * delta
            if i == 2:
                p_ref += height * math.sin(math.pi * x)
                v_ref += height * math.pi * math.cos(math.pi * x) / swing_time
            v_foot = 0.0
            for k in range(nv):
                v_foot += jac[i, k] * qvel[k]
            force[i] = gains[5] * (p_ref - feet[side, i]) + gains[6] * (v_ref - v_foot)
        force[2] += gains[7]
        for j in range(1, 4):
            col = d0 + j
            torque[j0 + j] = (force[0] * jac[0, col] + force[1] * jac[1, col]
                              + force[2] * jac[2, col])
        qa = joint_qpos[j0]
        torque[j0] = -gains[8] * qpos[qa] - gains[9] * qvel[d0]
        ankle_level = -(pitch + qpos[qa + 2] + qpos[qa + 3])
        torque[j0 + 4] = gains[10] * (ankle_level - qpos[qa + 4]) - gains[11] * qvel[d0 + 4]
    total = 0.0
    for i in range(torque.shape[0]):
        torque[i] = _clip(torque[i], -torque_limit[i], torque_limit[i])
        total += torque[i] * torque[i]
    if not np.isfinite(total):
        for i in range(torque.shape[0]):
            torque[i] = 0.0
        return NON_FINITE_TORQUE
    return status


@njit
def _site_jacobian(point: NDArray[np.float64], base_position: NDArray[np.float64],
                   rotation: NDArray[np.float64], anchor: NDArray[np.float64],
                   axis: NDArray[np.float64], joints: NDArray[np.int64], dof_start: int,
                   out: NDArray[np.float64]) -> None:
    """World Jacobian (6, nv) of a point on a leg: free joint, then the leg's hinges.

    Free joint: ``qvel[0:3]`` is the base origin's world velocity and ``qvel[3:6]`` the body-
    frame angular velocity, so column ``3 + i`` is ``(R e_i) x (p - x_base)`` over ``R e_i``.
    Hinge with world axis ``a`` through ``anchor``: ``a x (p - anchor)`` over ``a``. The other
    leg's columns are zero.
    """
    out[:, :] = 0.0
    for i in range(3):
        out[i, i] = 1.0
    rx, ry, rz = point[0] - base_position[0], point[1] - base_position[1], \
        point[2] - base_position[2]
    for i in range(3):
        ax, ay, az = rotation[0, i], rotation[1, i], rotation[2, i]
        out[0, 3 + i], out[1, 3 + i], out[2, 3 + i] = ay * rz - az * ry, az * rx - ax * rz, \
            ax * ry - ay * rx
        out[3, 3 + i], out[4, 3 + i], out[5, 3 + i] = ax, ay, az
    for k in range(joints.shape[0]):
        j, col = joints[k], dof_start + k
        ax, ay, az = axis[j, 0], axis[j, 1], axis[j, 2]
        rx, ry, rz = point[0] - anchor[j, 0], point[1] - anchor[j, 1], point[2] - anchor[j, 2]
        out[0, col], out[1, col], out[2, col] = ay * rz - az * ry, az * rx - ax * rz, \
            ax * ry - ay * rx
        out[3, col], out[4, col], out[5, col] = ax, ay, az


@njit
def _clip(value: float, low: float, high: float) -> float:
    """``value`` clipped to ``[low, high]``, NaN kept: ``min(high, max(low, nan))`` would give
    ``low``, a finite torque made of garbage, where the caller must see the NaN."""
    if value != value:
        return value
    return min(high, max(low, value))


@njit
def _omega_world(rotation: NDArray[np.float64], qvel: NDArray[np.float64]) -> NDArray[np.float64]:
    """Base angular velocity (rad/s, world) from the free joint's body-frame ``qvel[3:6]``."""
    out = np.empty(3)
    for i in range(3):
        out[i] = rotation[i, 0] * qvel[3] + rotation[i, 1] * qvel[4] + rotation[i, 2] * qvel[5]
    return out


@njit
def joint_power(qfrc_actuator: NDArray[np.float64], qvel: NDArray[np.float64],
                dofs: NDArray[np.int64]) -> float:
    """``sum |tau qdot|`` (W) over the joint dofs ``dofs``: :func:`bonnie_env.rewards.energy`."""
    total = 0.0
    for k in dofs:
        total += abs(qfrc_actuator[k] * qvel[k])
    return total


if mujoco_c.AVAILABLE:
    _step, _step1, _step2 = mujoco_c.mj_step, mujoco_c.mj_step1, mujoco_c.mj_step2

    @njit
    def control_loop(
        model_address: int,
        data_address: int,
        ticks: int,
        substeps: int,
        push: NDArray[np.float64],
        push_force: NDArray[np.float64],
        qfrc_actuator: NDArray[np.float64],
        joint_dofs: NDArray[np.int64],
        totals: NDArray[np.float64],
        head: tuple,
        tail: tuple,
        dt_s: float,
        outputs: tuple,
        ctrl: NDArray[np.float64],
        xfrc_base: NDArray[np.float64],
    ) -> tuple[int, int]:
        """``ticks`` control ticks of ``substeps`` physics steps each, as the environment's
        Python loop runs them: ``mj_step1``, :func:`control_tick` into ``ctrl``, ``mj_step2``,
        then ``substeps - 1`` times ``mj_step``. ``head`` (command and constants) and ``tail``
        (a :class:`TickViews`) are :func:`control_tick`'s arguments before ``dt_s``, ``outputs``
        those after it less the torque (``LowLevelController.kernel_arguments``).

        ``push`` is ``[steps_left, active]``: while steps are left, each physics step applies
        ``push_force`` (N, world) to the base (``xfrc_base``, its ``xfrc_applied[:3]``) and
        counts one down; the step after the last one writes zeros. ``totals`` accumulates the
        joint energy (J), the WBC residual (N, summed over ticks) and the fallback count.
        Returns ``(code, ticks done)``: ``code`` is 1, or :func:`control_tick`'s error code for
        the tick that stopped the loop (its physics step not taken, not counted).
        """
        memory, qvel = head[2], tail[1]
        for k in range(ticks):
            _step1(model_address, data_address)
            code = control_tick(*head, *tail, dt_s, *outputs, ctrl)
            if code == INVALID_INPUT or code == NON_FINITE_TORQUE:
                return code, k
            totals[1] += memory[RESIDUAL]
            if memory[STATUS] != 1.0:
                totals[2] += 1.0
            for s in range(substeps):
                if push[0] > 0.0:
                    xfrc_base[0], xfrc_base[1], xfrc_base[2] = \
                        push_force[0], push_force[1], push_force[2]
                    push[0] -= 1.0
                    push[1] = 1.0
                elif push[1] != 0.0:
                    xfrc_base[0] = xfrc_base[1] = xfrc_base[2] = 0.0
                    push[1] = 0.0
                if s == 0:
                    _step2(model_address, data_address)
                else:
                    _step(model_address, data_address)
            totals[0] += joint_power(qfrc_actuator, qvel, joint_dofs) * dt_s
        return 1, ticks
else:
    control_loop = None
