"""The robot-side controller: the policy at 50 Hz, the estimator and the action layer at 500 Hz.

:class:`PolicyRunner` is what a robot runs between reading its sensors and writing its motors,
and it is the environment's ``state_source="estimated"`` step taken apart tick by tick, with
the same code: every policy step the observation
(:func:`wbc.locomotion.observation.observe_from_tuples`) of the last tick's estimate, the
sample's contact, the gait clock, the velocity command and the last action; the policy; the
action's :class:`wbc.locomotion.Command` (through the action space of the policy's action
layer, :mod:`wbc.locomotion.layers`); then,
every tick, the estimator and the action layer in one compiled call
(:class:`wbc.estimation.EstimatedController`). The tests hold it to the environment's torques
and observations bit for bit.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc._checks import as_array, as_scalar
from wbc.config import WBCConfig
from wbc.deploy.robot_interface import RobotSample
from wbc.estimation import EstimatedController, EstimatorConfig, StateEstimator
from wbc.exceptions import InvalidInput
from wbc.locomotion import (
    ACTION_SIZE,
    OBSERVATION_SIZE,
    ActionLayer,
    Command,
    LocomotionController,
    LocomotionGains,
    RobotDescription,
    State,
)
from wbc.locomotion.command_filter import COMMAND_RATE_LIMIT, VelocityCommand
from wbc.locomotion.layers import DEFAULT_ACTION_LAYER
from wbc.locomotion.layers import action_layer as layer_named  # the argument's name is taken
from wbc.locomotion.observation import check_observe, observe_from_tuples
from wbc.mass_properties import com_in_base


class Policy(Protocol):
    """A policy as SB3 and :class:`wbc.locomotion.onnx_policy.OnnxPolicy` offer it."""

    def predict(self, observation: NDArray[np.float32]) -> tuple[NDArray[np.float32], object]:
        """The action (11,) in [-1, 1] for one observation (:data:`OBSERVATION_SIZE`,)."""


class PolicyRunner:
    """Sensor samples in, joint torques out: policy, estimator and action layer.

    Parameters
    ----------
    robot
        The robot's description (``models/bonnie_description.json``).
    policy
        Anything with ``predict(observation) -> (action, _)``; its input is float32.
    control_hz, policy_hz
        Tick and policy rates (Hz); ``policy_hz`` must divide ``control_hz``.
    wbc_config, gains, estimator_config, action_layer
        As the environment's arguments of the same names (defaults: the environment's). The
        action layer must be the one the policy was trained with: by default the one the
        policy names (``policy.action_layer``: an exported ONNX file's metadata,
        :class:`wbc.locomotion.onnx_policy.OnnxPolicy`), else ``"v2"``; one that contradicts
        the policy's raises.
    command_rate_limit
        Largest change per second of the velocity command (:mod:`wbc.locomotion.command_filter`).

    Notes
    -----
    :meth:`step` returns finite torques or raises (:class:`wbc.SensorFailure`,
    :class:`wbc.InvalidInput`, ``FloatingPointError``); the caller's reaction is the motors'
    damping mode (:func:`wbc.deploy.control_loop.run_episode`).
    """

    def __init__(self, robot: RobotDescription, policy: Policy, *, control_hz: float = 500.0,
                 policy_hz: float = 50.0, wbc_config: WBCConfig | None = None,
                 gains: LocomotionGains | None = None,
                 estimator_config: EstimatorConfig | None = None,
                 command_rate_limit: ArrayLike | None = COMMAND_RATE_LIMIT,
                 action_layer: str | ActionLayer | None = None) -> None:
        control_hz = as_scalar("control_hz", control_hz, minimum=0.0, strict=True)
        policy_hz = as_scalar("policy_hz", policy_hz, minimum=0.0, strict=True)
        if control_hz % policy_hz:
            raise InvalidInput(f"rates must divide: control_hz {control_hz}, policy_hz "
                               f"{policy_hz}")
        if not callable(getattr(policy, "predict", None)):
            raise InvalidInput(f"policy: expected an object with predict(observation), got "
                               f"{type(policy).__name__}")
        self.robot, self.policy = robot, policy
        self.control_dt = 1.0 / control_hz
        self.policy_dt = 1.0 / policy_hz
        self.ticks_per_policy_step = round(control_hz / policy_hz)
        declared = getattr(policy, "action_layer", None)  # an exported policy's metadata
        if action_layer is None:
            action_layer = DEFAULT_ACTION_LAYER if declared is None else declared
        try:
            layer = layer_named(action_layer)
        except ValueError as error:
            raise InvalidInput(str(error)) from None
        if declared is not None and declared != layer.name:
            raise InvalidInput(f"action_layer: the policy was trained with the {declared} "
                               f"action layer, not {layer.name}")
        #: The action layer (action space, gains, the WBC's yaw damping) the policy drives.
        self.action_layer = layer
        self.controller = LocomotionController(
            robot, layer.wbc_config(robot) if wbc_config is None else wbc_config,
            layer.gains if gains is None else gains)
        self.estimator = StateEstimator(robot, estimator_config)
        self.tick = EstimatedController(self.estimator, self.controller)
        self.velocity = VelocityCommand(command_rate_limit)
        self._robot_tuple = tuple(self.controller.robot_record)
        self._state_tuple = tuple(self.tick.state)
        #: The last observation the policy saw (float64, :data:`OBSERVATION_SIZE`).
        self.observation = np.zeros(OBSERVATION_SIZE)
        self._contact = np.zeros(2)
        self._feet, self._jacobians = np.zeros((2, 3)), np.zeros((2, 6, 5))
        self._observe_checked = False
        #: The policy's last action, clipped to [-1, 1] (what the next observation carries).
        self.last_action = self.action_layer.actions.standing()
        #: The Command of the policy step under way (None before the first tick).
        self.command: Command | None = None
        #: Samples handled since the reset, and ticks the robot's clock says were missed.
        self.ticks = 0
        self.skipped_ticks = 0
        self._k, self._next_policy_k, self._last_time_s = 0, 0, 0.0

    @property
    def state(self) -> State:
        """The action layer's input, the estimator's output of the last tick."""
        return self.tick.state

    def set_velocity_command(self, command: ArrayLike, ramp: bool = True) -> None:
        """Ask for ``[vx, vy, wz]`` (m/s, m/s, rad/s, heading frame): what a joystick calls.
        With ``ramp`` it is approached at the rate limit, as the environment's commands are."""
        self.velocity.set(command, ramp)

    def reset(self, p_base_world_m: ArrayLike, start: State | None = None,
              velocity_command: ArrayLike = (0.0, 0.0, 0.0)) -> None:
        """Start an episode, standing, with the base at ``p_base_world_m`` (m, world).

        ``start`` is the state known at the start, as the environment knows it at reset; by
        default it is built from the first sample (its IMU and encoders, the base at
        ``p_base_world_m`` and still, the CoM from the legs' masses).
        """
        p_base = as_array("p_base_world_m", p_base_world_m, (3,))
        self.controller.reset(heading_rad=0.0)
        v_base = np.zeros(3) if start is None else as_array("start.v_base_world_mps",
                                                             start.v_base_world_mps, (3,))
        self.estimator.reset(p_base, v_base)
        self._start = start
        self._p_base_start = p_base
        self.velocity.reset(velocity_command)
        self.last_action = self.action_layer.actions.standing()
        self.command = None
        self.ticks = 0

    def warm_up(self, ticks: int = 12) -> None:
        """Run ``ticks`` ticks (a policy step and more) on a standing sample, then leave the
        runner for :meth:`reset`: the first tick of a real episode then does not wait for
        numba to load the compiled code and onnxruntime to plan the graph (about a second)."""
        sample = RobotSample()
        sample.reading.q_rad[:] = self.robot.q_stand_rad
        self.reset(np.array([0.0, 0.0, 0.5]))
        for _ in range(ticks):
            self.step(sample)
        self.reset(np.array([0.0, 0.0, 0.5]))

    def _write_start(self, sample: RobotSample) -> None:
        """Fill the state and the estimate with the known start before the first tick."""
        state = self.tick.state
        if self._start is not None:
            for name in State._fields:
                getattr(state, name)[...] = as_array(
                    f"start.{name}", getattr(self._start, name), getattr(state, name).shape)
        else:
            reading = sample.reading
            state.R_body_to_world[:, :] = reading.R_body_to_world
            state.gyro_body_radps[:] = reading.gyro_body_radps
            state.q_rad[:] = reading.q_rad
            state.qd_radps[:] = reading.qd_radps
            state.p_base_world_m[:] = self._p_base_start
            state.v_base_world_mps[:] = 0.0
            com_base = np.empty(3)
            com_in_base(self.controller.robot_record, np.ascontiguousarray(reading.q_rad),
                        com_base)
            state.p_com_world_m[:] = self._p_base_start + reading.R_body_to_world @ com_base
            state.v_com_world_mps[:] = 0.0
        estimate = self.estimator.estimate
        estimate.p_com_world_m[:] = state.p_com_world_m
        estimate.v_com_world_mps[:] = state.v_com_world_mps
        estimate.p_base_world_m[:] = state.p_base_world_m
        estimate.v_base_world_mps[:] = state.v_base_world_mps
        if not all(np.isfinite(getattr(state, name)).all() for name in State._fields):
            raise InvalidInput("start: the first sample or the start state is not finite")

    def step(self, sample: RobotSample) -> NDArray[np.float64]:
        """Joint torques (10,) (N m, :data:`wbc.locomotion.JOINT_NAMES` order) for one sample.

        At the first tick of each policy step (every ``ticks_per_policy_step`` ticks of the
        robot's clock, ``sample.time_s``) the policy acts first, on the last tick's estimate
        and this sample's contact; the environment's observation after a step is taken at the
        same instant. A sample that comes more than one tick after the last (the loop missed
        one) is integrated over the ticks that passed.

        Raises
        ------
        wbc.SensorFailure
            The IMU stayed bad.
        wbc.InvalidInput
            A malformed sample, a non-finite or wrongly sized action, or a refused state.
        FloatingPointError
            A non-finite torque (zeros are in the controller's torque).
        """
        n = self.ticks_per_policy_step
        if self.ticks == 0:
            elapsed, self._k = 1, 0
            self._write_start(sample)
            self._act(sample.contact)
            self._next_policy_k = n
        else:
            # Ticks since the last sample, from the robot's clock: a sample the loop missed
            # must not slow the gait clock or the estimator's integration (capped at a policy
            # step; the loop's timeout handles longer gaps).
            ticks = round((sample.time_s - self._last_time_s) / self.control_dt)
            elapsed = min(max(1, ticks), n)
            self._k += elapsed
            if self._k >= self._next_policy_k:
                self.velocity.advance(self.policy_dt)
                self._act(sample.contact)
                self._next_policy_k = (self._k // n + 1) * n
        self._last_time_s = sample.time_s
        torque = self.tick.step(sample.reading, sample.contact, self.command,
                                elapsed * self.control_dt)
        self.ticks += 1
        self.skipped_ticks += elapsed - 1
        return torque

    def _act(self, contact: tuple[bool, bool]) -> None:
        """One policy step: observation, policy, clipped action, command."""
        self._contact[0] = 1.0 if contact[0] else 0.0
        self._contact[1] = 1.0 if contact[1] else 0.0
        controller = self.controller
        written = observe_from_tuples(self._robot_tuple, self._state_tuple,
                                      self.robot.q_stand_rad, self._contact,
                                      controller.heading_rad, controller.phase,
                                      controller.ground_height_m, self.velocity.current,
                                      self.last_action, self._feet,
                                      self._jacobians, self.observation)
        if not self._observe_checked:
            check_observe(written)
            self._observe_checked = True
        raw, _ = self.policy.predict(self.observation.astype(np.float32))
        action = np.asarray(raw, dtype=float).reshape(-1)
        if action.shape != (ACTION_SIZE,) or not np.isfinite(action).all():
            raise InvalidInput(f"policy: expected {ACTION_SIZE} finite numbers, got "
                               f"{action.tolist()}")
        action = np.clip(action, -1.0, 1.0)
        self.command = self.action_layer.actions.command(action, self.velocity.current)
        self.last_action = action
