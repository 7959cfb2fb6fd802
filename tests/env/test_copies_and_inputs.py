"""Copies of the env are independent and working; every bad input raises before any change."""

from __future__ import annotations

import copy
import pickle
from collections.abc import Callable

import cloudpickle
import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import SubprocVecEnv

from bonnie_env import validation

COPIES: dict[str, Callable[[gym.Env], gym.Env]] = {
    "copy": lambda env: copy.copy(env.unwrapped),
    "deepcopy": copy.deepcopy,
    "pickle": lambda env: pickle.loads(pickle.dumps(env)),
    "cloudpickle": lambda env: cloudpickle.loads(cloudpickle.dumps(env)),
}


@pytest.mark.parametrize("how", sorted(COPIES))
def test_a_copy_continues_exactly_and_leaves_the_original_alone(
        how: str, make_env: Callable[..., gym.Env]) -> None:
    # Pushes every 0.1-0.2 s, noise and randomization: all of the state a copy must carry.
    env = make_env("BonnieWalk-v1", push_interval_s=(0.1, 0.2))
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.3, 0.3, size=(20, 11)).astype(np.float32)
    for action in actions[:10]:
        env.step(action)
    duplicate = COPIES[how](env)
    assert duplicate.unwrapped.data is not env.unwrapped.data
    qpos = env.unwrapped.data.qpos.copy()
    copied = [duplicate.step(action) for action in actions[10:]]
    assert np.array_equal(env.unwrapped.data.qpos, qpos), "stepping the copy moved the original"
    original = [env.step(action) for action in actions[10:]]
    for (obs_a, reward_a, *_), (obs_b, reward_b, *_) in zip(original, copied, strict=True):
        assert np.array_equal(obs_a, obs_b)
        assert reward_a == reward_b
    duplicate.close()


def test_a_copy_of_a_fresh_env_must_be_reset_too(make_env: Callable[..., gym.Env]) -> None:
    duplicate = copy.deepcopy(make_env("BonnieStand-v1").unwrapped)
    with pytest.raises(RuntimeError, match="reset"):
        duplicate.step(np.zeros(11))
    duplicate.reset(seed=0)
    assert np.isfinite(duplicate.step(np.zeros(11))[0]).all()


def test_subproc_worker_with_a_captured_built_env(make_env: Callable[..., gym.Env]) -> None:
    # The env is cloudpickled into the worker process: it used to die there of signal 11.
    built = make_env("BonnieStand-v1")
    venv = SubprocVecEnv([lambda: built], start_method="spawn")
    try:
        venv.seed(0)
        observation = venv.reset()
        observation, reward, _, _ = venv.step(np.zeros((1, 11), np.float32))
        assert observation.shape == (1, 54) and np.isfinite(observation).all()
        assert np.isfinite(reward).all()
    finally:
        venv.close()


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"observation_noise": float("inf")}, "observation_noise"),
    ({"observation_noise": -1.0}, "observation_noise"),
    ({"friction_range": (float("nan"), 1.0)}, "friction_range"),
    ({"friction_range": (-0.5, 1.0)}, "friction_range"),
    ({"friction_range": (1.2, 0.7)}, "friction_range"),
    ({"mass_scale_range": (1.0, float("nan"))}, "mass_scale_range"),
    ({"motor_strength_range": (0.0, 1.0)}, "motor_strength_range"),
    ({"push_impulse_ns": 1e39}, "push_impulse_ns"),
    ({"push_interval_s": (0.0, 1.0)}, "push_interval_s"),
    ({"command_ranges": {"vx": (0.0, 1e39)}}, "command_ranges"),
    ({"command_ranges": {"speed": (0.0, 1.0)}}, "command_ranges"),
    ({"sim_hz": 10**400}, "sim_hz"),
    ({"policy_hz": "50"}, "policy_hz"),
    ({"action_latency_steps": 1.5}, "action_latency_steps"),
    ({"reward_weights": {"alive": float("nan")}}, "reward_weights"),
    ({"command_rate_limit": (1.0, 1.0, float("inf"))}, "command_rate_limit"),
])
def test_bad_arguments_name_the_field(kwargs: dict, field: str,
                                      make_env: Callable[..., gym.Env]) -> None:
    with pytest.raises(ValueError, match=field):
        make_env("BonnieWalk-v1", **kwargs)


