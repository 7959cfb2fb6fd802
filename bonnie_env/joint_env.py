"""``BonnieJointEnv``: Bonnie's walking task with joint position targets as the action.

The joint-space twin of :class:`bonnie_env.env.BonnieEnv`, for the study of what the WBC layer
buys (``BonnieJointWalk-v2``, ``bonnie_env/__init__.py``): the same task
(:class:`bonnie_env.task.BonnieTask`), with a joint PD at the control rate in place of the WBC,
the legged_gym / MuJoCo Playground convention.
"""

from __future__ import annotations

import functools
import math
import warnings
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from numpy.typing import NDArray

from bonnie_env import loop, mujoco_c, rewards, validation
from bonnie_env.sensors import DRAWS_PER_TICK, SensorNoise
from bonnie_env.task import BonnieTask
from bonnie_env.terrain import TerrainParameters
from wbc.estimation import EstimatorConfig
from wbc.estimation.kalman import IMU_FAILED
from wbc.locomotion import ACTION_SIZE, JOINT_NAMES, LocomotionGains
from wbc.locomotion.command_filter import COMMAND_RATE_LIMIT
from wbc.locomotion.observation import (
    OBSERVATION_SIZE,
    OBSERVATION_TABLE,
    ObservationEntry,
)
from wbc.locomotion.tick import NON_FINITE_TORQUE

#: Joints the policy sets, in :data:`wbc.locomotion.JOINT_NAMES` order.
JOINT_ACTION_SIZE = len(JOINT_NAMES)
#: Default PD stiffness (N m/rad) of hip yaw, hip roll, hip pitch, knee, ankle (each leg).
DEFAULT_KP_NM_PER_RAD = (60.0, 80.0, 120.0, 120.0, 80.0)
#: Default PD damping (N m s/rad): critical, ``2 sqrt(kp M_jj)``, at each joint's inertia
#: ``M_jj`` in the standing pose (0.017, 0.116, 0.101, 0.041, 0.011 kg m^2, armature
#: included), rounded.
DEFAULT_KD_NMS_PER_RAD = (2.0, 6.0, 7.0, 4.5, 2.0)
#: Default joint target per unit of action (rad): legged_gym's biped (Cassie) value.
DEFAULT_ACTION_SCALE_RAD = 0.5
#: Default period of the clock input (s): the WBC's gait cycle at a zero action.
DEFAULT_CLOCK_PERIOD_S = 0.5

#: The observation, in order: the WBC environment's groups that a joint-space policy also has
#: on a robot (same names, sizes and noise), the clock in place of the gait phase, and the
#: last action of ten joints. ``com_height`` is left out: it is the height above the ground
#: that the WBC's touch-down detection estimates, which this environment does not run.
JOINT_OBSERVATION_TABLE: tuple[ObservationEntry, ...] = tuple(
    ObservationEntry("clock", 2, 0.0) if entry.name == "gait_phase"
    else ObservationEntry("last_action", JOINT_ACTION_SIZE, 0.0)
    if entry.name == "last_action" else entry
    for entry in OBSERVATION_TABLE if entry.name != "com_height")
#: Number of entries of the observation.
JOINT_OBSERVATION_SIZE = sum(entry.size for entry in JOINT_OBSERVATION_TABLE)
#: The WBC table's group each entry is read from (the builder is the WBC's own).
_SOURCE = {"clock": "gait_phase"}


def _source_indices() -> NDArray[np.int64]:
    """Where each entry of :data:`JOINT_OBSERVATION_TABLE` sits in the output of
    :func:`wbc.locomotion.observation.observe` called with a ten-entry last action (the
    WBC's layout; its last group is the last action, so the others keep their offsets)."""
    offsets, start = {}, 0
    for entry in OBSERVATION_TABLE:
        size = JOINT_ACTION_SIZE if entry.name == "last_action" else entry.size
        offsets[entry.name] = (start, size)
        start += size
    picked = []
    for entry in JOINT_OBSERVATION_TABLE:
        offset, size = offsets[_SOURCE.get(entry.name, entry.name)]
        if size != entry.size:
            raise RuntimeError(f"joint observation: {entry.name} has {entry.size} entries, "
                               f"its source {size}")
        picked.extend(range(offset, offset + size))
    return np.array(picked, dtype=np.int64)


