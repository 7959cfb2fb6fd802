"""``BonnieEnv``: Bonnie in MuJoCo with the single-rigid-body WBC as the action layer.

Registered as ``BonnieWalk-v2`` (velocity tracking on estimated state, uneven ground and
randomization) and ``BonnieStand-v2`` (zero command, no randomization), their first versions
``-v1``, ``-v3`` (v2's tasks through the v3 action layer), ``-v4`` (v3's through the v4 layer,
yaw damping 80, walking pushes up to 12 N s), ``-v5`` and ``-v6`` (v4's with other weights of
the yaw-rate tracking term; v6 the shipped policy's), ``-v7`` (v6's through the v5 layer,
the swing path's clearance), ``-v8`` (v6's with the terrain mixture weighted to steps) and
``-v9`` (the same weight on steps, taken from flat ground); see
``bonnie_env/__init__.py``. The action layer is :mod:`wbc.locomotion` (the code a robot runs);
commands, pushes, randomization, rendering and rewards are in their own modules of this package.
"""

from __future__ import annotations

import functools
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from numpy.typing import NDArray

from bonnie_env import loop, mujoco_c, rewards, validation
from bonnie_env.sensors import DRAWS_PER_TICK, SensorNoise
from bonnie_env.task import BonnieTask
from bonnie_env.terrain import TerrainParameters
from wbc import InvalidInput, WBCConfig, kernels
from wbc.estimation import EstimatorConfig
from wbc.estimation.kalman import IMU_FAILED
from wbc.locomotion import (
    ACTION_SIZE,
    ACTION_TABLE,
    ActionLayer,
    Command,
    LocomotionController,
    LocomotionGains,
    action_to_physical,
    observation_structure,
    physical_to_action,
)
from wbc.locomotion.command_filter import COMMAND_RATE_LIMIT
from wbc.locomotion.ground import FLAT_GROUND_GAINS
from wbc.locomotion.layers import DEFAULT_ACTION_LAYER
from wbc.locomotion.layers import action_layer as layer_named  # the argument's name is taken
from wbc.locomotion.observation import check_observe, noise_scales
from wbc.locomotion.tick import INVALID_COMMAND, NON_FINITE_TORQUE, new_tick_context

__all__ = ["ACTION_SIZE", "ACTION_TABLE", "BonnieEnv", "action_to_physical", "physical_to_action"]


#: The action layer's gains of the v1 environments: no touch-down detection, the ground's
#: height held at the start's (what the shipped v1 policy was trained with).
V1_GAINS = FLAT_GROUND_GAINS

_IMU_FAILURE = "SensorFailure: the IMU stayed bad (non-finite, dropped or frozen)"


@functools.cache
def _warn_python_loop() -> None:
    """Say once per process that the environment steps from Python, and why."""
    warnings.warn(f"bonnie_env: the compiled control loop is unavailable ({mujoco_c.REASON}); "
                  "stepping from Python (same results, about 3x slower)", RuntimeWarning,
                  stacklevel=3)


