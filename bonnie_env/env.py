"""``BonnieEnv``: Bonnie in MuJoCo with the single-rigid-body WBC as the action layer.

Registered as ``BonnieWalk-v0`` (velocity tracking with randomization) and ``BonnieStand-v0``
(zero command, no randomization); see ``bonnie_env/__init__.py``.
"""

from __future__ import annotations

import collections
import math
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from numpy.typing import NDArray

from bonnie_env import copying, observe, rewards, tick, validation
from bonnie_env.low_level import Command, LowLevelController, LowLevelGains
from bonnie_env.robot import JOINT_NAMES, BonnieModel
from bonnie_env.tick import RESIDUAL, STATUS
from wbc import InvalidInput, WBCConfig, kernels

#: Action layout: index -> (name, nominal, scale, low, high). The physical value is
#: ``clip(nominal + scale * a, low, high)``: a zero action is the scripted stepping gait (a good
#: prior for a policy), and the clip keeps every value physical.
ACTION_TABLE: tuple[tuple[str, float, float, float, float], ...] = (
    ("a_com_x_mps2", 0.0, 3.0, -3.0, 3.0),
    ("a_com_y_mps2", 0.0, 3.0, -3.0, 3.0),
    ("a_com_z_mps2", 0.0, 3.0, -3.0, 3.0),
    ("roll_rad", 0.0, 0.2, -0.2, 0.2),
    ("pitch_rad", 0.0, 0.2, -0.2, 0.2),
    ("yaw_offset_rad", 0.0, 0.3, -0.3, 0.3),
    ("period_s", 0.5, 0.2, 0.3, 0.7),
    ("duty", 0.6, 0.4, 0.5, 1.0),
    ("foothold_x_m", 0.0, 0.1, -0.1, 0.1),
    ("foothold_y_m", 0.0, 0.05, -0.05, 0.05),
    ("swing_height_m", 0.04, 0.04, 0.02, 0.08),
)
ACTION_SIZE = len(ACTION_TABLE)
_NOMINAL, _SCALE, _LOW, _HIGH = (np.array([row[i] for row in ACTION_TABLE]) for i in (1, 2, 3, 4))


def action_to_physical(action: NDArray[np.float64]) -> NDArray[np.float64]:
    """Map a normalised action in [-1, 1] onto physical values (:data:`ACTION_TABLE`)."""
    return np.clip(_NOMINAL + _SCALE * np.asarray(action, dtype=float), _LOW, _HIGH)


def physical_to_action(values: NDArray[np.float64]) -> NDArray[np.float32]:
    """A normalised action that maps onto ``values`` (clipped to [-1, 1])."""
    action = (np.asarray(values, dtype=float) - _NOMINAL) / _SCALE
    return np.clip(action, -1.0, 1.0).astype(np.float32)


