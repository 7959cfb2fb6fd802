"""The action layer (``wbc.locomotion``) in the simulator, against independent references.

- MuJoCo's own kinematics: the soles' positions, world Jacobians and velocities the action layer
  computes from the encoders (``wbc.kinematics``) are ``site_xpos``, ``mj_jacSite`` and
  ``mj_objectVelocity``'s.
- Another QP solver: the same action layer with DAQP between its compiled halves
  (``prepare``/``finish``) sends the ``native`` tick's torques, and steps the same trajectory.
- The uncompiled source: ``WBC_DISABLE_NUMBA=1`` replays recorded ticks to the same torques.
- The safety net: a non-finite state or torque never reaches the motors.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import wbc
from bonnie_env import mujoco_c
from bonnie_env.scripted import ScriptedController
from wbc.locomotion import LocomotionController, LocomotionGains, command_from_action
from wbc.locomotion.action import standing_action
from wbc.locomotion.records import new_memory, new_outputs
from wbc.locomotion.swing import foot_velocity
from wbc.locomotion.tick import NON_FINITE_TORQUE, control_tick, legs_in_world, omega_world
from wbc.solvers import daqp_c

MakeEnv = Callable[..., gym.Env]


def _walk(env: gym.Env, seed: int, steps: int, behaviour: str = "walk"):
    """Yield after each step of a scripted walk."""
    obs, _ = env.reset(seed=seed)
    policy = ScriptedController(behaviour)  # type: ignore[arg-type]
    for _ in range(steps):
        obs, _, terminated, _, info = env.step(policy.predict(obs)[0])
        assert not terminated
        yield info


def test_leg_kinematics_match_mujoco(make_env: MakeEnv) -> None:
    """Sole points, world Jacobians (leg columns) and sole velocities from the encoders against
    MuJoCo's site_xpos, mj_jacSite and mj_objectVelocity, along a pushed walk."""
    env = make_env("BonnieWalk-v1", push_interval_s=(0.5, 1.0), push_impulse_ns=2.0)
    raw = env.unwrapped
    record = raw.controller.robot_record
    feet, jac = np.zeros((2, 3)), np.zeros((2, 6, 5))
    jacp, jacr = np.zeros((3, raw.model.nv)), np.zeros((3, raw.model.nv))
    omega, v_foot, velocity = np.zeros(3), np.zeros(3), np.zeros(6)
    worst = np.zeros(3)
    for _ in _walk(env, 2, 60):
        legs_in_world(record, raw.state, feet, jac)
        omega_world(raw.state, omega)
        for side in (0, 1):
            site = raw.robot.foot_site[side]
            mujoco.mj_jacSite(raw.model, raw.data, jacp, jacr, site)
            start = raw.robot.leg_dof_start[side]
            expected = np.vstack([jacp, jacr])[:, start:start + 5]
            foot_velocity(side, raw.state, omega, feet[side], jac[side], v_foot)
            mujoco.mj_objectVelocity(raw.model, raw.data, mujoco.mjtObj.mjOBJ_SITE, site,
                                     velocity, 0)
            worst = np.maximum(worst, [np.abs(feet[side] - raw.data.site_xpos[site]).max(),
                                       np.abs(jac[side] - expected).max(),
                                       np.abs(v_foot - velocity[3:]).max()])
    assert (worst < [1e-12, 1e-12, 1e-11]).all(), worst  # m, m/rad, m/s


#: The two routes of ``solver="daqp"``: DAQP's C solver inside the compiled tick (no options,
#: where its binding loads), and its Python interface between the tick's compiled halves
#: (any ``solver_options``; the default iteration limit changes no answer).
DAQP_ROUTES = [pytest.param({}, id="C-in-the-compiled-tick"),
               pytest.param({"iter_limit": 10000}, id="Python-between-the-halves")]


