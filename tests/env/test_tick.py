"""The compiled control tick (``bonnie_env.tick``) against the Python action layer.

The Python tick with DAQP is an independent implementation (another QP solver, the validated
``wbc`` API, Python floats): the compiled tick must give the same torques at every tick of a
real simulated walk, with pushes, swing phases and touch-downs.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import gymnasium as gym
import numpy as np
import pytest

import wbc
from bonnie_env.low_level import LowLevelController
from bonnie_env.scripted import ScriptedController
from bonnie_env.tick import NON_FINITE_TORQUE, control_tick

MakeEnv = Callable[..., gym.Env]


@pytest.mark.parametrize("behaviour", ["walk", "step"])
def test_compiled_tick_matches_the_python_tick(make_env: MakeEnv, behaviour: str) -> None:
    env = make_env("BonnieWalk-v1", push_interval_s=(0.5, 1.0), push_impulse_ns=2.0)
    raw = env.unwrapped
    raw._compiled_loop = None  # the Python loop, which calls controller.step at each tick
    obs, _ = env.reset(seed=4)
    compiled = raw.controller
    assert compiled.compiled and compiled.config.solver == "native"
    python = LowLevelController(raw.robot, dataclasses.replace(compiled.config, solver="daqp"),
                                compiled.gains)
    assert not python.compiled
    python.reset()
    step = compiled.step
    worst = {"torque": 0.0, "u": 0.0, "memory": 0.0}
    stance_patterns: set[tuple[bool, bool]] = set()

    def both(command, dt_s):
        expected = python.step(command, dt_s).copy()
        torque = step(command, dt_s)
        worst["torque"] = max(worst["torque"], float(np.abs(torque - expected).max()))
        worst["u"] = max(worst["u"], float(np.abs(compiled.last_result.u
                                                  - python.last_result.u).max()))
        worst["memory"] = max(worst["memory"], float(np.abs(
            compiled.memory[:10] - python.memory[:10]).max()))
        assert compiled.contact == python.contact
        stance_patterns.add(compiled.contact)
        return torque

    compiled.step = both
    policy = ScriptedController(behaviour)
    for _ in range(150):  # 3 s, 1500 ticks
        obs, _, terminated, _, info = env.step(policy.predict(obs)[0])
        if terminated:
            break
    assert info["wbc_fallbacks"] == 0
    assert {(True, True), (True, False), (False, True)} <= stance_patterns
    assert worst["torque"] < 1e-8, worst  # N m
    assert worst["u"] < 1e-8, worst  # N, N m
    assert worst["memory"] < 1e-12, worst  # heading, phase, lift-off points


def test_compiled_loop_steps_exactly_like_the_python_loop(make_env: MakeEnv) -> None:
    """Whole policy steps in one compiled call (MuJoCo called from numba) give the Python
    loop's trajectory bit for bit: same kernel, same physics calls, same push draws. (The
    Python loop also builds the observation and rewards in Python: equal to round-off.)"""
    frequent_pushes = {"push_interval_s": (0.3, 0.6), "push_impulse_ns": 2.0}
    fast, slow = (make_env("BonnieWalk-v1", **frequent_pushes) for _ in range(2))
    assert fast.unwrapped._compiled_loop is not None
    slow.unwrapped._compiled_loop = None
    obs_fast, _ = fast.reset(seed=9)
    obs_slow, _ = slow.reset(seed=9)
    policy = ScriptedController("walk")
    pushed = 0
    for _ in range(150):
        action = policy.predict(obs_fast)[0]
        obs_fast, r_fast, term_fast, _, info_fast = fast.step(action)
        obs_slow, r_slow, term_slow, _, info_slow = slow.step(action)
        pushed += bool(fast.unwrapped._push_active)
        np.testing.assert_array_equal(fast.unwrapped.data.qpos, slow.unwrapped.data.qpos)
        np.testing.assert_array_equal(obs_fast, obs_slow)
        # The reward is summed from the compiled terms on one side, Python's on the other.
        assert r_fast == pytest.approx(r_slow, rel=1e-12) and term_fast == term_slow
        assert info_fast["energy_j"] == info_slow["energy_j"]
        assert info_fast["wbc_fallbacks"] == info_slow["wbc_fallbacks"]
        if term_fast:
            break
    assert pushed > 0


def test_kernel_jacobians_match_mj_jac_site(make_env: MakeEnv) -> None:
    """The soles' Jacobians the kernel computes from xanchor and xaxis are mj_jacSite's."""
    env = make_env("BonnieWalk-v1")
    obs, _ = env.reset(seed=2)
    raw = env.unwrapped
    policy = ScriptedController("walk")
    checked = 0
    for _ in range(40):
        obs, _, terminated, _, _ = env.step(policy.predict(obs)[0])
        assert not terminated
        import mujoco

        mujoco.mj_forward(raw.model, raw.data)
        raw.controller.step(raw._command_from_action(raw._neutral_action()), raw.control_dt)
        for side in (0, 1):
            expected = raw.robot.full_foot_jacobian(side)
            np.testing.assert_allclose(raw.controller._jacobians[side], expected, atol=1e-12)
            checked += 1
    assert checked == 80


def test_compiled_tick_refuses_a_non_finite_state(make_env: MakeEnv) -> None:
    env = make_env("BonnieStand-v1")
    env.reset(seed=0)
    raw = env.unwrapped
    raw.data.qvel[7] = np.nan
    import mujoco

    mujoco.mj_forward(raw.model, raw.data)
    command = raw._command_from_action(raw._neutral_action())
    with pytest.raises(wbc.InvalidInput, match="not finite"):
        raw.controller.step(command, raw.control_dt)
    assert (raw.controller.torque == 0.0).all()


def test_compiled_tick_never_returns_a_non_finite_torque(make_env: MakeEnv) -> None:
    """A NaN gain makes a torque NaN: the kernel zeroes them all and says so (clipping must
    not turn the NaN into a torque limit)."""
    env = make_env("BonnieStand-v1")
    env.reset(seed=0)
    controller = env.unwrapped.controller
    gains = controller._gains_array.copy()
    gains[2] = np.nan  # cop_kp
    command = env.unwrapped._command_from_action(env.unwrapped._neutral_action())
    torque = np.full(10, 5.0)
    controller._pack(command)
    head = list(controller._head)
    head[1], head[2] = gains, controller.memory.copy()
    code = control_tick(*head, *controller._tail, 0.002, *controller._outputs, torque)
    assert code == NON_FINITE_TORQUE
    assert (torque == 0.0).all()


def test_compiled_observation_and_rewards_match_the_python_ones(make_env: MakeEnv) -> None:
    """bonnie_env.observe against BonnieEnv._observation and _reward_terms, on a pushed walk."""
    env = make_env("BonnieWalk-v1", push_interval_s=(0.5, 1.0), push_impulse_ns=2.0,
                   observation_noise=0.0)
    raw = env.unwrapped
    obs, _ = env.reset(seed=6)
    policy = ScriptedController("walk")
    slips = 0
    for _ in range(120):
        action = np.clip(policy.predict(obs)[0], -1.0, 1.0).astype(float)
        obs, _, terminated, _, info = env.step(action)
        if terminated:
            break
        previous = raw._last_action + 0.1  # any previous action: the rate term must follow it
        power, residual = 37.0, 0.25
        step_command = raw._command + np.array([0.05, -0.02, 0.1])
        expected_terms = raw._reward_terms(action, previous, power, residual, False,
                                           step_command)
        expected_obs = raw._observation()
        compiled_obs, compiled_terms = raw._observe_compiled(action, previous, power, residual,
                                                             False, step_command)
        np.testing.assert_allclose(compiled_obs, expected_obs, rtol=1e-6, atol=1e-6)  # float32
        assert compiled_terms.keys() == expected_terms.keys()
        for name, value in expected_terms.items():
            assert compiled_terms[name] == pytest.approx(value, rel=1e-10, abs=1e-12), name
        slips += expected_terms["foot_slip"] != 0.0
        np.testing.assert_allclose(raw._velocity_heading, info["velocity_heading"], atol=1e-12)
    assert slips > 10
