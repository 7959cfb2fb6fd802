"""BonnieEnv against the real simulator: API checkers, determinism, rewards, action validation,
the scripted controller, pushes, rendering, termination, rates, commands, randomization and a
non-editable install.

Step counts are budgeted: one policy step costs about 4 ms on a 2-core machine.
"""

from __future__ import annotations

import itertools
import math
import os
import re
import shutil
import subprocess
import sys
import textwrap
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from gymnasium.utils.passive_env_checker import env_render_passive_checker
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from bonnie_env import rewards
from bonnie_env.env import ACTION_SIZE, action_to_physical
from bonnie_env.scripted import ScriptedController

STAND, WALK = "BonnieStand-v1", "BonnieWalk-v1"
POLICY_HZ = 50.0
TEN_SECONDS = 500  # policy steps at 50 Hz
REPO = Path(__file__).resolve().parents[2]

MakeEnv = Callable[..., gym.Env]


# -- helpers -------------------------------------------------------------------------------------
def obs_slices(env: gym.Env) -> dict[str, slice]:
    """``observation_structure`` as slices into the observation vector."""
    slices, start = {}, 0
    for name, size in env.unwrapped.observation_structure.items():
        slices[name] = slice(start, start + size)
        start += size
    return slices


def com_m(env: gym.Env) -> np.ndarray:
    """Whole-robot CoM (m, world), copied."""
    return env.unwrapped.robot.com_position().copy()


def sim_state(env: gym.Env) -> tuple[np.ndarray, np.ndarray, float]:
    data = env.unwrapped.data
    return data.qpos.copy(), data.qvel.copy(), float(data.time)


def rollout(
    env: gym.Env,
    policy: Callable[[np.ndarray, int], np.ndarray],
    n_steps: int,
    *,
    seed: int | None = 0,
    options: dict[str, Any] | None = None,
    on_step: Callable[[int], None] | None = None,
) -> dict[str, list[Any]]:
    """Reset, then step ``policy(observation, step)`` until ``n_steps`` or termination.

    Records copies of everything, so that later steps cannot alias earlier records.
    """
    obs, info = env.reset(seed=seed, options=options)
    record: dict[str, list[Any]] = {
        "obs": [obs.copy()], "reward": [], "info": [info], "terminated": [], "qpos": [],
    }
    for step in range(n_steps):
        obs, reward, terminated, _, info = env.step(policy(obs, step))
        record["obs"].append(obs.copy())
        record["reward"].append(reward)
        record["info"].append(info)
        record["terminated"].append(terminated)
        record["qpos"].append(env.unwrapped.data.qpos.copy())
        if on_step is not None:
            on_step(step)
        if terminated:
            break
    return record


def scripted(behaviour: str) -> Callable[[np.ndarray, int], np.ndarray]:
    controller = ScriptedController(behaviour)  # type: ignore[arg-type]
    return lambda obs, step: controller.predict(obs)[0]


def fixed(action: np.ndarray) -> Callable[[np.ndarray, int], np.ndarray]:
    return lambda obs, step: action


def assert_no_unexpected_warnings(caught: list[warnings.WarningMessage]) -> None:
    """Only the checkers' notes on the unbounded observation space (and Gymnasium's note that
    a v1 id has a newer version) are acceptable."""
    unexpected = [str(w.message) for w in caught
                  if not re.search(r"infinit|unbounded|out of date", str(w.message),
                                   re.IGNORECASE)]
    assert not unexpected, unexpected


# -- 1. API checkers -----------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", [WALK, STAND, "BonnieWalk-v2", "BonnieStand-v2"])
def test_gymnasium_env_checker_passes(make_env: MakeEnv, env_id: str) -> None:
    # skip_render_check: the checker would also build a render_mode="human" env, whose GLFW
    # window cannot open headless (MuJoCo then aborts the process). rgb_array rendering is
    # checked with the same passive checker in test_render_rgb_array_shows_the_robot.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gym_check_env(make_env(env_id).unwrapped, skip_render_check=True)
    assert_no_unexpected_warnings(caught)


@pytest.mark.parametrize("env_id", [WALK, STAND])
def test_sb3_env_checker_passes(make_env: MakeEnv, env_id: str) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(make_env(env_id), warn=True)
    assert_no_unexpected_warnings(caught)


# -- 2. determinism ------------------------------------------------------------------------------
def _random_walk_rollout(env: gym.Env, seed: int) -> dict[str, list[Any]]:
    """50 steps of seeded random actions (half range) on BonnieWalk-v1; marks steps that end
    while a push acts on the trunk."""
    actions = np.random.default_rng(1234).uniform(-0.5, 0.5, (50, ACTION_SIZE)).astype(np.float32)
    data = env.unwrapped.data
    pushed: list[bool] = []
    record = rollout(env, lambda obs, step: actions[step], 50, seed=seed,
                     on_step=lambda step: pushed.append(bool(data.xfrc_applied.any())))
    record["pushed"] = pushed
    return record


def _assert_same(a: dict[str, list[Any]], b: dict[str, list[Any]]) -> None:
    assert len(a["reward"]) == len(b["reward"])
    np.testing.assert_array_equal(np.array(a["obs"]), np.array(b["obs"]))
    np.testing.assert_array_equal(np.array(a["reward"]), np.array(b["reward"]))
    np.testing.assert_array_equal(np.array([i["com_velocity"] for i in a["info"]]),
                                  np.array([i["com_velocity"] for i in b["info"]]))
    np.testing.assert_array_equal(np.array(a["qpos"]), np.array(b["qpos"]))