@functools.cache
def _warn_python_loop() -> None:
    """Say once per process that the environment steps from Python, and why."""
    warnings.warn(f"bonnie_env: the compiled joint loop is unavailable ({mujoco_c.REASON}); "
                  "stepping from Python (same results, several times slower)", RuntimeWarning,
                  stacklevel=3)


def _per_joint(name: str, value: Any, default: tuple[float, ...], high: float,
               ) -> NDArray[np.float64]:
    """Five values (one leg, mirrored) or ten, each finite in [0, high], as (10,)."""
    if value is None:
        value = default
    array = np.asarray(validation.real_array(name, value, (np.size(value),)))
    if array.shape not in ((5,), (10,)):
        raise ValueError(f"{name}: expected 5 values (hip yaw, hip roll, hip pitch, knee, "
                         f"ankle; both legs) or 10, got {array.shape[0]}")
    for i, number in enumerate(array.tolist()):
        validation.real(f"{name}[{i}]", number, 0.0, high)
    return np.tile(array, 2) if array.shape == (5,) else array


class BonnieJointEnv(BonnieTask):
    """Bonnie biped in MuJoCo; a policy sets the joints' position targets, a PD tracks them.

    **Action** (float32 Box, shape (10,), each in [-1, 1]; out-of-range values are clipped,
    NaN raises ``ValueError``): ``q_target = q_stand + action_scale_rad * a`` (rad) for the ten
    joints in :data:`wbc.locomotion.JOINT_NAMES` order (right leg then left, each hip yaw, hip
    roll, hip pitch, knee, ankle), around the ``stand`` keyframe's pose. A zero action holds
    the standing pose. Targets beyond a joint's range are allowed (the joint stops at its
    limit), as in legged_gym.

    **Action layer**: at every control tick (``control_hz``, 500 Hz) a PD on the measured
    joints, ``tau = clip(kp (q_target - q) - kd qd, -tau_max, tau_max)``, with the motors'
    limits ``tau_max`` (33.5 N m, 67 N m at the knee) and per-joint gains
    (:func:`bonnie_env.loop.pd_torques`, compiled with the physics steps:
    :func:`bonnie_env.loop.joint_loop`). The PD reads what the WBC reads: the encoders through
    the sensor model (``state_source="estimated"``) or the simulator's joints (``"true"``).

    ==========  ===========  ============  ============================================
    joint       kp (N m/rad) kd (N m s/rad) why
    ==========  ===========  ============  ============================================
    hip yaw     60           2.0           legged_gym's Cassie hips (100) times Bonnie's
                                           mass ratio (14 / 31 kg), rounded up
    hip roll    80           6.0
    hip pitch   120          7.0           the least of 80, 100, 120 that stands for 3 s
    knee        120          4.5           at zero action with margin (80 falls; 120
                                           sags 0.07 rad under the 6.5 N m knee load)
    ankle       80           2.0           two ankles must stiffen the inverted pendulum:
                                           2 kp > m g h = 13.9 x 9.81 x 0.505 = 69 N m/rad
    ==========  ===========  ============  ============================================

    Each kd is critical damping of the joint with the rest of the chain fixed, ``2 sqrt(kp
    M_jj)`` at the standing pose's joint inertia (armature included), so a swing leg settles
    on its target without ringing; legged_gym's damping ratios are similar. The action scale,
    0.5 rad, is legged_gym's for Cassie: enough for a knee swing of +-0.5 rad about the crouch.
    ``joint_kp``/``joint_kd``/``action_scale_rad`` override them.

    **Observation** (float32, :data:`JOINT_OBSERVATION_TABLE`: name, size, noise scale;
    :attr:`observation_structure`): the WBC environment's groups that need no WBC, built by
    the same compiled builder (:func:`wbc.locomotion.observation.observe`) from the same
    estimated state: gravity direction and angular velocity in the base frame, CoM velocity in
    the base frame, joint positions (from the standing pose) and velocities, feet relative to
    the CoM in the heading frame, measured foot contact, a clock (sin, cos of ``2 pi t /
    clock_period_s``), the velocity command, and the last action. The clock stands in for the
    WBC's gait phase, as in legged_gym's and Playground's bipeds: an open-loop rhythm a
    policy may lock its steps to (no reward term asks it to). The CoM height above the ground
    the WBC estimates from touch-downs is left out.

    **Heading**: the base's own yaw (estimated for the observation, true for the reward), the
    legged_gym convention; the WBC environment measures in the heading it integrates from the
    yaw-rate command and holds itself, so the two agree while the WBC tracks its heading.

    **Reward**: :class:`bonnie_env.env.BonnieEnv`'s terms except ``wbc_residual``
    (:data:`bonnie_env.rewards.TERMS`, the same weights; ``reward_weights`` overrides), each
    weighted term in ``info["reward_<name>"]``. The height target is the WBC's default CoM
    height (:class:`wbc.locomotion.LocomotionGains`) above the ground under the CoM.

    **Termination, commands, pushes, randomization, terrain, sensors, copies**: those of
    :class:`bonnie_env.env.BonnieEnv` (the shared :class:`bonnie_env.task.BonnieTask`).

    **Version history**:

    - v2: first release, the twin of ``BonnieWalk-v2``.
    """

    REWARD_TERMS: ClassVar[tuple[str, ...]] = tuple(name for name in rewards.TERMS
                                                   if name != "wbc_residual")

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
        joint_kp: tuple[float, ...] | None = None,
        joint_kd: tuple[float, ...] | None = None,
        action_scale_rad: float = DEFAULT_ACTION_SCALE_RAD,
        clock_period_s: float = DEFAULT_CLOCK_PERIOD_S,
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
        joint_kp, joint_kd
            PD stiffness (N m/rad, 0..1000) and damping (N m s/rad, 0..100): five values (hip
            yaw, hip roll, hip pitch, knee, ankle; both legs alike) or ten
            (:data:`wbc.locomotion.JOINT_NAMES` order); default :data:`DEFAULT_KP_NM_PER_RAD`
            and :data:`DEFAULT_KD_NMS_PER_RAD`.
        action_scale_rad
            Joint target per unit of action (rad, 0 < s <= 2).
        clock_period_s
            Period of the clock input (s, 0.05..10).
        others
            As :class:`bonnie_env.env.BonnieEnv`'s (checked by :mod:`bonnie_env.validation`).
        """
        arguments = {k: v for k, v in locals().items() if k not in ("self", "__class__")}
        kp = _per_joint("joint_kp", joint_kp, DEFAULT_KP_NM_PER_RAD, 1000.0)
        kd = _per_joint("joint_kd", joint_kd, DEFAULT_KD_NMS_PER_RAD, 100.0)
        self.action_scale_rad = validation.real("action_scale_rad", action_scale_rad, 0.0, 2.0,
                                                low_open=True)
        self.clock_period_s = validation.real("clock_period_s", clock_period_s, 0.05, 10.0)
        super().__init__(arguments)
        #: The joint PD (its target is set at each step), and the same as a plain tuple for
        #: the compiled loop (:func:`wbc.locomotion.tick.records` says why).
        self.pd = loop.JointPD(kp, kd, np.array(self.description.torque_limit_nm, dtype=float),
                               np.array(self.description.q_stand_rad, dtype=float))
        self._pd_tuple = tuple(self.pd)
        self._compiled_loop = loop.joint_loop if compiled_loop else None
        if compiled_loop and self._compiled_loop is None:
            _warn_python_loop()
        self._height_m = LocomotionGains().com_height_m
        self.observation_structure = {entry.name: entry.size for entry in JOINT_OBSERVATION_TABLE}
        self._noise_base = np.concatenate([np.full(entry.size, entry.noise)
                                           for entry in JOINT_OBSERVATION_TABLE])
        self._picked = _source_indices()
        self._wbc_layout = np.zeros(OBSERVATION_SIZE - ACTION_SIZE + JOINT_ACTION_SIZE)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (JOINT_OBSERVATION_SIZE,),
                                                np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (JOINT_ACTION_SIZE,), np.float32)
        self._last_action = np.zeros(JOINT_ACTION_SIZE)

    # -- the action layer's part of an episode -------------------------------------------------
    def _reset_action_layer(self) -> None:
        self.pd.q_target_rad[:] = self.description.q_stand_rad
        self.data.ctrl[:] = 0.0

    def _initial_action(self) -> NDArray[np.float64]:
        return np.zeros(JOINT_ACTION_SIZE)

    def _heading_rad(self) -> float:
        # The reward's heading: the true base's yaw (legged_gym measures in the base's frame).
        R = self.robot.base_rotation()
        return math.atan2(R[1, 0], R[0, 0])

    def _height_target_m(self, ground_m: float) -> float:
        return self._height_m + ground_m

    def joint_targets(self, action: Any) -> NDArray[np.float64]:
        """The joint targets (rad, (10,)) that ``action`` (clipped to [-1, 1]) sets."""
        a = np.clip(validation.action(action, JOINT_ACTION_SIZE), -1.0, 1.0)
        return self.description.q_stand_rad + self.action_scale_rad * a

    def step(self, action: Any):
        applied = self._start_step(action, JOINT_ACTION_SIZE)
        target = self.pd.q_target_rad  # in place: the compiled loop's tuple holds this array
        np.multiply(self.action_scale_rad, applied, out=target)
        target += self.description.q_stand_rad
        draws = (None if self._estimation is None
                 else self.np_random.normal(size=(self.n_control, DRAWS_PER_TICK)))
        if (self._compiled_loop is not None
                and validation.loop_options(self.model) == self._loop_options):
            energy, unstable, reason = self._run_ticks_compiled(draws)
        else:
            energy, unstable, reason = self._run_ticks_python(draws)
        return self._finish_step(energy, unstable, reason, 0.0)

    # -- pieces --------------------------------------------------------------------------------
    def _run_ticks_python(self, draws: NDArray[np.float64] | None) -> tuple[float, bool, str]:
        """The policy step's control ticks stepped from Python: the same PD, sensing and pushes
        as :meth:`_run_ticks_compiled`. Returns the joint energy (J) and whether and why the
        simulation went unstable."""
        d, m, state, pushes = self.data, self.model, self.state, self.pushes
        energy = 0.0
        for tick in range(self.n_control):
            if self._time_s >= pushes.next_s:
                pushes.start_due(self.np_random, self._time_s)
            mujoco.mj_step1(m, d)
            loop.sense_contact(self._touch, rewards.CONTACT_THRESHOLD_N, state.foot_contact)
            if self._estimation is not None and loop.estimate_state(
                    self._estimation, draws[tick], self.robot_record, self.control_dt,
                    state) != 1:
                return energy, True, _REASONS[IMU_FAILED]
            if loop.pd_torques(self._pd_tuple, state.q_rad, state.qd_radps, d.ctrl) != 1:
                return energy, True, _REASONS[NON_FINITE_TORQUE]
            for s in range(self.n_substeps):
                loop.apply_push(pushes.state_tuple, self._xfrc_base)
                if s == 0:
                    mujoco.mj_step2(m, d)
                else:
                    mujoco.mj_step(m, d)
            energy += loop.joint_power(d.qfrc_actuator, d.qvel, self._joint_dofs) \
                * self.control_dt
            self._advance_time(1)
        return energy, False, ""

    def _run_ticks_compiled(self, draws: NDArray[np.float64] | None) -> tuple[float, bool, str]:
        """:meth:`_run_ticks_python` as one compiled call per push-free stretch of ticks
        (:func:`bonnie_env.loop.joint_loop`); a push is drawn here, at the tick it is due."""
        loop_context, pd, estimation = self._loop_context, self._pd_tuple, \
            self._estimation_context
        code = self._run_stretches(lambda count, done: self._compiled_loop(
            loop_context, pd, count, estimation, None if draws is None else draws[done:]))
        totals = self._totals
        reason = _REASONS.get(code, "")
        return float(totals.energy_j[0]), bool(reason), reason

    def _observe(self) -> NDArray[np.float32]:
        """The policy's observation (noise added), from the WBC environment's builder on the
        action layer's state, with the base's yaw as the heading and the clock as the phase;
        the legs' kinematics stay in ``_feet``/``_jacobians`` for the reward."""
        R = self.state.R_body_to_world
        heading = math.atan2(R[1, 0], R[0, 0])
        phase = (self._time_s / self.clock_period_s) % 1.0
        self._read_observation(heading, phase, 0.0, self._wbc_layout)
        return self._add_noise(self._wbc_layout[self._picked], self._noise_base)

    def _action_layer_info(self) -> dict[str, Any]:
        return {"q_target_rad": self.pd.q_target_rad.copy(),
                "joint_torques_nm": self.data.ctrl.copy()}


#: Why a step stopped, by the loop's code.
_REASONS = {IMU_FAILED: "SensorFailure: the IMU stayed bad (non-finite, dropped or frozen)",
            NON_FINITE_TORQUE: "FloatingPointError: non-finite joint torque (zero sent)"}

__all__ = ["JOINT_ACTION_SIZE", "JOINT_OBSERVATION_TABLE", "BonnieJointEnv"]
