"""A whole policy step of control ticks and physics steps, compiled: the environments' hot loops.

The action layer is :mod:`wbc.locomotion` (the code a robot runs), or for the joint-space
environment a joint PD (:func:`pd_torques`, :func:`joint_loop`); this module only puts it
between MuJoCo's physics steps. :func:`control_loop` calls ``mj_step1``, the tick (which reads
the simulation through :meth:`bonnie_env.robot.BonnieModel.state_views` and writes the torques
straight into ``ctrl``), ``mj_step2``, then ``mj_step`` for the remaining physics steps of the
tick, with MuJoCo's C functions called from numba (:mod:`bonnie_env.mujoco_c`): at 500 ticks per
simulated second, a Python loop around them cost more than the physics. The environment hands
the loop its simulation, records and buffers as a few references built once (:data:`LoopContext`,
:data:`EstimationContext`, the tick's :data:`wbc.locomotion.tick.TickContext`), not as the
hundred arrays numba would otherwise type and unbox at every call.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from bonnie_env import mujoco_c
from bonnie_env.sensors import SensorMemory, SensorNoise, SensorViews, sample_sensors
from wbc.estimation.kalman import IMU_FAILED, estimator_step, write_state
from wbc.estimation.records import Estimate, EstimatorConfig, EstimatorMemory, SensorReading
from wbc.jit import njit, reference_record
from wbc.kernels import INVALID_INPUT
from wbc.locomotion.records import Command, RobotRecord, State
from wbc.locomotion.tick import (
    INVALID_COMMAND,
    NON_FINITE_TORQUE,
    TickContext,
    control_tick,
)

#: Codes of a tick that stops the loop: the physics step is not taken.
_STOPS = (INVALID_INPUT, INVALID_COMMAND, NON_FINITE_TORQUE, IMU_FAILED)


class PushState(NamedTuple):
    """A push under way (arrays of one entry, updated in place by :func:`push_base`).

    Attributes
    ----------
    steps_left
        Physics steps of the push still to apply.
    active
        1.0 while the last physics step applied a force (the next one must clear it).
    force_n
        (3,) the force (N, world) on the base while the push lasts.
    """

    steps_left: NDArray[np.float64]
    active: NDArray[np.float64]
    force_n: NDArray[np.float64]


class LoopTotals(NamedTuple):
    """What a run of ticks adds up (arrays of one entry, accumulated in place)."""

    energy_j: NDArray[np.float64]  # joint energy, sum |tau qdot| dt (J)
    residual_n: NDArray[np.float64]  # |A u - b_d| summed over the ticks (N)
    fallbacks: NDArray[np.float64]  # ticks whose QP fell back to the static-support wrench


def new_totals() -> LoopTotals:
    """Zeroed :class:`LoopTotals`."""
    return LoopTotals(np.zeros(1), np.zeros(1), np.zeros(1))


@njit
def joint_power(qfrc_actuator: NDArray[np.float64], qvel: NDArray[np.float64],
                dofs: NDArray[np.int64]) -> float:
    """``sum |tau qdot|`` (W) over the joint dofs ``dofs``."""
    total = 0.0
    for k in dofs:
        total += abs(qfrc_actuator[k] * qvel[k])
    return total


@njit
def apply_push(push_tuple: tuple, xfrc_base: NDArray[np.float64]) -> None:
    """:func:`push_base` with the :class:`PushState` as a plain tuple, for calls from Python
    (numba types NamedTuples in Python, :func:`wbc.locomotion.tick.records`)."""
    push_base(PushState(*push_tuple), xfrc_base)


@njit
def push_base(push: PushState, xfrc_base: NDArray[np.float64]) -> None:
    """Before a physics step: while steps are left, apply the push's force to the base
    (``xfrc_base``, the base's applied force, N, world) and count one down; the step after the
    last one writes zeros."""
    if push.steps_left[0] > 0.0:
        xfrc_base[0], xfrc_base[1], xfrc_base[2] = push.force_n[0], push.force_n[1], \
            push.force_n[2]
        push.steps_left[0] -= 1.0
        push.active[0] = 1.0
    elif push.active[0] != 0.0:
        xfrc_base[0] = xfrc_base[1] = xfrc_base[2] = 0.0
        push.active[0] = 0.0


class Estimation(NamedTuple):
    """What the estimated-state path needs at each tick (``state_source="estimated"``):
    the sensor model, the estimator, and where the soles' touch sensors read (each record as
    a plain tuple, see :func:`wbc.locomotion.tick.records`).

    Attributes
    ----------
    noise, views, sensor_memory
        :class:`bonnie_env.sensors.SensorNoise`, ``SensorViews``, ``SensorMemory``.
    config, memory, reading, estimate
        The estimator's ``EstimatorConfig``, ``EstimatorMemory``, its ``SensorReading`` and
        ``Estimate``.
    contact
        (2,) the feet's sensed contact (the action layer's ``State.foot_contact``, filled by
        :func:`sense_contact` before each tick).
    """

    noise: tuple
    views: tuple
    sensor_memory: tuple
    config: tuple
    memory: tuple
    reading: tuple
    estimate: tuple
    contact: NDArray[np.float64]


@njit
def sense_contact(touch: NDArray[np.float64], threshold_n: float,
                  contact: NDArray[np.float64]) -> None:
    """The feet's contact sensors: 1.0 where a sole's touch reading (N) exceeds
    ``threshold_n``, into ``contact`` (2,)."""
    for side in range(2):
        contact[side] = 1.0 if touch[side] > threshold_n else 0.0


#: An :class:`Estimation` as one reference for calls from Python (its records built once,
#: :func:`new_estimation_context`; see :func:`wbc.jit.reference_record`).
EstimationContext = reference_record(
    "EstimationContext", Estimation._fields, __name__,
    "The estimated-state path's records, as one reference (loop.EstimationContext).")


@njit
def new_estimation_context(estimation: tuple) -> EstimationContext:
    """An :data:`EstimationContext` of ``estimation`` (an :class:`Estimation` as a plain
    tuple of plain tuples); its arrays are shared, not copied."""
    e = Estimation(*estimation)
    return EstimationContext(SensorNoise(*e.noise), SensorViews(*e.views),
                             SensorMemory(*e.sensor_memory), EstimatorConfig(*e.config),
                             EstimatorMemory(*e.memory), SensorReading(*e.reading),
                             Estimate(*e.estimate), e.contact)


@njit
def sense_and_estimate(noise: SensorNoise, views: SensorViews, sensor_memory: SensorMemory,
                       config: EstimatorConfig, memory: EstimatorMemory,
                       reading: SensorReading, estimate: Estimate,
                       contact: NDArray[np.float64], draws: NDArray[np.float64],
                       robot: RobotRecord, dt_s: float, state: State) -> int:
    """One tick of the robot's sensing: sample the sensors, run the estimator with the soles'
    contact sensors (``contact``, already sensed, :func:`sense_contact`), and fill the action
    layer's ``state`` from the estimate. Returns 1, or
    :data:`wbc.estimation.kalman.IMU_FAILED`."""
    sample_sensors(noise, views, sensor_memory, draws, dt_s, reading)
    code = estimator_step(config, robot, memory, reading, contact, dt_s, estimate)
    if code != 1:
        return code
    write_state(memory, reading, estimate, state)
    return 1


@njit
def estimate_state(estimation: tuple, draws: NDArray[np.float64], robot: RobotRecord,
                   dt_s: float, state: State) -> int:
    """:func:`sense_and_estimate` with an :class:`Estimation` as a plain tuple (the Python
    loop's call)."""
    e = Estimation(*estimation)
    return sense_and_estimate(SensorNoise(*e.noise), SensorViews(*e.views),
                              SensorMemory(*e.sensor_memory), EstimatorConfig(*e.config),
                              EstimatorMemory(*e.memory), SensorReading(*e.reading),
                              Estimate(*e.estimate), e.contact, draws, robot, dt_s, state)


@njit
def estimate_state_in(e: EstimationContext, draws: NDArray[np.float64], robot: RobotRecord,
                      dt_s: float, state: State) -> int:
    """:func:`sense_and_estimate` on an :data:`EstimationContext` (the compiled loops')."""
    return sense_and_estimate(e.noise, e.views, e.sensor_memory, e.config, e.memory, e.reading,
                              e.estimate, e.contact, draws, robot, dt_s, state)


#: What the compiled loops read and write at every tick but the action layer's own records,
#: as one reference for calls from Python (:func:`wbc.jit.reference_record`: a call typing
#: and unboxing these arrays one by one cost 15 us per policy step). Fields:
#: ``model_address``/``data_address`` (the ``MjModel``/``MjData``), ``substeps`` physics steps
#: per tick, ``dt_s`` the tick (s), ``robot`` (:class:`RobotRecord`), ``state`` (the action
#: layer's :class:`State`), ``push`` (:class:`PushState`), ``qfrc_actuator`` and ``qvel``
#: (views of ``MjData``) with ``joint_dofs`` (10,) the joints' dof indices, ``totals``
#: (:class:`LoopTotals`), ``xfrc_base`` (3,) the base's applied force (N, world, a view),
#: ``touch`` (2,) the soles' touch readings (N, a view), ``contact_threshold_n`` (N), and
#: ``ctrl`` (10,) the motors' torques (N m, a view of ``MjData.ctrl``).
LoopContext = reference_record(
    "LoopContext", ("model_address", "data_address", "substeps", "dt_s", "robot", "state",
                    "push", "qfrc_actuator", "qvel", "joint_dofs", "totals", "xfrc_base",
                    "touch", "contact_threshold_n", "ctrl"), __name__,
    "The compiled loops' simulation and buffers, as one reference (loop.LoopContext).")


@njit
def new_loop_context(model_address: int, data_address: int, substeps: int, dt_s: float,
                     robot: tuple, state: tuple, push: tuple,
                     qfrc_actuator: NDArray[np.float64], qvel: NDArray[np.float64],
                     joint_dofs: NDArray[np.int64], totals: tuple,
                     xfrc_base: NDArray[np.float64], touch: NDArray[np.float64],
                     contact_threshold_n: float, ctrl: NDArray[np.float64]) -> LoopContext:
    """A :data:`LoopContext` of these (records as plain tuples of their fields; arrays shared,
    not copied)."""
    return LoopContext(model_address, data_address, substeps, dt_s, RobotRecord(*robot),
                       State(*state), PushState(*push), qfrc_actuator, qvel, joint_dofs,
                       LoopTotals(*totals), xfrc_base, touch, contact_threshold_n, ctrl)


if mujoco_c.AVAILABLE:
    _step, _step1, _step2 = mujoco_c.mj_step, mujoco_c.mj_step1, mujoco_c.mj_step2

    @njit
    def sense_tick(c: LoopContext, estimation: EstimationContext | None,
                   draws: NDArray[np.float64] | None, k: int) -> int:
        """A tick's start: ``mj_step1`` (positions, velocities and sensors brought up to date
        with ``qpos`` and ``qvel``), the feet's contact from the touch sensors into the
        state's ``foot_contact`` (:func:`sense_contact`), then with ``estimation`` the
        estimator into the state (:func:`estimate_state_in`, row ``k`` of ``draws``; None for
        the simulator's own state). Returns 1 or the estimator's error code."""
        _step1(c.model_address, c.data_address)
        sense_contact(c.touch, c.contact_threshold_n, c.state.foot_contact)
        if estimation is not None:
            return estimate_state_in(estimation, draws[k], c.robot, c.dt_s, c.state)
        return 1

    @njit
    def physics_steps(c: LoopContext) -> None:
        """A tick's physics after the action layer set ``ctrl``: ``mj_step2``, then
        ``mj_step`` for the tick's other physics steps, the push applied before each
        (:func:`push_base`); then the tick's joint energy into the totals."""
        for s in range(c.substeps):
            push_base(c.push, c.xfrc_base)
            if s == 0:
                _step2(c.model_address, c.data_address)
            else:
                _step(c.model_address, c.data_address)
        c.totals.energy_j[0] += joint_power(c.qfrc_actuator, c.qvel, c.joint_dofs) * c.dt_s

    @njit
    def control_loop(context: LoopContext, tick: TickContext, ticks: int, command: tuple,
                     estimation: EstimationContext | None,
                     draws: NDArray[np.float64] | None) -> tuple[int, int]:
        """``ticks`` control ticks of the whole-body controller, each of ``substeps`` physics
        steps.

        ``tick`` is the action layer's :data:`wbc.locomotion.tick.TickContext` (its state the
        context's, its torques a view of ``ctrl``), ``command`` the policy step's
        :class:`wbc.locomotion.Command` as a plain tuple. Each tick: :func:`sense_tick`,
        :func:`wbc.locomotion.tick.control_tick`, :func:`physics_steps`; the WBC's residual
        and fallbacks add to the context's totals. Returns ``(code, ticks done)``: ``code``
        is 1, or the error code of the tick that stopped the loop (its physics not taken,
        not counted).
        """
        c, t = context, tick
        command_record = Command(*command)
        for k in range(ticks):
            code = sense_tick(c, estimation, draws, k)
            if code != 1:
                return code, k
            code = control_tick(t.robot, t.gains, t.wbc, command_record, t.memory, t.state,
                                c.dt_s, t.outputs, t.torque)
            if code in _STOPS:
                return code, k
            c.totals.residual_n[0] += t.outputs.residual_n[0]
            if code != 1:
                c.totals.fallbacks[0] += 1.0
            physics_steps(c)
        return 1, ticks
else:
    sense_tick = physics_steps = control_loop = None


class JointPD(NamedTuple):
    """The joint-space action layer: a PD on each joint's position, at the control rate.

    Attributes
    ----------
    kp_nm_per_rad
        (10,) stiffness of each joint (N m/rad), :data:`wbc.locomotion.JOINT_NAMES` order.
    kd_nms_per_rad
        (10,) damping of each joint (N m s/rad).
    torque_limit_nm
        (10,) symmetric limit of each motor (N m): the PD's torque is clipped to it.
    q_target_rad
        (10,) the joint targets (rad) the policy set for this policy step.
    """

    kp_nm_per_rad: NDArray[np.float64]
    kd_nms_per_rad: NDArray[np.float64]
    torque_limit_nm: NDArray[np.float64]
    q_target_rad: NDArray[np.float64]


@njit
def pd_torques(pd_tuple: tuple, q_rad: NDArray[np.float64], qd_radps: NDArray[np.float64],
               ctrl: NDArray[np.float64]) -> int:
    """``tau = clip(kp (q_target - q) - kd qd, -limit, limit)`` per joint, into ``ctrl``.

    ``pd_tuple`` is a :class:`JointPD` as a plain tuple; ``q_rad`` and ``qd_radps`` (10,) the
    measured joint positions (rad) and velocities (rad/s). Returns 1, or
    :data:`wbc.locomotion.tick.NON_FINITE_TORQUE` (zeros sent) when a torque is not finite
    (a NaN measurement): a motor must never receive NaN.
    """
    pd = JointPD(*pd_tuple)
    for j in range(ctrl.shape[0]):
        tau = pd.kp_nm_per_rad[j] * (pd.q_target_rad[j] - q_rad[j]) \
            - pd.kd_nms_per_rad[j] * qd_radps[j]
        if not math.isfinite(tau):
            ctrl[:] = 0.0
            return NON_FINITE_TORQUE
        limit = pd.torque_limit_nm[j]
        ctrl[j] = min(max(tau, -limit), limit)
    return 1


if mujoco_c.AVAILABLE:

    @njit
    def joint_loop(context: LoopContext, pd: tuple, ticks: int,
                   estimation: EstimationContext | None,
                   draws: NDArray[np.float64] | None) -> tuple[int, int]:
        """:func:`control_loop` with the joint PD (:func:`pd_torques`, ``pd`` a
        :class:`JointPD` as a plain tuple) as the action layer: each tick
        :func:`sense_tick`, the PD on the state's measured joints into ``ctrl``,
        :func:`physics_steps`. Returns ``(code, ticks done)`` as :func:`control_loop` does.
        """
        c = context
        for k in range(ticks):
            code = sense_tick(c, estimation, draws, k)
            if code != 1:
                return code, k
            code = pd_torques(pd, c.state.q_rad, c.state.qd_radps, c.ctrl)
            if code != 1:
                return code, k
            physics_steps(c)
        return 1, ticks
else:
    joint_loop = None
