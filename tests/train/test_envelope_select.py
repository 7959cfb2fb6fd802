"""scripts/envelope_select.py: checkpoints compared on envelope groups, the choice into best/."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest
from stable_baselines3.common.base_class import BaseAlgorithm

from train import manifest, protocol, run_folder

from script_loading import LoadScript

SmokeRun = tuple[Path, BaseAlgorithm]


def _fabricated(falls: dict[int, dict[str, int]], calls: list,
                streams_seen: list | None = None) -> Any:
    """A ``run_protocol`` stand-in: a model falls in each group as often as ``falls`` says for
    its step count, with a yaw-rate error of 0.1 rad/s plus 0.01 a fall; the command streams
    it was asked for go into ``streams_seen``."""
    def run_protocol(spec: protocol.PolicySpec, env_id: str, groups: Any, episodes: int,
                     seed: int, workers: int, streams: Any = None,
                     ) -> dict[str, list[protocol.EpisodeResult]]:
        if streams_seen is not None:
            streams_seen.append(tuple(streams))
        steps = run_folder.model_timesteps(Path(spec.path))
        calls.append((steps, env_id, tuple(g.name for g in groups), episodes, seed))
        return {g.name: [protocol.EpisodeResult(
                    fell=k < falls[steps][g.name], vx_error_mps=0.05, vy_error_mps=0.05,
                    wz_error_radps=0.1 + 0.01 * falls[steps][g.name], length_s=20.0,
                    seed=seed + k) for k in range(episodes)] for g in groups}
    return run_protocol


def test_the_candidate_with_fewest_falls_goes_into_best(smoke_run: SmokeRun, tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch,
                                                        capsys: pytest.CaptureFixture,
                                                        load_script: LoadScript) -> None:
    folder = tmp_path / "run"
    shutil.copytree(smoke_run[0], folder)
    script = load_script("scripts/envelope_select.py")
    # The smoke run's checkpoints are at 128 and 256 steps; the final save is at 256.
    calls: list = []
    streams: list = []
    falls = {128: {"commands": 0, "steps": 1}, 256: {"commands": 2, "steps": 3}}
    monkeypatch.setattr(protocol, "run_protocol", _fabricated(falls, calls, streams))
    table = tmp_path / "table.json"
    assert script.main([str(folder), "--every", "128", "--groups", "commands", "steps",
                        "--episodes", "10", "--seed", "2000", "--out", str(table),
                        "--choose"]) == 0
    # Each candidate on the same seed block and groups: checkpoints 128 and 256; the final
    # save, at 256 steps too, holds the same weights and is not evaluated again.
    assert [c[0] for c in calls] == [128, 256]
    assert {c[2:] for c in calls} == {(("commands", "steps"), 10, 2000)}
    written = json.loads(table.read_text())
    # Each group on its stream of the full table: steps is the envelope's seventh group.
    names = [g.name for g in protocol.PROTOCOLS["envelope"]]
    expected = (names.index("commands"), names.index("steps"))
    assert expected == (0, 6) and set(streams) == {expected}
    assert written["streams"] == list(expected)
    # --streams repeats an older selection's (each group on its position in --groups).
    assert script.main([str(folder), "--every", "128", "--groups", "commands", "steps",
                        "--episodes", "10", "--streams", "0", "1"]) == 0
    assert streams[-1] == (0, 1)
    calls.clear()
    assert [(r["candidate"], r["falls"]) for r in written["rows"]] == [
        ("checkpoint 128", 1), ("checkpoint 256", 5)]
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

    # From the table, without evaluating again, other choices. A tie on falls goes to the
    # lower mean yaw-rate error.
    for row in written["rows"]:
        row["falls"] = 4
    written["rows"][1]["commands"]["yaw_rate_error_radps"] = 0.01
    table.write_text(json.dumps(written))
    calls.clear()
    assert script.main([str(folder), "--choose", "--table", str(table)]) == 0
    assert calls == []
    assert run_folder.model_timesteps(best) == 256
    assert run_folder.valid_pair(folder, best, stats)
    chosen = run_folder.read_meta(folder)["best_selection"]
    assert chosen["source"] == "checkpoint 256"
    assert (chosen["episodes"], chosen["episodes_per_group"]) == (20, 10)  # 2 groups x 10

    # The final save, when it wins (a row of it, as a run stopped between checkpoints has),
    # goes in with its own files.
    final_row = {**written["rows"][1], "candidate": "final",
                 "model": str(folder / run_folder.MODEL), "falls": 0}
    written["rows"].append(final_row)
    table.write_text(json.dumps(written))
    assert script.main([str(folder), "--choose", "--table", str(table)]) == 0
    assert best.read_bytes() == (folder / run_folder.MODEL).read_bytes()
    assert stats.read_bytes() == (folder / run_folder.VECNORMALIZE).read_bytes()
    assert run_folder.read_meta(folder)["best_selection"]["source"] == "final"

    # A table whose row no longer matches its file (the step count it was evaluated at) is
    # refused, and best/ stays as it was.
    final_row["timesteps"] = 999
    table.write_text(json.dumps(written))
    before = best.read_bytes()
    with pytest.raises(SystemExit, match="999 steps"):
        script.main([str(folder), "--choose", "--table", str(table)])
    assert best.read_bytes() == before


def test_every_group_fallen_loses_the_tie_and_writes_strict_json(
        smoke_run: SmokeRun, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        load_script: LoadScript) -> None:
    folder = tmp_path / "run"
    shutil.copytree(smoke_run[0], folder)
    falls = {128: {"steps": 10}, 256: {"steps": 0}}
    calls: list = []
    fabricated = _fabricated(falls, calls)

    def all_fallen_at_128(spec: Any, env_id: str, groups: Any, **kwargs: Any) -> Any:
        results = fabricated(spec, env_id, groups, **kwargs)
        if run_folder.model_timesteps(Path(spec.path)) == 128:
            for rows in results.values():
                for row in rows:
                    row.wz_error_radps = float("nan")
        return results

    monkeypatch.setattr(protocol, "run_protocol", all_fallen_at_128)
    table = tmp_path / "table.json"
    script = load_script("scripts/envelope_select.py")
    assert script.main([str(folder), "--every", "128", "--groups", "steps", "--episodes", "10",
                        "--out", str(table), "--choose"]) == 0
    # The final save is at 256 like the last checkpoint: evaluated once, not twice.
    assert [c[0] for c in calls] == [128, 256]
    written = json.loads(table.read_text(), parse_constant=lambda name: pytest.fail(name))
    assert written["rows"][0]["steps"]["yaw_rate_error_radps"] is None
    assert run_folder.model_timesteps(folder / run_folder.BEST_MODEL) == 256


def test_bad_input_is_refused(smoke_run: SmokeRun, tmp_path: Path,
                              capsys: pytest.CaptureFixture, load_script: LoadScript) -> None:
    script = load_script("scripts/envelope_select.py")
    run = str(smoke_run[0])
    for argv, message in (
            ([run, "--groups", "commands", "stairs"], "unknown groups ['stairs']"),
            ([run, "--every", "0"], "expected integers >= 1"),
            ([run, "--groups", "commands", "steps", "--streams", "0"],
             "--streams: expected 2 stream numbers"),
            ([run, "--episodes", "0"], "expected integers >= 1"),
            ([run, "--also", "77"], "no valid checkpoint at steps [77]"),
            ([run, "--table", str(tmp_path / "t.json")], "--table is for --choose")):
        with pytest.raises(SystemExit):
            script.main(argv)
        assert message in capsys.readouterr().err
    (tmp_path / "t.json").write_text("{not json")
    with pytest.raises(SystemExit, match="not a table"):
        script.main([run, "--choose", "--table", str(tmp_path / "t.json")])
    (tmp_path / "t.json").write_text(json.dumps({
        "env": "BonnieWalk-v4", "seed": 0, "episodes": 1, "groups": ["steps"],
        "rows": [{"candidate": "final", "model": "x", "timesteps": 1, "falls": 0}]}))
    with pytest.raises(SystemExit, match="measured on BonnieWalk-v4"):
        script.main([run, "--choose", "--table", str(tmp_path / "t.json")])
