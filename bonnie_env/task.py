"""``BonnieTask``: the walking task's world, shared by every action layer's environment.

What an episode is does not depend on how the policy moves the robot: the robot and its
ground, the commands, the pushes, the randomization, the sensors and the state estimator, the
fall check and the reward's measurements. :class:`BonnieTask` holds all of them once;
:class:`bonnie_env.env.BonnieEnv` adds the whole-body controller as the action layer and
:class:`bonnie_env.joint_env.BonnieJointEnv` a joint PD, so the two tasks cannot drift apart.
A subclass builds its action layer, its spaces and its observation, and runs the physics of a
step; the rest is here.
"""

from __future__ import annotations

import collections
from collections.abc import Callable
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from numpy.typing import NDArray

from bonnie_env import copying, loop, readout, rewards, validation
from bonnie_env.commands import DEFAULT_RANGES, CommandProcess
from bonnie_env.pushes import PushProcess
from bonnie_env.randomization import DomainRandomization
from bonnie_env.rendering import RENDER_MODES, SceneRenderer
from bonnie_env.robot import BonnieModel, scene_xml
from bonnie_env.sensors import (
    SensorNoise,
    check_noise,
    new_sensor_memory,
    reset_sensor_memory,
    sensor_views,
)
from bonnie_env.terrain import Terrain, TerrainParameters, check_terrain, terrain_model
from wbc.estimation import StateEstimator, new_reading
from wbc.kernels import all_finite
from wbc.locomotion.records import State


