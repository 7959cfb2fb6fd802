"""One control tick of the action layer, compiled: from what the robot measures to joint torques.

:func:`control_tick` runs, in this order:

1. the gait clock and the contact schedule (:mod:`wbc.locomotion.gait`);
2. the legs' kinematics from the encoders (:func:`wbc.kinematics.leg_kinematics`): sole points
   and their world Jacobians; early touch-downs and the ground's height from the feet that
   are sensed on it (:mod:`wbc.locomotion.ground`);
3. the WBC reference from the command, its CoM height above that ground
   (:mod:`wbc.locomotion.reference`);
4. the seed's QP for the stance feet's wrenches (:func:`wbc.kernels.wbc_solve`, with the
   project's ``native`` solver, its acceptance check and the static-support fallback);
5. stance legs (``tau = -J^T w`` and the ankle strategy, :mod:`wbc.locomotion.stance`) and swing
   legs (:mod:`wbc.locomotion.swing`);
6. the torque limits, and the non-finite guard: a non-finite state, an invalid command or a
   non-finite torque sends zeros and says so in the return code.

For a QP backend other than ``native`` the same tick runs in two compiled halves around the
backend's call: :func:`prepare` (steps 1-3 and the QP's ``P`` and ``q``) and :func:`finish`
(step 5-6), so the action layer is the same code whatever the solver.

From Python, :func:`control_tick_in`, :func:`prepare_in` and :func:`finish_in` take the tick's
records as one :data:`TickContext` (built once, :func:`new_tick_context`): numba types and
unboxes a reference in about 1 us, where the records' ~80 arrays one by one cost several.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from wbc.jit import njit, reference_record
from wbc.kernels import INVALID_INPUT, WBCConstants, all_finite, assemble, wbc_solve
from wbc.kinematics import leg_kinematics
from wbc.locomotion.gait import advance_clock, contact_schedule
from wbc.locomotion.ground import detect_touchdown, ground_height, record_ground
from wbc.locomotion.records import Command, LocomotionGains, Memory, Outputs, RobotRecord, State
from wbc.locomotion.reference import wbc_reference
from wbc.locomotion.stance import ankle_centre_of_pressure, clip_keep_nan, stance_torques
from wbc.locomotion.swing import swing_torques

#: Return code of a tick whose torques came out non-finite (zeros were sent instead).
NON_FINITE_TORQUE = -20
#: Return code of a tick refused for its command or time step (zeros sent, memory untouched).
INVALID_COMMAND = -21


@njit
def state_is_finite(state: State) -> bool:
    """Whether every measured quantity is finite (the tick refuses anything else)."""
    return (all_finite(state.R_body_to_world) and all_finite(state.gyro_body_radps)
            and all_finite(state.q_rad) and all_finite(state.qd_radps)
            and all_finite(state.p_base_world_m) and all_finite(state.v_base_world_mps)
            and all_finite(state.p_com_world_m) and all_finite(state.v_com_world_mps)
            and all_finite(state.foot_contact))


@njit
def command_is_valid(command: Command, dt_s: float) -> bool:
    """Whether the command can drive the clock and the reference: every field finite, a
    positive period and time step, a duty in [0.5, 1]. (Finiteness alone would let a zero
    period or a NaN yaw rate poison the clock for good.)"""
    return (all_finite(command.a_com_feedforward_mps2)
            and all_finite(command.foothold_offset_m)
            and all_finite(command.velocity_command)
            and np.isfinite(command.roll_rad) and np.isfinite(command.pitch_rad)
            and np.isfinite(command.yaw_offset_rad) and np.isfinite(command.swing_height_m)
            and command.period_s > 0.0 and np.isfinite(command.period_s)
            and 0.5 <= command.duty <= 1.0 and dt_s > 0.0 and np.isfinite(dt_s))


@njit
def omega_world(state: State, out: NDArray[np.float64]) -> None:
    """Base angular velocity in the world frame (rad/s): ``R gyro``."""
    R, w = state.R_body_to_world, state.gyro_body_radps
    for i in range(3):
        out[i] = R[i, 0] * w[0] + R[i, 1] * w[1] + R[i, 2] * w[2]


@njit
def legs_in_world(robot: RobotRecord, state: State, p_foot_world_m: NDArray[np.float64],
                  jacobian_world: NDArray[np.float64]) -> None:
    """Sole points (2, 3) (m, world) and their world Jacobians (2, 6, 5) over each leg's joints.

    ``p = p_base + R p_base_frame``, and each 3-row block of the base-frame Jacobian rotated by
    ``R``: what ``mj_jacSite`` gives for the leg's columns.
    """
    R, p_base = state.R_body_to_world, state.p_base_world_m
    p_local, R_foot, J = np.empty(3), np.empty((3, 3)), np.empty((6, 5))
    for side in range(2):
        leg_kinematics(robot.leg_offsets[side], state.q_rad[5 * side:5 * side + 5], p_local,
                       R_foot, J)
        for i in range(3):
            p_foot_world_m[side, i] = p_base[i] + (R[i, 0] * p_local[0] + R[i, 1] * p_local[1]
                                                   + R[i, 2] * p_local[2])
        for block in range(2):
            for i in range(3):
                for j in range(5):
                    jacobian_world[side, 3 * block + i, j] = (
                        R[i, 0] * J[3 * block, j] + R[i, 1] * J[3 * block + 1, j]
                        + R[i, 2] * J[3 * block + 2, j])


@njit
def plan(robot: RobotRecord, gains: LocomotionGains, command: Command, memory: Memory,
         state: State, dt_s: float, outputs: Outputs) -> int:
    """Steps 1-3: clock, schedule, leg kinematics, touch-down and ground height, the world
    angular velocity and the WBC reference (into ``outputs``).

    Returns 1; or :data:`wbc.kernels.INVALID_INPUT` (a non-finite state) or
    :data:`INVALID_COMMAND`, with the memory untouched.
    """
    if not state_is_finite(state):
        return INVALID_INPUT
    if not command_is_valid(command, dt_s):
        return INVALID_COMMAND
    advance_clock(memory, command.period_s, command.velocity_command[2], dt_s)
    contact_schedule(memory.phase[0], command.duty, outputs.contact, outputs.progress)
    legs_in_world(robot, state, outputs.p_foot_world_m, outputs.jacobian_world)
    detect_touchdown(gains, state, outputs.contact, outputs.progress)
    record_ground(gains, state, outputs.contact, outputs.p_foot_world_m, dt_s, memory)
    omega_world(state, outputs.omega_world_radps)
    wbc_reference(command, memory.heading_rad[0], ground_height(memory) + gains.com_height_m,
                  state.p_com_world_m,
                  outputs.p_foot_world_m, outputs.reference, outputs.desired,
                  outputs.v_command_world)
    return 1


@njit
def prepare(robot: RobotRecord, gains: LocomotionGains, wbc: WBCConstants, command: Command,
            memory: Memory, state: State, dt_s: float, outputs: Outputs,
            a: NDArray[np.float64], hessian: NDArray[np.float64],
            linear: NDArray[np.float64]) -> int:
    """The tick up to the QP, for a backend outside the compiled code: :func:`plan`, then the
    seed's ``A`` (6, 8), ``b_d`` (into ``outputs``), ``P`` (8, 8) and ``q`` (8,)
    (:func:`wbc.kernels.assemble`). Returns 1, or :func:`plan`'s error code."""
    code = plan(robot, gains, command, memory, state, dt_s, outputs)
    if code != 1:
        return code
    if not assemble(wbc, state.p_com_world_m, state.v_com_world_mps, state.R_body_to_world,
                    outputs.omega_world_radps,
                    outputs.p_foot_world_m, outputs.reference, memory.u_prev, a, outputs.b_d,
                    hessian, linear, outputs.desired):
        return INVALID_INPUT
    return 1