@pytest.mark.parametrize("command", [
    [1e39, 0.0, 0.0], [0.0, 0.0, 1e300], [0.0, 0.0, 10**400], [3.0, 0.0, 0.0],
    [float("nan"), 0, 0], ["0.5", 0, 0], [0.5j, 0, 0], [0.1, 0.2],
])
def test_bad_commands_raise_before_anything_changes(
        command: list, make_env: Callable[..., gym.Env]) -> None:
    env = make_env("BonnieWalk-v1")
    raw = env.unwrapped
    env.reset(seed=0)
    env.step(np.zeros(11))
    time_s, qpos = raw._time_s, raw.data.qpos.copy()
    rng_state = copy.deepcopy(raw.np_random.bit_generator.state)
    with pytest.raises(ValueError, match="command"):
        env.reset(seed=5, options={"command": command})
    with pytest.raises(ValueError, match="command"):
        raw.set_command(command)
    assert raw._time_s == time_s and np.array_equal(raw.data.qpos, qpos)
    assert raw.np_random.bit_generator.state == rng_state
    observation, reward, *_ = env.step(np.zeros(11))  # the episode goes on as before
    assert np.isfinite(observation).all() and np.isfinite(reward)


def test_commands_at_the_limits_give_finite_steps(make_env: Callable[..., gym.Env]) -> None:
    env = make_env("BonnieWalk-v1")
    limits = [high for _, high in validation.COMMAND_LIMITS.values()]
    observation, _ = env.reset(seed=0, options={"command": limits})
    observation, reward, *_ = env.step(np.zeros(11))
    assert np.isfinite(observation).all() and np.isfinite(reward)


@pytest.mark.parametrize("action", [
    np.full(11, 0.5j), ["0.5"] * 11, [10**400] + [0] * 10, [True] * 11, np.zeros(10),
    [None] * 11, "0" * 11,
])
def test_bad_actions_raise(action: object, make_env: Callable[..., gym.Env]) -> None:
    env = make_env("BonnieStand-v1")
    env.reset(seed=0)
    qpos = env.unwrapped.data.qpos.copy()
    with pytest.raises(ValueError, match="action"):
        env.step(action)
    assert np.array_equal(env.unwrapped.data.qpos, qpos)


def test_python_int_actions_are_numbers(make_env: Callable[..., gym.Env]) -> None:
    env = make_env("BonnieStand-v1")
    env.reset(seed=0)
    observation, *_ = env.step([0] * 11)
    assert np.isfinite(observation).all()


def test_a_mujoco_error_is_a_python_exception(make_env: Callable[..., gym.Env]) -> None:
    # An unknown constraint solver is an mju_error in mj_step; from the compiled loop it ended
    # the process. The env now steps such a model from Python, where the bindings raise.
    import mujoco

    env = make_env("BonnieStand-v1")
    env.reset(seed=0)
    env.unwrapped.model.opt.solver = 9
    with pytest.raises(mujoco.FatalError, match="solver"):
        env.step(np.zeros(11))


def test_gains_and_config_are_checked(make_env: Callable[..., gym.Env]) -> None:
    from wbc.locomotion import LocomotionGains

    with pytest.raises(ValueError, match=r"gains\.cop_kp"):
        make_env("BonnieStand-v1", gains=LocomotionGains(cop_kp=10**400))
    with pytest.raises(ValueError, match="gains"):
        make_env("BonnieStand-v1", gains={"cop_kp": 1.0})
    with pytest.raises(ValueError, match="wbc_config"):
        make_env("BonnieStand-v1", wbc_config={"mass_kg": 13.9})
    with pytest.raises(ValueError, match=r"action_layer: expected one of \['v1', 'v2', "
                       r"'v3', 'v4', 'v5'\]"):
        make_env("BonnieStand-v2", action_layer="v9")


