"""Where a walking policy's yaw-rate error comes from: the stance foot turning on the ground.

Runs a policy (the shipped one by default) on flat ground at each held forward speed given
(the envelope's ``commands`` group settings, seeded episodes:
:func:`train.protocol.run_group_episode`) and, after every policy step, reads from MuJoCo how
many contact points each sole has with the floor and the sole's yaw rate (rad/s, world z).
It prints per speed:

- the trunk's yaw-rate error, the envelope's measure (mean ``|w_cmd - w|`` per step, rad/s);
- the share of steps a foot stands on one contact point (the capsule sole rolled onto its toe
  or heel) and on two (flat);
- the root mean square yaw rate of a foot standing on one point and on two: a foot on the
  ground that turns is slipping about the vertical, and the trunk turns with it.

A line foot on one point resists a yaw moment only with its torsional friction (0.02 m times
the normal force, ``models/bonnie.xml``), about 2.6 N m under the whole weight; flat, its two
ends' sliding friction add the width of the sole. The WBC asks for up to 6 N m.

Run: ``python benchmarks/yaw_slip.py [--speeds 0.3 1.0] [--episodes 3] [--seconds 10]``.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

import bonnie_env  # noqa: F401  (registers the environments)
from bonnie_env.versions import trained_on
from train.deploy import load_onnx
from train.protocol import PROTOCOLS, run_group_episode

SIDES = ("right", "left")


class SoleRecorder:
    """An observer for :func:`train.protocol.run_group_episode`: per policy step, each sole's
    floor contact points and world yaw rate (rad/s), after the first ``skip_s`` seconds."""

    def __init__(self, skip_s: float = 1.0) -> None:
        self.skip_s = skip_s
        self.points: list[list[int]] = []
        self.yaw_rate: list[list[float]] = []
        self._ids: tuple[list[int], list[int]] | None = None

    def __call__(self, env: Any, info: dict[str, Any]) -> None:
        if info["time_s"] < self.skip_s:
            return
        model, data = env.unwrapped.model, env.unwrapped.data
        if self._ids is None:
            self._ids = ([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{s}_foot")
                          for s in SIDES],
                         [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM,
                                            f"{s}_foot_collision") for s in SIDES])
        bodies, geoms = self._ids
        velocity = np.zeros(6)
        points, rates = [], []
        for body, geom in zip(bodies, geoms, strict=True):
            contacts = data.contact[:data.ncon]
            points.append(int(np.count_nonzero((contacts.geom1 == geom)
                                               | (contacts.geom2 == geom))))
            # [angular; linear] about the body's origin in world axes (flg_local 0)
            mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, body, velocity, 0)
            rates.append(float(velocity[2]))
        self.points.append(points)
        self.yaw_rate.append(rates)


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values ** 2))) if values.size else float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--onnx", default="models/policies/walk/policy.onnx")
    parser.add_argument("--env", help="default: the env in the policy folder's config.yaml")
    parser.add_argument("--speeds", type=float, nargs="+", default=[0.3, 1.0],
                        help="forward commands (m/s), lateral and yaw 0")
    parser.add_argument("--episodes", type=int, default=3, help="per speed")
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    args.env = args.env or trained_on(Path(args.onnx).parent)
    policy = load_onnx(args.onnx)
    base = PROTOCOLS["envelope"][0]  # "commands": flat ground, no pushes
    print(f"{args.onnx} on {args.env}, {args.episodes} episodes of {args.seconds:.0f} s a "
          "speed, flat ground")
    for speed in args.speeds:
        group = dataclasses.replace(base, commands=((speed, speed), (0.0, 0.0), (0.0, 0.0)))
        recorder = SoleRecorder()
        errors, falls = [], 0
        for episode in range(args.episodes):  # run_group_episode makes the id quietly
            result = run_group_episode(policy, args.env, group, 0, episode, args.episodes,
                                       0, args.seconds, observer=recorder)
            errors.append(result.wz_error_radps)
            falls += result.fell
        points, rates = np.array(recorder.points), np.array(recorder.yaw_rate)
        one, two = points == 1, points >= 2
        rms = [_rms(rates[mask]) for mask in (one, two)]
        print(f"forward {speed:4.2f} m/s: yaw-rate error {np.mean(errors):.3f} rad/s, falls "
              f"{falls} of {args.episodes}; a sole on one point {one.mean():.0%} of steps, on "
              f"two {two.mean():.0%}; its yaw rate (rms) on one point {rms[0]:.2f} rad/s, "
              f"on two {rms[1]:.2f} rad/s", flush=True)


if __name__ == "__main__":
    main()
