"""The state estimator while the robot runs on it: the env with ``state_source="estimated"``.

Prints, for the shipped policy on the env it was trained on (its ``config.yaml``; seeded 20 s
episodes, that env's defaults: on ``BonnieWalk-v2`` its terrain mixture, pushes and
randomization; ``--flat`` for flat ground, ``--no-pushes`` without its pushes, ``--policy walk_v1``
for the first policy on its own env) and for 60 s of scripted stepping in place, the
estimated CoM's velocity and height errors against the simulator's truth (RMSE) and the falls;
for the policy also over the episodes that did not fall.

    python benchmarks/estimation.py [--episodes 30] [--flat] [--no-pushes] [--policy walk_v1]
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import bonnie_env  # noqa: F401  (registers the environments)
from bonnie_env.demo import trained_on
from bonnie_env.robot import model_dir
from bonnie_env.scripted import ScriptedController
from wbc.locomotion.onnx_policy import OnnxPolicy


def errors_of(info: dict) -> np.ndarray:
    """Velocity (3,) and position (3,) errors of the estimated CoM."""
    e = info["estimate"]
    return np.concatenate([e["v_com_world_mps"] - e["v_com_true_world_mps"],
                           e["p_com_world_m"] - e["p_com_true_world_m"]])


def report(name: str, errors: list[np.ndarray], falls: int, runs: int) -> None:
    e = np.array(errors)
    rmse = np.sqrt((e ** 2).mean(axis=0))
    print(f"{name:40s} CoM velocity RMSE {rmse[0]:.3f} {rmse[1]:.3f} {rmse[2]:.3f} m/s, "
          f"height RMSE {1e3 * rmse[5]:.1f} mm (max {1e2 * np.abs(e[:, 5]).max():.1f} cm), "
          f"falls {falls} of {runs}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--flat", action="store_true", help="flat ground for the policy")
    parser.add_argument("--no-pushes", action="store_true", help="no random pushes")
    parser.add_argument("--policy", default="walk", help="a folder of models/policies")
    args = parser.parse_args()
    folder = model_dir() / "policies" / args.policy
    policy, env_id = OnnxPolicy(folder / "policy.onnx"), trained_on(folder)
    ground = {"terrain": "flat"} if args.flat else {}
    if args.no_pushes:
        ground["push_interval_s"] = None
    errors, standing, falls = [], [], 0
    for seed in range(args.episodes):
        env = gym.make(env_id, state_source="estimated", **ground)
        obs, _ = env.reset(seed=seed)
        episode = []
        while True:
            obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
            episode.append(errors_of(info))
            if terminated or truncated:
                break
        falls += bool(terminated)
        errors += episode
        if not terminated:  # a fall's last second is an estimator meeting the ground
            standing += episode
        env.close()
    name = (f"{args.policy} policy on {env_id}{', flat' if args.flat else ''}"
            f"{', no pushes' if args.no_pushes else ''}")
    report(f"{name}, {args.episodes} x 20 s", errors, falls, args.episodes)
    if standing:
        report(f"{name}, the episodes that stayed up", standing, 0, args.episodes - falls)
    env = gym.make("BonnieStand-v1", state_source="estimated", max_episode_steps=3000)
    obs, _ = env.reset(seed=0)
    stepping, errors = ScriptedController("step"), []
    while True:
        obs, _, terminated, truncated, info = env.step(stepping.predict(obs)[0])
        errors.append(errors_of(info))
        if terminated or truncated:
            break
    report("scripted stepping in place, 60 s", errors, int(terminated), 1)


if __name__ == "__main__":
    main()
