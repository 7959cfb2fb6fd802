"""The state estimator while the robot runs on it: the env with ``state_source="estimated"``.

Prints, for the shipped policy on the env it was trained on (its ``config.yaml``; seeded 20 s
episodes, that env's defaults: on the shipped policy's ``BonnieWalk-v6`` its terrain mixture,
pushes and randomization; ``--flat`` for flat ground, ``--no-pushes`` without its pushes,
``--policy walk_v1`` for the first policy on its own env) and for 60 s of scripted stepping
in place, the estimated CoM's velocity and height errors against the simulator's truth
(RMSE) and the falls; for the policy also while it walked (every episode but a fall's last
second) and over the episodes that did not fall.

Two height errors: in the world (the estimated CoM's z against the true one), and above the
ground the robot stands on (the estimate above the filter's ground, ``ground_height_m``,
against the truth above the terrain under the standing feet, the last such ground while both
are in the air). They are one on flat ground. On unknown terrain the first is not observable
without a map or an external reference (the filter's ground is one number), and the second is
what the controller and the policy use: the CoM's height over the feet that carry it.

    python benchmarks/estimation.py [--episodes 30] [--flat] [--no-pushes] [--policy walk_v1]
    python benchmarks/estimation.py --policy runs/walk_v3_ppo/finish/candidate
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

import bonnie_env  # noqa: F401  (registers the environments)
from bonnie_env.rewards import CONTACT_THRESHOLD_N
from bonnie_env.robot import model_dir
from bonnie_env.scripted import ScriptedController
from bonnie_env.versions import make_quietly, trained_on
from wbc.locomotion.onnx_policy import OnnxPolicy


class SupportGround:
    """The true terrain height (m, world z) under the feet that stand: the mean of the terrain
    under each sole whose touch sensor reads more than the contact threshold, held while both
    feet are in the air."""

    def __init__(self, env: gym.Env) -> None:
        self.task = env.unwrapped
        self.height_m = self.task.terrain.height_at(0.0, 0.0)

    def __call__(self) -> float:
        robot = self.task.robot
        standing = robot.foot_contact_forces() > CONTACT_THRESHOLD_N
        if standing.any():
            soles = robot.data.site_xpos[robot.foot_site[standing]]
            self.height_m = float(np.mean([self.task.terrain.height_at(x, y)
                                           for x, y, _ in soles]))
        return self.height_m

#: Policy steps (50 Hz) of a fall's end left out of the walking figures: 1 s.
FALL_STEPS = 50


def errors_of(info: dict, env: gym.Env, support: SupportGround) -> np.ndarray:
    """Velocity (3,) and position (3,) errors of the estimated CoM, and its height error above
    the standing feet's ground (1,)."""
    e = info["estimate"]
    over_ground = ((e["p_com_world_m"][2] - env.unwrapped.estimator.config.ground_height_m)
                   - (e["p_com_true_world_m"][2] - support()))
    return np.concatenate([e["v_com_world_mps"] - e["v_com_true_world_mps"],
                           e["p_com_world_m"] - e["p_com_true_world_m"], [over_ground]])


def report(name: str, errors: list[np.ndarray], falls: int, runs: int) -> None:
    e = np.array(errors)
    rmse = np.sqrt((e ** 2).mean(axis=0))
    print(f"{name:40s} CoM velocity RMSE {rmse[0]:.3f} {rmse[1]:.3f} {rmse[2]:.3f} m/s, "
          f"height RMSE {1e3 * rmse[5]:.1f} mm (max {1e2 * np.abs(e[:, 5]).max():.1f} cm) in "
          f"the world, {1e3 * rmse[6]:.1f} mm (max {1e2 * np.abs(e[:, 6]).max():.1f} cm) above "
          f"the standing feet's ground, falls {falls} of {runs}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--flat", action="store_true", help="flat ground for the policy")
    parser.add_argument("--no-pushes", action="store_true", help="no random pushes")
    parser.add_argument("--policy", default="walk",
                        help="a folder of models/policies, or the path of a policy folder "
                             "(policy.onnx and config.yaml: a shipped one or a candidate)")
    args = parser.parse_args()
    folder = Path(args.policy)
    if not folder.is_dir():
        folder = model_dir() / "policies" / args.policy
    policy, env_id = OnnxPolicy(folder / "policy.onnx"), trained_on(folder)
    ground = {"terrain": "flat"} if args.flat else {}
    if args.no_pushes:
        ground["push_interval_s"] = None
    errors, standing, walking, falls = [], [], [], 0
    for seed in range(args.episodes):
        # the policy's own env, however old
        env = make_quietly(env_id, state_source="estimated", **ground)
        obs, _ = env.reset(seed=seed)
        episode, support = [], SupportGround(env)
        while True:
            obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
            episode.append(errors_of(info, env, support))
            if terminated or truncated:
                break
        falls += bool(terminated)
        errors += episode
        # A fall's last second is an estimator meeting the ground, not one of a walk.
        walking += episode[:-FALL_STEPS] if terminated else episode
        if not terminated:
            standing += episode
        env.close()
    name = (f"{args.policy} policy on {env_id}{', flat' if args.flat else ''}"
            f"{', no pushes' if args.no_pushes else ''}")
    report(f"{name}, {args.episodes} x 20 s", errors, falls, args.episodes)
    if walking:
        report(f"{name}, all but each fall's last second", walking, falls, args.episodes)
    if standing:
        report(f"{name}, the episodes that stayed up", standing, 0, args.episodes - falls)
    # v1 on purpose: the scripted stepping gait, no randomization
    env = make_quietly("BonnieStand-v1", state_source="estimated", max_episode_steps=3000)
    obs, _ = env.reset(seed=0)
    stepping, errors, support = ScriptedController("step"), [], SupportGround(env)
    while True:
        obs, _, terminated, truncated, info = env.step(stepping.predict(obs)[0])
        errors.append(errors_of(info, env, support))
        if terminated or truncated:
            break
    report("scripted stepping in place, 60 s", errors, int(terminated), 1)


if __name__ == "__main__":
    main()
