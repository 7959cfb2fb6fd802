"""Benchmark the environment and the scripted controller.

Prints, from one run:

- env steps per second, and the ratio of the time of ``env.step`` to the time of the bare
  ``mujoco.mj_step`` calls it contains (same model, same number of substeps, same state);
- the largest horizontal push (N s, over 0.05 s, after 1 s of standing) the scripted stand
  survives for 3 s, per direction (bisection to 0.25 N s);
- the scripted walker's forward speed and how long it stays up, per commanded speed.

The ratio is printed for the compiled loop with the ``native`` solver (the default), the same
loop with DAQP's C solver (``solver="daqp"``, :mod:`wbc.solvers.daqp_c`), and DAQP through its
Python interface between the compiled halves of each tick (``solver_options`` given: what any
other WBC backend runs). Run: ``python benchmarks/env_step.py [--steps 300] [--ratios-only]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import mujoco
import numpy as np

import bonnie_env  # noqa: F401  (registers the environments)
from bonnie_env.scripted import ScriptedController
from bonnie_env.versions import make_quietly

#: The WBC backends timed: name, solver, solver_options. DAQP's default iteration limit as an
#: option changes nothing in its answers but selects its Python interface (daqp_c's docstring).
BACKENDS = (("compiled loop, native", "native", {}), ("compiled loop, daqp (C)", "daqp", {}),
            ("daqp (Python), halves", "daqp", {"iter_limit": 10000}))


def step_ratio(env_id: str, behaviour: str, steps: int, solver: str = "native",
               options: dict | None = None) -> tuple[float, float]:
    """Median time of ``env.step`` (the policy's own time excluded) and of the bare
    ``mj_step`` calls it contains, timed in alternating blocks of 20 policy steps from the
    same states, so that the machine's drift hits both alike."""
    env = make_quietly(env_id)
    config = dataclasses.replace(env.unwrapped.controller.config, solver=solver,
                                 solver_options=dict(options or {}))
    env.close()
    env = make_quietly(env_id, wbc_config=config)
    raw = env.unwrapped
    obs, _ = env.reset(seed=0)
    policy = ScriptedController(behaviour)
    for _ in range(20):
        obs, *_ = env.step(policy.predict(obs)[0])
    model = raw.model
    data = mujoco.MjData(model)
    substeps = raw.n_control * raw.n_substeps
    env_times, bare_times = [], []
    for _ in range(max(1, steps // 20)):
        data.qpos[:], data.qvel[:], data.ctrl[:] = raw.data.qpos, raw.data.qvel, raw.data.ctrl
        elapsed = 0.0
        for _ in range(20):
            action = policy.predict(obs)[0]
            start = time.perf_counter()
            obs, _, terminated, truncated, _ = env.step(action)
            elapsed += time.perf_counter() - start
            if terminated or truncated:
                obs, _ = env.reset(seed=1)
        env_times.append(elapsed / 20)
        start = time.perf_counter()
        for _ in range(20 * substeps):
            mujoco.mj_step(model, data)
        bare_times.append((time.perf_counter() - start) / 20)
    env.close()
    return float(np.median(env_times)), float(np.median(bare_times))


def survives_push(impulse: np.ndarray) -> bool:
    env = make_quietly("BonnieStand-v1")
    obs, _ = env.reset(seed=0)
    policy = ScriptedController("stand")
    for k in range(200):
        if k == 50:
            env.unwrapped.apply_impulse(impulse)
        obs, _, terminated, _, _info = env.step(policy.predict(obs)[0])
        if terminated:
            return False
    return True


def largest_push(direction: np.ndarray, high: float = 20.0, tol: float = 0.25) -> float:
    low = 0.0
    if survives_push(high * direction):
        return high
    while high - low > tol:
        mid = 0.5 * (low + high)
        low, high = (mid, high) if survives_push(mid * direction) else (low, mid)
    return low


def walker(speed: float, seconds: float = 20.0) -> tuple[float, float, float]:
    env = make_quietly("BonnieStand-v1", max_episode_steps=int(seconds * 50))
    obs, _ = env.reset(seed=0, options={"command": [speed, 0.0, 0.0]})
    policy = ScriptedController("walk")
    start = env.unwrapped.robot.com_position().copy()
    info = {"time_s": 0.0}
    for _ in range(int(seconds * 50)):
        obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        if terminated or truncated:
            break
    displacement = env.unwrapped.robot.com_position() - start
    return displacement[0] / max(info["time_s"], 1e-9), info["time_s"], displacement[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--ratios-only", action="store_true",
                        help="only the env.step ratios (no pushes, no scripted walker)")
    args = parser.parse_args()
    # v1: the simulator's own state; v2: sensors and the state estimator at every tick.
    for env_id, behaviour in (("BonnieStand-v1", "stand"), ("BonnieStand-v1", "step"),
                              ("BonnieWalk-v1", "walk"), ("BonnieWalk-v2", "walk")):
        for loop, solver, options in BACKENDS:
            env_time, bare_time = step_ratio(env_id, behaviour, args.steps, solver, options)
            print(f"{env_id:15s} {behaviour:5s} {loop:23s}: {1.0 / env_time:6.0f} env steps/s; "
                  f"env.step {env_time * 1e3:.2f} ms vs bare mj_step x20 "
                  f"{bare_time * 1e3:.2f} ms: ratio {env_time / bare_time:.2f}")
    if args.ratios_only:
        return
    # Named by where the push comes from: an impulse towards +x pushes from behind.
    for name, direction in (("from behind (+x)", [1, 0, 0]), ("from the front (-x)", [-1, 0, 0]),
                            ("from the left (-y)", [0, -1, 0]),
                            ("from the right (+y)", [0, 1, 0])):
        print(f"largest push survived standing, {name:19s}: "
              f"{largest_push(np.array(direction, float)):.2f} N s")
    for speed in (0.2, 0.4):
        vx, up, drift = walker(speed)
        print(f"scripted walker, command {speed:.1f} m/s: forward {vx:.3f} m/s, up {up:.1f} s "
              f"of 20 s, lateral drift {drift:+.2f} m")


if __name__ == "__main__":
    main()