@njit
def finish(robot: RobotRecord, gains: LocomotionGains, command: Command, memory: Memory,
           state: State, outputs: Outputs, status: int, torque: NDArray[np.float64]) -> int:
    """Steps 5-6 from the wrenches in ``outputs.u``: stance and swing legs, torque limits, the
    non-finite guard. Records ``status`` and ``|A u - b_d|`` (from ``outputs.residual``) and
    moves ``u`` into ``memory.u_prev``. Returns ``status``, or :data:`NON_FINITE_TORQUE`."""
    outputs.status[0] = status
    memory.u_prev[:] = outputs.u
    r = outputs.residual
    outputs.residual_n[0] = math.sqrt(r[0] ** 2 + r[1] ** 2 + r[2] ** 2 + r[3] ** 2 + r[4] ** 2
                                      + r[5] ** 2)
    heading = memory.heading_rad[0]
    ch, sh = math.cos(heading), math.sin(heading)
    R = state.R_body_to_world
    omega = outputs.omega_world_radps
    v_command = outputs.v_command_world
    # Trunk pitch in the heading frame (forward lean positive) and its rate.
    pitch = math.atan2(-R[2, 0], R[0, 0] * ch + R[1, 0] * sh)
    pitch_rate = -sh * omega[0] + ch * omega[1]
    ankle_pitch = (gains.ankle_kp_nm_per_rad * (pitch - command.pitch_rad)
                   + gains.ankle_kd_nms_per_rad * pitch_rate)
    cop = ankle_centre_of_pressure(gains, heading, outputs.contact, state.p_com_world_m,
                                   state.v_com_world_mps, outputs.p_foot_world_m, v_command)
    for side in range(2):
        jacobian = outputs.jacobian_world[side]
        if outputs.contact[side] != 0.0:
            stance_torques(side, gains, robot, outputs.u, jacobian, cop, ankle_pitch, torque)
            memory.was_stance[side] = 1.0
            continue
        liftoff = memory.liftoff_world_m[side]
        if memory.was_stance[side] != 0.0:
            liftoff[:] = outputs.p_foot_world_m[side]
            memory.was_stance[side] = 0.0
        # The swing foot aims at the height of the foot it walks from (the ground it knows).
        swing_torques(side, gains, command, state, heading, outputs.progress[side], pitch,
                      robot.leg_offsets[side, 0], liftoff, outputs.p_foot_world_m[side],
                      jacobian, omega, v_command, memory.ground_z_m[1 - side], torque)
    # Finiteness before the clip: the clip keeps NaN but would turn an infinite torque into
    # the limit.
    if not all_finite(torque):
        torque[:] = 0.0
        return NON_FINITE_TORQUE
    for i in range(torque.shape[0]):
        limit = robot.torque_limit_nm[i]
        torque[i] = clip_keep_nan(torque[i], -limit, limit)
    return status


