"""The command line as a newcomer meets it: progress lines in a log, outputs under runs/, help
text without reStructuredText, and the versions a run records."""

from __future__ import annotations

import importlib.metadata
import io
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest
from stable_baselines3.common.base_class import BaseAlgorithm

from train import run_folder
from train.__main__ import default_onnx_path, main
from train.progress import ProgressLog

REPO = Path(__file__).resolve().parents[2]


def test_progress_lines_name_steps_rate_and_last_evaluation() -> None:
    now = [100.0]
    history = SimpleNamespace(evaluations_timesteps=[], evaluations_results=[],
                              evaluations_length=[])
    out = io.StringIO()
    log = ProgressLog(1000, 4000, history, out, clock=lambda: now[0])  # type: ignore[arg-type]
    log.num_timesteps = 500  # a resumed run: the rate counts from here
    log._on_training_start()
    for steps in (900, 1000, 1500, 2100):
        now[0] += 10.0
        log.num_timesteps = steps
        if steps == 1500:
            history.evaluations_timesteps.append(1500)
            history.evaluations_results.append([10.0, 20.0])
            history.evaluations_length.append([50, 70])
        log._on_step()
    log._on_training_end()
    lines = out.getvalue().splitlines()
    assert lines == [
        "steps 1,000 / 4,000 (25.0 %), 25 steps/s, 0:00:20 elapsed; no evaluation yet",
        "steps 2,100 / 4,000 (52.5 %), 40 steps/s, 0:00:40 elapsed; last evaluation at 1,500 "
        "steps: return 15.0 +- 5.0, episode 60 steps",
    ]
    with pytest.raises(ValueError, match="every_steps"):
        ProgressLog(0, 10)


def test_training_into_a_pipe_prints_a_line_per_checkpoint(tmp_path: Path) -> None:
    """stdout is a pipe here, as under nohup or a scheduler: lines, not a blank progress bar."""
    result = subprocess.run(
        [sys.executable, "-m", "train", "train", "--config", "smoke_ppo", "--run-dir",
         str(tmp_path / "run")], cwd=REPO, capture_output=True, text=True, timeout=600,
        env={**os.environ, "PYTHONPATH": str(REPO)})
    assert result.returncode == 0, result.stderr
    lines = [line for line in result.stdout.splitlines() if line.startswith("steps ")]
    assert [line.split(",")[0] for line in lines] == ["steps 128 / 256 (50.0 %)",
                                                     "steps 256 / 256 (100.0 %)"]
    assert "; last evaluation at 128 steps: return" in lines[0]
    assert "; last evaluation at 256 steps: return" in lines[1]
    assert f"run folder: {tmp_path / 'run'}" in result.stdout


def test_eval_runs_the_env_the_policy_was_trained_on(smoke_run: tuple[Path, BaseAlgorithm],
                                                      tmp_path: Path) -> None:
    """Without ``--env``, ``eval`` reads the policy's config: a run folder, one of its
    checkpoints, an ONNX file beside a config; a bare file and the scripted walker get v1."""
    from train.config import load_config
    from train.evaluate import trained_env_id

    folder = smoke_run[0]
    trained = load_config(folder / run_folder.CONFIG).env.id
    assert trained != "BonnieWalk-v1"  # or the test could not tell
    args = SimpleNamespace(onnx=None, policy=str(folder), trust_pickle=False)
    assert trained_env_id(args) == trained
    checkpoint = sorted((folder / "checkpoints").glob("*_steps.zip"))[-1]
    assert trained_env_id(SimpleNamespace(onnx=None, policy=str(checkpoint),
                                          trust_pickle=False)) == trained
    (tmp_path / "policy.onnx").write_bytes(b"")
    onnx = SimpleNamespace(onnx=str(tmp_path / "policy.onnx"), policy=None, trust_pickle=False)
    assert trained_env_id(onnx) == "BonnieWalk-v1"
    (tmp_path / run_folder.CONFIG).write_text((folder / run_folder.CONFIG).read_text())
    assert trained_env_id(onnx) == trained
    assert trained_env_id(SimpleNamespace(onnx=None, policy=None, scripted="walk",
                                          trust_pickle=False)) == "BonnieWalk-v1"


def test_export_writes_under_runs_by_default(smoke_run: tuple[Path, BaseAlgorithm],
                                             tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    folder = smoke_run[0]
    assert default_onnx_path(folder) == Path("runs/export") / f"{folder.name}.onnx"
    assert default_onnx_path("runs/a/best/best_model.zip") == Path("runs/export/best_model.onnx")
    monkeypatch.chdir(tmp_path)
    assert main(["export", "--policy", str(folder)]) == 0
    written = tmp_path / "runs" / "export" / f"{folder.name}.onnx"
    assert written.is_file()
    assert f"wrote {Path('runs/export') / written.name}" in capsys.readouterr().out
    assert not list(folder.rglob("*.onnx"))  # nothing written into the policy's folder


@pytest.mark.parametrize("verb", [[], ["train"], ["eval"], ["export"], ["deploy"], ["ship"]])
def test_help_has_no_restructuredtext(verb: list[str],
                                      capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stopped:
        main([*verb, "--help"])
    assert stopped.value.code == 0
    text = capsys.readouterr().out
    assert "usage: python -m train" in text
    assert "``" not in text and ":class:" not in text


def test_meta_records_every_version(smoke_run: tuple[Path, BaseAlgorithm]) -> None:
    recorded = run_folder.read_meta(smoke_run[0])["versions"]
    assert "?" not in recorded.values()
    assert recorded["daqp"] == importlib.metadata.version("daqp")
