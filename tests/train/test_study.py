"""The study: its file's trials, the figure script on fabricated run folders, the evaluation's
per-episode metrics."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from train.eval_metrics import MetricsEval
from train.study import load_study

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "study_figure.py"


def test_the_shipped_study_has_both_configs_three_seeds_and_one_budget() -> None:
    name, trials = load_study(REPO / "train" / "studies" / "wbc_vs_joint.yaml")
    assert name == "wbc_vs_joint"
    assert sorted({t.config.env.id for t in trials}) == ["BonnieJointWalk-v2", "BonnieWalk-v2"]
    assert len(trials) == 6 and {t.config.seed for t in trials} == {0, 1, 2}
    assert {t.config.total_timesteps for t in trials} == {3_000_000}
    assert len({t.folder for t in trials}) == 6
    # The two arms differ in their environment only.
    wbc = next(t.config for t in trials if t.base == "walk_v2_ppo_study")
    joint = next(t.config for t in trials if t.base == "joint_ppo")
    assert wbc.algo_kwargs == joint.algo_kwargs and wbc.policy_kwargs == joint.policy_kwargs
    assert (wbc.eval_every, wbc.eval_episodes, wbc.curriculum) == (
        joint.eval_every, joint.eval_episodes, joint.curriculum)


def test_the_sweep_gives_both_arms_the_same_learning_rates() -> None:
    """The sweep before the study: each arm at each learning rate, one seed, a third of the
    study's budget; nothing else differs between the arms' trials but the env."""
    _, trials = load_study(REPO / "train" / "studies" / "wbc_vs_joint_sweep.yaml")
    rates = {base: sorted(t.config.algo_kwargs["learning_rate"] for t in trials
                          if t.base == base) for base in ("walk_v2_ppo_study", "joint_ppo")}
    assert rates["walk_v2_ppo_study"] == rates["joint_ppo"] == [0.0001, 0.0003]
    assert {t.config.total_timesteps for t in trials} == {1_000_000}
    assert {t.config.seed for t in trials} == {0} and len({t.folder for t in trials}) == 4
    assert all(f"learning_rate={t.config.algo_kwargs['learning_rate']}" in t.name
               for t in trials)


def test_a_bad_study_file_names_its_fault(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("configs: [joint_ppo]\nseeds: []\n")
    with pytest.raises(ValueError, match="seeds"):
        load_study(bad)
    bad.write_text("configs: [joint_ppo]\nseeds: [0]\ngrid:\n  env.n_envs: [0]\n")
    with pytest.raises(ValueError, match=r"trial joint_ppo_n_envs=0_seed=0: .*n_envs"):
        load_study(bad)
    bad.write_text("configs: [joint_ppo]\nseeds: [0]\nbudget: 3\n")
    with pytest.raises(ValueError, match="unknown keys"):
        load_study(bad)


def _fabricate(folder: Path, falls: list[float], errors: list[float], final_falls: int,
               shift: int = 0) -> None:
    """A run folder with four evaluations of 10 episodes (every 100k steps, plus ``shift``)
    and a 100-episode selection."""
    steps = np.array([100_000, 200_000, 300_000, 400_000]) + shift
    n = len(steps)
    rng = np.random.default_rng(0)
    (folder / "eval").mkdir(parents=True)
    np.savez(folder / "eval" / "evaluations.npz", timesteps=steps,
             results=rng.uniform(100, 200, size=(n, 10)), ep_lengths=np.full((n, 10), 1000),
             falls=np.array([[1.0] * round(10 * f) + [0.0] * (10 - round(10 * f))
                             for f in falls]),
             forward_error_mps=np.repeat(np.array(errors)[:, None], 10, axis=1),
             elapsed_s=steps / 500.0)
    (folder / "select").mkdir()
    (folder / "select" / "selection.json").write_text(json.dumps({
        "chosen": "best", "candidates": [
            {"name": "final", "episodes": 100, "falls": 50, "forward_error_mps": 0.5,
             "mean_return": 1.0, "timesteps": 400_000},
            {"name": "best", "episodes": 100, "falls": final_falls, "forward_error_mps": 0.08,
             "mean_return": 900.0, "timesteps": 300_000}]}))


def test_the_figure_script_draws_and_tabulates_fabricated_runs(tmp_path: Path) -> None:
    study = tmp_path / "study"
    # Reaches both targets at 300k steps (seed mean), the other never.
    _fabricate(study / "fast_seed=0", [0.5, 0.2, 0.0, 0.0], [0.3, 0.2, 0.09, 0.05], 2)
    _fabricate(study / "fast_seed=1", [0.6, 0.1, 0.1, 0.0], [0.3, 0.1, 0.08, 0.05], 3)
    _fabricate(study / "slow_seed=0", [0.9, 0.8, 0.5, 0.3], [0.5, 0.4, 0.3, 0.09], 30)
    # Falls in every episode, tracking "well" until it falls: no forward target.
    _fabricate(study / "down_seed=0", [1.0, 1.0, 1.0, 1.0], [0.05, 0.05, 0.05, 0.05], 100)
    out = tmp_path / "docs" / "study.png"
    done = subprocess.run([sys.executable, str(SCRIPT), "--study", str(study), "--out",
                           str(out)], capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert out.stat().st_size > 10_000
    rows = {line.split("|")[1].strip(): line for line in out.with_suffix(".md").read_text()
            .splitlines()[2:]}
    cells = {name: [cell.strip() for cell in row.split("|")[3:8]] for name, row in rows.items()}
    # Each target apart, then both: "slow" meets the forward error at 400k, never the falls.
    assert cells["fast"][:3] == ["0.30 M", "0.30 M", "0.30 M"]
    assert cells["slow"][:3] == ["not within budget (0.40 M)", "0.40 M",
                                 "not within budget (0.40 M)"]
    assert cells["fast"][3] == "2, 3" and cells["slow"][3] == "30"
    assert cells["down"][:3] == ["not within budget (0.40 M)"] * 3
    # Final falls pooled over the seeds, with the Wilson interval of 5 in 200.
    assert "5/200 = 2.5 %" in rows["fast"] and "[1.1, 5.7]" in rows["fast"]
    assert "30/100 = 30.0 %" in rows["slow"]


def _task(folder: Path, falls: int, yaw_error: float) -> None:
    """The ``--protocol task --out`` JSON of an independent 100-episode evaluation."""
    (folder / "finish").mkdir(parents=True, exist_ok=True)
    (folder / "finish" / "task_100.json").write_text(json.dumps({"title": "t", "rows": [
        {"group": "task", "episodes": 100, "falls": falls, "vx_error_mps": 0.2,
         "wz_error_radps": yaw_error, "vx_mean_error_mps": 0.05,
         "wz_mean_error_radps": yaw_error / 2}]}))


def test_the_independent_evaluation_is_a_second_table_of_every_seed(tmp_path: Path) -> None:
    study = tmp_path / "study"
    _fabricate(study / "fast_seed=0", [0.5, 0.2, 0.0, 0.0], [0.3, 0.2, 0.09, 0.05], 2)
    _fabricate(study / "fast_seed=1", [0.6, 0.1, 0.1, 0.0], [0.3, 0.1, 0.08, 0.05], 3)
    _fabricate(study / "slow_seed=0", [0.9, 0.8, 0.5, 0.3], [0.5, 0.4, 0.3, 0.09], 30)
    _task(study / "fast_seed=0", 4, 0.1)
    out = tmp_path / "study.png"
    command = [sys.executable, str(SCRIPT), "--study", str(study), "--out", str(out)]
    done = subprocess.run(command, capture_output=True, text=True)
    # One seed evaluated and two not: refused, naming the two, before anything is drawn.
    assert done.returncode != 0 and not out.exists()
    assert "fast_seed=1" in done.stderr and "slow_seed=0" in done.stderr
    _task(study / "fast_seed=1", 6, 0.3)
    _task(study / "slow_seed=0", 40, 0.5)
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    text = out.with_suffix(".md").read_text()
    first, second = text.split("other seeded episodes")
    assert "4/100" not in first
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]]
            for line in second.splitlines() if line.startswith("| fast") or
            line.startswith("| slow")}
    assert rows["fast"][:3] == ["task", "4/100, 6/100", "10/200 = 5.0 % [2.7, 9.0]"]
    assert rows["fast"][3] == "190"  # the errors are the standing episodes'
    assert rows["fast"][5] == "0.200 +- 0.100" and rows["fast"][6] == "0.050 / 0.100"
    assert rows["slow"][1:3] == ["40/100", "40/100 = 40.0 % [30.9, 49.8]"]
    assert "walking envelope" not in text  # no trial has that table


def test_protocol_tables_of_different_groups_are_refused(tmp_path: Path) -> None:
    study = tmp_path / "study"
    for seed in (0, 1):
        _fabricate(study / f"joint_ppo_seed={seed}", [0.5, 0.2, 0.0, 0.0],
                   [0.3, 0.2, 0.09, 0.05], 2)
        _task(study / f"joint_ppo_seed={seed}", 4, 0.1)
    path = study / "joint_ppo_seed=1" / "finish" / "task_100.json"
    original = path.read_text()
    path.write_text(original.replace('"task"', '"rough"'))
    command = [sys.executable, str(SCRIPT), "--study", str(study), "--out",
               str(tmp_path / "x.png")]
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode != 0 and "different groups" in done.stderr
    # The same groups, but one seed's episodes ran 10 s: not pooled with the 20 s ones.
    path.write_text(original.replace('"title": "t"', '"title": "policy p on E, 10 s"'))
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode != 0 and "different settings" in done.stderr
    assert not (tmp_path / "x.png").exists()


@pytest.mark.parametrize("damage", ["no_eval", "no_metrics", "no_selection", "ragged"])
def test_the_figure_script_fails_loudly_on_missing_data(tmp_path: Path, damage: str) -> None:
    study = tmp_path / "study"
    folder = study / "joint_ppo_seed=0"
    _fabricate(folder, [0.5, 0.2, 0.0, 0.0], [0.3, 0.2, 0.09, 0.05], 2)
    path = folder / "eval" / "evaluations.npz"
    if damage == "no_eval":
        path.unlink()
    elif damage == "no_selection":
        (folder / "select" / "selection.json").unlink()
    else:
        with np.load(path) as data:
            arrays = {k: data[k] for k in data.files}
        if damage == "no_metrics":
            del arrays["falls"]
        else:
            arrays["elapsed_s"] = arrays["elapsed_s"][:2]
        np.savez(path, **arrays)
    done = subprocess.run([sys.executable, str(SCRIPT), "--study", str(study), "--out",
                           str(tmp_path / "x.png")], capture_output=True, text=True)
    assert done.returncode != 0
    assert "StudyDataError" in done.stderr and "joint_ppo_seed=0" in done.stderr
    assert not (tmp_path / "x.png").exists()


def test_metrics_eval_records_falls_errors_and_the_clock() -> None:
    clock = iter([10.0, 25.0])
    callback = MetricsEval.__new__(MetricsEval)  # the recording alone, without an env
    callback.clock = lambda: next(clock)
    callback.__dict__.update(evaluations_falls=[], evaluations_forward_error=[],
                             evaluations_elapsed_s=[], elapsed_before_s=100.0, _falls=[],
                             _errors=[], _running={}, _is_success_buffer=[])
    callback._start_s = callback.clock()
    info = {"command": np.array([0.5, 0, 0]), "velocity_heading": np.array([0.3, 0, 0])}
    callback._log_success_callback({"info": info, "i": 0, "done": False}, {})
    callback._log_success_callback({"info": {**info, "velocity_heading": np.array([0.4, 0, 0]),
                                             "fall": True}, "i": 0, "done": True}, {})
    callback._log_success_callback({"info": {**info, "unstable": True}, "i": 0, "done": True},
                                   {})
    assert callback._falls == [1.0, 1.0]
    assert callback._errors[0] == pytest.approx(0.15) and math.isnan(callback._errors[1])
    history = {"timesteps": np.array([5]), "results": np.array([[1.0, 2.0]]),
               "ep_lengths": np.array([[3, 4]])}
    callback.restore(history)  # an old history: metric rows of NaN, the clock from 0
    assert np.isnan(callback.evaluations_falls).all() and callback.elapsed_before_s == 0.0


def test_the_learning_curve_script_draws_a_run_and_its_running_mean(
        tmp_path: Path, load_script: Callable[[str], ModuleType]) -> None:
    running_mean = load_script("scripts/learning_curve.py").running_mean
    np.testing.assert_allclose(running_mean(np.array([1.0, 2.0, 3.0, 10.0]), 2),
                               [1.0, 1.5, 2.5, 6.5])
    np.testing.assert_allclose(running_mean(np.array([np.nan, 2.0, np.nan, 4.0]), 2),
                               [np.nan, 2.0, 2.0, 4.0])
    run = tmp_path / "run"
    (run / "eval").mkdir(parents=True)
    n, rng = 12, np.random.default_rng(0)
    np.savez(run / "eval" / "evaluations.npz", timesteps=np.arange(1, n + 1) * 200_000,
             results=rng.normal(500, 100, (n, 10)), ep_lengths=np.full((n, 10), 1000),
             falls=rng.random((n, 10)) < 0.3, forward_error_mps=rng.random((n, 10)) * 0.1,
             elapsed_s=np.arange(1, n + 1) * 300.0)
    out = tmp_path / "curve.png"
    done = subprocess.run([sys.executable, str(REPO / "scripts" / "learning_curve.py"),
                           str(run), "--out", str(out)], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    import imageio.v2 as imageio

    image = imageio.imread(out)
    assert image.shape[0] > 200 and image.shape[1] > 800 and image.std() > 5.0
    # Beside another run: its dashed mean is drawn in the second colour (C1, orange), which
    # the single run's figure has nowhere.
    done = subprocess.run([sys.executable, str(REPO / "scripts" / "learning_curve.py"),
                           str(run), "--compare", str(run), "--out", str(tmp_path / "b.png")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr

    def orange(picture: np.ndarray) -> int:
        rgb = picture[..., :3].astype(int)
        return int(((rgb[..., 0] > 230) & (abs(rgb[..., 1] - 127) < 30) & (rgb[..., 2] < 40)).sum())

    assert orange(image) == 0 and orange(imageio.imread(tmp_path / "b.png")) > 100


def test_the_figure_script_refuses_seeds_evaluated_on_different_grids(tmp_path: Path) -> None:
    """A seed resumed off the evaluation grid (evaluating at 142,960, ...) shares no step with
    its siblings after the resume: the mean would silently drop those evaluations."""
    study = tmp_path / "study"
    _fabricate(study / "joint_ppo_seed=0", [0.5, 0.2, 0.0, 0.0], [0.3, 0.2, 0.09, 0.05], 2)
    _fabricate(study / "joint_ppo_seed=1", [0.5, 0.2, 0.0, 0.0], [0.3, 0.2, 0.09, 0.05], 2)
    path = study / "joint_ppo_seed=1" / "eval" / "evaluations.npz"
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["timesteps"] = np.array([100_000, 142_960, 242_960, 342_960])
    np.savez(path, **arrays)
    done = subprocess.run([sys.executable, str(SCRIPT), "--study", str(study), "--out",
                           str(tmp_path / "x.png")], capture_output=True, text=True)
    assert done.returncode != 0
    assert "StudyDataError" in done.stderr and "joint_ppo_seed=1" in done.stderr
    assert "off its grid" in done.stderr and "joint_ppo_seed=0" not in done.stderr


def test_the_figure_script_skips_an_evaluation_a_seed_missed(tmp_path: Path) -> None:
    """A kill during an evaluation can leave one seed without it: the mean skips that step
    (and says so), it does not refuse the config."""
    study = tmp_path / "study"
    _fabricate(study / "joint_ppo_seed=0", [0.5, 0.2, 0.0, 0.0], [0.3, 0.2, 0.09, 0.05], 2)
    _fabricate(study / "joint_ppo_seed=1", [0.5, 0.2, 0.0, 0.0], [0.3, 0.2, 0.09, 0.05], 2)
    path = study / "joint_ppo_seed=1" / "eval" / "evaluations.npz"
    with np.load(path) as data:
        arrays = {k: np.delete(data[k], 2, axis=0) for k in data.files}  # no 300k
    np.savez(path, **arrays)
    done = subprocess.run([sys.executable, str(SCRIPT), "--study", str(study), "--out",
                           str(tmp_path / "x.png")], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "[300000] missing in some seed" in done.stderr
