"""The simulated sensors (``bonnie_env.sensors``) and the environment on estimated state."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from bonnie_env.env import BonnieEnv
from bonnie_env.robot import BonnieModel
from bonnie_env.scripted import ScriptedController
from bonnie_env.sensors import (
    DRAWS_PER_TICK,
    NO_NOISE,
    SensorNoise,
    new_sensor_memory,
    reset_sensor_memory,
    sample_sensors,
    sensor_views,
)
from wbc.estimation import new_reading

DT_S = 0.002


def _moving_robot():
    robot = BonnieModel()
    m, d = robot.model, robot.data
    mujoco.mj_resetDataKeyframe(m, d, robot.stand_key)
    d.qvel[:] = np.random.default_rng(0).normal(size=m.nv)
    mujoco.mj_forward(m, d)
    return robot, sensor_views(m, d)


def test_exact_sensors_read_the_simulation() -> None:
    robot, views = _moving_robot()
    d = robot.data
    reading, memory = new_reading(), new_sensor_memory(NO_NOISE)
    reset_sensor_memory(NO_NOISE, memory, np.random.default_rng(0))
    sample_sensors(NO_NOISE, views, memory, np.zeros(DRAWS_PER_TICK), DT_S, reading)
    np.testing.assert_allclose(reading.R_body_to_world, d.xmat[robot.base_body].reshape(3, 3),
                               atol=1e-15)
    np.testing.assert_array_equal(reading.gyro_body_radps, d.qvel[3:6])
    np.testing.assert_array_equal(reading.q_rad, d.qpos[7:17])
    np.testing.assert_array_equal(reading.qd_radps, d.qvel[6:16])


def test_noise_quantisation_and_latency_are_as_specified() -> None:
    robot, views = _moving_robot()
    d = robot.data
    noise = SensorNoise(latency_ticks=3, gyro_bias_std_radps=0.0, gyro_bias_walk_radps_rthz=0.0)
    rng = np.random.default_rng(1)
    reading, memory = new_reading(), new_sensor_memory(noise)
    reset_sensor_memory(noise, memory, rng)
    gyro, joints = [], []
    for k in range(4000):
        d.qpos[7] = 0.001 * k  # a ramp on the right hip yaw, to see the delay
        mujoco.mj_forward(robot.model, d)
        sample_sensors(noise, views, memory, rng.normal(size=DRAWS_PER_TICK), DT_S, reading)
        gyro.append(reading.gyro_body_radps - d.qvel[3:6])
        joints.append(reading.q_rad[0])
    white = np.array(gyro)[10:]
    expected = noise.gyro_noise_radps_rthz / math.sqrt(DT_S)
    assert np.std(white) == pytest.approx(expected, rel=0.05)  # density / sqrt(dt)
    step = 2 * math.pi / 2 ** noise.encoder_bits
    q = np.array(joints)
    np.testing.assert_allclose(q / step, np.round(q / step), atol=1e-9)  # on the grid
    truth = 0.001 * np.arange(4000)
    np.testing.assert_allclose(q[10:], truth[7:-3], atol=step / 2 + 1e-12)  # 3 ticks late


@pytest.mark.parametrize("noise", [NO_NOISE, None], ids=["exact", "hardware"])
def test_the_env_runs_on_estimated_state(noise) -> None:
    """Stepping in place on the estimator's output for 10 s, with exact and with hardware-like
    sensors: the robot stays up, the estimate tracks the simulator's CoM, and the compiled and
    Python loops agree bit for bit. Measured: CoM velocity RMSE 0.012-0.021 m/s (exact) and
    0.019-0.039 m/s (hardware), CoM height RMSE 1 mm (exact) and 6 mm (hardware)."""
    envs = [BonnieEnv(stand_only=True, state_source="estimated", sensor_noise=noise,
                      compiled_loop=compiled) for compiled in (True, False)]
    observations = [env.reset(seed=0)[0] for env in envs]
    policy = ScriptedController("step")
    errors = []
    for _ in range(500):
        results = [env.step(policy.predict(obs)[0]) for env, obs in zip(envs, observations,
                                                                          strict=True)]
        observations = [result[0] for result in results]
        np.testing.assert_array_equal(observations[0], observations[1])
        info = results[0][4]
        assert not results[0][2], info["unstable_reason"]
        e = info["estimate"]
        errors.append(np.concatenate([e["v_com_world_mps"] - e["v_com_true_world_mps"],
                                      e["p_com_world_m"] - e["p_com_true_world_m"]]))
    rmse = np.sqrt((np.array(errors) ** 2).mean(axis=0))
    assert (rmse[:3] < 0.06).all(), rmse[:3]
    assert rmse[5] < 0.01, rmse[5]


def test_bad_sensor_arguments_are_refused() -> None:
    with pytest.raises(ValueError, match="state_source"):
        BonnieEnv(state_source="privileged")
    with pytest.raises(ValueError, match="latency_ticks"):
        BonnieEnv(state_source="estimated", sensor_noise=SensorNoise(latency_ticks=-1))
    with pytest.raises(ValueError, match="gyro_noise_radps_rthz"):
        BonnieEnv(state_source="estimated",
                  sensor_noise=SensorNoise(gyro_noise_radps_rthz=float("nan")))


def test_sensor_options_need_the_estimated_state_and_reset_reports_the_start() -> None:
    with pytest.raises(ValueError, match="sensor_noise"):
        BonnieEnv(state_source="true", sensor_noise=NO_NOISE)
    env = BonnieEnv(state_source="estimated")
    _, info = env.reset(seed=0)
    e = info["estimate"]
    np.testing.assert_array_equal(e["p_com_world_m"], e["p_com_true_world_m"])
    np.testing.assert_array_equal(e["v_com_world_mps"], e["v_com_true_world_mps"])


def test_a_copy_keeps_changed_ranges_and_simulator_options() -> None:
    import copy

    env = BonnieEnv(friction_range=(0.5, 1.5))
    env.friction_range = (2.0, 2.0)
    env.model.opt.gravity[2] = -5.0
    duplicate = copy.deepcopy(env)
    assert duplicate.friction_range == (2.0, 2.0)
    assert duplicate.model.opt.gravity[2] == -5.0
    for e in (env, duplicate):
        e.reset(seed=1)
    np.testing.assert_array_equal(duplicate.model.geom_friction, env.model.geom_friction)
    with pytest.raises(ValueError, match="friction_range"):
        env.friction_range = (float("nan"), 1.0)


def test_the_shipped_policy_walks_on_estimated_state() -> None:
    """The shipped policy (trained on the simulator's state) on BonnieWalk-v1's randomization,
    reading the estimator's output with hardware sensor noise: 2 seeded 12 s episodes stay up
    and the estimate tracks the CoM. (30 episodes of 20 s: see the README.)"""
    pytest.importorskip("onnxruntime")
    import gymnasium as gym

    from bonnie_env.robot import model_dir
    from wbc.locomotion.onnx_policy import OnnxPolicy

    policy = OnnxPolicy(model_dir() / "policies" / "walk_v1" / "policy.onnx")
    errors = []
    for seed in (0, 1):
        env = gym.make("BonnieWalk-v1", state_source="estimated", max_episode_steps=600)
        obs, _ = env.reset(seed=seed)
        while True:
            obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
            assert not terminated, info["unstable_reason"]
            e = info["estimate"]
            errors.append(np.concatenate([e["v_com_world_mps"] - e["v_com_true_world_mps"],
                                          e["p_com_world_m"] - e["p_com_true_world_m"]]))
            if truncated:
                break
        env.close()
    rmse = np.sqrt((np.array(errors) ** 2).mean(axis=0))
    assert (rmse[:3] < 0.05).all(), rmse[:3]
    assert rmse[5] < 0.01, rmse[5]