def test_same_seed_gives_identical_trajectory(make_env: MakeEnv) -> None:
    # Pushes every 0.1-0.4 s so that several land within the 1 s compared.
    env = make_env(WALK, push_interval_s=(0.1, 0.4))
    first = _random_walk_rollout(env, seed=1)
    _random_walk_rollout(env, seed=2)  # history in between must not leak through reset
    again = _random_walk_rollout(env, seed=1)
    fresh = _random_walk_rollout(make_env(WALK, push_interval_s=(0.1, 0.4)), seed=1)
    assert len(first["reward"]) >= 20
    assert any(first["pushed"])
    _assert_same(first, again)
    _assert_same(first, fresh)


def test_different_seed_gives_different_trajectory(make_env: MakeEnv) -> None:
    env = make_env(WALK, push_interval_s=(0.1, 0.4))
    a = _random_walk_rollout(env, seed=1)
    b = _random_walk_rollout(env, seed=2)
    n = min(len(a["reward"]), len(b["reward"]))
    # Observation noise differs from the first observation on; the physics (friction, mass,
    # motors, pushes) differ too.
    assert not np.array_equal(a["obs"][0], b["obs"][0])
    v_a = np.array([i["com_velocity"] for i in a["info"][1:n + 1]])
    v_b = np.array([i["com_velocity"] for i in b["info"][1:n + 1]])
    assert np.abs(v_a - v_b).max() > 1e-3
    assert not np.allclose(a["reward"][:n], b["reward"][:n])


# -- 3. rewards ----------------------------------------------------------------------------------
def _reward_terms(info: dict[str, Any]) -> dict[str, float]:
    return {k.removeprefix("reward_"): v for k, v in info.items() if k.startswith("reward_")}


def test_reward_is_the_sum_of_its_terms(make_env: MakeEnv) -> None:
    env = make_env(WALK, push_interval_s=(0.1, 0.4))
    record = _random_walk_rollout(env, seed=2)
    for reward, info in zip(record["reward"], record["info"][1:], strict=True):
        terms = _reward_terms(info)
        assert set(terms) == set(rewards.DEFAULT_WEIGHTS)
        assert all(math.isfinite(v) for v in terms.values())
        assert reward == pytest.approx(sum(terms.values()), rel=1e-12, abs=1e-12)
    # Not vacuous: the terms vary along the run.
    energy = [info["reward_energy"] for info in record["info"][1:]]
    assert min(energy) < 0.0
    assert np.std(record["reward"]) > 0.0


def test_reward_weight_scales_only_its_term(make_env: MakeEnv) -> None:
    weights = rewards.DEFAULT_WEIGHTS
    base = rollout(make_env(STAND), scripted("step"), 25)
    changed = rollout(make_env(STAND, reward_weights={"energy": 3.0 * weights["energy"],
                                                      "alive": 0.0}), scripted("step"), 25)
    assert len(base["reward"]) == len(changed["reward"]) == 25
    for r0, r1, i0, i1 in zip(base["reward"], changed["reward"], base["info"][1:],
                              changed["info"][1:], strict=True):
        t0, t1 = _reward_terms(i0), _reward_terms(i1)
        assert t0["energy"] < 0.0
        assert t1["energy"] == pytest.approx(3.0 * t0["energy"], rel=1e-12)
        assert t0["alive"] == weights["alive"]
        assert t1["alive"] == 0.0
        for name in set(t0) - {"energy", "alive"}:
            assert t1[name] == t0[name], name
        assert r1 - r0 == pytest.approx(2.0 * t0["energy"] - t0["alive"], abs=1e-9)


def test_unknown_reward_term_raises(make_env: MakeEnv) -> None:
    with pytest.raises(ValueError, match="not_a_term"):
        make_env(STAND, reward_weights={"not_a_term": 1.0})


# -- 4. action validation ------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [(0, math.nan), (3, math.inf), (10, -math.inf)],
                         ids=["nan", "inf", "-inf"])
def test_non_finite_action_raises_and_leaves_simulation_untouched(
        make_env: MakeEnv, bad: tuple[int, float]) -> None:
    # BonnieWalk-v1 draws observation noise and pushes from the env's generator: a rejected
    # action must not consume it either, so the run must match a twin that never saw it.
    policy = scripted("step")
    twin = rollout(make_env(WALK), policy, 10, seed=5)
    env = make_env(WALK)
    obs, _ = env.reset(seed=5)
    for step in range(5):
        obs, *_ = env.step(policy(obs, step))
    before = sim_state(env)
    action = policy(obs, 5).copy()
    action[bad[0]] = bad[1]
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(action)
    after = sim_state(env)
    np.testing.assert_array_equal(before[0], after[0])
    np.testing.assert_array_equal(before[1], after[1])
    assert before[2] == after[2]
    for step in range(5, 10):
        obs, _, terminated, _, _ = env.step(policy(obs, step))
        assert not terminated
    np.testing.assert_array_equal(obs, twin["obs"][10])
    np.testing.assert_array_equal(env.unwrapped.data.qpos, twin["qpos"][9])


@pytest.mark.parametrize("shape", [(ACTION_SIZE - 1,), (ACTION_SIZE + 1,), (1, ACTION_SIZE), ()])
def test_wrong_action_shape_raises(make_env: MakeEnv, shape: tuple[int, ...]) -> None:
    env = make_env(STAND)
    env.reset(seed=0)
    before = sim_state(env)
    with pytest.raises(ValueError, match="shape"):
        env.unwrapped.step(np.zeros(shape))
    np.testing.assert_array_equal(before[0], env.unwrapped.data.qpos)