@pytest.mark.parametrize("options", DAQP_ROUTES)
def test_daqp_sends_the_native_torques(make_env: MakeEnv, options: dict) -> None:
    """At every tick of a pushed walk and of stepping in place (all three stance patterns), the
    action layer with DAQP (in the compiled tick, or prepare, DAQP, finish) gives the native
    tick's torques and wrenches from the same state and memory."""
    env = make_env("BonnieWalk-v1", push_interval_s=(0.5, 1.0), push_impulse_ns=2.0,
                   compiled_loop=False)  # the Python loop calls controller.step at each tick
    raw = env.unwrapped
    native = raw.controller
    daqp = LocomotionController(
        native.robot, dataclasses.replace(native.config, solver="daqp", solver_options=options),
        native.gains)
    assert native.native and native.compiled and not daqp.native
    assert daqp.compiled == (daqp_c.AVAILABLE and not options)
    worst = {"torque": 0.0, "u": 0.0}
    patterns: set[tuple[bool, bool]] = set()
    step = native.step

    def both(state, command, dt_s):
        for field, value in zip(daqp.memory, native.memory, strict=True):
            field[...] = value  # the same memory going in
        expected = daqp.step(state, command, dt_s).copy()
        torque = step(state, command, dt_s)
        worst["torque"] = max(worst["torque"], float(np.abs(torque - expected).max()))
        worst["u"] = max(worst["u"], float(np.abs(native.outputs.u - daqp.outputs.u).max()))
        assert native.contact == daqp.contact
        patterns.add(native.contact)
        return torque

    native.step = both
    for behaviour in ("walk", "step"):
        infos = list(_walk(env, 4, 100, behaviour))
        assert infos[-1]["wbc_fallbacks"] == 0
    assert {(True, True), (True, False), (False, True)} <= patterns
    assert worst["torque"] < 1e-8 and worst["u"] < 1e-8, worst  # N m, N


@pytest.mark.parametrize("options", DAQP_ROUTES)
def test_daqp_env_steps_the_native_trajectory(make_env: MakeEnv, options: dict) -> None:
    """``gym.make(..., wbc_config=replace(cfg, solver="daqp"))`` walks the native trajectory to
    round-off: the action layer is the same code, only the QP solver differs. Without options
    it runs the compiled loop (DAQP's C solver in the tick), with them the compiled halves."""
    native = make_env("BonnieWalk-v1")
    config = dataclasses.replace(native.unwrapped.controller.config, solver="daqp",
                                 solver_options=options)
    daqp = make_env("BonnieWalk-v1", wbc_config=config)
    compiled = daqp_c.AVAILABLE and mujoco_c.AVAILABLE and not options
    assert (daqp.unwrapped._compiled_loop is not None) == compiled
    assert daqp.unwrapped._compiled_halves == (not compiled and mujoco_c.AVAILABLE)
    obs_n, _ = native.reset(seed=5)
    obs_d, _ = daqp.reset(seed=5)
    policy = ScriptedController("walk")
    steps = 0
    while steps < 100:
        steps += 1
        obs_n, r_n, term_n, *_ = native.step(policy.predict(obs_n)[0])
        obs_d, r_d, term_d, *_ = daqp.step(policy.predict(obs_d)[0])
        np.testing.assert_allclose(daqp.unwrapped.data.qpos, native.unwrapped.data.qpos,
                                   atol=1e-7)
        assert r_d == pytest.approx(r_n, abs=1e-6) and term_d == term_n
        if term_n:
            break
    assert steps >= 50


def test_compiled_loop_steps_exactly_like_the_python_loop(make_env: MakeEnv) -> None:
    """Whole policy steps in one compiled call (MuJoCo called from numba) give the Python
    loop's trajectory bit for bit: same kernels, same physics calls, same push draws."""
    frequent_pushes = {"push_interval_s": (0.3, 0.6), "push_impulse_ns": 2.0}
    fast = make_env("BonnieWalk-v1", **frequent_pushes)
    slow = make_env("BonnieWalk-v1", compiled_loop=False, **frequent_pushes)
    assert fast.unwrapped._compiled_loop is not None and slow.unwrapped._compiled_loop is None
    obs_fast, _ = fast.reset(seed=9)
    obs_slow, _ = slow.reset(seed=9)
    policy = ScriptedController("walk")
    pushed = 0
    for _ in range(150):
        action = policy.predict(obs_fast)[0]
        obs_fast, r_fast, term_fast, _, info_fast = fast.step(action)
        obs_slow, r_slow, term_slow, _, info_slow = slow.step(action)
        pushed += bool(fast.unwrapped.pushes.state.active[0])
        np.testing.assert_array_equal(fast.unwrapped.data.qpos, slow.unwrapped.data.qpos)
        np.testing.assert_array_equal(obs_fast, obs_slow)
        assert r_fast == r_slow and term_fast == term_slow
        assert info_fast["energy_j"] == info_slow["energy_j"]
        assert info_fast["wbc_fallbacks"] == info_slow["wbc_fallbacks"]
        if term_fast:
            break
    assert pushed > 0


