"""scripts/envelope_select.py: checkpoints compared on envelope groups, the choice into best/."""

from __future__ import annotations

import importlib.util
import json
import shutil
from pathlib import Path
from typing import Any

import pytest
from stable_baselines3.common.base_class import BaseAlgorithm

from train import manifest, protocol, run_folder

REPO = Path(__file__).resolve().parents[2]
SmokeRun = tuple[Path, BaseAlgorithm]


def _script() -> Any:
    spec = importlib.util.spec_from_file_location("envelope_select",
                                                  REPO / "scripts" / "envelope_select.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _fabricated(falls: dict[int, dict[str, int]], calls: list) -> Any:
    """A ``run_protocol`` stand-in: a model falls in each group as often as ``falls`` says for
    its step count, with a yaw-rate error of 0.1 rad/s plus 0.01 a fall."""
    def run_protocol(spec: protocol.PolicySpec, env_id: str, groups: Any, episodes: int,
                     seed: int, workers: int) -> dict[str, list[protocol.EpisodeResult]]:
        steps = run_folder.model_timesteps(Path(spec.path))
        calls.append((steps, env_id, tuple(g.name for g in groups), episodes, seed))
        return {g.name: [protocol.EpisodeResult(
                    fell=k < falls[steps][g.name], vx_error_mps=0.05, vy_error_mps=0.05,
                    wz_error_radps=0.1 + 0.01 * falls[steps][g.name], length_s=20.0,
                    seed=seed + k) for k in range(episodes)] for g in groups}
    return run_protocol


def test_the_candidate_with_fewest_falls_goes_into_best(smoke_run: SmokeRun, tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch,
                                                        capsys: pytest.CaptureFixture) -> None:
    folder = tmp_path / "run"
    shutil.copytree(smoke_run[0], folder)
    script = _script()
    # The smoke run's checkpoints are at 128 and 256 steps; the final save is at 256.
    calls: list = []
    falls = {128: {"commands": 0, "steps": 1}, 256: {"commands": 2, "steps": 3}}
    monkeypatch.setattr(protocol, "run_protocol", _fabricated(falls, calls))
    table = tmp_path / "table.json"
    assert script.main([str(folder), "--every", "128", "--groups", "commands", "steps",
                        "--episodes", "10", "--seed", "2000", "--out", str(table),
                        "--choose"]) == 0
    # Each candidate on the same seed block and groups: checkpoints 128 and 256, the final.
    assert [c[0] for c in calls] == [128, 256, 256]
    assert {c[2:] for c in calls} == {(("commands", "steps"), 10, 2000)}
    written = json.loads(table.read_text())
    assert [(r["candidate"], r["falls"]) for r in written["rows"]] == [
        ("checkpoint 128", 1), ("checkpoint 256", 5), ("final", 5)]
    assert written["rows"][1]["steps"]["yaw_rate_error_radps"] == pytest.approx(0.13)
    best = folder / run_folder.BEST_MODEL
    stats = best.with_name(run_folder.VECNORMALIZE)
    model_128, stats_128, _ = run_folder.checkpoint_files(folder, 128)
    assert best.read_bytes() == model_128.read_bytes()
    assert stats.read_bytes() == stats_128.read_bytes()
    assert run_folder.valid_pair(folder, best, stats)
    manifest.check(folder, best, stats, folder / run_folder.META)
    chosen = run_folder.read_meta(folder)["best_selection"]
    assert (chosen["timesteps"], chosen["falls"], chosen["first_seed"]) == (128, 1, 2000)
    assert "checkpoint 128" in capsys.readouterr().out

    # From the table, without evaluating again, another choice: the later checkpoint now
    # falls less (a tie on falls goes to the lower yaw-rate error).
    for row in written["rows"]:
        row["falls"] = 1 if row["candidate"] == "checkpoint 256" else 4
    table.write_text(json.dumps(written))
    calls.clear()
    assert script.main([str(folder), "--choose", "--table", str(table)]) == 0
    assert calls == []
    assert run_folder.model_timesteps(best) == 256
    assert run_folder.valid_pair(folder, best, stats)
    assert run_folder.read_meta(folder)["best_selection"]["source"] == "checkpoint 256"


def test_bad_input_is_refused(smoke_run: SmokeRun, tmp_path: Path) -> None:
    script = _script()
    with pytest.raises(SystemExit):  # not an envelope group
        script.main([str(smoke_run[0]), "--groups", "commands", "stairs"])
    with pytest.raises(SystemExit):  # a table is only read to choose
        script.main([str(smoke_run[0]), "--table", str(tmp_path / "t.json")])
