"""Where a walking policy's trunk faces against where it goes, on flat ground.

The reward tracks the commanded velocity in the heading frame and the yaw *rate*, not a yaw
angle: a policy may walk with its trunk turned from its path at no cost. This runs a policy on
its own env (flat ground, no pushes) at a forward command approached from standstill at the
env's rate limit and held, as the walking envelope's are (:mod:`train.protocol`), and prints,
over the episodes that stayed up and after their first seconds, the mean velocity of the base
in its own yaw frame (m/s, forward and lateral) and the angle between the trunk's yaw and the
direction of travel (deg, the trunk's yaw less the path's, from the mean forward and lateral
velocity in the base's frame; positive: the trunk is turned counter-clockwise, to the left, of
its path).

Run: ``python benchmarks/trunk_heading.py [--onnx models/policies/walk/policy.onnx]
[--speed 0.5] [--episodes 10] [--seconds 10]``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

import bonnie_env  # noqa: F401  (registers the environments)
from bonnie_env.versions import make_quietly, trained_on
from wbc.locomotion.onnx_policy import OnnxPolicy
from wbc.so3 import quat_to_matrix

#: Seconds left out at an episode's start: the command's ramp from standstill (1 m/s^2: 0.5 s
#: to 0.5 m/s) and the first steps.
SETTLE_S = 2.0


def base_frame_velocity(qpos: np.ndarray, qvel: np.ndarray) -> tuple[float, float]:
    """The base's horizontal velocity (m/s) in its own yaw frame: forward, lateral (left).

    ``qpos[3:7]`` is the free joint's quaternion (w, x, y, z), ``qvel[0:2]`` its world-frame
    linear velocity.
    """
    rotation = quat_to_matrix(qpos[3:7])
    yaw = math.atan2(rotation[1, 0], rotation[0, 0])
    c, s = math.cos(yaw), math.sin(yaw)
    return c * qvel[0] + s * qvel[1], -s * qvel[0] + c * qvel[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--onnx", default="models/policies/walk/policy.onnx")
    parser.add_argument("--env", help="default: the env in the policy folder's config.yaml")
    parser.add_argument("--speed", type=float, default=0.5, help="forward command (m/s)")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seconds", type=float, default=10.0, help="per episode")
    args = parser.parse_args()
    if args.episodes < 1 or args.seconds <= SETTLE_S:
        parser.error(f"--episodes >= 1 and --seconds > {SETTLE_S} expected")
    env_id = args.env or trained_on(Path(args.onnx).parent)
    policy = OnnxPolicy(args.onnx)
    # the policy's own env, however old
    env = make_quietly(env_id, push_interval_s=None, terrain="flat")
    raw = env.unwrapped
    velocities, falls = [], 0
    for seed in range(args.episodes):
        # Held from the reset, approached from zero at the rate limit, as train.protocol does.
        observation, _ = env.reset(seed=seed)
        raw.set_command([args.speed, 0.0, 0.0], ramp=True)
        episode = []
        for k in range(round(args.seconds / raw.dt)):
            observation, _, terminated, truncated, _ = env.step(policy.predict(observation)[0])
            if terminated or truncated:
                break
            if k * raw.dt >= SETTLE_S:
                episode.append(base_frame_velocity(raw.data.qpos, raw.data.qvel))
        falls += int(terminated)
        if not terminated:  # a fall's sway is not the gait's heading
            velocities.extend(episode)
    env.close()
    if not velocities:
        raise SystemExit(f"every one of the {args.episodes} episodes fell: no heading to tell")
    forward, lateral = np.mean(velocities, axis=0)
    print(f"{args.onnx} on {env_id}, forward {args.speed:.2f} m/s, {args.episodes} x "
          f"{args.seconds:.0f} s (the first {SETTLE_S:.0f} s left out), {falls} fell (left "
          f"out): base-frame velocity forward {forward:.3f} m/s, lateral {lateral:+.3f} m/s (rms "
          f"{math.sqrt(np.mean(np.square(np.asarray(velocities)[:, 1]))):.3f}); trunk turned "
          f"{math.degrees(math.atan2(-lateral, forward)):+.1f} deg from its path")


if __name__ == "__main__":
    main()
