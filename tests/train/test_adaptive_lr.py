"""The KL-adaptive learning rate: its rule, its settings, and a real PPO run that carries the
rate through a checkpoint and a resume."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from train import run_folder, safe_load
from train.adaptive_lr import check_adaptive_lr, next_learning_rate
from train.config import TrainConfig, from_dict
from train.train import train

BAND = {"target_kl": 0.02, "min_lr": 1e-5, "max_lr": 1e-3, "factor": 1.5}


@pytest.mark.parametrize(("kl", "expected"), [
    (0.041, 2e-4), (0.5, 2e-4),  # above twice the target: down by the factor
    (0.0099, 4.5e-4), (0.0, 4.5e-4),  # below half: up
    (0.01, 3e-4), (0.02, 3e-4), (0.04, 3e-4),  # in the band, edges included: kept
    (math.nan, 2e-4), (math.inf, 2e-4),  # a diverged update: down
])
def test_the_rate_moves_by_the_factor_outside_the_band_only(kl: float, expected: float) -> None:
    assert next_learning_rate(3e-4, kl, **BAND) == pytest.approx(expected, rel=1e-12)


def test_the_rate_stays_within_its_bounds() -> None:
    assert next_learning_rate(1.2e-5, 1.0, **BAND) == 1e-5
    assert next_learning_rate(8e-4, 0.0, **BAND) == 1e-3
    rate = 3e-4
    for _ in range(100):
        rate = next_learning_rate(rate, 1.0, **BAND)
    assert rate == 1e-5


def test_settings_are_checked_and_factor_defaults() -> None:
    assert check_adaptive_lr({}) == {}
    assert check_adaptive_lr({"target_kl": 0.01, "min_lr": 1e-5, "max_lr": 1e-3}) == {
        "target_kl": 0.01, "min_lr": 1e-5, "max_lr": 1e-3, "factor": 1.5}
    bad = [({"target_kl": 0.01, "min_lr": 1e-5, "max_lr": 1e-3, "step": 2}, "unknown"),
           ({"target_kl": -0.01, "min_lr": 1e-5, "max_lr": 1e-3}, "target_kl"),
           ({"target_kl": 0.01, "max_lr": 1e-3}, "min_lr"),
           ({"target_kl": 0.01, "min_lr": 1e-3, "max_lr": 1e-5}, "above max_lr"),
           ({"target_kl": 0.01, "min_lr": 1e-5, "max_lr": 1e-3, "factor": 1.0}, "factor"),
           ({"target_kl": True, "min_lr": 1e-5, "max_lr": 1e-3}, "target_kl"),
           ({"target_kl": math.nan, "min_lr": 1e-5, "max_lr": 1e-3}, "target_kl")]
    for settings, message in bad:
        with pytest.raises(ValueError, match=message):
            check_adaptive_lr(settings)
    with pytest.raises(ValueError, match="PPO"):
        from_dict({"name": "s", "algo": "sac", "adaptive_lr": BAND})


def test_a_real_run_lowers_its_rate_and_a_resume_continues_from_the_saved_one(
        smoke_config: TrainConfig, tmp_path: Path) -> None:
    """A target KL no update can meet: every update after the first lowers the rate by the
    factor, the checkpoint saves it, and the resumed run starts from it, not from the
    configured 3e-4."""
    config = dataclasses.replace(
        smoke_config, total_timesteps=192, checkpoint_every=64,
        algo_kwargs={**smoke_config.algo_kwargs, "learning_rate": 3e-4},
        adaptive_lr={"target_kl": 1e-12, "min_lr": 1e-7, "max_lr": 1e-3})
    folder = tmp_path / "run"
    model = train(config, folder, progress_bar=False)
    # 3 updates of 64 steps: the second and third rollouts follow an update.
    assert model.learning_rate == pytest.approx(3e-4 / 1.5 ** 2, rel=1e-12)
    assert model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(3e-4 / 1.5 ** 2,
                                                                         rel=1e-12)
    saved = safe_load.load_model(folder / "checkpoints" / "model_192_steps.zip",
                                 type(model), config.algo_kwargs)
    assert saved.learning_rate == pytest.approx(3e-4 / 1.5 ** 2, rel=1e-12)
    assert saved.lr_schedule(0.5) == pytest.approx(3e-4 / 1.5 ** 2, rel=1e-12)

    resumed = train(config, folder, resume=True, total_timesteps=320, progress_bar=False)
    # Two more updates, each after the rollout that follows an update: down twice more.
    assert resumed.num_timesteps == 320
    assert resumed.learning_rate == pytest.approx(3e-4 / 1.5 ** 3, rel=1e-12)
    assert run_folder.read_meta(folder)["timesteps"] == 320


def test_without_settings_the_rate_is_the_configured_constant(smoke_config: TrainConfig,
                                                              tmp_path: Path) -> None:
    config = dataclasses.replace(smoke_config, total_timesteps=128, checkpoint_every=64,
                                 algo_kwargs={**smoke_config.algo_kwargs,
                                              "learning_rate": 3e-4})
    model = train(config, tmp_path / "run", progress_bar=False)
    assert model.learning_rate == 3e-4
    assert model.policy.optimizer.param_groups[0]["lr"] == 3e-4