def test_out_of_range_actions_are_clipped(make_env: MakeEnv) -> None:
    nominal = ScriptedController("step").action.astype(np.float64)
    at_limits, beyond, inside = nominal.copy(), nominal.copy(), nominal.copy()
    at_limits[[0, 6, 10]], beyond[[0, 6, 10]] = [1.0, -1.0, 1.0], [5.0, -5.0, 5.0]
    inside[[0, 6, 10]] = [0.5, -0.5, 0.5]
    runs = {name: rollout(make_env(STAND), fixed(action.astype(np.float32)), 15)
            for name, action in (("limits", at_limits), ("beyond", beyond), ("inside", inside))}
    n = len(runs["limits"]["reward"])
    assert n == len(runs["beyond"]["reward"])
    for key in ("qpos", "obs", "reward"):
        np.testing.assert_array_equal(np.array(runs["limits"][key]), np.array(runs["beyond"][key]))
    # The observed last action is the clipped one.
    last = obs_slices(make_env(STAND))["last_action"]
    np.testing.assert_array_equal(runs["beyond"]["obs"][1][last], at_limits.astype(np.float32))
    # Not vacuous: those entries matter.
    m = min(n, len(runs["inside"]["qpos"]))
    assert not np.allclose(runs["limits"]["qpos"][m - 1], runs["inside"]["qpos"][m - 1])


# -- 5. observation ------------------------------------------------------------------------------
def test_observation_matches_its_structure(make_env: MakeEnv) -> None:
    env = make_env(STAND)
    structure = env.unwrapped.observation_structure
    obs, info = env.reset(seed=0)
    assert sum(structure.values()) == obs.shape[0] == env.observation_space.shape[0]
    s = obs_slices(env)
    # At the standing keyframe: level, feet loaded, joints at the standing pose, at rest.
    np.testing.assert_allclose(obs[s["gravity_body"]], [0.0, 0.0, -1.0], atol=1e-6)
    assert obs[s["com_height"]][0] == pytest.approx(com_m(env)[2], abs=1e-6)
    assert 0.45 < obs[s["com_height"]][0] < 0.55
    np.testing.assert_allclose(obs[s["joint_positions"]], 0.0, atol=1e-6)
    np.testing.assert_allclose(obs[s["joint_velocities"]], 0.0, atol=1e-6)
    np.testing.assert_array_equal(obs[s["foot_contact"]], [1.0, 1.0])
    feet = obs[s["feet_relative_com"]].reshape(2, 3)
    assert feet[0, 1] < -0.05 and feet[1, 1] > 0.05  # right foot right of the CoM, left left
    np.testing.assert_allclose(feet[:, 2], -obs[s["com_height"]][0], atol=1e-3)
    np.testing.assert_array_equal(obs[s["command"]], info["command"].astype(np.float32))
    action = ScriptedController("step").action
    for _ in range(20):
        obs, *_ = env.step(action)
        assert obs.dtype == np.float32
        assert np.isfinite(obs).all()
        assert env.observation_space.contains(obs)
        assert float(np.linalg.norm(obs[s["gait_phase"]])) == pytest.approx(1.0, abs=1e-6)
        assert float(np.linalg.norm(obs[s["gravity_body"]])) == pytest.approx(1.0, abs=1e-6)
        np.testing.assert_array_equal(obs[s["last_action"]], action)


def test_observation_noise_spares_exact_groups(make_env: MakeEnv) -> None:
    """BonnieWalk-v1's noise perturbs the sensed groups, never command or contact."""
    noisy, clean = make_env(WALK), make_env(WALK, observation_noise=0.0)
    obs_noisy, info = noisy.reset(seed=3)
    obs_clean, _ = clean.reset(seed=3)
    s = obs_slices(noisy)
    for name in ("foot_contact", "gait_phase", "command", "last_action"):
        np.testing.assert_array_equal(obs_noisy[s[name]], obs_clean[s[name]], err_msg=name)
    np.testing.assert_array_equal(obs_noisy[s["command"]], info["command"].astype(np.float32))
    for name in ("gravity_body", "joint_positions", "joint_velocities"):
        assert not np.array_equal(obs_noisy[s[name]], obs_clean[s[name]]), name
    assert np.isfinite(obs_noisy).all() and obs_noisy.dtype == np.float32


# -- 6. scripted controller ----------------------------------------------------------------------
def test_scripted_stand_holds_for_ten_seconds(make_env: MakeEnv) -> None:
    env = make_env(STAND)
    env.reset(seed=0)
    start = com_m(env)
    heights: list[float] = []
    record = rollout(env, scripted("stand"), TEN_SECONDS,
                     on_step=lambda step: heights.append(com_m(env)[2]))
    assert len(record["reward"]) == TEN_SECONDS
    assert not any(record["terminated"])
    assert not any(info["fall"] for info in record["info"])
    assert all(info["contact_schedule"] == (True, True) for info in record["info"][1:])
    assert np.abs(np.array(heights) - start[2]).max() < 0.03
    assert np.linalg.norm(com_m(env)[:2] - start[:2]) < 0.05


def test_scripted_step_alternates_feet_for_ten_seconds(make_env: MakeEnv) -> None:
    env = make_env(STAND)
    controller = ScriptedController("step")
    period_s = action_to_physical(controller.action.astype(np.float64))[6]
    record = rollout(env, scripted("step"), TEN_SECONDS)
    assert len(record["reward"]) == TEN_SECONDS
    assert not any(record["terminated"])
    assert not any(info["fall"] for info in record["info"])
    schedule = [info["contact_schedule"] for info in record["info"][1:]]
    assert (True, False) in schedule and (False, True) in schedule
    assert (False, False) not in schedule
    # One lift-off of each foot per gait cycle.
    lift_offs = [sum(a[side] and not b[side] for a, b in itertools.pairwise(schedule))
                 for side in (0, 1)]
    expected = 10.0 / period_s
    assert all(abs(n - expected) <= 1 for n in lift_offs), (lift_offs, expected)
    # The feet really leave the ground: the measured contact shows single support too.
    contact = obs_slices(env)["foot_contact"]
    measured = {tuple(obs[contact]) for obs in record["obs"]}
    assert (1.0, 0.0) in measured and (0.0, 1.0) in measured