class BonnieEnv(BonnieTask):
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

    That is the v1 and v2 action space (:data:`wbc.locomotion.ACTION_TABLE`). The v3 layer's
    (``action_layer="v3"``, :data:`wbc.locomotion.ACTION_TABLE_V3`) differs in six rows:
    a_com_z ``5 a`` m/s^2, -5..3; roll and pitch ``0.3 a`` rad; period ``0.5 + 0.25 a``,
    0.25..0.7 s; foothold_y ``0.1 a`` m, -0.06..0.10 (inwards short of crossing the feet);
    swing height ``0.04 + 0.06 a``, 0.01..0.10 m.

    A zero action is therefore the scripted stepping gait; ``a[7] = 1`` stands.

    The contact schedule follows from period and duty: each foot swings for ``(1 - duty)
    period``, the left half a cycle after the right.

    **Rates**: the policy acts at ``policy_hz`` (50), the WBC QP runs at ``control_hz`` (500),
    MuJoCo steps at ``sim_hz`` (1000). ``control_hz`` must divide ``sim_hz`` and ``policy_hz``
    ``control_hz``.

    **Observation** (float32, :data:`wbc.locomotion.OBSERVATION_TABLE`: name, size, noise scale;
    :attr:`observation_structure` gives the sizes): gravity direction and angular velocity in the
    base frame, CoM velocity in the base frame, CoM height, joint positions (relative to the
    standing pose) and velocities, feet relative to the CoM in the heading frame, measured foot
    contact, gait phase (sin, cos), velocity command, last action. It is built by the same
    compiled code a robot runs (:func:`wbc.locomotion.observation.observe`).

    **Action layer**: :class:`wbc.locomotion.LocomotionController`, the MuJoCo-free code a robot
    runs; the environment only supplies its sensor state (views of ``MjData``) and applies the
    torques it returns.

    **Reward**: the sum of weighted terms (:data:`bonnie_env.rewards.TERMS`, override the
    weights with ``reward_weights``); each weighted term is in ``info["reward_<name>"]``.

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

    **Version history**:

    - Within v2 and v3, on estimated state: the estimator's ground-height measurement, beyond
      its gate on a step or a slope, is taken at a bounded weight instead of dropped
      (:mod:`wbc.estimation.kalman`; the dropped one let the height drift tens of cm on
      steps). On flat ground it seldom acts (a foot sunk in at an impact); on uneven ground often.
      The v3 policy, trained before it, fell far less with it on every terrain
      (README, "State estimation").
    - v9 (``BonnieWalk-v9``, ``BonnieStand-v9``; the ``walk_v10_ppo`` retrain's): v6's tasks,
      action layer and reward, with the walking task's terrain drawn from flat 0.2, rough 0.2,
      slope 0.2 and steps 0.4: v8's share of steps, taken from flat ground instead of rough
      ground and slopes (v8 fell less on steps and more under 8 N s pushes than v6).
    - v8 (``BonnieWalk-v8``, ``BonnieStand-v8``; the ``walk_v8_ppo`` retrain's and the
      ``walk_v9_ppo`` branch's): v6's tasks, action layer and reward, with the walking task's
      terrain drawn from flat 0.4, rough 0.1, slope 0.1 and steps 0.4 (v2-v7: 0.4, 0.2, 0.2,
      0.2): for the steps, where v7's controller change did not help, twice the training
      episodes on them.
    - v7 (``BonnieWalk-v7``, ``BonnieStand-v7``; the ``walk_v7_ppo`` retrain's): v6's tasks
      and reward through the action layer ``"v5"``, v4's with the swing path's clearance at
      0.15 (:func:`wbc.locomotion.swing.swing_path`: the foot lifts straight up over the
      first 15 % of its swing and comes straight down over the last 15 %). The v6 policy fell
      on 5 cm steps in 4-6 % of episodes, the group nearest its target; the v3 policy, not
      retrained, fell there in 6 of 100 with that path against 13 without (the v6 policy,
      not retrained, in 6 against 6).
    - v6 (``BonnieWalk-v6``, ``BonnieStand-v6``; the shipped policy's, ``walk_v6_ppo``): v4's
      tasks and action layer with the yaw-rate tracking term at weight 0.75, between v4's and
      v5's. The v5 policy (trained, measured, not shipped) met the yaw-rate target with margin
      (0.11-0.18 rad/s in every envelope group), but its chosen and final checkpoints
      survived 8 N s pushes in 86-89 % against v4's 91-95 % (the one that held them, at
      5.8 M steps, fell on steps): the weight trades one for the other, and v6 asks for both.
      Its retrain met both (0.12-0.19 rad/s; 97-99 % of 8 N s pushes survived, three blocks of
      100 seeds), the steps group at its 5 % edge (15 of 300).
    - v5 (``BonnieWalk-v5``, ``BonnieStand-v5``; the ``walk_v5_ppo`` retrain's): v4's tasks and
      action layer with the reward's yaw-rate tracking term at weight 1.0 (from 0.5). The v4
      policy tracked the yaw rate on average (0.011-0.016 rad/s of error in the mean) but its
      trunk swayed within each step (0.195-0.209 rad/s instantaneous on the command box),
      most at speed (0.28 above 0.6 m/s): the stance foot slips about the vertical, up to
      1.5-1.9 rad/s rms while it stands on its toe or heel alone (one contact point). A
      feed-forward of the swing leg's yaw reaction into the WBC did not cure it with the v4
      policy (0.204 against 0.209 rad/s, 40 episodes): it asks the slipping foot for more.
      The gait choices that keep the sole flat and the yaw steady are the policy's, so the
      reward asks for them.
    - v4 (``BonnieWalk-v4``, ``BonnieStand-v4``; the v4 policy's, ``walk_v4_ppo``): the action
      layer ``"v4"``, v3's with the WBC's yaw-rate damping ``K_wd,z`` at 80 (from 30), and
      the walking task's pushes up to 12 N s (from 10); everything else v3's.
    - v3 (``BonnieWalk-v3``, ``BonnieStand-v3``; the v3 policy's, ``walk_v3_ppo``): the action
      layer ``"v3"`` (:mod:`wbc.locomotion.layers`): the action ranges that the v2 policy held
      at a bound in a fifth to two thirds of its steps widened (vertical CoM feed-forward
      down to -5 m/s^2, roll and pitch +-0.3 rad, period from 0.25 s, lateral footholds
      -0.06..+0.10 m, swing height 0.01..0.10 m; :data:`wbc.locomotion.ACTION_TABLE_V3`), the
      nominal values and WBC configuration v2's, and v2's gains but the swing hip yaw, which
      holds the swing foot at the commanded heading (``swing_yaw_world``) instead of at zero
      relative to the trunk. The task, sensors and randomization are v2's. The v1 ids name
      their layer (``"v1"``), ``"v2"`` is the default, and both keep their behaviour.
    - v2: the environment runs on estimated state by default (``state_source``); uneven
      ground (``terrain``: rough, slope, steps, or a mixture drawn per episode), with the
      action layer's touch-down detection and ground height from the feet
      (:mod:`wbc.locomotion.ground`; the observation's CoM height is above that ground);
      ``BonnieWalk-v2`` widens the commands (forward -0.5..1.2 m/s, lateral +-0.4 m/s, yaw
      +-1.2 rad/s), the pushes (up to 10 N s over 0.1 s every 3-6 s) and the friction
      (0.4..1.2), and draws the terrain per episode. The v1 ids keep their behaviour (their
      gains, :data:`V1_GAINS`, switch the ground features off; the golden recordings of v1
      reproduce to 1e-13).
    - v1: drawn commands approach their target at ``command_rate_limit`` (from zero at reset;
      ``info["command_target"]`` is the drawn one), and the reward and ``info`` score the command
      the step ran with; torsional sole friction (condim 4), yaw gains tuned on the model, and
      a centre of pressure that may reach 95 % of the foot; mass randomization updates MuJoCo's
      derived constants, motor strength scales the gear, an unstable simulation costs the fall
      penalty; the control loop runs compiled (the same trajectories as the Python loop); ``dt``.
      The action layer is ``wbc.locomotion`` (robot-side, kinematics from the encoders: the
      same trajectories to 1e-13), the robot is read from the MJCF (``xml_file``), and
      ``compiled_loop`` selects the loop.
    - v0: first release.
    """

    def __init__(
        self,
        *,
        policy_hz: float = 50.0,
        control_hz: float = 500.0,
        sim_hz: float = 1000.0,
        command_ranges: dict[str, tuple[float, float]] | None = None,
        command_resample_s: float = 10.0,
        command_rate_limit: tuple[float, float, float] | None = COMMAND_RATE_LIMIT,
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
        gains: LocomotionGains | None = None,
        wbc_config: WBCConfig | None = None,
        action_layer: str | ActionLayer = DEFAULT_ACTION_LAYER,
        xml_file: str | Path | None = None,
        terrain: str | dict[str, float] = "flat",
        terrain_parameters: TerrainParameters | None = None,
        difficulty: float = 1.0,
        compiled_loop: bool = True,
        state_source: str = "estimated",
        sensor_noise: SensorNoise | None = None,
        estimator_config: EstimatorConfig | None = None,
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
            Scale of Gaussian observation noise (the table's per-entry scale times this).
        action_latency_steps
            The action applied is the one given this many policy steps before.
        gains
            Gains of the action layer outside the QP; default ``action_layer``'s. A record
            given here replaces the layer's whole: to change one gain, start from the layer's
            (``ACTION_LAYERS["v3"].gains._replace(com_height_m=0.48)``), or the other fields
            are the ``LocomotionGains`` defaults (v2's).
        wbc_config
            The WBC's configuration; default ``action_layer``'s
            (:meth:`wbc.locomotion.ActionLayer.wbc_config`: the model's mass and composite
            inertia, the layer's yaw damping).
        action_layer
            The action layer of an environment version (:data:`wbc.locomotion.ACTION_LAYERS`:
            ``"v1"`` to ``"v5"``): its action space, gains and WBC yaw
            damping, what the robot-side runner builds from the same name.
        xml_file
            Another MJCF scene of Bonnie's topology (the robot description is read from it);
            default ``models/scene.xml``.
        terrain
            The ground (:mod:`bonnie_env.terrain`): ``"flat"`` (the plane), ``"rough"``
            (+-2 cm bumps), ``"slope"`` (ramps up to 10 degrees) or ``"steps"`` (up to 5 cm up
            or down), drawn anew at each reset; or weights ``{kind: w}`` of a mixture drawn per
            episode. ``info["terrain"]`` names the episode's kind.
        terrain_parameters
            Sizes of the generated terrain (:class:`bonnie_env.terrain.TerrainParameters`).
        difficulty
            A curriculum's factor in [0, 1] on the random pushes' largest impulse and the
            terrain's bumps, slopes and steps (:meth:`set_difficulty` changes it between
            episodes; training raises it with the steps, ``train.curriculum``).
        compiled_loop
            Run whole policy steps as one compiled call (with a compiled solver, ``native``
            or DAQP's C solver, where :mod:`bonnie_env.mujoco_c` binds MuJoCo; with another
            solver, each tick's sensing
            and physics as the compiled loop's two calls around the Python QP); False steps
            from Python, with the same result (the tests compare the two).
        state_source
            What the action layer and the observation read: ``"estimated"`` (the default),
            what a robot has: the MJCF's IMU and encoders through
            ``sensor_noise`` and the state estimator (:class:`wbc.estimation.StateEstimator`,
            contact from the soles' touch sensors); or ``"true"``, the simulator's own base and
            CoM (the privileged path of the v1 environments, for ablations). Rewards and
            termination always use the simulator's truth; ``info["estimate"]`` compares the
            two.
        sensor_noise
            The sensor model of ``"estimated"`` (:class:`bonnie_env.sensors.SensorNoise`;
            default: common hardware; ``bonnie_env.sensors.NO_NOISE`` for exact sensors).
        estimator_config
            The estimator's noise model and limits (default :class:`EstimatorConfig`).
        render_mode, width, height
            ``"human"`` (passive viewer) or ``"rgb_array"`` (offscreen frames of this size).
        """
        # Every argument, as given: checked before anything is built, and what a copy of the
        # env is rebuilt from (bonnie_env.copying).
        super().__init__({k: v for k, v in locals().items() if k not in ("self", "__class__")})
        #: The action layer (action space, gains, the WBC's yaw damping) of this version.
        self.action_layer = layer = layer_named(action_layer)
        config = layer.wbc_config(self.description) if wbc_config is None else wbc_config
        self.controller = LocomotionController(self.description, config,
                                               layer.gains if gains is None else gains)
        self._weight_n = config.mass_times_gravity_n
        # The compiled loop (numba and a compiled solver: native, or DAQP's C solver): whole
        # policy steps in one call.
        self._compiled_loop = (loop.control_loop if self.controller.compiled and compiled_loop
                               else None)
        if self.controller.compiled and compiled_loop and self._compiled_loop is None:
            _warn_python_loop()
        # Any other backend solves in Python between two compiled halves of each tick
        # (loop.sense_tick, loop.physics_steps): a Python loop around mj_step1, the estimator
        # and each physics step cost more than the backend's QP (measured in one run: DAQP's
        # env.step went from 4.2x to 3.8x its bare mj_step calls on v1, to 3.0-3.5x on v2).
        self._compiled_halves = (compiled_loop and not self.controller.compiled
                                 and loop.sense_tick is not None)
        c = self.controller
        # The compiled loop's tick: the controller's records, its torques straight into ctrl.
        self._tick_context = new_tick_context(
            c.robot_record, c.gains, c.wbc_constants, c.memory, self.state, c.outputs,
            self.data.ctrl, np.empty((6, 8)), np.empty((8, 8)), np.empty(8))
        self.observation_structure = observation_structure()
        self._noise_base = noise_scales()
        size = self._noise_base.shape[0]
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (size,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (ACTION_SIZE,), np.float32)
        self._observation_buffer = np.zeros(size)
        self._observe_checked = False
        self._last_action = np.zeros(ACTION_SIZE)
        self._fallbacks = 0

    # -- the action layer's part of an episode -------------------------------------------------
    def _reset_action_layer(self) -> None:
        # The robot starts on the start area's level ground, z = 0, and knows it.
        self.controller.reset(heading_rad=0.0, ground_height_m=self.terrain.height_at(0.0, 0.0))
        self._fallbacks = 0

    def _initial_action(self) -> NDArray[np.float64]:
        return self.action_layer.actions.standing()

    def _heading_rad(self) -> float:
        # The WBC holds the commanded heading (integrated from the yaw-rate command).
        return self.controller.heading_rad

    def _height_target_m(self, ground_m: float) -> float:
        return self.controller.gains.com_height_m + ground_m

    def step(self, action: Any):
        applied = self._start_step(action, ACTION_SIZE)
        command = self.action_layer.actions.command(applied, self.commands.current)
        draws = (None if self._estimation is None
                 else self.np_random.normal(size=(self.n_control, DRAWS_PER_TICK)))
        same_options = validation.loop_options(self.model) == self._loop_options
        if self._compiled_loop is not None and same_options:
            energy, residual_sum, unstable, reason = self._run_ticks_compiled(command, draws)
        else:
            energy, residual_sum, unstable, reason = self._run_ticks_python(
                command, draws, self._compiled_halves and same_options)
        residual = residual_sum / self._weight_n / self.n_control
        return self._finish_step(energy, unstable, reason, residual)

    # -- pieces --------------------------------------------------------------------------------
    def _run_ticks_python(self, command: Command, draws: NDArray[np.float64] | None,
                          halves: bool = False) -> tuple[float, float, bool, str]:
        """The policy step's control ticks, stepped from Python (any WBC backend): the same
        action layer and push process as :meth:`_run_ticks_compiled`, around the backend's QP.

        With ``halves`` each tick's sensing (``mj_step1``, contact, estimator) and physics
        (the pushes, ``mj_step2`` and ``mj_step``, the energy) are the compiled loop's own
        two calls (:func:`bonnie_env.loop.sense_tick`, :func:`bonnie_env.loop.physics_steps`),
        with the same arithmetic; without (no compiled MuJoCo binding, or changed options),
        the same steps are taken one by one from Python.

        Returns the joint energy (J), the summed WBC residual (N), and whether and why the
        simulation went unstable.
        """
        d, m = self.data, self.model
        controller, state, pushes = self.controller, self.state, self.pushes
        power, apply_push = loop.joint_power, loop.apply_push
        qfrc, qvel, dofs = d.qfrc_actuator, d.qvel, self._joint_dofs
        step1, step2, step = mujoco.mj_step1, mujoco.mj_step2, mujoco.mj_step
        context, estimation = self._loop_context, self._estimation_context
        energy_total = self._totals.energy_j
        energy_total[0] = 0.0
        residual_sum = 0.0
        for tick in range(self.n_control):
            if self._time_s >= pushes.next_s:
                pushes.start_due(self.np_random, self._time_s)
            # mj_step1 brings positions, velocities and sensors up to date with qpos and qvel,
            # the controller reads them and sets ctrl, mj_step2 integrates: the controller never
            # mixes the previous step's kinematics with the new state.
            if halves:
                sensed = loop.sense_tick(context, estimation, draws, tick)
            else:
                step1(m, d)
                loop.sense_contact(self._touch, rewards.CONTACT_THRESHOLD_N, state.foot_contact)
                sensed = 1 if self._estimation is None else loop.estimate_state(
                    self._estimation, draws[tick], controller.robot_record, self.control_dt,
                    state)
            if sensed != 1:
                return float(energy_total[0]), residual_sum, True, _IMU_FAILURE
            try:
                d.ctrl[:] = controller.step(state, command, self.control_dt)
            except (FloatingPointError, InvalidInput) as error:
                return (float(energy_total[0]), residual_sum, True,
                        f"{type(error).__name__}: {error}")
            self._fallbacks += int(not controller.last_solved)
            residual_sum += controller.last_residual_n
            if halves:
                loop.physics_steps(context)
            else:
                for s in range(self.n_substeps):
                    apply_push(pushes.state_tuple, self._xfrc_base)
                    if s == 0:
                        step2(m, d)
                    else:
                        step(m, d)
                # The joint torques the motors applied (gear included), against the rates.
                energy_total[0] += power(qfrc, qvel, dofs) * self.control_dt
            self._advance_time(1)
        return float(energy_total[0]), residual_sum, False, ""

    def _run_ticks_compiled(self, command: Command, draws: NDArray[np.float64] | None,
                            ) -> tuple[float, float, bool, str]:
        """:meth:`_run_ticks_python` as one compiled call per push-free stretch of ticks
        (:func:`bonnie_env.loop.control_loop`): a push is drawn here, at the tick it is due,
        with the same random draws in the same order."""
        command_tuple, loop_context, tick_context = tuple(command), self._loop_context, \
            self._tick_context
        estimation, totals = self._estimation_context, self._totals
        code = self._run_stretches(lambda count, done: self._compiled_loop(
            loop_context, tick_context, count, command_tuple, estimation,
            None if draws is None else draws[done:]))
        self._fallbacks += int(totals.fallbacks[0])
        reason = {kernels.INVALID_INPUT: "InvalidInput: state: the measured state is not finite",
                  NON_FINITE_TORQUE: "FloatingPointError: non-finite joint torque (zero sent)",
                  INVALID_COMMAND: "InvalidInput: command: refused by the action layer",
                  IMU_FAILED: _IMU_FAILURE}.get(code, "")
        return float(totals.energy_j[0]), float(totals.residual_n[0]), bool(reason), reason

    def _observe(self) -> NDArray[np.float32]:
        """The policy's observation of the current state (noise added), through the action
        layer's own builder; the legs' kinematics it computes stay in ``_feet``/``_jacobians``
        for the reward."""
        memory = self.controller.memory
        written = self._read_observation(float(memory.heading_rad[0]), float(memory.phase[0]),
                                         self.controller.ground_height_m,
                                         self._observation_buffer)
        if not self._observe_checked:
            check_observe(written)
            self._observe_checked = True
        return self._add_noise(self._observation_buffer.copy(), self._noise_base)

    def _action_layer_info(self) -> dict[str, Any]:
        controller = self.controller
        ticked = self._ticks > 0
        return {"contact_schedule": controller.contact, "wbc_fallbacks": self._fallbacks,
                "wbc_residual_n": controller.last_residual_n if ticked else 0.0,
                "foot_wrenches": controller.last_u if ticked else None}
