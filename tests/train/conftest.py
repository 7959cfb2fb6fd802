"""Fixtures for the training tests: one smoke run and its ONNX export, shared by the session.

Training is the expensive part (a few seconds per few hundred steps on a busy 2-core machine),
so the read-only tests (reload, evaluate, export, deploy, space checks) share one run; a test
that changes a run works on a copy or trains its own.
"""

from __future__ import annotations

import os

# MuJoCo picks its OpenGL backend when it is first imported: EGL renders without a display.
os.environ.setdefault("MUJOCO_GL", "egl")

from pathlib import Path

import pytest
from stable_baselines3.common.base_class import BaseAlgorithm

import bonnie_env  # noqa: F401  (registers BonnieWalk-v1 and BonnieStand-v1)
from train.config import TrainConfig, load_config
from train.export import export_onnx
from train.train import train


@pytest.fixture(scope="session")
def smoke_config() -> TrainConfig:
    """``train/configs/smoke_ppo.yaml``: 256 PPO steps on BonnieStand-v1, 50-step episodes."""
    return load_config("smoke_ppo")


@pytest.fixture(scope="session")
def smoke_run(smoke_config: TrainConfig,
              tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, BaseAlgorithm]:
    """The smoke config trained once into a fresh run folder: ``(folder, returned model)``."""
    folder = tmp_path_factory.mktemp("smoke") / "run"
    model = train(smoke_config, folder, progress_bar=False)
    return folder, model


@pytest.fixture(scope="session")
def smoke_onnx(smoke_run: tuple[Path, BaseAlgorithm],
               tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, float]:
    """The smoke run exported to ONNX: ``(policy.onnx, largest difference to predict)``."""
    out = tmp_path_factory.mktemp("onnx") / "policy.onnx"
    worst = export_onnx(smoke_run[0], out)
    return out, worst