@pytest.mark.parametrize("env_id", ["BonnieStand-v1", "BonnieStand-v2", "BonnieStand-v3"])
def test_every_layers_zero_action_steps_in_place(make_env: MakeEnv, env_id: str) -> None:
    """The gait a policy starts from (a zero action: the layer's nominal values) steps in place
    for 10 s on each version's layer, seeds 0-2. A CoM target of 0.47 m or yaw damping 80,
    considered for v3, failed this (README, "The action layer the robot runs")."""
    import bonnie_env

    env = make_env(env_id)
    controller = ScriptedController("step", bonnie_env.registered_action_layer(env_id))
    for seed in range(3):
        observation, _ = env.reset(seed=seed)
        for _ in range(TEN_SECONDS):
            observation, _, terminated, _, info = env.step(controller.predict(observation)[0])
            assert not terminated, (env_id, seed, info["time_s"])


def _lift_offs_and_landings(env_id: str, make_env: MakeEnv, seconds: float = 5.0,
                            ) -> tuple[list[float], list[float]]:
    """Scripted stepping in place on ``env_id``, seeds 0-2: the swing hip-yaw torque (N m) at
    the first policy step of each swing, and each landing foot's world yaw off the heading
    (rad)."""
    import bonnie_env

    env = make_env(env_id)
    raw = env.unwrapped
    feet = [mujoco.mj_name2id(raw.model, mujoco.mjtObj.mjOBJ_BODY, name)
            for name in ("right_foot", "left_foot")]
    controller = ScriptedController("step", bonnie_env.registered_action_layer(env_id))
    kicks, landings = [], []
    for seed in range(3):
        observation, _ = env.reset(seed=seed)
        before = (True, True)
        for _ in range(round(50 * seconds)):
            observation, _, terminated, _, info = env.step(controller.predict(observation)[0])
            assert not terminated
            schedule = info["contact_schedule"]
            for side in range(2):
                if before[side] and not schedule[side]:
                    kicks.append(abs(float(raw.data.ctrl[5 * side])))
                if schedule[side] and not before[side]:
                    R = raw.data.xmat[feet[side]].reshape(3, 3)
                    error = math.atan2(R[1, 0], R[0, 0]) - raw.heading_rad
                    landings.append(abs(math.atan2(math.sin(error), math.cos(error))))
            before = schedule
    return kicks, landings


def test_v3_swing_feet_hold_the_heading_without_a_lift_off_kick(make_env: MakeEnv) -> None:
    """v3's swing hip yaw holds the foot at the heading (``swing_yaw_world``): measured in the
    simulator, the hip-yaw torque at lift-off fell from up to 9.6 N m (v2, the joint snapped
    back to zero) to 2.1, and the landing foot's yaw off the heading from 0.12 rad on average
    (up to 0.41) to 0.05 (up to 0.07)."""
    kicks_v2, landings_v2 = _lift_offs_and_landings("BonnieStand-v2", make_env)
    kicks_v3, landings_v3 = _lift_offs_and_landings("BonnieStand-v3", make_env)
    assert len(kicks_v3) >= 25 and len(landings_v3) >= 25
    assert max(kicks_v3) < 0.4 * max(kicks_v2), (max(kicks_v3), max(kicks_v2))
    assert max(landings_v3) < 0.1 < max(landings_v2)
    assert np.mean(landings_v3) < 0.6 * np.mean(landings_v2)


def test_scripted_walk_moves_forward(make_env: MakeEnv) -> None:
    env = make_env(STAND)
    env.reset(seed=0)
    start = com_m(env)
    record = rollout(env, scripted("walk"), TEN_SECONDS, options={"command": [0.2, 0.0, 0.0]})
    assert len(record["reward"]) == TEN_SECONDS
    assert not any(record["terminated"])
    assert not any(info["fall"] for info in record["info"])
    np.testing.assert_array_equal(record["info"][0]["command"], [0.2, 0.0, 0.0])
    assert com_m(env)[0] - start[0] > 0.5


def test_scripted_controller_rejects_unknown_behaviour() -> None:
    with pytest.raises(ValueError, match="run"):
        ScriptedController("run")  # type: ignore[arg-type]


# -- 7. pushes -----------------------------------------------------------------------------------
@pytest.mark.parametrize("direction", [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)],
                         ids=["front", "back", "left", "right"])
def test_standing_survives_a_3ns_push(make_env: MakeEnv, direction: tuple[float, float]) -> None:
    """A 3 N s impulse (over push_duration_s) after 1 s of standing; 3 s more without a fall."""
    env = make_env(STAND)
    impulse = 3.0 * np.array([*direction, 0.0])
    peak_speed: list[float] = []

    def push_after_one_second(step: int) -> None:
        if step == 49:
            env.unwrapped.apply_impulse(impulse)
        peak_speed.append(float(env.unwrapped.robot.com_velocity() @ impulse) / 3.0)

    record = rollout(env, scripted("stand"), 200, on_step=push_after_one_second)
    assert len(record["reward"]) == 200
    assert not any(record["terminated"])
    assert not any(info["fall"] for info in record["info"])
    # The push did move the robot (3 N s on 13.9 kg is 0.22 m/s without the ground).
    assert max(peak_speed[50:60]) > 0.05
    assert max(peak_speed[:49]) < 0.05


