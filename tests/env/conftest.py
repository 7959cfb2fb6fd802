"""Fixtures for the environment tests: headless rendering, and an env closed after each test."""

from __future__ import annotations

import os

# MuJoCo picks its OpenGL backend when it is first imported. bonnie_env chooses EGL without a
# display, but tests/wbc may import mujoco before it when the folders run in another order;
# test_package.py checks bonnie_env's own choice in a fresh process.
os.environ.setdefault("MUJOCO_GL", "egl")

from collections.abc import Callable, Iterator
from typing import Any

import gymnasium as gym
import pytest

import bonnie_env  # noqa: F401  (registers BonnieWalk-v1 and BonnieStand-v1)


@pytest.fixture
def make_env() -> Iterator[Callable[..., gym.Env]]:
    """``make_env(env_id, **kwargs)``: ``gymnasium.make`` whose envs are closed at teardown."""
    envs: list[gym.Env] = []

    def make(env_id: str, **kwargs: Any) -> gym.Env:
        env = gym.make(env_id, **kwargs)
        envs.append(env)
        return env

    yield make
    for env in envs:
        env.close()
