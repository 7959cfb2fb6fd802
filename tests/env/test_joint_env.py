"""The joint-space twin (``BonnieJointWalk-v2``): the PD law, the shared task, copies, inputs."""

from __future__ import annotations

import copy
import math
import pickle

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from bonnie_env import rewards
from bonnie_env.env import BonnieEnv
from bonnie_env.joint_env import (
    DEFAULT_KD_NMS_PER_RAD,
    DEFAULT_KP_NM_PER_RAD,
    JOINT_OBSERVATION_SIZE,
    BonnieJointEnv,
)

#: Flat ground, no pushes, no randomization: what the standing and PD checks need.
QUIET = {"terrain": "flat", "push_interval_s": None}


def _slices(env: BonnieJointEnv) -> dict[str, slice]:
    out, start = {}, 0
    for name, size in env.observation_structure.items():
        out[name] = slice(start, start + size)
        start += size
    return out


def test_gymnasium_env_checker_passes() -> None:
    env = gym.make("BonnieJointWalk-v2").unwrapped
    check_env(env, skip_render_check=True)
    assert env.observation_space.shape == (JOINT_OBSERVATION_SIZE,)
    assert env.action_space.shape == (10,)
    assert sum(env.observation_structure.values()) == JOINT_OBSERVATION_SIZE
    assert "wbc_residual" not in env.reward_weights and "com_height" not in \
        env.observation_structure
    env.close()


def test_zero_action_holds_the_standing_pose_for_2_s() -> None:
    env = BonnieJointEnv(**QUIET, stand_only=True)  # estimated state, as BonnieJointWalk-v2
    env.reset(seed=0)
    q_stand = env.description.q_stand_rad
    for _ in range(100):  # 2 s at 50 Hz
        _, _, terminated, _, info = env.step(np.zeros(10))
        assert not terminated, info["unstable_reason"] or "fell"
    assert env.robot.com_position()[2] > 0.47
    assert env.robot.base_rotation()[2, 2] > math.cos(math.radians(10.0))
    assert np.abs(env.data.qpos[7:17] - q_stand).max() < 0.1
    assert np.linalg.norm(env.robot.com_velocity()) < 0.05  # settled, not drifting


def test_pd_torques_are_the_clipped_pd_law_on_a_recorded_tick() -> None:
    # One control tick per step (policy at the control rate) on the simulator's own joints:
    # the torques left in ctrl are those of the step's only tick, from the state before it.
    env = BonnieJointEnv(**QUIET, policy_hz=500.0, state_source="true")
    env.reset(seed=1)
    kp = np.tile(DEFAULT_KP_NM_PER_RAD, 2)
    kd = np.tile(DEFAULT_KD_NMS_PER_RAD, 2)
    limit = np.array([33.5, 33.5, 33.5, 67.0, 33.5] * 2)
    rng = np.random.default_rng(0)
    clipped = 0
    for _ in range(40):
        action = rng.uniform(-1.5, 1.5, size=10)  # beyond [-1, 1] too: clipped first
        q, qd = env.data.qpos[7:17].copy(), env.data.qvel[6:16].copy()
        _, _, terminated, _, info = env.step(action)
        target = env.description.q_stand_rad + 0.5 * np.clip(action, -1.0, 1.0)
        raw = kp * (target - q) - kd * qd
        expected = np.clip(raw, -limit, limit)
        np.testing.assert_allclose(env.data.ctrl, expected, rtol=0, atol=1e-12)
        np.testing.assert_allclose(info["q_target_rad"], target, rtol=0, atol=1e-15)
        clipped += int((np.abs(raw) > limit).sum())
        if terminated:
            break
    assert clipped > 0, "no torque reached its limit: the clipping went untested"


def test_the_compiled_loop_and_the_python_loop_give_the_same_trajectory() -> None:
    envs = [BonnieJointEnv(push_interval_s=(0.1, 0.2), push_impulse_ns=3.0,
                           compiled_loop=compiled) for compiled in (True, False)]
    rng = np.random.default_rng(2)
    actions = rng.uniform(-0.3, 0.3, size=(15, 10))
    runs = []
    for env in envs:
        env.reset(seed=4)
        runs.append([env.step(a)[:2] for a in actions])
    for (obs_a, reward_a), (obs_b, reward_b) in zip(*runs, strict=True):
        np.testing.assert_allclose(obs_a, obs_b, rtol=0, atol=1e-6)
        assert reward_a == pytest.approx(reward_b, abs=1e-9)


def test_observation_entries_are_the_state_they_name() -> None:
    env = BonnieJointEnv(**QUIET, state_source="true", clock_period_s=0.8)
    env.reset(seed=0)
    action = np.linspace(-0.5, 0.5, 10)
    for _ in range(7):
        observation, *_ = env.step(action)
    s = _slices(env)
    np.testing.assert_allclose(observation[s["joint_positions"]],
                               env.data.qpos[7:17] - env.description.q_stand_rad, atol=1e-6)
    np.testing.assert_allclose(observation[s["joint_velocities"]], env.data.qvel[6:16],
                               atol=1e-5)
    np.testing.assert_allclose(observation[s["last_action"]], action, atol=1e-7)
    phase = 2.0 * math.pi * (7 * 0.02) / 0.8
    np.testing.assert_allclose(observation[s["clock"]], [math.sin(phase), math.cos(phase)],
                               atol=1e-6)
    np.testing.assert_allclose(observation[s["gravity_body"]],
                               -env.robot.base_rotation()[2, :], atol=1e-6)