def _delivered_impulse_ns(env: gym.Env, action: np.ndarray, n_steps: int) -> np.ndarray:
    """Sum of the trunk's applied force times the timestep over the physics steps of the next
    ``n_steps`` policy steps, read inside MuJoCo (control callback, one record per time)."""
    unwrapped = env.unwrapped
    base = unwrapped.robot.base_body
    forces: dict[float, np.ndarray] = {}

    def record(model: mujoco.MjModel, data: mujoco.MjData) -> None:
        forces[float(data.time)] = data.xfrc_applied[base, :3].copy()

    mujoco.set_mjcb_control(record)
    try:
        for _ in range(n_steps):
            env.step(action)
    finally:
        mujoco.set_mjcb_control(None)
    return np.sum(list(forces.values()), axis=0) * unwrapped.model.opt.timestep


# 123 policy steps: where summing control_dt once made the push last a tick too long.
@pytest.mark.parametrize("steps_before", [50, 123])
def test_apply_impulse_delivers_the_requested_impulse(make_env: MakeEnv, steps_before: int) -> None:
    env = make_env(STAND)
    action = ScriptedController("stand").action
    rollout(env, fixed(action), steps_before)
    env.unwrapped.apply_impulse(np.array([0.0, 3.0, 0.0]))
    delivered = _delivered_impulse_ns(env, action, 5)
    np.testing.assert_allclose(delivered, [0.0, 3.0, 0.0], atol=1e-9)


# -- 8. rendering --------------------------------------------------------------------------------
def _render_without_robot(env: gym.Env) -> np.ndarray:
    """A frame with every robot geom (and its material) made fully transparent."""
    model = env.unwrapped.model
    robot_geoms = np.flatnonzero(model.geom_bodyid != 0)
    saved_geom, saved_mat = model.geom_rgba.copy(), model.mat_rgba.copy()
    model.geom_rgba[robot_geoms, 3] = 0.0
    materials = model.geom_matid[robot_geoms]
    model.mat_rgba[materials[materials >= 0], 3] = 0.0
    try:
        return env.render().copy()
    finally:
        model.geom_rgba[:], model.mat_rgba[:] = saved_geom, saved_mat


def _robot_pixels(frame: np.ndarray, without_robot: np.ndarray) -> np.ndarray:
    return np.abs(frame.astype(int) - without_robot.astype(int)).max(axis=2) > 30