@njit
def control_tick(robot: RobotRecord, gains: LocomotionGains, wbc: WBCConstants,
                 command: Command, memory: Memory, state: State, dt_s: float, outputs: Outputs,
                 torque: NDArray[np.float64]) -> int:
    """One tick with the ``native`` QP solver; the joint torques (N m) go to ``torque`` (10,).

    ``wbc`` is :func:`wbc.kernels.pack_config` of the WBC's configuration. Returns the
    WBC status (1 solved, negative: the static-support fallback was sent),
    :data:`wbc.kernels.INVALID_INPUT` for a non-finite state, :data:`INVALID_COMMAND`, or
    :data:`NON_FINITE_TORQUE`; ``torque`` is zero in those three cases.
    """
    torque[:] = 0.0
    code = plan(robot, gains, command, memory, state, dt_s, outputs)
    if code != 1:
        outputs.status[0] = code
        return code
    status = wbc_solve(wbc, state.p_com_world_m, state.v_com_world_mps, state.R_body_to_world,
                       outputs.omega_world_radps, outputs.p_foot_world_m, outputs.reference,
                       outputs.contact[0] != 0.0, outputs.contact[1] != 0.0, memory.u_prev,
                       outputs.u, outputs.b_d,
                       outputs.residual, outputs.desired)
    if status == INVALID_INPUT:
        outputs.status[0] = INVALID_INPUT
        return INVALID_INPUT
    return finish(robot, gains, command, memory, state, outputs, status, torque)