def test_shared_reward_terms_equal_bonnie_envs_for_the_same_state() -> None:
    kwargs = {**QUIET, "state_source": "true", "friction_range": (0.5, 1.1),
              "mass_scale_range": (0.9, 1.1), "command_ranges": {"vx": (0.2, 0.6)}}
    joint, wbc = BonnieJointEnv(**kwargs), BonnieEnv(**kwargs)
    joint.reset(seed=5)
    wbc.reset(seed=5)  # the same draws in the same order: model and command alike
    np.testing.assert_array_equal(joint.model.body_mass, wbc.model.body_mass)
    rng = np.random.default_rng(1)
    for _ in range(12):
        _, reward, terminated, _, info = joint.step(rng.uniform(-0.2, 0.2, size=10))
        assert not terminated
    # BonnieEnv in the twin's state, its WBC heading on the twin's yaw.
    wbc.data.qpos[:] = joint.data.qpos
    wbc.data.qvel[:] = joint.data.qvel
    mujoco.mj_forward(wbc.model, wbc.data)
    R = joint.robot.base_rotation()
    yaw = math.atan2(R[1, 0], R[0, 0])
    wbc.controller.memory.heading_rad[0] = yaw
    wbc._sense_contact()
    command = info["command"]
    inputs = wbc._reward_inputs(command, 0.0, np.zeros(11), np.zeros(11), 0.0, False)
    theirs = rewards.weighted_terms(inputs, wbc.reward_weights)
    for name in ("tracking_lin_vel", "tracking_ang_vel", "alive", "upright", "height",
                 "foot_slip", "fall"):
        assert info[f"reward_{name}"] == pytest.approx(theirs[name], rel=1e-12, abs=1e-15), name
    # Two of them by hand, from the simulator's own sensors.
    v = joint.robot.com_velocity()
    ex = command[0] - (math.cos(yaw) * v[0] + math.sin(yaw) * v[1])
    ey = command[1] - (-math.sin(yaw) * v[0] + math.cos(yaw) * v[1])
    assert info["reward_tracking_lin_vel"] == pytest.approx(
        math.exp(-(ex * ex + ey * ey) / rewards.LIN_VEL_SIGMA_MPS ** 2), rel=1e-12)
    assert info["reward_upright"] == pytest.approx(-(R[2, 0] ** 2 + R[2, 1] ** 2), rel=1e-12)
    assert reward == pytest.approx(sum(v for k, v in info.items() if k.startswith("reward_")),
                                   rel=1e-15)
    assert info["reward_energy"] < 0.0 and info["reward_action_rate"] < 0.0


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_a_copy_continues_exactly(how: str) -> None:
    env = gym.make("BonnieJointWalk-v2", push_interval_s=(0.1, 0.2))
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.3, 0.3, size=(16, 10)).astype(np.float32)
    for action in actions[:8]:
        env.step(action)
    duplicate = copy.deepcopy(env) if how == "deepcopy" else pickle.loads(pickle.dumps(env))
    assert duplicate.unwrapped.data is not env.unwrapped.data
    copied = [duplicate.step(action)[:2] for action in actions[8:]]
    original = [env.step(action)[:2] for action in actions[8:]]
    for (obs_a, reward_a), (obs_b, reward_b) in zip(original, copied, strict=True):
        assert np.array_equal(obs_a, obs_b)
        assert reward_a == reward_b


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"joint_kp": (100.0, 100.0, 100.0)}, "joint_kp"),
    ({"joint_kp": (100.0, -1.0, 100.0, 100.0, 40.0)}, "joint_kp"),
    ({"joint_kd": (1.0, 1.0, float("nan"), 1.0, 1.0)}, "joint_kd"),
    ({"joint_kd": "fast"}, "joint_kd"),
    ({"action_scale_rad": 0.0}, "action_scale_rad"),
    ({"clock_period_s": float("inf")}, "clock_period_s"),
    ({"reward_weights": {"wbc_residual": -0.2}}, "reward_weights"),
    ({"observation_noise": -1.0}, "observation_noise"),
])
def test_bad_arguments_raise_naming_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        BonnieJointEnv(**kwargs)


def test_bad_actions_raise_before_the_simulation_moves() -> None:
    env = BonnieJointEnv(**QUIET)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(10))
    env.reset(seed=0)
    qpos = env.data.qpos.copy()
    for bad in (np.full(10, np.nan), np.zeros(11), ["a"] * 10, np.zeros(10, complex)):
        with pytest.raises(ValueError, match="action"):
            env.step(bad)
    assert np.array_equal(env.data.qpos, qpos)
    with pytest.raises(TypeError):
        BonnieJointEnv(gains=None)  # a WBC argument: not this environment's