def test_render_rgb_array_shows_the_robot(make_env: MakeEnv) -> None:
    env = make_env(STAND, render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(3):
        env.step(ScriptedController("stand").action)
    frame = env.render()
    assert isinstance(frame, np.ndarray)
    assert frame.dtype == np.uint8 and frame.shape == (240, 320, 3)
    assert frame.std() > 5.0
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 50
    # Robot visible: hiding its geoms changes a good part of the frame, near the centre (the
    # "track" camera looks at the CoM).
    robot = _robot_pixels(frame, _render_without_robot(env))
    assert robot.mean() > 0.01
    rows, cols = np.nonzero(robot)
    assert 60 < rows.mean() < 180 and 80 < cols.mean() < 240
    # Moving the robot 50 m away hides it from a fixed view, but the tracking camera follows.
    data = env.unwrapped.data
    data.qpos[0] += 50.0
    mujoco.mj_forward(env.unwrapped.model, data)
    moved = env.render().copy()
    assert _robot_pixels(moved, _render_without_robot(env)).mean() > 0.01
    env_render_passive_checker(env.unwrapped)


# -- 9. termination and instability --------------------------------------------------------------
def _quat_about(axis: int, angle_rad: float) -> np.ndarray:
    quat = np.zeros(4)
    quat[0] = math.cos(angle_rad / 2.0)
    quat[1 + axis] = math.sin(angle_rad / 2.0)
    return quat


@pytest.mark.parametrize("pose", ["lying", "tilted"])
def test_fall_terminates(make_env: MakeEnv, pose: str) -> None:
    env = make_env(STAND)
    action = ScriptedController("stand").action
    rollout(env, fixed(action), 5)
    data = env.unwrapped.data
    if pose == "lying":  # on its back, 0.2 m up
        data.qpos[2] = 0.2
        data.qpos[3:7] = _quat_about(1, -math.pi / 2.0)
    else:  # rolled 90 degrees about x at the standing height
        data.qpos[3:7] = _quat_about(0, math.pi / 2.0)
    mujoco.mj_forward(env.unwrapped.model, data)
    obs, reward, terminated, truncated, info = env.step(action)
    assert terminated and not truncated
    assert info["fall"] is True and info["unstable"] is False
    assert info["reward_fall"] == rewards.DEFAULT_WEIGHTS["fall"]
    assert reward == pytest.approx(sum(_reward_terms(info).values()), rel=1e-12)
    assert np.isfinite(obs).all()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(action)
    env.reset(seed=0)
    *_, terminated, _, info = env.step(action)
    assert not terminated and not info["fall"]


def test_the_fall_check_finds_ground_contacts_off_the_feet() -> None:
    """The compiled contact scan against a set-based oracle, on random contact lists over the
    real model's geoms, and on the real simulator: standing (feet only) and lying on its back."""
    from bonnie_env.robot import FOOT, GROUND, BonnieModel, touches_ground_off_foot

    robot = BonnieModel()
    ground, feet = set(robot.ground_geoms.tolist()), set(robot.foot_geom.tolist())
    rng = np.random.default_rng(3)
    verdicts = []
    for _ in range(300):
        geoms = rng.integers(0, robot.model.ngeom, size=(int(rng.integers(0, 6)), 2),
                             dtype=np.int32)
        oracle = any((a in ground and b not in feet) or (b in ground and a not in feet)
                     for a, b in geoms.tolist())
        assert touches_ground_off_foot(geoms, robot._geom_role) == oracle
        verdicts.append(oracle)
    assert any(verdicts) and not all(verdicts)
    assert set(robot._geom_role.tolist()) == {0, FOOT, GROUND}
    data, model = robot.data, robot.model
    mujoco.mj_resetDataKeyframe(model, data, robot.stand_key)
    mujoco.mj_forward(model, data)
    assert data.ncon > 0 and not robot.nonfoot_floor_contact()
    data.qpos[2] = 0.05  # on its back, the trunk's box touching the floor
    data.qpos[3:7] = _quat_about(1, -math.pi / 2.0)
    mujoco.mj_forward(model, data)
    assert robot.nonfoot_floor_contact()


@pytest.mark.parametrize("corrupt", ["huge", "nan"])
def test_unstable_simulation_terminates_and_needs_reset(
        make_env: MakeEnv, corrupt: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warnings to MUJOCO_LOG.TXT in the cwd
    env = make_env(STAND)
    action = ScriptedController("stand").action
    rollout(env, fixed(action), 5)
    env.unwrapped.data.qvel[:] = 1e10 if corrupt == "huge" else np.nan
    obs, reward, terminated, _, info = env.step(action)
    assert terminated
    assert info["unstable"] is True and info["fall"] is False
    assert np.isfinite(obs).all() and obs.dtype == np.float32
    assert math.isfinite(reward)
    # Instability must never be cheaper than a fall: it costs exactly the fall penalty.
    assert reward == rewards.DEFAULT_WEIGHTS["fall"] == info["reward_fall"]
    assert info["unstable_reason"]
    with pytest.raises(RuntimeError, match="reset"):
        env.step(action)
    # Reset makes it usable again, as good as new.
    after = rollout(env, fixed(action), 10)
    fresh = rollout(make_env(STAND), fixed(action), 10)
    assert not any(after["terminated"])
    np.testing.assert_array_equal(np.array(after["qpos"]), np.array(fresh["qpos"]))


def test_step_before_reset_raises(make_env: MakeEnv) -> None:
    env = make_env(STAND).unwrapped
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(ACTION_SIZE))


# -- 10. rates -----------------------------------------------------------------------------------
@pytest.mark.parametrize(("rates", "policy_dt_s"), [
    ({}, 0.02),
    ({"policy_hz": 25, "control_hz": 250, "sim_hz": 1000}, 0.04),
    ({"policy_hz": 100, "control_hz": 500, "sim_hz": 2000}, 0.01),
])
def test_rates_pass_through_make(make_env: MakeEnv, rates: dict[str, float],
                                 policy_dt_s: float) -> None:
    env = make_env(STAND, **rates)
    env.reset(seed=0)
    *_, terminated, _, info = env.step(ScriptedController("stand").action)
    assert not terminated
    assert info["time_s"] == pytest.approx(policy_dt_s, abs=1e-12)
    assert env.unwrapped.data.time == pytest.approx(policy_dt_s, abs=1e-12)
    assert env.unwrapped.model.opt.timestep == pytest.approx(1.0 / rates.get("sim_hz", 1000))


@pytest.mark.parametrize("rates", [
    {"control_hz": 300, "sim_hz": 1000},
    {"policy_hz": 40, "control_hz": 500},
    {"policy_hz": 50, "control_hz": 1000, "sim_hz": 500},
])
def test_rates_that_do_not_divide_raise(make_env: MakeEnv, rates: dict[str, float]) -> None:
    with pytest.raises(ValueError, match="rates"):
        make_env(STAND, **rates)


@pytest.mark.parametrize("rates", [{"policy_hz": 0.0}, {"sim_hz": -1000.0}],
                         ids=["zero", "negative"])
def test_non_positive_rates_raise_value_error(make_env: MakeEnv, rates: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        make_env(STAND, **rates)


# -- 11. commands --------------------------------------------------------------------------------
DOCUMENTED_RANGES = {"vx": (-0.3, 0.8), "vy": (-0.3, 0.3), "wz": (-0.8, 0.8)}


def test_walk_commands_cover_the_documented_ranges(make_env: MakeEnv) -> None:
    env = make_env(WALK)
    commands = np.array([env.reset(seed=seed)[1]["command_target"] for seed in range(300)])
    for column, (low, high) in enumerate(DOCUMENTED_RANGES.values()):
        values = commands[:, column]
        assert values.min() >= low and values.max() <= high
        span = high - low
        assert values.min() < low + 0.1 * span and values.max() > high - 0.1 * span
    assert len({tuple(c) for c in commands}) == len(commands)


def test_command_ranges_and_reset_option_override(make_env: MakeEnv) -> None:
    env = make_env(WALK, command_ranges={"vx": (0.5, 0.6)})
    commands = np.array([env.reset(seed=seed)[1]["command_target"] for seed in range(50)])
    assert commands[:, 0].min() >= 0.5 and commands[:, 0].max() <= 0.6
    assert np.abs(commands[:, 1]).max() <= 0.3 and np.abs(commands[:, 1]).max() > 0.1
    obs, info = env.reset(seed=0, options={"command": [0.1, -0.2, 0.3]})
    np.testing.assert_array_equal(info["command"], [0.1, -0.2, 0.3])
    np.testing.assert_allclose(obs[obs_slices(env)["command"]], [0.1, -0.2, 0.3], rtol=1e-6)
    stand = make_env(STAND)
    assert all(not stand.reset(seed=seed)[1]["command"].any() for seed in range(20))


def test_commands_are_resampled_within_an_episode(make_env: MakeEnv) -> None:
    env = make_env(WALK, command_resample_s=0.2, push_interval_s=None)
    record = rollout(env, scripted("walk"), 50, seed=3)
    commands = [info["command_target"] for info in record["info"]]
    changes = [step for step in range(1, len(commands))
               if not np.array_equal(commands[step], commands[step - 1])]
    # Every 0.2 s = 10 policy steps (a step late at most, from the float clock).
    n = len(commands) - 1
    assert n >= 30
    expected = list(range(10, n + 1, 10))
    assert len(changes) == len(expected)
    assert all(0 <= c - e <= 1 for c, e in zip(changes, expected, strict=True)), changes
    for command in commands:
        for value, (low, high) in zip(command, DOCUMENTED_RANGES.values(), strict=True):
            assert low <= value <= high


# -- 12. randomization ---------------------------------------------------------------------------
def _foot_friction_and_trunk(env: gym.Env) -> tuple[np.ndarray, float, np.ndarray]:
    unwrapped = env.unwrapped
    model, robot = unwrapped.model, unwrapped.robot
    return (model.geom_friction[robot.foot_geom, 0].copy(),
            float(model.body_mass[robot.base_body]),
            model.body_inertia[robot.base_body].copy())


def test_randomization_is_seeded_and_reset_restores_nominal(make_env: MakeEnv) -> None:
    nominal_env = make_env(STAND)
    nominal_env.reset(seed=0)
    nominal_friction, nominal_mass, nominal_inertia = _foot_friction_and_trunk(nominal_env)
    nominal_model = nominal_env.unwrapped.model
    assert nominal_mass == pytest.approx(8.5)
    np.testing.assert_array_equal(nominal_friction, [1.0, 1.0])

    env = make_env(STAND, friction_range=(0.5, 1.5), mass_scale_range=(0.8, 1.2))
    model = env.unwrapped.model
    draws = []
    for seed in (0, 1, 0, 2):
        env.reset(seed=seed)
        draws.append(_foot_friction_and_trunk(env))
        friction, mass, inertia = draws[-1]
        assert friction[0] == friction[1]
        assert 0.5 <= friction[0] <= 1.5 and 0.8 * 8.5 <= mass <= 1.2 * 8.5
        np.testing.assert_allclose(inertia, nominal_inertia * mass / nominal_mass, rtol=1e-12)
        # Only the feet and the trunk change.
        others = np.setdiff1d(np.arange(model.ngeom), env.unwrapped.robot.foot_geom)
        np.testing.assert_array_equal(model.geom_friction[others],
                                      nominal_model.geom_friction[others])
        bodies = np.arange(model.nbody) != env.unwrapped.robot.base_body
        np.testing.assert_array_equal(model.body_mass[bodies], nominal_model.body_mass[bodies])
    (f0, m0, _), (f1, m1, _), (f0_again, m0_again, _), _ = draws
    assert f0[0] != f1[0] and m0 != m1
    assert f0[0] == f0_again[0] and m0 == m0_again  # also: no compounding across resets
    # Ranges of (1, 1): the next reset puts the nominal model back.
    env.unwrapped.friction_range = (1.0, 1.0)
    env.unwrapped.mass_scale_range = (1.0, 1.0)
    env.reset(seed=1)
    friction, mass, inertia = _foot_friction_and_trunk(env)
    np.testing.assert_array_equal(friction, nominal_friction)
    assert mass == nominal_mass
    np.testing.assert_array_equal(inertia, nominal_inertia)


def test_walk_randomization_changes_the_physics(make_env: MakeEnv) -> None:
    """Same noise-free actions, different seeds: BonnieWalk-v1's draws change the motion."""
    action = ScriptedController("stand").action
    runs = [rollout(make_env(WALK, observation_noise=0.0, push_interval_s=None), fixed(action),
                    10, seed=seed) for seed in (0, 1)]
    assert np.abs(runs[0]["qpos"][-1] - runs[1]["qpos"][-1]).max() > 1e-6


# -- 13. non-editable install --------------------------------------------------------------------
def test_non_editable_install_imports_from_any_directory(make_env: MakeEnv,
                                                         tmp_path: Path) -> None:
    # Build from a copy, so that setuptools' build/ and egg-info never touch the checkout.
    source = tmp_path / "source"
    shutil.copytree(REPO, source, ignore=shutil.ignore_patterns(
        ".git", "build", "dist", "runs", "*.egg-info", "__pycache__", ".venv", "*.mp4",
        ".ruff_cache", ".pytest_cache", ".hypothesis", "MUJOCO_LOG.TXT"))
    target = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
         "--target", str(target), str(source)],
        check=True, capture_output=True, text=True, timeout=300)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    script = textwrap.dedent("""
        import bonnie_env, gymnasium, wbc
        from bonnie_env.robot import model_dir
        env = gymnasium.make("BonnieStand-v1")
        obs, info = env.reset(seed=0)
        env.step(env.action_space.sample())
        print(bonnie_env.__file__)
        print(wbc.__file__)
        print(model_dir())
        print(obs.shape[0])
    """)
    # Without numba's compilation (a fresh install compiles for ~30 s of CPU): this checks
    # the packaging, and that the uncompiled kernels run.
    result = subprocess.run(
        [sys.executable, "-c", script], cwd=elsewhere, capture_output=True, text=True,
        timeout=120, env={**os.environ, "PYTHONPATH": str(target), "WBC_DISABLE_NUMBA": "1"})
    assert result.returncode == 0, result.stderr
    package, wbc_file, models, size = result.stdout.split()
    for path in (package, wbc_file, models):
        assert Path(path).resolve().is_relative_to(target.resolve()), path
    assert int(size) == sum(make_env(STAND).unwrapped.observation_structure.values())


