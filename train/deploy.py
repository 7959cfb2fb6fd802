"""Deployment example: an ONNX policy with onnxruntime plus ``wbc``, against the simulator.

This is the loop that runs on the robot, with the simulator standing in for the hardware: it
imports numpy, onnxruntime and the environment (whose action layer is ``wbc``), never torch or
Stable-Baselines3. The observation normalisation is folded into the ONNX graph, so the raw
observation goes in and the action in [-1, 1] comes out.
"""

from __future__ import annotations

import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import bonnie_env  # noqa: F401  (registers the environments)
from wbc.locomotion.onnx_policy import OnnxPolicy


def load_onnx(path: str | Path, verify: bool = True) -> OnnxPolicy:
    """The ONNX policy at ``path``; with ``verify``, if its folder has a manifest (a shipped
    policy or a run folder), the file must match it (``train.manifest``)."""
    from train import manifest

    folder = Path(path).parent
    if verify and (folder / manifest.MANIFEST).exists():
        manifest.check(folder, path)
    return OnnxPolicy(path)


def deploy(onnx_path: str, env_id: str = "BonnieWalk-v1", episodes: int = 1,
           seed: int = 0) -> list[tuple[float, bool]]:
    """Run ``episodes`` episodes; returns (duration s, fell) of each and prints them."""
    from train.config import check_env_id

    policy = load_onnx(onnx_path)
    env = gym.make(check_env_id(env_id, "env"))
    out = []
    for episode in range(episodes):
        observation, _ = env.reset(seed=seed + episode)
        while True:
            action, _ = policy.predict(observation)
            observation, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        out.append((info["time_s"], bool(info["fall"])))
        print(f"episode {episode}: {info['time_s']:.1f} s, fall={info['fall']}, "
              f"command {np.round(info['command'], 2).tolist()}")
    heavy = [name for name in ("torch", "stable_baselines3") if name in sys.modules]
    print(f"torch or SB3 imported: {heavy or 'no'}")
    env.close()
    return out
