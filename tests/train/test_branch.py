"""train/branch.py: a new run that starts from another run's checkpoint."""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from stable_baselines3.common.base_class import BaseAlgorithm

from train import manifest, run_folder
from train.__main__ import main
from train.branch import branch_run
from train.config import TrainConfig
from train.safe_load import load_model
from train.train import ALGORITHM_CLASSES, train

SmokeRun = tuple[Path, BaseAlgorithm]


def _oldest_checkpoint(folder: Path) -> tuple[Path, int]:
    steps = run_folder.checkpoint_steps(folder)[-1]
    return run_folder.checkpoint_files(folder, steps)[0], steps


def _weights(path: Path, config: TrainConfig) -> list[torch.Tensor]:
    model = load_model(path, ALGORITHM_CLASSES[config.algo], config.algo_kwargs)
    return [p.detach().clone() for p in model.policy.parameters()]


def test_a_branch_resumes_at_the_sources_checkpoint_and_trains_on(
        smoke_run: SmokeRun, smoke_config: TrainConfig, tmp_path: Path) -> None:
    source, _ = smoke_run
    checkpoint, steps = _oldest_checkpoint(source)
    newest = run_folder.checkpoint_steps(source)[0]
    assert steps < newest  # the branch point is not the source's end
    config = dataclasses.replace(smoke_config, name="branched",
                                 total_timesteps=newest + steps)
    folder = tmp_path / "branched"
    assert branch_run(config, folder, checkpoint) == steps

    # The resume point is the copied checkpoint, vouched for by the new folder's own manifest.
    model, _, resumed_at = run_folder.resume_point(folder)
    assert resumed_at == steps and model.parent == folder / "checkpoints"
    assert manifest.sha256(model) == manifest.sha256(checkpoint)
    meta = run_folder.read_meta(folder)["branched_from"]
    assert meta["timesteps"] == steps and meta["sha256"] == manifest.sha256(checkpoint)
    assert meta["changed"] == {"name": ["smoke_ppo", "branched"],
                               "total_timesteps": [smoke_config.total_timesteps,
                                                   newest + steps]}
    # The curve up to the branch point is the source's; nothing after it is carried over.
    with np.load(source / run_folder.EVALUATIONS) as history:
        source_steps = history["timesteps"]
    with np.load(folder / run_folder.EVALUATIONS) as history:
        np.testing.assert_array_equal(history["timesteps"], source_steps[source_steps <= steps])
    assert np.any(source_steps > steps)

    trained = train(config, folder, resume=True, progress_bar=False)
    assert trained.num_timesteps == newest + steps
    # It trained from the source's weights: its first new checkpoint moved away from them,
    # and the source's own folder is untouched.
    first_new = run_folder.checkpoint_files(folder, run_folder.checkpoint_steps(folder)[-2])[0]
    before, after = _weights(checkpoint, config), _weights(first_new, config)
    assert any(not torch.equal(a, b) for a, b in zip(before, after, strict=True))
    assert manifest.matches(source, checkpoint)


def test_a_branch_refuses_what_it_cannot_continue(smoke_run: SmokeRun,
                                                   smoke_config: TrainConfig,
                                                   tmp_path: Path) -> None:
    source, _ = smoke_run
    checkpoint, steps = _oldest_checkpoint(source)
    longer = dataclasses.replace(smoke_config, total_timesteps=steps * 10)
    folder = tmp_path / "new"
    wider = dataclasses.replace(longer, policy_kwargs={**longer.policy_kwargs,
                                                       "net_arch": [64, 64]})
    with pytest.raises(ValueError, match="policy_kwargs"):
        branch_run(wider, folder, checkpoint)
    with pytest.raises(ValueError, match="algo"):
        branch_run(dataclasses.replace(longer, algo="sac"), folder, checkpoint)
    with pytest.raises(ValueError, match="total_timesteps"):
        branch_run(dataclasses.replace(longer, total_timesteps=steps), folder, checkpoint)
    with pytest.raises(FileNotFoundError, match="not a checkpoint"):
        branch_run(longer, folder, source / run_folder.MODEL)  # a final model, not a checkpoint
    # A checkpoint whose statistics no longer match the source's manifest is not branched from.
    damaged = tmp_path / "damaged"
    shutil.copytree(source, damaged)
    copy, _ = _oldest_checkpoint(damaged)
    stats = run_folder.checkpoint_files(damaged, steps)[1]
    stats.write_bytes(stats.read_bytes() + b"\0")
    with pytest.raises(manifest.ManifestError, match="vouches"):
        branch_run(longer, folder, copy)
    assert not folder.exists()  # every refusal above left nothing behind
    # Nor into a folder that holds a run.
    with pytest.raises(FileExistsError):
        branch_run(longer, source, checkpoint)


def test_the_cli_does_not_branch_and_resume_at_once(smoke_run: SmokeRun,
                                                    capsys: pytest.CaptureFixture) -> None:
    checkpoint, _ = _oldest_checkpoint(smoke_run[0])
    with pytest.raises(SystemExit) as exited:
        main(["train", "--run-dir", str(smoke_run[0]), "--resume",
              "--branch-from", str(checkpoint)])
    assert exited.value.code == 2
    assert "--branch-from starts a new run" in capsys.readouterr().err