@njit
def records(robot: tuple, gains: tuple, wbc: tuple, command: tuple, memory: tuple,
            state: tuple, outputs: tuple) -> tuple:
    """The records of :func:`control_tick` rebuilt from plain tuples of their fields.

    For calls from Python: numba types a plain tuple of arrays and floats from a fingerprint in
    C, but a NamedTuple through Python, which costs 10-15 us per call, more than the tick. The
    caller passes ``tuple(record)`` (kept while the record is the same object); rebuilding the
    NamedTuples in compiled code costs nothing.
    """
    return (RobotRecord(*robot), LocomotionGains(*gains), WBCConstants(*wbc), Command(*command),
            Memory(*memory), State(*state), Outputs(*outputs))


@njit
def control_tick_from_tuples(robot: tuple, gains: tuple, wbc: tuple, command: tuple,
                             memory: tuple, state: tuple, dt_s: float, outputs: tuple,
                             torque: NDArray[np.float64]) -> int:
    """:func:`control_tick` with each record passed as a plain tuple (see :func:`records`)."""
    r, g, w, c, m, s, o = records(robot, gains, wbc, command, memory, state, outputs)
    return control_tick(r, g, w, c, m, s, dt_s, o, torque)


#: Everything a tick reads and writes but the command, as one reference for calls from Python
#: (see :func:`wbc.jit.reference_record`): ``robot`` (:class:`RobotRecord`), ``gains``
#: (:class:`LocomotionGains`), ``wbc`` (:class:`wbc.kernels.WBCConstants`), ``memory``,
#: ``state``, ``outputs`` (the records), ``torque`` (10,) where the torques go (N m), and the
#: work arrays of a backend outside the compiled code: ``a`` (6, 8), ``hessian`` (8, 8) and
#: ``linear`` (8,), the QP's ``A``, ``P`` and ``q`` (:func:`prepare`).
TickContext = reference_record(
    "TickContext", ("robot", "gains", "wbc", "memory", "state", "outputs", "torque", "a",
                    "hessian", "linear"), __name__,
    "A tick's records and buffers, passed from Python as one reference (tick.TickContext).")


@njit
def new_tick_context(robot: RobotRecord, gains: LocomotionGains, wbc: WBCConstants,
                     memory: Memory, state: State, outputs: Outputs,
                     torque: NDArray[np.float64], a: NDArray[np.float64],
                     hessian: NDArray[np.float64], linear: NDArray[np.float64]) -> TickContext:
    """A :data:`TickContext` of these records and arrays (not copied)."""
    return TickContext(robot, gains, wbc, memory, state, outputs, torque, a, hessian, linear)


@njit
def control_tick_in(context: TickContext, command: tuple, dt_s: float) -> int:
    """:func:`control_tick` on a :data:`TickContext`, the command as a plain tuple of its
    fields (see :func:`records`)."""
    c = context
    return control_tick(c.robot, c.gains, c.wbc, Command(*command), c.memory, c.state, dt_s,
                        c.outputs, c.torque)


@njit
def prepare_in(context: TickContext, command: tuple, dt_s: float) -> int:
    """:func:`prepare` on a :data:`TickContext` (``P`` and ``q`` into its ``hessian`` and
    ``linear``)."""
    c = context
    return prepare(c.robot, c.gains, c.wbc, Command(*command), c.memory, c.state, dt_s,
                   c.outputs, c.a, c.hessian, c.linear)


@njit
def finish_in(context: TickContext, command: tuple, u: NDArray[np.float64],
              solved: int) -> int:
    """A backend's wrenches ``u`` (8,) into the tick: ``outputs.u``, the residual
    ``A u - b_d`` into ``outputs.residual``, then :func:`finish` with status ``solved`` (its
    torques into the context's ``torque``)."""
    c = context
    o = c.outputs
    o.u[:] = u
    for i in range(6):
        total = 0.0
        for j in range(8):
            total += c.a[i, j] * u[j]
        o.residual[i] = total - o.b_d[i]
    return finish(c.robot, c.gains, Command(*command), c.memory, c.state, o, solved, c.torque)
