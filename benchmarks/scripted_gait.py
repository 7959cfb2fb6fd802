"""How often the controller's own gait falls: the scripted walker on ``BonnieWalk-v3``.

Seeded 20 s episodes on flat ground without pushes, the task's friction, sensor and (unless
switched off) mass and motor randomization, the command held from the reset at the rate
limit: at rest, 0.3 m/s forward, 0.2 m/s lateral, 0.6 rad/s yaw. Prints the falls and the mean
yaw-rate error per command. ``--swing-yaw-world 0`` is v2's swing hip yaw on v3's layer
(README, "the swing foot holds the heading").

    python benchmarks/scripted_gait.py [--episodes 16] [--seed 200] [--swing-yaw-world 0]
        [--no-mass-randomization] [--no-motor-randomization]
"""

from __future__ import annotations

import argparse

import numpy as np

import bonnie_env  # noqa: F401  (registers the environments)
from bonnie_env.scripted import ScriptedController
from bonnie_env.versions import make_quietly
from wbc.locomotion import ACTION_LAYERS

COMMANDS = ((0.0, 0.0, 0.0), (0.3, 0.0, 0.0), (0.0, 0.2, 0.0), (0.0, 0.0, 0.6))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=16, help="seeds per command")
    parser.add_argument("--seed", type=int, default=200, help="the first seed")
    parser.add_argument("--swing-yaw-world", type=float, default=1.0)
    parser.add_argument("--no-mass-randomization", action="store_true")
    parser.add_argument("--no-motor-randomization", action="store_true")
    args = parser.parse_args()
    gains = ACTION_LAYERS["v3"].gains._replace(swing_yaw_world=args.swing_yaw_world)
    kwargs = {"push_interval_s": None, "friction_range": (0.7, 1.2), "terrain": "flat",
              "gains": gains, "max_episode_steps": 1000}
    if args.no_mass_randomization:
        kwargs["mass_scale_range"] = (1.0, 1.0)
    if args.no_motor_randomization:
        kwargs["motor_strength_range"] = (1.0, 1.0)
    env = make_quietly("BonnieWalk-v3", **kwargs)
    controller = ScriptedController("walk", "v3")
    total = 0
    for command in COMMANDS:
        falls, yaw_errors = 0, []
        for k in range(args.episodes):
            observation, _ = env.reset(seed=args.seed + k)
            env.unwrapped.set_command(np.array(command), ramp=True)
            while True:
                observation, _, terminated, truncated, info = env.step(
                    controller.predict(observation)[0])
                if info["time_s"] > 1.0:
                    yaw_errors.append(abs(info["command"][2] - info["velocity_heading"][2]))
                if terminated or truncated:
                    break
            falls += bool(info["fall"] or info["unstable"])
        total += falls
        print(f"command {command}: {falls} of {args.episodes} fell, mean yaw-rate error "
              f"{np.mean(yaw_errors):.2f} rad/s")
    print(f"swing_yaw_world {args.swing_yaw_world}: {total} of "
          f"{len(COMMANDS) * args.episodes} fell")


if __name__ == "__main__":
    main()
