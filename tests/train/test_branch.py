"""train/branch.py: a new run that starts from another run's checkpoint."""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3.common.base_class import BaseAlgorithm

from train import manifest, run_folder
from train.__main__ import main
from train.branch import branch_run
from train.config import TrainConfig
from train.eval_metrics import MetricsEval
from train.train import train

from script_loading import LoadScript

SmokeRun = tuple[Path, BaseAlgorithm]


def _oldest_checkpoint(folder: Path) -> tuple[Path, int]:
    steps = run_folder.checkpoint_steps(folder)[-1]
    return run_folder.checkpoint_files(folder, steps)[0], steps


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

    source_files = {p: manifest.sha256(p) for p in source.rglob("*") if p.is_file()}
    trained = train(config, folder, resume=True, progress_bar=False)
    assert trained.num_timesteps == newest + steps
    # It went on from the checkpoint, not from scratch: a fresh start would have written its
    # own checkpoint at `steps` over the copied one, logged no resume at the branch point and
    # begun a history of its own.
    assert manifest.sha256(model) == manifest.sha256(checkpoint)
    assert run_folder.read_meta(folder)["resumes"][0]["at_timesteps"] == steps
    assert run_folder.checkpoint_steps(folder)[-1] == steps
    with np.load(folder / run_folder.EVALUATIONS) as history:
        after = history["timesteps"]
    np.testing.assert_array_equal(after[:np.sum(source_steps <= steps)],
                                  source_steps[source_steps <= steps])
    assert after[-1] == newest + steps
    # The source's folder is untouched, file for file.
    assert {p: manifest.sha256(p) for p in source.rglob("*") if p.is_file()} == source_files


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
    with pytest.raises(ValueError, match="'algo'"):
        branch_run(dataclasses.replace(longer, algo="sac"), folder, checkpoint)
    # Settings SB3 restores from the saved model, or the buffers are sized by: not silently
    # kept at the source's while the new config says otherwise.
    with pytest.raises(ValueError, match=r"algo_kwargs\.n_steps"):
        branch_run(dataclasses.replace(longer, algo_kwargs={**longer.algo_kwargs, "n_steps": 32}),
                   folder, checkpoint)
    with pytest.raises(ValueError, match=r"env\.n_envs"):
        branch_run(dataclasses.replace(longer, env=dataclasses.replace(longer.env, n_envs=2)),
                   folder, checkpoint)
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
    # Nor into a folder that holds a run, nor into the source's own folder.
    with pytest.raises(FileExistsError, match="holds a run"):
        branch_run(longer, damaged, checkpoint)
    with pytest.raises(FileExistsError, match="source run's folder"):
        branch_run(longer, source / "branch", checkpoint)


def test_a_branch_stopped_before_its_config_is_branched_again(smoke_run: SmokeRun,
                                                              smoke_config: TrainConfig,
                                                              tmp_path: Path) -> None:
    """The config is written last: a folder without one is not a run (``--resume`` refuses
    it), and branching into it again completes it; another run's checkpoints are refused."""
    source, _ = smoke_run
    checkpoint, steps = _oldest_checkpoint(source)
    config = dataclasses.replace(smoke_config, total_timesteps=steps * 10)
    folder = tmp_path / "half"
    branch_run(config, folder, checkpoint)
    (folder / run_folder.CONFIG).unlink()  # as if stopped just before writing it
    manifest.forget(folder, folder / run_folder.CONFIG)
    with pytest.raises(FileNotFoundError, match="nothing to resume"):
        train(config, folder, resume=True, progress_bar=False)
    assert branch_run(config, folder, checkpoint) == steps
    assert run_folder.resume_point(folder)[2] == steps
    # A folder holding some other checkpoint is not merged into.
    other = tmp_path / "other"
    (other / "checkpoints").mkdir(parents=True)
    (other / "checkpoints" / "model_999_steps.zip").write_bytes(b"an older run's")
    with pytest.raises(FileExistsError, match=r"model_999_steps\.zip"):
        branch_run(config, other, checkpoint)


def test_a_new_best_must_beat_only_the_branchs_own_evaluations() -> None:
    """The copied rows are the source's task: their best would stand over every evaluation
    of the branch's (v6's 1510.9 against v8's task, whose runs stay under 1250)."""
    history = {"timesteps": np.array([100, 200, 300]),
               "results": np.array([[50.0, 70.0], [900.0, 1100.0], [10.0, 30.0]]),
               "ep_lengths": np.full((3, 2), 50)}
    evaluation = MetricsEval.__new__(MetricsEval)  # restore() needs no environment
    evaluation.restore(history)
    assert evaluation.best_mean_reward == 1000.0
    evaluation.restore(history, best_after=200)
    assert evaluation.best_mean_reward == 20.0
    evaluation.best_mean_reward = -np.inf
    evaluation.restore(history, best_after=300)  # nothing of its own yet
    assert evaluation.best_mean_reward == -np.inf


def test_the_cli_does_not_branch_and_resume_at_once(smoke_run: SmokeRun,
                                                    capsys: pytest.CaptureFixture) -> None:
    checkpoint, _ = _oldest_checkpoint(smoke_run[0])
    with pytest.raises(SystemExit) as exited:
        main(["train", "--run-dir", str(smoke_run[0]), "--resume",
              "--branch-from", str(checkpoint)])
    assert exited.value.code == 2
    assert "--branch-from starts a new run" in capsys.readouterr().err


def test_the_cli_branches_with_its_budget_and_reports_a_refusal(
        smoke_run: SmokeRun, tmp_path: Path, capsys: pytest.CaptureFixture,
        load_script: LoadScript) -> None:
    checkpoint, steps = _oldest_checkpoint(smoke_run[0])
    folder = tmp_path / "cli"
    assert main(["train", "--config", "smoke_ppo", "--run-dir", str(folder), "--branch-from",
                 str(checkpoint), "--total-timesteps", str(steps * 3), "--no-progress"]) == 0
    assert run_folder.resume_point(folder)[2] == steps * 3  # past the config's 256
    meta = run_folder.read_meta(folder)
    assert meta["branched_from"]["changed"]["total_timesteps"][1] == steps * 3
    # The learning curve marks the branch point (and nothing on an unbranched run).
    curve = load_script("scripts/learning_curve.py")
    assert curve._branch_point(folder) == steps and curve._branch_point(smoke_run[0]) is None
    capsys.readouterr()
    with pytest.raises(SystemExit) as exited:  # a clear message, not a traceback
        main(["train", "--config", "smoke_ppo", "--run-dir", str(folder), "--branch-from",
              str(checkpoint), "--total-timesteps", str(steps * 4)])
    assert exited.value.code == 2
    err = capsys.readouterr().err
    assert "--branch-from:" in err and "holds a run" in err and "Traceback" not in err