# -- randomization acts on the physics --------------------------------------------------------


def test_mass_randomization_keeps_the_com_right(make_env: MakeEnv) -> None:
    """A heavier trunk moves the CoM that MuJoCo reports (subtree_com, com_vel) correctly."""
    env = make_env(STAND, mass_scale_range=(1.2, 1.2))
    env.reset(seed=0)
    raw = env.unwrapped
    raw.data.qpos[0] += 2.0  # away from the origin, where a stale subtree mass shows most
    mujoco.mj_forward(raw.model, raw.data)
    m, d = raw.model, raw.data
    true_com = (m.body_mass[1:, None] * d.xipos[1:]).sum(axis=0) / m.body_mass[1:].sum()
    np.testing.assert_allclose(raw.robot.com_position(), true_com, atol=1e-12)
    assert m.body_mass[raw.robot.base_body] == pytest.approx(8.5 * 1.2)


def test_friction_randomization_reaches_the_contacts(make_env: MakeEnv) -> None:
    """Foot friction below the floor's 1.0 is the contact's friction (geom priority)."""
    env = make_env(STAND, friction_range=(0.4, 0.4))
    env.reset(seed=0)
    raw = env.unwrapped
    mujoco.mj_forward(raw.model, raw.data)
    frictions = [raw.data.contact.friction[i][0] for i in range(raw.data.ncon)]
    assert frictions and np.allclose(frictions, 0.4)