class BonnieEnv(gym.Env):
    """Bonnie biped in MuJoCo; a policy drives the single-rigid-body WBC.

    **Action** (float32 Box, shape (11,), each in [-1, 1], mapped linearly; out-of-range values
    are clipped, NaN raises ``ValueError`` before the simulation is touched):

    ===  ==============  ======================  ==========================================
    idx  name            value for action a       meaning
    ===  ==============  ======================  ==========================================
    0-2  a_com_{x,y,z}   3 a m/s^2               CoM acceleration added to the WBC's PD law,
                                                 heading frame
    3    roll            0.2 a rad               desired trunk roll
    4    pitch           0.2 a rad               desired trunk pitch
    5    yaw_offset      0.3 a rad               desired yaw relative to the heading
    6    period          0.5 + 0.2 a s           gait cycle (one step of each leg)
    7    duty            0.6 + 0.4 a, >= 0.5     stance fraction of each foot; 1 = stand
    8    foothold_x      0.1 a m                 added to the Raibert foothold (heading x)
    9    foothold_y      0.05 a m                outward offset of the foothold
    10   swing_height    0.04 + 0.04 a, >= 0.02  apex of the swing foot (m)
    ===  ==============  ======================  ==========================================

    A zero action is therefore the scripted stepping gait; ``a[7] = 1`` stands.

    The contact schedule follows from period and duty: each foot swings for ``(1 - duty)
    period``, the left half a cycle after the right.

    **Rates**: the policy acts at ``policy_hz`` (50), the WBC QP runs at ``control_hz`` (500),
    MuJoCo steps at ``sim_hz`` (1000). ``control_hz`` must divide ``sim_hz`` and ``policy_hz``
    ``control_hz``.

    **Observation** (float32, see :attr:`observation_structure` for slices): gravity direction and
    angular velocity in the base frame, CoM velocity in the base frame, CoM height, joint
    positions (relative to the standing pose) and velocities, feet relative to the CoM in the
    heading frame, measured foot contact, gait phase (sin, cos), velocity command, last action.

    **Reward**: the sum of weighted terms (:data:`bonnie_env.rewards.DEFAULT_WEIGHTS`, override
    with ``reward_weights``); each weighted term is in ``info["reward_<name>"]``.

    **Termination**: a fall (CoM below 0.3 m, tilt beyond 60 degrees, or anything but a foot on
    the floor; ``info["fall"]``) or an unstable simulation (NaN state or a MuJoCo warning;
    ``info["unstable"]`` and ``info["unstable_reason"]``; it costs the fall penalty, and the env
    must then be reset). Time limit: ``max_episode_steps``.

    **Commands** are drawn per episode and redrawn every ``command_resample_s``; one passed as
    ``reset(options={"command": [vx, vy, wz]})`` holds for the whole episode. A drawn command is
    approached at ``command_rate_limit`` (from zero at reset), as a joystick's filter would: a
    step from 0.8 to -0.3 m/s is not something a 14 kg biped can follow, and such steps caused
    most falls of the first policy. The observation, the reward and ``info["command"]`` carry
    the rate-limited command: the observation the next step's, the reward and ``info`` the one
    the step ran with.

    **Arguments** (all keyword, all pass through ``gymnasium.make``): see ``__init__``; their
    ranges, and those of commands, actions and impulses, are :mod:`bonnie_env.validation`'s
    (a value outside raises ``ValueError`` naming it, before any state changes).

    **Copies**: ``copy.deepcopy``, ``pickle`` and ``cloudpickle`` give an independent env that
    continues exactly as the original would (:mod:`bonnie_env.copying`).

    **Version history**: v0, first release.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["human", "rgb_array"],
                                          "render_fps": 50}

    def __init__(
        self,
        *,
        policy_hz: float = 50.0,
        control_hz: float = 500.0,
        sim_hz: float = 1000.0,
        command_ranges: dict[str, tuple[float, float]] | None = None,
        command_resample_s: float = 10.0,
        command_rate_limit: tuple[float, float, float] | None = (1.0, 1.0, 2.0),
        stand_only: bool = False,
        reward_weights: dict[str, float] | None = None,
        push_interval_s: tuple[float, float] | None = None,
        push_impulse_ns: float = 0.0,
        push_duration_s: float = 0.05,
        friction_range: tuple[float, float] = (1.0, 1.0),
        mass_scale_range: tuple[float, float] = (1.0, 1.0),
        motor_strength_range: tuple[float, float] = (1.0, 1.0),
        observation_noise: float = 0.0,
        action_latency_steps: int = 0,
        gains: LowLevelGains | None = None,
        wbc_config: WBCConfig | None = None,
        render_mode: str | None = None,
        width: int = 320,
        height: int = 240,
    ) -> None:
        """
        Parameters
        ----------
        policy_hz, control_hz, sim_hz
            Policy, WBC and physics rates (Hz).
        command_ranges
            Uniform ranges of ``vx`` (m/s), ``vy`` (m/s), ``wz`` (rad/s); default
            forward -0.3..0.8, lateral +-0.3, yaw +-0.8 (zero when ``stand_only``).
        command_resample_s
            A new command is drawn this often within an episode (s).
        command_rate_limit
            Largest change per second of the drawn command's ``vx`` (m/s^2), ``vy`` (m/s^2) and
            ``wz`` (rad/s^2); ``None`` switches commands in one step.
        stand_only
            Zero command throughout (the standing task).
        reward_weights
            Overrides of :data:`bonnie_env.rewards.DEFAULT_WEIGHTS`.
        push_interval_s, push_impulse_ns, push_duration_s
            Random horizontal pushes on the trunk: one every ``uniform(*push_interval_s)``
            seconds, of impulse ``uniform(0, push_impulse_ns)`` (N s) in a random direction,
            spread over ``push_duration_s``. ``None`` disables them.
        friction_range, mass_scale_range, motor_strength_range
            Per-episode uniform factors on foot friction, trunk mass, and each motor's torque.
        observation_noise
            Scale of Gaussian observation noise (a per-group base, times this factor).
        action_latency_steps
            The action applied is the one given this many policy steps before.
        gains
            Gains of the action layer outside the QP.
        wbc_config
            The WBC's configuration; default
            :func:`bonnie_env.low_level.default_wbc_config` (this model's mass and inertia).
        render_mode, width, height
            ``"human"`` (passive viewer) or ``"rgb_array"`` (offscreen frames of this size).
        """
        # Every argument, as given: checked before anything is built, and what a copy of the
        # env is rebuilt from (bonnie_env.copying).
        self._init_kwargs = {k: v for k, v in locals().items() if k not in ("self", "__class__")}
        validation.env_arguments(self._init_kwargs)
        if min(policy_hz, control_hz, sim_hz) <= 0:
            raise ValueError(
                f"rates must be positive: sim_hz {sim_hz}, control_hz {control_hz}, "
                f"policy_hz {policy_hz}"
            )
        if sim_hz % control_hz or control_hz % policy_hz:
            raise ValueError(
                f"rates must divide: sim_hz {sim_hz}, control_hz {control_hz}, "
                f"policy_hz {policy_hz}"
            )
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode: {render_mode!r} not in {self.metadata['render_modes']}")
        self.robot = BonnieModel()
        self.model, self.data = self.robot.model, self.robot.data
        self.model.opt.timestep = 1.0 / sim_hz
        self.n_control = round(control_hz / policy_hz)
        self.n_substeps = round(sim_hz / control_hz)
        self.control_dt = 1.0 / control_hz
        self.policy_dt = 1.0 / policy_hz
        self.stand_only = stand_only
        default_ranges = {"vx": (-0.3, 0.8), "vy": (-0.3, 0.3), "wz": (-0.8, 0.8)}
        self.command_ranges = {**default_ranges, **(command_ranges or {})}
        self.command_resample_s = command_resample_s
        self.command_rate_limit = (None if command_rate_limit is None
                                   else np.array(command_rate_limit, dtype=float).reshape(3))
        if self.command_rate_limit is not None and not (self.command_rate_limit > 0.0).all():
            raise ValueError(f"command_rate_limit: expected three positive rates, got "
                             f"{command_rate_limit}")
        self.reward_weights = {**rewards.DEFAULT_WEIGHTS, **(reward_weights or {})}
        unknown = set(self.reward_weights) - set(rewards.DEFAULT_WEIGHTS)
        if unknown:
            raise ValueError(f"reward_weights: unknown terms {sorted(unknown)}")
        self.push_interval_s = push_interval_s
        self.push_impulse_ns = push_impulse_ns
        self.push_duration_s = push_duration_s
        self._push_steps = max(1, round(push_duration_s * sim_hz))
        self.friction_range = friction_range
        self.mass_scale_range = mass_scale_range
        self.motor_strength_range = motor_strength_range
        self.observation_noise = observation_noise
        self.action_latency_steps = int(action_latency_steps)
        self.render_mode = render_mode
        self.width, self.height = width, height

        self.controller = LowLevelController(self.robot, config=wbc_config, gains=gains)
        self._weight_n = self.controller.config.mass_times_gravity_n
        self._joint_dofs = self.robot.joint_qvel.astype(np.int64)
        self._xfrc_base = self.data.xfrc_applied[self.robot.base_body, :3]
        # The compiled loop (numba and the native solver): whole policy steps in one call.
        self._compiled_loop = tick.control_loop if self.controller.compiled else None
        self._model_address, self._data_address = self.model._address, self.data._address
        self._loop_options = validation.loop_options(self.model)
        self._totals = np.zeros(3)
        self._push_state = np.zeros(2)
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.robot.stand_key)
        mujoco.mj_forward(self.model, self.data)
        self._stand_qpos = self.data.qpos.copy()
        self._stand_joints = self.robot.joint_positions().copy()
        self._nominal_friction = self.model.geom_friction.copy()
        self._nominal_mass = self.model.body_mass.copy()
        self._nominal_inertia = self.model.body_inertia.copy()
        self._nominal_gear = self.model.actuator_gear[:, 0].copy()
        self._motor_strength = np.ones(len(JOINT_NAMES))

        self.observation_structure = {
            "gravity_body": 3, "angular_velocity_body": 3, "com_velocity_body": 3,
            "com_height": 1, "joint_positions": len(JOINT_NAMES),
            "joint_velocities": len(JOINT_NAMES), "feet_relative_com": 6, "foot_contact": 2,
            "gait_phase": 2, "command": 3, "last_action": ACTION_SIZE,
        }
        size = sum(self.observation_structure.values())
        self._noise_base = np.concatenate([
            np.full(3, 0.02), np.full(3, 0.1), np.full(3, 0.05), [0.005],
            np.full(10, 0.01), np.full(10, 0.3), np.full(6, 0.005), np.zeros(2), np.zeros(2),
            np.zeros(3), np.zeros(ACTION_SIZE),
        ])
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (size,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (ACTION_SIZE,), np.float32)
        # The compiled observation and reward terms (bonnie_env.observe): views and buffers.
        robot = self.robot
        v = self.controller.views
        self._observe_views = (
            v.qpos, v.qvel, v.rotation, v.p_com, v.v_com, v.feet, v.base_position,
            v.joint_anchor, v.joint_axis, v.leg_joints, v.leg_dof_start,
            np.zeros_like(v.jacobians), self.data.sensordata, robot._touch.astype(np.int64),
            v.joint_qpos, robot.joint_qvel.astype(np.int64))
        self._observation_buffer = np.zeros(sum(self.observation_structure.values()))
        self._terms_buffer = np.zeros(len(observe.TERMS))
        self._velocity_heading = np.zeros(3)
        self._observe_scalars = np.zeros(4)

        self._renderer: mujoco.Renderer | None = None
        self._viewer: Any = None
        self._needs_reset = True
        self._last_action = np.zeros(ACTION_SIZE)
        self._queue: collections.deque[NDArray[np.float64]] = collections.deque()
        self._command = np.zeros(3)
        self._command_target = np.zeros(3)
        self._command_fixed = False
        self._time_s = 0.0
        self._step_energy_j = 0.0

    def __reduce__(self) -> tuple[Any, ...]:
        """Copies and pickles are rebuilt from the arguments and the state (``copying``)."""
        return copying.reduce(self)

    # -- episode -------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if options and "command" in options:
            options = {**options, "command": validation.command(options["command"])}
        super().reset(seed=seed)
        rng = self.np_random
        m, d = self.model, self.data
        m.geom_friction[:] = self._nominal_friction
        m.geom_friction[self.robot.foot_geom, 0] *= rng.uniform(*self.friction_range)
        scale = rng.uniform(*self.mass_scale_range)
        m.body_mass[:] = self._nominal_mass
        m.body_inertia[:] = self._nominal_inertia
        m.body_mass[self.robot.base_body] *= scale
        m.body_inertia[self.robot.base_body] *= scale
        # Motor strength scales the gear, so it acts at saturation too (ctrlrange clamps the
        # command before the gear multiplies it).
        self._motor_strength = rng.uniform(*self.motor_strength_range, size=len(JOINT_NAMES))
        m.actuator_gear[self.robot.actuator, 0] = (
            self._nominal_gear[self.robot.actuator] * self._motor_strength)
        # Derived constants (subtree masses, which subtree_com and the com_vel sensor divide by)
        # must follow the new mass; mj_setConst also rewrites qpos, so it comes before the reset.
        mujoco.mj_setConst(m, d)
        mujoco.mj_resetData(m, d)
        d.qpos[:] = self._stand_qpos
        mujoco.mj_forward(m, d)
        self.controller.reset(heading_rad=0.0)
        self._ticks = 0
        self._time_s = 0.0
        self._next_command_s = self.command_resample_s
        self._command_target = self._sample_command()
        self._command = (self._command_target if self.command_rate_limit is None
                         else np.zeros(3))
        self._next_push_s = self._sample_push_time()
        self._push_steps_left = 0
        self._push_active = False
        self._push_force = np.zeros(3)
        self._last_action = self._neutral_action()
        self._queue = collections.deque([self._last_action.copy()] * self.action_latency_steps)
        self._needs_reset = False
        self._fallbacks = 0
        self._step_energy_j = 0.0
        self._command_fixed = bool(options and "command" in options)
        if self._command_fixed:
            # A command given at reset holds for the whole episode (no resampling).
            self.set_command(options["command"], ramp=False)
        return self._observation(), self._info(0.0, {}, False, False)

    def set_command(self, command: Any, ramp: bool = True) -> None:
        """Hold ``[vx, vy, wz]`` (m/s, m/s, rad/s, heading frame) for the rest of the episode.

        With ``ramp`` the command approaches it at ``command_rate_limit``; without, it switches
        at the next step. No command is drawn after this until the next ``reset``.
        """
        target = validation.command(command)
        self._command_target = target
        self._command_fixed = True
        if not ramp or self.command_rate_limit is None:
            self._command = target.copy()

    def step(self, action: Any):
        if self._needs_reset:
            raise RuntimeError("BonnieEnv.step: call reset() first (after termination too)")
        action = np.clip(validation.action(action, ACTION_SIZE), -1.0, 1.0)
        self._queue.append(action)
        applied = self._queue.popleft()
        command = self._command_from_action(applied)

        d, m = self.data, self.model
        if (self._compiled_loop is not None
                and validation.loop_options(m) == self._loop_options):
            energy, residual_sum, unstable, reason = self._run_ticks_compiled(command)
        else:
            energy, residual_sum, unstable, reason = self._run_ticks_python(command)
        residual_sum /= self._weight_n
        if not unstable and not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            unstable, reason = True, "non-finite state"
        if not unstable and d.warning.number.any():
            unstable, reason = True, "MuJoCo warning " + ", ".join(
                mujoco.mjtWarning(i).name for i in np.flatnonzero(d.warning.number))
        if self._time_s >= self._next_command_s and not self._command_fixed:
            self._command_target = self._sample_command()
            self._next_command_s += self.command_resample_s
        if self.command_rate_limit is None:
            self._command = self._command_target
        elif not np.array_equal(self._command, self._command_target):
            # A new array, not an in-place update: the last Command object holds the old one.
            limit = self.command_rate_limit * self.policy_dt
            self._command = self._command + np.clip(self._command_target - self._command,
                                                    -limit, limit)

        self._step_energy_j = energy
        if not unstable:
            mujoco.mj_forward(m, d)  # observation and rewards see the state after the step
        fall = (not unstable) and self._fallen()
        # An unstable simulation ends the episode with the fall penalty: it must never be the
        # cheaper way out for a policy.
        power_w, residual = energy / self.policy_dt, residual_sum / self.n_control
        previous, self._last_action = self._last_action, action
        if unstable:
            terms = {"fall": self.reward_weights["fall"]}
            observation = np.zeros(self.observation_space.shape, np.float32)
        elif self._compiled_loop is not None:
            observation, terms = self._observe_compiled(action, previous, power_w, residual, fall,
                                                        command.velocity_command)
        else:
            terms = self._reward_terms(action, previous, power_w, residual, fall,
                                       command.velocity_command)
            observation = self._observation()
        reward = float(sum(terms.values()))
        terminated = unstable or fall
        if terminated:
            self._needs_reset = True
        if self.render_mode == "human":
            self.render()
        compiled_observation = not unstable and self._compiled_loop is not None
        info = self._info(reward, terms, fall, unstable, command.velocity_command,
                          self._velocity_heading.copy() if compiled_observation else None)
        info["unstable_reason"] = reason
        return observation, reward, terminated, False, info

    # -- pieces --------------------------------------------------------------------------------
    def _run_ticks_python(self, command: Command) -> tuple[float, float, bool, str]:
        """The policy step's control ticks, stepped from Python (any WBC backend).

        Returns the joint energy (J), the summed WBC residual (N), and whether and why the
        simulation went unstable.
        """
        d, m = self.data, self.model
        controller = self.controller
        memory = controller.memory
        power = tick.joint_power
        qfrc, qvel, dofs = d.qfrc_actuator, d.qvel, self._joint_dofs
        step1, step2, step = mujoco.mj_step1, mujoco.mj_step2, mujoco.mj_step
        energy = 0.0
        residual_sum = 0.0
        unstable, reason = False, ""
        for _ in range(self.n_control):
            # mj_step1 brings positions, velocities and sensors up to date with qpos and qvel,
            # the controller reads them and sets ctrl, mj_step2 integrates: the controller never
            # mixes the previous step's kinematics with the new state.
            step1(m, d)
            try:
                d.ctrl[:] = controller.step(command, self.control_dt)
            except (FloatingPointError, InvalidInput) as error:
                unstable, reason = True, f"{type(error).__name__}: {error}"
                break
            self._fallbacks += int(memory[STATUS] != 1.0)
            residual_sum += memory[RESIDUAL]
            if self._push_active or self._time_s >= self._next_push_s:
                self._apply_push()
            step2(m, d)
            for _ in range(self.n_substeps - 1):
                if self._push_active:
                    self._apply_push()
                step(m, d)
            # The joint torques the motors applied (gear included), against the joint rates.
            energy += power(qfrc, qvel, dofs) * self.control_dt
            # Time from an integer tick count: summing control_dt drifts (2.56 s read
            # 2.5599999999999397), which moved push and command times by a tick.
            self._ticks += 1
            self._time_s = self._ticks * self.control_dt
        return energy, residual_sum, unstable, reason

    def _run_ticks_compiled(self, command: Command) -> tuple[float, float, bool, str]:
        """:meth:`_run_ticks_python` as one compiled call per push-free stretch of ticks
        (:func:`bonnie_env.tick.control_loop`): a push is drawn here, at the tick it is due,
        with the same random draws in the same order."""
        controller, dt = self.controller, self.control_dt
        head, tail = controller.kernel_arguments(command)
        totals = self._totals
        totals[:] = 0.0
        push = self._push_state
        done = 0
        while done < self.n_control:
            if self._time_s >= self._next_push_s:
                self._start_push()
            # Run up to the next tick at which a push falls due (or to the end).
            count = 1
            while (done + count < self.n_control
                   and (self._ticks + count) * dt < self._next_push_s):
                count += 1
            push[0], push[1] = self._push_steps_left, float(self._push_active)
            code, ran = self._compiled_loop(
                self._model_address, self._data_address, count, self.n_substeps, push,
                self._push_force, self.data.qfrc_actuator, self._joint_dofs, totals, head, tail,
                dt, controller._outputs, self.data.ctrl, self._xfrc_base)
            self._push_steps_left, self._push_active = int(push[0]), bool(push[1])
            controller._ticks += ran + (code != 1)
            self._ticks += ran
            self._time_s = self._ticks * dt
            done += ran
            if code != 1:
                self._fallbacks += int(totals[2])
            if code == kernels.INVALID_INPUT:
                return totals[0], totals[1], True, (
                    "InvalidInput: state: the measured state is not finite")
            if code == tick.NON_FINITE_TORQUE:
                return totals[0], totals[1], True, (
                    "FloatingPointError: non-finite joint torque (zero sent)")
        self._fallbacks += int(totals[2])
        return totals[0], totals[1], False, ""

    def _neutral_action(self) -> NDArray[np.float64]:
        """The "previous action" at the start of an episode: standing."""
        values = np.array([0, 0, 0, 0, 0, 0, 0.5, 1.0, 0, 0, 0.04])
        return physical_to_action(values).astype(float)

    def _command_from_action(self, action: NDArray[np.float64]) -> Command:
        v = action_to_physical(action)
        return Command(
            a_com_feedforward_mps2=v[0:3], roll_rad=v[3], pitch_rad=v[4], yaw_offset_rad=v[5],
            # Duty within 1e-6 of 1 is standing (float32 actions cannot hit 1.0 exactly).
            period_s=v[6], duty=1.0 if v[7] > 1.0 - 1e-6 else v[7],
            foothold_offset_m=v[8:10], swing_height_m=v[10], velocity_command=self._command,
        )

    def _sample_command(self) -> NDArray[np.float64]:
        if self.stand_only:
            return np.zeros(3)
        r = self.command_ranges
        return np.array([self.np_random.uniform(*r["vx"]), self.np_random.uniform(*r["vy"]),
                         self.np_random.uniform(*r["wz"])])

    def _sample_push_time(self) -> float:
        if self.push_interval_s is None or self.push_impulse_ns <= 0.0:
            return math.inf
        return self._time_s + self.np_random.uniform(*self.push_interval_s)

    def _start_push(self) -> None:
        """Draw the push that is due now (direction, size) and the time of the next one."""
        angle = self.np_random.uniform(0.0, 2.0 * math.pi)
        impulse = self.np_random.uniform(0.0, self.push_impulse_ns)
        self._push_force = impulse / (self._push_steps * self.model.opt.timestep) * np.array(
            [math.cos(angle), math.sin(angle), 0.0])
        self._push_steps_left = self._push_steps
        self._next_push_s = self._sample_push_time()

    def _apply_push(self) -> None:
        """Start a random push when one is due, and hold its force for its physics steps.

        The Python loop calls this only while a push is due or active (``_push_active``):
        writing zeros to ``xfrc_applied`` at every physics step cost more than the check.
        """
        if self._time_s >= self._next_push_s:
            self._start_push()
        # Counted in physics steps, so the impulse is exactly force x duration.
        if self._push_steps_left > 0:
            self._xfrc_base[:] = self._push_force
            self._push_steps_left -= 1
            self._push_active = True
        else:
            self._xfrc_base[:] = 0.0
            self._push_active = False

    def apply_impulse(self, impulse_world_ns: NDArray[np.float64]) -> None:
        """Push the trunk with a horizontal impulse (N s, world) over ``push_duration_s``."""
        self._push_force = validation.impulse(impulse_world_ns) / (
            self._push_steps * self.model.opt.timestep)
        self._push_steps_left = self._push_steps
        self._push_active = True

    def _fallen(self) -> bool:
        rotation = self.robot.base_rotation()
        return bool(self.robot.com_position()[2] < 0.3 or rotation[2, 2] < 0.5
                    or self.robot.nonfoot_floor_contact())

    def _heading(self) -> NDArray[np.float64]:
        yaw = self.controller.heading_rad
        c, s = math.cos(yaw), math.sin(yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def _reward_terms(self, action: NDArray[np.float64], previous: NDArray[np.float64],
                      power_w: float, residual: float, fall: bool,
                      step_command: NDArray[np.float64]) -> dict[str, float]:
        """Raw terms times their weights. Tracking is scored against ``step_command``, the
        command the step ran with (the observation already shows the next one)."""
        robot = self.robot
        rotation = robot.base_rotation()
        heading = self._heading()
        v_heading = heading.T @ robot.com_velocity()
        omega = robot.omega_world()
        feet_v = np.zeros((2, 2))
        for side in (0, 1):
            robot.foot_jacobian(side)
            feet_v[side] = robot.foot_linear_velocity()[:2]
        raw = {
            "tracking_lin_vel": rewards.tracking_lin_vel(step_command[:2], v_heading[:2]),
            "tracking_ang_vel": rewards.tracking_ang_vel(step_command[2], omega[2]),
            "alive": 1.0,
            "upright": rewards.upright(-rotation[2, :]),
            "height": rewards.height(robot.com_position()[2],
                                     self.controller.gains.com_height_m),
            "energy": power_w,
            "action_rate": rewards.action_rate(action, previous),
            "foot_slip": rewards.foot_slip(feet_v, robot.foot_contact_forces() > 5.0),
            "wbc_residual": residual,
            "fall": float(fall),
        }
        return {name: self.reward_weights[name] * value for name, value in raw.items()}

    def _observe_compiled(self, action: NDArray[np.float64], previous: NDArray[np.float64],
                          power_w: float, residual: float, fall: bool,
                          step_command: NDArray[np.float64],
                          ) -> tuple[NDArray[np.float32], dict[str, float]]:
        """:meth:`_observation` and :meth:`_reward_terms` in one compiled call."""
        scalars = self._observe_scalars
        scalars[:] = (power_w, residual, self.controller.gains.com_height_m, float(fall))
        memory = self.controller.memory
        observe.observe(*self._observe_views, self._stand_joints, float(memory[tick.HEADING]),
                        float(memory[tick.PHASE]), self._command, step_command, action,
                        previous, scalars,
                        self._observation_buffer, self._terms_buffer, self._velocity_heading)
        weights = self.reward_weights
        terms = {name: weights[name] * value
                 for name, value in zip(observe.TERMS, self._terms_buffer.tolist(), strict=True)}
        return self._noisy(self._observation_buffer.copy()), terms

    def _noisy(self, observation: NDArray[np.float64]) -> NDArray[np.float32]:
        if self.observation_noise > 0.0:
            observation += self.observation_noise * self._noise_base * self.np_random.normal(
                size=observation.shape)
        return observation.astype(np.float32)

    def _observation(self) -> NDArray[np.float32]:
        robot = self.robot
        rotation = robot.base_rotation()
        heading = self._heading()
        com = robot.com_position()
        phase = 2.0 * math.pi * self.controller.clock.phase
        parts = [
            -rotation[2, :],
            self.data.qvel[3:6],
            rotation.T @ robot.com_velocity(),
            [com[2]],
            robot.joint_positions() - self._stand_joints,
            robot.joint_velocities(),
            (heading.T @ (robot.foot_positions() - com).T).T.ravel(),
            (robot.foot_contact_forces() > 5.0).astype(float),
            [math.sin(phase), math.cos(phase)],
            self._command,
            self._last_action,
        ]
        return self._noisy(np.concatenate(parts))

    def _info(self, reward: float, terms: dict[str, float], fall: bool, unstable: bool,
              step_command: NDArray[np.float64] | None = None,
              velocity_heading: NDArray[np.float64] | None = None) -> dict[str, Any]:
        """``command`` is the one the step ran with (the one tracking was scored against);
        ``velocity_heading`` is computed here unless the compiled observation already did."""
        info: dict[str, Any] = {f"reward_{name}": value for name, value in terms.items()}
        controller = self.controller
        ticked = controller._ticks > 0
        if velocity_heading is None:
            velocity = self._heading().T @ self.robot.com_velocity()
            velocity_heading = np.array([velocity[0], velocity[1], self.robot.omega_world()[2]])
        info.update(
            fall=fall, unstable=unstable,
            command=(self._command if step_command is None else step_command).copy(),
            command_target=self._command_target.copy(),
            velocity_heading=velocity_heading,
            energy_j=self._step_energy_j,
            com_velocity=self.robot.com_velocity().copy(), time_s=self._time_s,
            contact_schedule=self.controller.contact, wbc_fallbacks=self._fallbacks,
            wbc_residual_n=controller.last_residual_n if ticked else 0.0,
            foot_wrenches=controller.last_u if ticked else None,
        )
        return info

    # -- rendering -----------------------------------------------------------------------------
    def render(self) -> NDArray[np.uint8] | None:
        if self.render_mode == "rgb_array":
            if self._renderer is None:
                self._renderer = mujoco.Renderer(self.model, self.height, self.width)
            self._renderer.update_scene(self.data, camera="track")
            return self._renderer.render()
        if self.render_mode == "human":
            if self._viewer is None:
                from mujoco import viewer

                self._viewer = viewer.launch_passive(self.model, self.data)
            self._viewer.sync()
        return None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
