"""Steps per second of the WBC environment and its joint-space twin, measured together.

``python benchmarks/joint_env_step.py [--steps 600]``

``BonnieWalk-v2`` and ``BonnieJointWalk-v2`` (both on estimated state, terrain mixture and
pushes, as trained) take Gaussian actions of std 0.37 (PPO's initial ``log_std_init: -1``),
clipped, and reset when an episode ends. They are timed in alternating blocks of 50 steps,
so that the load of a shared machine hits both alike; the medians of the blocks and their
ratio are printed, and the joint twin's Python loop (``compiled_loop=False``) for scale.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import bonnie_env  # noqa: F401  (registers the environments)
from bonnie_env.versions import make_quietly

BLOCK = 50


def block_time(env: gym.Env, rng: np.random.Generator, state: dict) -> float:
    """Seconds per ``env.step`` over one block (resets excluded)."""
    elapsed = 0.0
    for _ in range(BLOCK):
        action = np.clip(0.37 * rng.standard_normal(env.action_space.shape), -1.0, 1.0)
        start = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        elapsed += time.perf_counter() - start
        if terminated or truncated:
            state["resets"] += 1
            env.reset(seed=state["resets"])
    return elapsed / BLOCK


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=600, help="steps per env (default 600)")
    args = parser.parse_args()
    envs = {"BonnieWalk-v2 (WBC)": make_quietly("BonnieWalk-v2"),
            "BonnieJointWalk-v2 (joint PD)": make_quietly("BonnieJointWalk-v2"),
            "BonnieJointWalk-v2, Python loop": make_quietly("BonnieJointWalk-v2",
                                                            compiled_loop=False)}
    rng = np.random.default_rng(0)
    states = {name: {"resets": 0} for name in envs}
    times: dict[str, list[float]] = {name: [] for name in envs}
    for name, env in envs.items():
        env.reset(seed=0)
        block_time(env, rng, states[name])  # warm-up: numba's cache, first contacts
    for _ in range(max(1, args.steps // BLOCK)):
        for name, env in envs.items():
            times[name].append(block_time(env, rng, states[name]))
    medians = {name: float(np.median(t)) for name, t in times.items()}
    wbc = medians["BonnieWalk-v2 (WBC)"]
    for name, seconds in medians.items():
        print(f"{name:34s} {1.0 / seconds:7.0f} steps/s ({seconds * 1e3:.3f} ms/step, "
              f"{wbc / seconds:.2f}x the WBC env's rate, {states[name]['resets']} resets)")
    for env in envs.values():
        env.close()


if __name__ == "__main__":
    main()