class BonnieTask(gym.Env):
    """The walking task without an action layer (see the module docstring).

    A subclass passes its checked keyword arguments (those of the table in
    :mod:`bonnie_env.validation`) to :meth:`__init__`, and provides :meth:`_observe`,
    :meth:`_reset_action_layer`, :meth:`_initial_action` and ``step``. The reward's terms are
    those of :data:`REWARD_TERMS` (names of :data:`bonnie_env.rewards.TERMS`).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": list(RENDER_MODES),
                                          "render_fps": 50}
    #: The reward terms this task scores (a subclass without a WBC drops ``wbc_residual``).
    REWARD_TERMS: ClassVar[tuple[str, ...]] = tuple(rewards.TERMS)

    def __init__(self, arguments: dict[str, Any]) -> None:
        """Build the task from ``arguments``, the subclass's keyword arguments as given
        (what a copy is rebuilt from, :mod:`bonnie_env.copying`); they are checked here first.
        """
        self._init_kwargs = arguments
        validation.env_arguments(arguments)
        a = arguments
        policy_hz, control_hz, sim_hz = a["policy_hz"], a["control_hz"], a["sim_hz"]
        if sim_hz % control_hz or control_hz % policy_hz:
            raise ValueError(
                f"rates must divide: sim_hz {sim_hz}, control_hz {control_hz}, "
                f"policy_hz {policy_hz}"
            )
        terrain_weights = check_terrain(a["terrain"])
        parameters = (TerrainParameters() if a["terrain_parameters"] is None
                      else a["terrain_parameters"])
        xml_file = a["xml_file"]
        self.robot = BonnieModel(terrain_model(str(scene_xml() if xml_file is None else xml_file),
                                               terrain_weights, parameters))
        #: The ground: this episode's kind and heights (:class:`bonnie_env.terrain.Terrain`).
        self.terrain = Terrain(self.robot.model, terrain_weights, parameters)
        self.robot.add_ground_geom(self.terrain.geom_id)
        self.model, self.data = self.robot.model, self.robot.data
        self.model.opt.timestep = 1.0 / sim_hz
        self._loop_options = validation.loop_options(self.model)
        self.n_control = round(control_hz / policy_hz)
        self.n_substeps = round(sim_hz / control_hz)
        self.control_dt = 1.0 / control_hz
        self.policy_dt = 1.0 / policy_hz
        self.stand_only = a["stand_only"]
        self.command_ranges = {**DEFAULT_RANGES, **(a["command_ranges"] or {})}
        self.command_resample_s = a["command_resample_s"]
        rate_limit = a["command_rate_limit"]
        self.command_rate_limit = (None if rate_limit is None
                                   else np.array(rate_limit, dtype=float).reshape(3))
        defaults = {name: rewards.DEFAULT_WEIGHTS[name] for name in self.REWARD_TERMS}
        self.reward_weights = {**defaults, **(a["reward_weights"] or {})}
        self._reward_keys = {name: f"reward_{name}" for name in rewards.TERMS}
        unknown = set(self.reward_weights) - set(defaults)
        if unknown:
            raise ValueError(f"reward_weights: unknown terms {sorted(unknown)}; this "
                             f"environment's: {sorted(defaults)}")
        self.push_interval_s = a["push_interval_s"]
        self.push_impulse_ns = a["push_impulse_ns"]
        self.push_duration_s = a["push_duration_s"]
        self.observation_noise = a["observation_noise"]
        self.action_latency_steps = int(a["action_latency_steps"])
        self.render_mode = a["render_mode"]
        self.width, self.height = a["width"], a["height"]

        #: The robot as the action layer knows it, read from the MJCF.
        self.description = self.robot.description()
        #: The same, as compiled code reads it (kinematics of the estimator and the reward).
        self.robot_record = self.description.record()
        self._robot_tuple = tuple(self.robot_record)  # for compiled calls (records() says why)
        self._weight_n = self.robot.mass_kg * float(np.linalg.norm(self.model.opt.gravity))
        #: The action layer's input: views of MjData (the simulator's sensors).
        self._true_state = self.robot.state_views()
        self.state_source = a["state_source"]
        self._estimation: tuple | None = None
        if self.state_source == "estimated":
            sensor_noise = a["sensor_noise"]
            self.sensor_noise = check_noise(SensorNoise() if sensor_noise is None
                                            else sensor_noise)
            self.estimator = StateEstimator(self.description, a["estimator_config"])
            self._sensor_memory = new_sensor_memory(self.sensor_noise)
            self._reading = new_reading()
            # The action layer's input, filled each tick by the estimator (a robot's buffers).
            self.state = State(*(np.array(field) for field in self._true_state))
            est = self.estimator
            self._estimation = tuple(loop.Estimation(
                tuple(self.sensor_noise), tuple(sensor_views(self.model, self.data)),
                tuple(self._sensor_memory), tuple(est.config), tuple(est.memory),
                tuple(self._reading), tuple(est.estimate), self.state.foot_contact))
        else:
            self.state = self._true_state
        #: The soles' touch readings (N, a view of sensordata): the feet's contact sensors.
        self._touch = self.data.sensordata[self.robot.touch_slice]
        self._joint_dofs = self.robot.joint_qvel.astype(np.int64)
        self._xfrc_base = self.data.xfrc_applied[self.robot.base_body, :3]
        # MuJoCo's warning counters (a view: one attribute read per step, not a struct walk).
        self._warnings = self.data.warning.number
        self.commands = CommandProcess(self.command_ranges, self.command_resample_s,
                                       self.command_rate_limit, self.stand_only)
        self.pushes = PushProcess(self.push_interval_s, self.push_impulse_ns,
                                  max(1, round(self.push_duration_s * sim_hz)), 1.0 / sim_hz)
        self._model_address, self._data_address = self.model._address, self.data._address
        self._state_tuple = tuple(self.state)
        self._true_state_tuple = tuple(self._true_state)
        self._totals = loop.new_totals()
        self._totals_tuple = tuple(self._totals)
        # The compiled loops' simulation and buffers, as one reference (loop.LoopContext).
        self._loop_context = loop.new_loop_context(
            self._model_address, self._data_address, self.n_substeps, self.control_dt,
            self._robot_tuple, self._state_tuple, self.pushes.state_tuple,
            self.data.qfrc_actuator, self.data.qvel, self._joint_dofs, self._totals_tuple,
            self._xfrc_base, self._touch, rewards.CONTACT_THRESHOLD_N, self.data.ctrl)
        self._estimation_context = (None if self._estimation is None
                                    else loop.new_estimation_context(self._estimation))
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.robot.stand_key)
        mujoco.mj_forward(self.model, self.data)
        self._stand_qpos = self.data.qpos.copy()
        self.set_difficulty(a["difficulty"])
        self.randomization = DomainRandomization(self.robot, a["friction_range"],
                                                 a["mass_scale_range"],
                                                 a["motor_strength_range"])
        # Buffers of the compiled observation and reward measurements.
        self._feet = np.zeros((2, 3))
        self._jacobians = np.zeros((2, 6, 5))
        self._foot_contact = np.zeros(2)
        self._velocity_heading = np.zeros(3)
        self._gravity_body = np.zeros(3)
        # ... and the compiled readout of them: one reference per call (bonnie_env.readout).
        self._readout = readout.new_readout(
            self._robot_tuple, self._state_tuple, self._true_state_tuple,
            self.description.q_stand_rad, self._touch, rewards.CONTACT_THRESHOLD_N,
            self._foot_contact, self._feet, self._jacobians, self._velocity_heading,
            self._gravity_body)

        self.renderer = SceneRenderer(self.model, self.data, self.render_mode, self.width,
                                      self.height)
        self._needs_reset = True
        self._last_action = np.zeros(0)
        self._queue: collections.deque[NDArray[np.float64]] = collections.deque()
        self._ticks = 0
        self._time_s = 0.0
        self._step_energy_j = 0.0

    @property
    def dt(self) -> float:
        """Simulated time of one :meth:`step` (s): one policy step, ``1 / policy_hz``.

        Gymnasium's MuJoCo environments name it the same (``timestep * frame_skip`` there).
        """
        return self.policy_dt

    @property
    def weight_n(self) -> float:
        """The robot's nominal weight (N): what a cost of transport divides by."""
        return self._weight_n

    # -- what a subclass provides --------------------------------------------------------------
    def _observe(self) -> NDArray[np.float32]:
        """The policy's observation of the current state (noise added)."""
        raise NotImplementedError

    def _reset_action_layer(self) -> None:
        """Start the action layer again (after the model and the data are reset)."""
        raise NotImplementedError

    def _initial_action(self) -> NDArray[np.float64]:
        """The action taken as the last one at reset (and filling the latency queue)."""
        raise NotImplementedError

    @property
    def heading_rad(self) -> float:
        """The heading the task's velocities are measured in (rad, world yaw): the WBC's
        commanded heading, or the base's own yaw for the joint-space twin."""
        return self._heading_rad()

    def _heading_rad(self) -> float:
        """The heading (rad, world yaw) whose frame the reward's velocities are measured in."""
        raise NotImplementedError

    def _action_layer_info(self) -> dict[str, Any]:
        """The action layer's own entries of ``info``."""
        return {}

    # -- episode -------------------------------------------------------------------------------
    def __reduce__(self) -> tuple[Any, ...]:
        """Copies and pickles are rebuilt from the arguments and the state (``copying``)."""
        return copying.reduce(self)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if options and "command" in options:
            options = {**options, "command": validation.command(options["command"])}
        super().reset(seed=seed)
        rng = self.np_random
        m, d = self.model, self.data
        self.terrain.draw(rng)
        self.renderer.terrain_changed(self.terrain.hfield_id)
        self.randomization.apply(rng)
        mujoco.mj_resetData(m, d)
        d.qpos[:] = self._stand_qpos
        mujoco.mj_forward(m, d)
        self._reset_action_layer()
        if self._estimation is not None:
            # The robot starts where it knows it is; its sensors' biases are drawn anew.
            reset_sensor_memory(self.sensor_noise, self._sensor_memory, rng)
            self.estimator.reset(d.qpos[0:3])
            for mine, truth in zip(self.state, self._true_state, strict=True):
                mine[...] = truth
            # Until the first tick the estimate is the known start.
            estimate = self.estimator.estimate
            estimate.p_com_world_m[:] = self._true_state.p_com_world_m
            estimate.v_com_world_mps[:] = self._true_state.v_com_world_mps
            estimate.p_base_world_m[:] = self._true_state.p_base_world_m
            estimate.v_base_world_mps[:] = self._true_state.v_base_world_mps
        self._ticks = 0
        self._time_s = 0.0
        self.commands.reset(rng)
        self.pushes.reset(rng)
        self._last_action = self._initial_action()
        self._queue = collections.deque([self._last_action.copy()] * self.action_latency_steps)
        self._needs_reset = False
        self._step_energy_j = 0.0
        if options and "command" in options:
            # A command given at reset holds for the whole episode (no resampling).
            self.set_command(options["command"], ramp=False)
        return self._observe(), self._info(0.0, {}, False, False)

    def set_command(self, command: Any, ramp: bool = True) -> None:
        """Hold ``[vx, vy, wz]`` (m/s, m/s, rad/s, heading frame) for the rest of the episode.

        With ``ramp`` the command approaches it at ``command_rate_limit``; without, it switches
        at the next step. No command is drawn after this until the next ``reset``.
        """
        target = validation.command(command)
        self.commands.hold(target, ramp)

    def _start_step(self, action: Any, size: int) -> NDArray[np.float64]:
        """Check and clip ``action`` to [-1, 1], queue it; return the one to apply now
        (``action_latency_steps`` policy steps old)."""
        if self._needs_reset:
            raise RuntimeError(f"{type(self).__name__}.step: call reset() first (after "
                               "termination too)")
        # minimum(maximum()) is np.clip's arithmetic at a third of its cost.
        action = np.minimum(np.maximum(validation.action(action, size), -1.0), 1.0)
        self._queue.append(action)
        self._pending_action = action
        return self._queue.popleft()

    def _finish_step(self, energy_j: float, unstable: bool, reason: str,
                     wbc_residual: float) -> tuple:
        """After the step's physics: the stability checks, the command's clock, the fall, the
        observation, the reward and ``info``; the step's Gymnasium tuple.

        ``energy_j`` is the joint energy of the step (J), ``unstable``/``reason`` what the
        physics loop reported, ``wbc_residual`` the reward's WBC term input (0 without one).
        """
        d, m = self.data, self.model
        if not unstable and not (all_finite(d.qpos) and all_finite(d.qvel)):
            unstable, reason = True, "non-finite state"
        if not unstable and self._warnings.any():
            unstable, reason = True, "MuJoCo warning " + ", ".join(
                mujoco.mjtWarning(i).name for i in np.flatnonzero(self._warnings))
        step_command = self.commands.current
        self.commands.advance(self.np_random, self._time_s, self.policy_dt)
        self._step_energy_j = energy_j
        ground_m = 0.0
        if not unstable:
            mujoco.mj_forward(m, d)  # observation and rewards see the state after the step
            ground_m = self._ground_under_com()
        fall = (not unstable) and self._fallen(ground_m)
        # An unstable simulation ends the episode with the fall penalty: it must never be the
        # cheaper way out for a policy.
        action = self._pending_action
        previous, self._last_action = self._last_action, action
        if unstable:
            terms = {"fall": self.reward_weights["fall"]}
            observation = np.zeros(self.observation_space.shape, np.float32)
            self._velocity_heading[:] = 0.0
        else:
            observation = self._observe()
            inputs = self._reward_inputs(step_command, energy_j / self.policy_dt, action,
                                         previous, wbc_residual, fall, ground_m)
            terms = rewards.weighted_terms(inputs, self.reward_weights)
        reward = float(sum(terms.values()))
        terminated = unstable or fall
        if terminated:
            self._needs_reset = True
        if self.render_mode == "human":
            self.render()
        info = self._info(reward, terms, fall, unstable, step_command)
        info["unstable_reason"] = reason
        return observation, reward, terminated, False, info

    def _reward_inputs(self, step_command: NDArray[np.float64], power_w: float,
                       action: NDArray[np.float64], previous: NDArray[np.float64],
                       wbc_residual: float, fall: bool,
                       ground_m: float | None = None) -> rewards.RewardInputs:
        """The reward's inputs at the current (true) state, after :meth:`_observe` (whose
        foot contact the reward reads); the measurement's velocities stay in
        ``_velocity_heading`` for ``info``. ``ground_m`` is the ground's height under the CoM
        (m, world z; None: found here)."""
        slip = readout.measure_in(self._readout, self._heading_rad())
        if ground_m is None:
            ground_m = self._ground_under_com()
        return rewards.inputs(step_command, self._velocity_heading, self._gravity_body, slip,
                              float(self._true_state.p_com_world_m[2]),
                              self._height_target_m(ground_m), power_w, action, previous,
                              wbc_residual, fall)

    def _read_observation(self, heading_rad: float, phase: float, ground_height_m: float,
                          out: NDArray[np.float64]) -> int:
        """Sense the feet and write the WBC observation's table into ``out``, noise-free
        (:func:`bonnie_env.readout.observe_in`); returns the number of entries written."""
        return readout.observe_in(self._readout, heading_rad, phase, ground_height_m,
                                  self.commands.current, self._last_action, out)

    def _height_target_m(self, ground_m: float) -> float:
        """The CoM height the reward asks for (m, world z): the standing height above the
        ground under the CoM, ``ground_m`` (m, world z)."""
        raise NotImplementedError

    def _sense_contact(self) -> None:
        """The feet's contact flags from the soles' touch sensors, into ``_foot_contact``."""
        readout.sense_feet(self._readout)

    def set_difficulty(self, difficulty: float) -> None:
        """The curriculum's factor in [0, 1] on the pushes' largest impulse and the terrain's
        height (from the next push and the next reset)."""
        level = validation.real("difficulty", difficulty, 0.0, 1.0)
        self.difficulty = level
        self.pushes.scale = level
        self.terrain.scale = level

    @property
    def friction_range(self) -> tuple[float, float]:
        """Range of the per-episode factor on foot friction (takes effect at the next reset)."""
        return self.randomization.friction_range

    @friction_range.setter
    def friction_range(self, value: tuple[float, float]) -> None:
        self.randomization.friction_range = validation.interval("friction_range", value, 0.0,
                                                                10.0, low_open=True)

    @property
    def mass_scale_range(self) -> tuple[float, float]:
        """Range of the per-episode factor on the trunk's mass (from the next reset)."""
        return self.randomization.mass_scale_range

    @mass_scale_range.setter
    def mass_scale_range(self, value: tuple[float, float]) -> None:
        self.randomization.mass_scale_range = validation.interval("mass_scale_range", value,
                                                                  0.1, 10.0)

    @property
    def motor_strength_range(self) -> tuple[float, float]:
        """Range of the per-episode factor on each motor (from the next reset)."""
        return self.randomization.motor_strength_range

    @motor_strength_range.setter
    def motor_strength_range(self, value: tuple[float, float]) -> None:
        self.randomization.motor_strength_range = validation.interval(
            "motor_strength_range", value, 0.0, 10.0, low_open=True)

    def apply_impulse(self, impulse_world_ns: NDArray[np.float64]) -> None:
        """Push the trunk with a horizontal impulse (N s, world) over ``push_duration_s``."""
        self.pushes.apply(validation.impulse(impulse_world_ns))

    # -- pieces --------------------------------------------------------------------------------
    def _advance_time(self, ticks: int) -> None:
        # Time from an integer tick count: summing control_dt drifts (2.56 s read
        # 2.5599999999999397), which moved push and command times by a tick.
        self._ticks += ticks
        self._time_s = self._ticks * self.control_dt

    def _run_stretches(self, run: Callable[[int, int], tuple[int, int]]) -> int:
        """The policy step's ticks as compiled calls, one per push-free stretch: a push is
        drawn here, at the tick it is due (the same random draws in the same order as a
        Python loop). ``run(count, done)`` runs ``count`` ticks after the ``done`` already
        run and returns ``(code, ticks run)``; the totals are zeroed first. Returns the last
        call's code (1, or the code that stopped the step)."""
        dt, pushes = self.control_dt, self.pushes
        for total in self._totals:
            total[0] = 0.0
        done, code = 0, 1
        while done < self.n_control:
            if self._time_s >= pushes.next_s:
                pushes.start_due(self.np_random, self._time_s)
            # Run up to the next tick at which a push falls due (or to the end).
            count = 1
            while (done + count < self.n_control
                   and (self._ticks + count) * dt < pushes.next_s):
                count += 1
            code, ran = run(count, done)
            self._advance_time(ran)
            done += ran
            if code != 1:
                break
        return code

    def _ground_under_com(self) -> float:
        """The true ground height (m, world z) under the CoM."""
        com = self.robot.com_position()
        return self.terrain.height_at(com[0], com[1])

    def _fallen(self, ground_m: float) -> bool:
        """Whether the robot has fallen, with the ground under its CoM at ``ground_m``."""
        return self.robot.fallen(ground_m)

    def _add_noise(self, observation: NDArray[np.float64],
                   noise_base: NDArray[np.float64]) -> NDArray[np.float32]:
        """``observation`` plus Gaussian noise of ``observation_noise`` times the table's
        per-entry scale ``noise_base``, as float32."""
        if self.observation_noise > 0.0:
            observation += self.observation_noise * noise_base * self.np_random.normal(
                size=observation.shape)
        return observation.astype(np.float32)

    def _info(self, reward: float, terms: dict[str, float], fall: bool, unstable: bool,
              step_command: NDArray[np.float64] | None = None) -> dict[str, Any]:
        """``command`` is the one the step ran with (the one tracking was scored against)."""
        keys = self._reward_keys
        info: dict[str, Any] = {keys[name]: value for name, value in terms.items()}
        if step_command is None:  # at reset
            readout.measure_in(self._readout, self._heading_rad())
        info.update(
            fall=fall, unstable=unstable,
            command=(self.commands.current if step_command is None else step_command).copy(),
            command_target=self.commands.target.copy(),
            velocity_heading=self._velocity_heading.copy(),
            energy_j=self._step_energy_j,
            com_velocity=self.robot.com_velocity().copy(), time_s=self._time_s,
            terrain=self.terrain.kind,
        )
        info.update(self._action_layer_info())
        if self._estimation is not None:
            estimate = self.estimator.estimate
            info["estimate"] = {
                "p_com_world_m": estimate.p_com_world_m.copy(),
                "v_com_world_mps": estimate.v_com_world_mps.copy(),
                "p_com_true_world_m": self.robot.com_position().copy(),
                "v_com_true_world_mps": self.robot.com_velocity().copy(),
                "flags": self.estimator.flags,
            }
        return info

    # -- rendering
    def render(self) -> NDArray[np.uint8] | None:
        return self.renderer.render()

    def close(self) -> None:
        self.renderer.close()
