"""A whole policy step of control ticks and physics steps, compiled: the environments' hot loops.

The action layer is :mod:`wbc.locomotion` (the code a robot runs), or for the joint-space
environment a joint PD (:func:`pd_torques`, :func:`joint_loop`); this module only puts it
between MuJoCo's physics steps. :func:`control_loop` calls ``mj_step1``, the tick (which reads
the simulation through :meth:`bonnie_env.robot.BonnieModel.state_views` and writes the torques
straight into ``ctrl``), ``mj_step2``, then ``mj_step`` for the remaining physics steps of the
tick, with MuJoCo's C functions called from numba (:mod:`bonnie_env.mujoco_c`): at 500 ticks per
simulated second, a Python loop around them cost more than the physics.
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
from wbc.jit import njit
from wbc.kernels import INVALID_INPUT
from wbc.locomotion.records import RobotRecord, State
from wbc.locomotion.tick import INVALID_COMMAND, NON_FINITE_TORQUE, control_tick, records

#: Codes of a tick that stops the loop: the physics step is not taken.
_STOPS = (INVALID_INPUT, INVALID_COMMAND, NON_FINITE_TORQUE, IMU_FAILED)


class PushState(NamedTuple):
    """A push under way (arrays of one entry, updated in place by :func:`apply_push`).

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
    """Before a physics step: while steps are left, apply the push's force to the base and
    count one down; the step after the last one writes zeros. ``push_tuple`` is the
    :class:`PushState` as a plain tuple (numba types NamedTuples in Python,
    :func:`wbc.locomotion.tick.records`)."""
    push = PushState(*push_tuple)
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


@njit
def estimate_state(estimation: tuple, draws: NDArray[np.float64], robot: RobotRecord,
                   dt_s: float, state: State) -> int:
    """One tick of the robot's sensing: sample the sensors, run the estimator with the soles'
    contact sensors (already sensed, :func:`sense_contact`), and fill the action layer's
    ``state`` from the estimate. Returns 1, or :data:`wbc.estimation.kalman.IMU_FAILED`."""
    e = Estimation(*estimation)
    reading = SensorReading(*e.reading)
    sample_sensors(SensorNoise(*e.noise), SensorViews(*e.views), SensorMemory(*e.sensor_memory),
                   draws, dt_s, reading)
    memory, estimate = EstimatorMemory(*e.memory), Estimate(*e.estimate)
    code = estimator_step(EstimatorConfig(*e.config), robot, memory, reading, e.contact, dt_s,
                          estimate)
    if code != 1:
        return code
    write_state(memory, reading, estimate, state)
    return 1


if mujoco_c.AVAILABLE:
    _step, _step1, _step2 = mujoco_c.mj_step, mujoco_c.mj_step1, mujoco_c.mj_step2

    @njit
    def control_loop(model_address: int, data_address: int, ticks: int, substeps: int,
                     push: tuple, qfrc_actuator: NDArray[np.float64], qvel: NDArray[np.float64],
                     joint_dofs: NDArray[np.int64], totals: tuple, tick_arguments: tuple,
                     dt_s: float, outputs: tuple, ctrl: NDArray[np.float64],
                     xfrc_base: NDArray[np.float64], touch: NDArray[np.float64],
                     contact_threshold_n: float, estimation: tuple | None,
                     draws: NDArray[np.float64] | None) -> tuple[int, int]:
        """``ticks`` control ticks of ``substeps`` physics steps each.

        ``tick_arguments`` is ``(robot, gains, wbc, command, memory, state)`` of
        :func:`wbc.locomotion.tick.control_tick` (``state`` views of ``MjData``), ``outputs``
        its outputs; each record as a plain tuple (:func:`wbc.locomotion.tick.records`). The
        torques go to ``ctrl``. ``push`` is a :class:`PushState` and ``totals`` the
        :class:`LoopTotals` it accumulates, both as plain tuples too. Each tick first senses the
        feet's contact from ``touch`` (the soles' touch readings, N) into the state's
        ``foot_contact`` (:func:`sense_contact`). With ``estimation`` (an
        :class:`Estimation` as a plain tuple; None for the simulator's own state)
        each tick first runs :func:`estimate_state` into ``state``, drawing row ``k`` of
        ``draws`` (ticks, ``DRAWS_PER_TICK``). Returns ``(code, ticks done)``: ``code`` is 1,
        or the error code of the tick that stopped the loop (its physics step not taken, not
        counted).
        """
        robot, gains, wbc, command, memory, state, outputs = records(*tick_arguments, outputs)
        sums = LoopTotals(*totals)
        for k in range(ticks):
            _step1(model_address, data_address)
            sense_contact(touch, contact_threshold_n, state.foot_contact)
            if estimation is not None:
                code = estimate_state(estimation, draws[k], robot, dt_s, state)
                if code != 1:
                    return code, k
            code = control_tick(robot, gains, wbc, command, memory, state, dt_s, outputs, ctrl)
            if code in _STOPS:
                return code, k
            sums.residual_n[0] += outputs.residual_n[0]
            if code != 1:
                sums.fallbacks[0] += 1.0
            for s in range(substeps):
                apply_push(push, xfrc_base)
                if s == 0:
                    _step2(model_address, data_address)
                else:
                    _step(model_address, data_address)
            sums.energy_j[0] += joint_power(qfrc_actuator, qvel, joint_dofs) * dt_s
        return 1, ticks
else:
    control_loop = None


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
    def joint_loop(model_address: int, data_address: int, ticks: int, substeps: int,
                   push: tuple, qfrc_actuator: NDArray[np.float64], qvel: NDArray[np.float64],
                   joint_dofs: NDArray[np.int64], totals: tuple, pd: tuple, robot: tuple,
                   state_tuple: tuple, dt_s: float, ctrl: NDArray[np.float64],
                   xfrc_base: NDArray[np.float64], touch: NDArray[np.float64],
                   contact_threshold_n: float, estimation: tuple | None,
                   draws: NDArray[np.float64] | None) -> tuple[int, int]:
        """:func:`control_loop` with the joint PD (:func:`pd_torques`) as the action layer.

        Each tick: ``mj_step1``, the feet's contact, the estimator (with ``estimation``, as
        in :func:`control_loop`; ``robot`` is the :class:`RobotRecord` as a plain tuple), the
        PD on the measured joints of ``state_tuple`` (the action layer's
        :class:`wbc.locomotion.State`, views of ``MjData`` or the estimator's buffers) into
        ``ctrl``, then the tick's physics steps with the push. Returns ``(code, ticks
        done)`` as :func:`control_loop` does.
        """
        state = State(*state_tuple)
        robot_record = RobotRecord(*robot)
        sums = LoopTotals(*totals)
        for k in range(ticks):
            _step1(model_address, data_address)
            sense_contact(touch, contact_threshold_n, state.foot_contact)
            if estimation is not None:
                code = estimate_state(estimation, draws[k], robot_record, dt_s, state)
                if code != 1:
                    return code, k
            code = pd_torques(pd, state.q_rad, state.qd_radps, ctrl)
            if code != 1:
                return code, k
            for s in range(substeps):
                apply_push(push, xfrc_base)
                if s == 0:
                    _step2(model_address, data_address)
                else:
                    _step(model_address, data_address)
            sums.energy_j[0] += joint_power(qfrc_actuator, qvel, joint_dofs) * dt_s
        return 1, ticks
else:
    joint_loop = None
