"""The main job: run Bonnie in MuJoCo and print what it does.

``python -m bonnie_env.demo`` runs the scripted controller (standing, a 3 N s push, stepping in
place, walking), then, when a walking policy is shipped (``models/policies/walk/policy.onnx``),
that policy on ``BonnieWalk-v1`` through onnxruntime. ``--video out.mp4`` records it offscreen
(``MUJOCO_GL=egl``); ``--viewer`` opens the MuJoCo viewer.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

import bonnie_env  # noqa: F401  (registers the environments)
from bonnie_env.robot import model_dir
from bonnie_env.scripted import ScriptedController


def run(video: str | None, viewer: bool, seconds_per_phase: float) -> None:
    render_mode = "human" if viewer else "rgb_array" if video else None
    env = gym.make("BonnieStand-v1", render_mode=render_mode,
                   max_episode_steps=int(4 * seconds_per_phase * 50) + 10)
    frames = []
    obs, _ = env.reset(seed=0)
    raw = env.unwrapped
    phases = [("stand", None), ("stand+push", None), ("step", None), ("walk", [0.2, 0.0, 0.0])]
    for name, command in phases:
        policy = ScriptedController(name.split("+")[0])
        if command is not None:
            raw.set_command(command)
        start = raw.robot.com_position().copy()
        for k in range(int(seconds_per_phase * 50)):
            if name == "stand+push" and k == 25:
                raw.apply_impulse(np.array([0.0, 3.0, 0.0]))
            obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
            if video and k % 2 == 0:
                frames.append(env.render())
            if terminated or truncated:
                print(f"{name}: ended at {info['time_s']:.1f} s (fall={info['fall']})")
                return
        moved = raw.robot.com_position() - start
        print(f"{name:11s}: {seconds_per_phase:.0f} s up, CoM moved {moved.round(3).tolist()} m, "
              f"WBC residual {info['wbc_residual_n']:.2f} N, fallbacks {info['wbc_fallbacks']}")
    env.close()
    policy_file = model_dir() / "policies" / "walk" / "policy.onnx"
    if policy_file.exists():
        frames += run_policy(policy_file, render_mode, seconds_per_phase * 2, bool(video))
    else:
        print(f"no shipped walking policy at {policy_file}: scripted controller only")
    if video:
        import imageio

        imageio.mimsave(video, frames, fps=25)
        print(f"video: {video} ({len(frames)} frames)")


def run_policy(path: Path, render_mode: str | None, seconds: float,
               record: bool) -> list[np.ndarray]:
    """The shipped policy on BonnieWalk-v1 (with its randomization and pushes)."""
    from train.deploy import OnnxPolicy

    policy = OnnxPolicy(str(path))
    env = gym.make("BonnieWalk-v1", render_mode=render_mode,
                   max_episode_steps=int(seconds * 50))
    obs, info = env.reset(seed=0)
    frames, errors = [], []
    while True:
        obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        errors.append(abs(info["command"][0] - info["velocity_heading"][0]))
        if record and len(errors) % 2 == 0:
            frames.append(env.render())
        if terminated or truncated:
            break
    print(f"policy     : {info['time_s']:.1f} s on BonnieWalk-v1, fall={info['fall']}, command "
          f"{np.round(info['command'], 2).tolist()}, mean forward error {np.mean(errors):.3f} m/s")
    env.close()
    return frames


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--video", help="write an mp4 here (offscreen rendering)")
    parser.add_argument("--viewer", action="store_true", help="open the MuJoCo viewer")
    parser.add_argument("--seconds", type=float, default=5.0, help="seconds per phase")
    args = parser.parse_args()
    run(args.video, args.viewer, args.seconds)


if __name__ == "__main__":
    main()