@pytest.mark.parametrize("env_id", ["BonnieWalk-v1", "BonnieWalk-v2"])
def test_a_backend_between_the_compiled_halves_steps_like_the_python_loop(
        make_env: MakeEnv, env_id: str) -> None:
    """DAQP's ticks between the compiled sensing and physics calls (``loop.sense_tick``,
    ``loop.physics_steps``) give the all-Python loop's trajectory bit for bit, on true state
    (v1) and through the sensors and the estimator (v2), with pushes under way."""
    kwargs = {"push_interval_s": (0.3, 0.6), "push_impulse_ns": 2.0, "terrain": "flat"}
    # DAQP through its Python interface (options given), as any backend but the compiled two.
    config = dataclasses.replace(make_env(env_id).unwrapped.controller.config, solver="daqp",
                                 solver_options={"iter_limit": 10000})
    halves = make_env(env_id, wbc_config=config, **kwargs)
    python = make_env(env_id, wbc_config=config, compiled_loop=False, **kwargs)
    assert halves.unwrapped._compiled_halves and not python.unwrapped._compiled_halves
    obs_h, _ = halves.reset(seed=4)
    obs_p, _ = python.reset(seed=4)
    policy = ScriptedController("walk")
    pushed = 0
    for _ in range(120):
        action = policy.predict(obs_h)[0]
        obs_h, r_h, term_h, _, info_h = halves.step(action)
        obs_p, r_p, term_p, _, info_p = python.step(action)
        pushed += bool(halves.unwrapped.pushes.state.active[0])
        np.testing.assert_array_equal(halves.unwrapped.data.qpos, python.unwrapped.data.qpos)
        np.testing.assert_array_equal(obs_h, obs_p)
        assert r_h == r_p and term_h == term_p
        assert info_h["energy_j"] == info_p["energy_j"]
        if term_h:
            break
    assert pushed > 0


def test_the_uncompiled_source_replays_recorded_ticks() -> None:
    """``WBC_DISABLE_NUMBA=1`` (the kernels' py_func, numba never imported) sends the golden
    recording's torques: the readable source is the one that runs."""
    script = (
        "import sys, numpy as np; sys.path.insert(0, 'tests/env');"
        "import golden, test_golden;"
        "rec = dict(np.load(golden.GOLDEN)); name = 'policy_walk';"
        "kwargs, _, seed, _ = golden.SCENARIOS[name];"
        "env = golden.make_env(kwargs); env.reset(seed=seed);"
        "assert 'numba' not in sys.modules;"
        "tick = lambda i: env.controller.step(env.state, test_golden._load_tick(env, rec, name, i),"
        " env.control_dt);"
        "worst = max(float(np.abs(tick(i) - rec[name + '/tick_torque'][i]).max())"
        " for i in range(0, 600, 7));"
        "print(worst)"
    )
    root = Path(__file__).resolve().parents[2]
    run = subprocess.run([sys.executable, "-c", script], cwd=root, capture_output=True,
                         text=True, timeout=300,
                         env={**os.environ, "WBC_DISABLE_NUMBA": "1", "PYTHONPATH": str(root)})
    assert run.returncode == 0, run.stderr[-2000:]
    assert float(run.stdout.split()[-1]) <= 1e-9


def test_a_non_finite_state_is_refused_with_zero_torques(make_env: MakeEnv) -> None:
    env = make_env("BonnieStand-v1")
    env.reset(seed=0)
    raw = env.unwrapped
    raw.controller.torque[:] = 3.0
    raw.data.qvel[7] = np.nan
    mujoco.mj_forward(raw.model, raw.data)
    command = command_from_action(standing_action(), np.zeros(3))
    phase = raw.controller.phase
    with pytest.raises(wbc.InvalidInput, match="not finite"):
        raw.controller.step(raw.state, command, raw.control_dt)
    assert (raw.controller.torque == 0.0).all()
    assert raw.controller.phase == phase  # nothing advanced on a refused tick


def test_a_non_finite_torque_is_never_sent(make_env: MakeEnv) -> None:
    """A NaN gain makes a torque NaN: the tick zeroes them all and says so (clipping must not
    turn the NaN into a torque limit)."""
    env = make_env("BonnieStand-v1")
    env.reset(seed=0)
    controller = env.unwrapped.controller
    gains = LocomotionGains()._replace(cop_kp=np.nan)
    torque = np.full(10, 5.0)
    command = command_from_action(standing_action(), np.zeros(3))
    code = control_tick(controller.robot_record, gains, controller.wbc_constants, command,
                        new_memory(), env.unwrapped.state, 0.002, new_outputs(), torque)
    assert code == NON_FINITE_TORQUE
    assert (torque == 0.0).all()


def test_gains_are_checked_by_name() -> None:
    from bonnie_env.robot import BonnieModel

    robot = BonnieModel().description()
    with pytest.raises(wbc.InvalidInput, match="swing_kp_n_per_m"):
        LocomotionController(robot, gains=LocomotionGains(swing_kp_n_per_m=-1.0))
    with pytest.raises(wbc.InvalidInput, match="cop_edge_fraction"):
        LocomotionController(robot, gains=LocomotionGains(cop_edge_fraction=1.5))
