"""A filmstrip of Bonnie walking on each uneven terrain: ``docs/terrain.png``.

``python scripts/terrain_filmstrip.py [--onnx POLICY] [--out docs/terrain.png]`` renders one
row per terrain kind (rough, slope, steps), four frames a second apart, from the tracking
camera, with the scripted walker (or an ONNX policy) holding 0.3 m/s forward.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import bonnie_env  # noqa: F401  (headless rendering, the registrations)
from bonnie_env.env import BonnieEnv


def filmstrip(policy, kinds=("rough", "slope", "steps"), frames: int = 4, every_s: float = 1.0,
              seed: int = 0, size: tuple[int, int] = (240, 180)) -> np.ndarray:
    """The image (rows of ``frames`` frames per kind), uint8."""
    rows = []
    for kind in kinds:
        env = BonnieEnv(terrain=kind, push_interval_s=None, render_mode="rgb_array",
                        width=size[0], height=size[1])
        observation, _ = env.reset(seed=seed, options={"command": [0.3, 0.0, 0.0]})
        shots = []
        steps_between = round(every_s / env.dt)
        for step in range(frames * steps_between):
            if step % steps_between == 0:
                shots.append(env.render())
            observation, _, terminated, _, _ = env.step(policy.predict(observation)[0])
            if terminated:  # keep the last picture: the strip shows what happened
                shots += [env.render()] * (frames - len(shots))
                break
        env.close()
        rows.append(np.concatenate(shots[:frames], axis=1))
    return np.concatenate(rows, axis=0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--onnx", help="an exported policy (default: the scripted walker)")
    parser.add_argument("--out", default="docs/terrain.png")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.onnx:
        from wbc.locomotion.onnx_policy import OnnxPolicy

        policy = OnnxPolicy(args.onnx)
    else:
        from bonnie_env.scripted import ScriptedController

        policy = ScriptedController("walk")
    import imageio

    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    imageio.imwrite(args.out, filmstrip(policy, seed=args.seed))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