def test_the_action_layer_sets_the_controller_and_its_arguments_override_it(
        make_env: Callable[..., gym.Env]) -> None:
    """``action_layer="v3"``: the layer's action space maps the actions (its vertical
    feed-forward reaches -5 m/s^2); ``gains`` and ``wbc_config`` given beside it win; the v1
    ids run the v1 layer; a copy shares the layer."""
    import dataclasses

    from wbc.locomotion import ACTION_LAYERS, LocomotionGains
    from wbc.locomotion.ground import FLAT_GROUND_GAINS

    v3 = make_env("BonnieStand-v3").unwrapped
    assert v3.action_layer is ACTION_LAYERS["v3"]
    v2 = make_env("BonnieStand-v2").unwrapped
    assert v2.action_layer is ACTION_LAYERS["v2"]
    low = np.full(11, -1.0, dtype=np.float32)
    assert v3.action_layer.actions.command(low, np.zeros(3)).a_com_feedforward_mps2[2] == -5.0
    assert v2.action_layer.actions.command(low, np.zeros(3)).a_com_feedforward_mps2[2] == -3.0
    v1 = make_env("BonnieStand-v1").unwrapped
    assert v1.action_layer is ACTION_LAYERS["v1"]
    assert v1.controller.gains == FLAT_GROUND_GAINS  # what tests/env/golden.py's v1 passes
    config = dataclasses.replace(v2.controller.config, k_wd=np.diag([10.0, 10.0, 50.0]))
    mine = make_env("BonnieStand-v3", gains=LocomotionGains(com_height_m=0.48),
                    wbc_config=config).unwrapped
    assert mine.controller.gains.com_height_m == 0.48
    assert mine._height_target_m(0.0) == 0.48  # the reward's height target follows the gains
    assert mine.controller.config.k_wd[2, 2] == 50.0
    twin = copy.deepcopy(mine)
    assert twin.action_layer is ACTION_LAYERS["v3"]  # rebuilt from the name, not copied
    assert twin.controller.config.k_wd[2, 2] == 50.0


@pytest.mark.parametrize("impulse", [[1e39, 0, 0], [float("nan"), 0, 0], [0, 0], ["1", 0, 0]])
def test_bad_impulses_raise(impulse: list, make_env: Callable[..., gym.Env]) -> None:
    env = make_env("BonnieStand-v1")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="impulse_world_ns"):
        env.unwrapped.apply_impulse(impulse)
    assert not env.unwrapped.pushes.state.active[0]
    assert not env.unwrapped.pushes.state.steps_left[0]


def test_a_copy_of_a_daqp_env_rebuilds_its_halves_and_steps_like_the_original() -> None:
    """Another backend's env (DAQP between the compiled halves) copied mid-episode: the copy
    decides for itself whether it can run the halves, and steps the original's trajectory to
    round-off (DAQP's warm start, its library's working set, is not copied: the copy's first
    solve starts cold, the same optimum to ~1e-16; measured 1.3e-14 m after 10 steps, the same
    with compiled_loop=False)."""
    import dataclasses

    from bonnie_env.env import BonnieEnv
    from bonnie_env.scripted import ScriptedController

    probe = BonnieEnv()
    # DAQP's settings select its Python interface between the halves (without them, where its
    # C binding loads, DAQP runs inside the compiled loop like native).
    config = dataclasses.replace(probe.controller.config, solver="daqp",
                                 solver_options={"iter_limit": 10000})
    env = BonnieEnv(wbc_config=config, terrain="flat")
    env.reset(seed=2)
    action = ScriptedController("walk").action
    for _ in range(5):
        env.step(action)
    twin = copy.deepcopy(env)
    assert twin._compiled_halves == env._compiled_halves
    for _ in range(10):
        env.step(action)
        twin.step(action)
        np.testing.assert_allclose(twin.data.qpos, env.data.qpos, rtol=0.0, atol=1e-10)
