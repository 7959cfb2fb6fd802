"""train.selection: the Wilson interval, the choice of best/, the files it writes."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from stable_baselines3.common.base_class import BaseAlgorithm

import train.selection as selection
from train import atomic, manifest, run_folder
from train.__main__ import main
from train.selection import select_best, wilson_interval

SmokeRun = tuple[Path, BaseAlgorithm]


def _wilson_by_roots(k: int, n: int, z: float = selection.Z_95) -> tuple[float, float]:
    """The interval as the two roots in p of (k/n - p)^2 = z^2 p (1 - p) / n."""
    phat = k / n
    roots = np.roots([1 + z * z / n, -(2 * phat + z * z / n), phat * phat])
    return float(min(roots.real)), float(max(roots.real))


@pytest.mark.parametrize(("k", "n"), [(0, 100), (5, 100), (6, 100), (1, 5), (100, 100)])
def test_wilson_interval_matches_its_definition(k: int, n: int) -> None:
    low, high = wilson_interval(k, n)
    want = _wilson_by_roots(k, n)
    assert low == pytest.approx(max(0.0, want[0]), abs=1e-9)
    assert high == pytest.approx(min(1.0, want[1]), abs=1e-9)


def test_wilson_interval_separates_0_from_5_percent_at_100_episodes() -> None:
    assert wilson_interval(0, 100) == pytest.approx((0.0, 0.036994), abs=1e-6)  # z²/(n+z²)
    assert wilson_interval(5, 100) == pytest.approx((0.02154, 0.11175), abs=1e-5)
    # Each excludes the other's rate: 0 falls in 100 rules out a 5 % policy, 5 rule out 0 %.
    assert wilson_interval(0, 100)[1] < 0.05 and wilson_interval(5, 100)[0] > 0.0
    assert wilson_interval(0, 5)[1] > 0.4  # 5 episodes: 0 falls says little


@pytest.mark.parametrize(("k", "n"), [(-1, 10), (11, 10), (0, 0), (1.0, 10), (True, 10)])
def test_wilson_interval_refuses_bad_counts(k: Any, n: Any) -> None:
    with pytest.raises(ValueError, match=r"failures|trials"):
        wilson_interval(k, n)


@pytest.fixture
def run_copy(smoke_run: SmokeRun, tmp_path: Path) -> Path:
    copy = tmp_path / "run"
    shutil.copytree(smoke_run[0], copy)
    return copy


def _fabricated(falls_by_steps: dict[int, int]) -> Any:
    """An ``_episodes`` stand-in: each model falls as often as its step count says."""
    def episodes(model: str, env_id: str, env_kwargs: dict, seed: int, count: int,
                 seconds: float) -> list[dict[str, Any]]:
        falls = falls_by_steps[run_folder.model_timesteps(Path(model))]
        return [{"fell": seed + i - selection.SELECTION_SEED < falls,
                 "episode_return": 10.0 - falls, "vx_error_mps": 0.1}
                for i in range(count)]
    return episodes


def test_selection_picks_the_checkpoint_that_falls_less(run_copy: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    # The smoke run's checkpoints are at 128 and 256 steps (final and best are one of them).
    monkeypatch.setattr(selection, "_episodes", _fabricated({128: 0, 256: 5}))
    results = select_best(run_copy, last=5, episodes=100, workers=1, verbose=False)
    assert [r.timesteps for r in results] == [128, 256]
    assert (results[0].falls, results[1].falls) == (0, 5)
    best = run_copy / run_folder.BEST_MODEL
    checkpoint, stats, _ = run_folder.checkpoint_files(run_copy, 128)
    assert best.read_bytes() == checkpoint.read_bytes()
    assert (run_copy / "best" / run_folder.VECNORMALIZE).read_bytes() == stats.read_bytes()
    assert run_folder.valid_pair(run_copy, best, run_copy / "best" / run_folder.VECNORMALIZE)

    table = json.loads((run_copy / selection.SELECTION_JSON).read_text())
    assert table["chosen"] == results[0].name and table["episodes"] == 100
    worse = table["candidates"][1]
    assert (worse["fall_rate_ci95_low"], worse["fall_rate_ci95_high"]) == pytest.approx(
        wilson_interval(5, 100))
    csv_lines = (run_copy / selection.SELECTION_CSV).read_text().splitlines()
    assert csv_lines[0].startswith("name,timesteps,episodes,falls,fall_rate,")
    assert len(csv_lines) == 3
    manifest.check(run_copy, run_copy / selection.SELECTION_JSON,
                   run_copy / selection.SELECTION_CSV, run_copy / run_folder.META)
    chosen = run_folder.read_meta(run_copy)["best_selection"]
    assert chosen["timesteps"] == 128 and chosen["falls"] == 0
    assert not list(run_copy.rglob(f"*{atomic.TEMPORARY_MARK}*"))

    # The other way round, the later checkpoint wins: the choice follows the falls.
    monkeypatch.setattr(selection, "_episodes", _fabricated({128: 3, 256: 1}))
    assert select_best(run_copy, episodes=20, workers=1, verbose=False)[0].timesteps == 256
    assert run_folder.model_timesteps(best) == 256


def test_a_failed_copy_never_pairs_a_model_with_other_statistics(
        run_copy: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(selection, "_episodes", _fabricated({128: 0, 256: 5}))
    best = run_copy / run_folder.BEST_MODEL
    if run_folder.model_timesteps(best) == 128:  # make the copy necessary
        monkeypatch.setattr(selection, "_episodes", _fabricated({128: 5, 256: 0}))
    original = atomic.write_bytes

    def dies_on_the_model(path: Any, data: bytes) -> None:
        if Path(path) == best:
            raise OSError("disk full")
        original(path, data)

    monkeypatch.setattr(atomic, "write_bytes", dies_on_the_model)
    with pytest.raises(OSError, match="disk full"):
        select_best(run_copy, episodes=4, workers=1, verbose=False)
    # The statistics were replaced, the model was not: the pair is refused, not mixed.
    assert not run_folder.valid_pair(run_copy, best, run_copy / "best" / run_folder.VECNORMALIZE)
    # ... and the run does not count as selected (the table of the earlier selection is
    # still there, but best/ no longer holds its winner): a study runs the selection again.
    final_steps = run_folder.resume_point(run_copy)[2]
    assert not selection.covers(run_copy, final_steps)
    monkeypatch.setattr(atomic, "write_bytes", original)
    select_best(run_copy, episodes=4, workers=1, verbose=False)
    assert run_folder.valid_pair(run_copy, best, run_copy / "best" / run_folder.VECNORMALIZE)
    assert selection.covers(run_copy, final_steps)


def test_the_smoke_run_ended_with_a_real_selection(smoke_run: SmokeRun) -> None:
    folder = smoke_run[0]
    table = json.loads((folder / selection.SELECTION_JSON).read_text())
    assert table["episodes"] == 2 and table["seed"] == selection.SELECTION_SEED
    assert {row["timesteps"] for row in table["candidates"]} == {128, 256}
    manifest.check(folder, folder / selection.SELECTION_JSON)


def test_select_command_on_an_existing_run(run_copy: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["select", "--run", str(run_copy), "--episodes", "2", "--last", "1",
                 "--workers", "1"]) == 0
    out = capsys.readouterr().out
    assert "selection over 2 episodes" in out and "<- best/" in out


def test_select_refuses_bad_input(tmp_path: Path, run_copy: Path) -> None:
    with pytest.raises(FileNotFoundError, match="not a run folder"):
        select_best(tmp_path)
    with pytest.raises(ValueError, match="episodes"):
        select_best(run_copy, episodes=0)


def test_a_signal_while_the_workers_start_is_held_until_they_can_be_stopped(
        run_copy: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """SIGTERM while ``map`` starts the pool's workers (a worker started but not yet in the
    executor's table could not be terminated): recorded, then the selection stops as soon as
    ``map`` returns, every worker terminated, no table written, the handler given back."""
    import concurrent.futures
    import multiprocessing
    import os
    import signal

    original_map = concurrent.futures.ProcessPoolExecutor.map
    went_on = []

    def map_signalled(self: Any, *args: Any, **kwargs: Any) -> Any:
        os.kill(os.getpid(), signal.SIGTERM)  # delivered at once, in the middle of map()
        went_on.append(True)  # not reached if the handler raised here
        return original_map(self, *args, **kwargs)  # starts the workers

    monkeypatch.setattr(concurrent.futures.ProcessPoolExecutor, "map", map_signalled)
    table = run_copy / selection.SELECTION_JSON
    table.unlink(missing_ok=True)
    before = signal.getsignal(signal.SIGTERM)
    stopped = selection.stoppable_select_best(run_copy, last=2, episodes=4, workers=2,
                                              verbose=False)
    assert went_on == [True] and stopped == signal.SIGTERM
    assert multiprocessing.active_children() == []
    assert not table.exists()
    assert signal.getsignal(signal.SIGTERM) is before


def test_a_small_selection_runs_in_process_and_a_large_one_starts_a_pool(
        run_copy: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The default ``workers``: a selection of fewer than ``POOL_MIN_STEPS`` policy steps
    (here 2 episodes of 50 steps a candidate) starts no process, one past it starts the pool
    with a worker per core (2 here, whatever the machine: one per environment at most)."""
    import concurrent.futures

    started: list[int] = []

    class NoPool:
        def __init__(self, workers: int, **kwargs: Any) -> None:
            started.append(workers)
            raise RuntimeError("a pool was started")

    monkeypatch.setattr(concurrent.futures, "ProcessPoolExecutor", NoPool)
    monkeypatch.setattr(selection, "_episodes", _fabricated({128: 1, 256: 0}))
    steps = 2 * len(selection.candidates(run_copy, 2)) * 50
    assert steps < selection.POOL_MIN_STEPS
    assert select_best(run_copy, last=2, episodes=2, verbose=False)[0].timesteps == 256
    assert started == []
    monkeypatch.setattr(selection, "POOL_MIN_STEPS", steps)
    monkeypatch.setattr(selection.os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    with pytest.raises(RuntimeError, match="a pool was started"):
        select_best(run_copy, last=2, episodes=2, verbose=False)
    assert started == [2]