def test_motor_strength_scales_the_gear(make_env: MakeEnv) -> None:
    env = make_env(STAND, motor_strength_range=(1.1, 1.1))
    env.reset(seed=0)
    raw = env.unwrapped
    np.testing.assert_allclose(raw.model.actuator_gear[:, 0], 1.1)
    env.reset(seed=1)  # no compounding across resets
    np.testing.assert_allclose(raw.model.actuator_gear[:, 0], 1.1)
    # At saturation the stronger motor delivers more than the nominal limit.
    raw.data.ctrl[:] = raw.robot.torque_limit
    mujoco.mj_forward(raw.model, raw.data)
    joint_torque = raw.data.qfrc_actuator[raw.robot.joint_qvel]
    np.testing.assert_allclose(joint_torque, 1.1 * raw.robot.torque_limit)


def test_command_given_at_reset_holds(make_env: MakeEnv) -> None:
    env = make_env(STAND, command_resample_s=0.1)
    env.reset(seed=0, options={"command": [0.2, 0.0, 0.1]})
    action = ScriptedController("walk").action
    for _ in range(15):
        *_, info = env.step(action)
    np.testing.assert_array_equal(info["command"], [0.2, 0.0, 0.1])


# -- command rate limit -------------------------------------------------------------------------
def test_drawn_commands_are_rate_limited(make_env: MakeEnv) -> None:
    env = make_env("BonnieWalk-v1", command_resample_s=1.0, push_interval_s=None)
    obs, info = env.reset(seed=3)
    raw = env.unwrapped
    limit = raw.command_rate_limit * raw.policy_dt
    np.testing.assert_array_equal(info["command"], np.zeros(3))  # from zero at reset
    previous, reached, targets = info["command"], 0, set()
    policy = ScriptedController("stand")
    for _ in range(150):
        obs, _, terminated, _, info = env.step(policy.predict(obs)[0])
        assert (np.abs(info["command"] - previous) <= limit + 1e-12).all()
        # The observation shows the next step's command, info the one this step ran with.
        assert obs[obs_slices(env)["command"]] == pytest.approx(raw.commands.current, abs=1e-6)
        reached += bool(np.array_equal(info["command"], raw.commands.target))
        targets.add(tuple(raw.commands.target))
        previous = info["command"]
        if terminated:
            break
    assert len(targets) >= 2 and reached > 0


def test_rate_limit_off_switches_in_one_step(make_env: MakeEnv) -> None:
    env = make_env("BonnieWalk-v1", command_rate_limit=None)
    _, info = env.reset(seed=3)
    np.testing.assert_array_equal(info["command"], env.unwrapped.commands.target)
    assert np.abs(info["command"]).max() > 0.0
    with pytest.raises(ValueError, match="command_rate_limit"):
        make_env("BonnieWalk-v1", command_rate_limit=(1.0, 0.0, 1.0))


def test_set_command_holds_and_ramps(make_env: MakeEnv) -> None:
    env = make_env(STAND)
    obs, _ = env.reset(seed=0)
    raw = env.unwrapped
    raw.set_command([0.3, 0.0, 0.0])
    policy = ScriptedController("stand")
    commands = []
    for _ in range(30):
        obs, _, _, _, info = env.step(policy.predict(obs)[0])
        commands.append(info["command"][0])
    step = raw.command_rate_limit[0] * raw.policy_dt
    # info["command"] is the one each step ran with: 0 first, then one ramp step more each.
    np.testing.assert_allclose(commands[:10], step * np.arange(10), atol=1e-12)
    assert commands[-1] == 0.3
    raw.set_command([0.0, 0.0, 0.5], ramp=False)
    _, _, _, _, info = env.step(policy.predict(obs)[0])
    np.testing.assert_array_equal(info["command"], [0.0, 0.0, 0.5])
    with pytest.raises(ValueError, match="command"):
        raw.set_command([np.nan, 0.0, 0.0])
