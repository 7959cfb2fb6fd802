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
    env = make_env("BonnieWalk-v0", push_interval_s=(0.5, 1.0), push_impulse_ns=2.0)
    raw = env.unwrapped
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


def test_compiled_tick_refuses_a_non_finite_state(make_env: MakeEnv) -> None:
    env = make_env("BonnieStand-v0")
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
    env = make_env("BonnieStand-v0")
    env.reset(seed=0)
    controller = env.unwrapped.controller
    gains = controller._gains_array.copy()
    gains[2] = np.nan  # cop_kp
    command = env.unwrapped._command_from_action(env.unwrapped._neutral_action())
    controller.robot.full_foot_jacobian(0)
    controller.robot.full_foot_jacobian(1)
    u, b_d, residual, desired = controller._outputs
    torque = np.full(10, 5.0)
    code = control_tick(controller._pack(command), gains, controller.memory.copy(),
                        controller._wbc_arrays, np.zeros((2, 3)), controller._foot_geometry,
                        *controller._views, 0.002, u, b_d, residual, desired, torque)
    assert code == NON_FINITE_TORQUE
    assert (torque == 0.0).all()
