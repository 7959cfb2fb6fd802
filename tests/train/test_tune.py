"""train.tune: the grid file, a trial resuming its run folder, and a tiny grid on Ray."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
import yaml

from train import manifest, run_folder
from train.tune import load_grid, run_trial


def _grid(tmp_path: Path, **fields: object) -> Path:
    data = {"name": "tiny", "base": "smoke_ppo", "seeds": [0, 1], "total_timesteps": 128,
            "cpus_per_trial": 1, "runs_dir": str(tmp_path / "runs"),
            "grid": {"algo_kwargs.learning_rate": [0.001, 0.0003]}, **fields}
    path = tmp_path / "grid.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_the_grid_is_configs_times_seeds(tmp_path: Path) -> None:
    name, trials, cpus = load_grid(_grid(tmp_path))
    assert (name, cpus, len(trials)) == ("tiny", 1.0, 4)
    assert {(t.config.algo_kwargs["learning_rate"], t.config.seed) for t in trials} == {
        (0.001, 0), (0.001, 1), (0.0003, 0), (0.0003, 1)}
    assert len({t.folder for t in trials}) == 4  # one run folder each
    assert all(t.folder.parent == (tmp_path / "runs" / "tiny").resolve() for t in trials)
    assert all(t.config.total_timesteps == 128 for t in trials)
    assert trials[0].config.algo_kwargs["n_steps"] == 64  # the rest comes from the base


@pytest.mark.parametrize(("fields", "message"), [
    ({"colour": 1}, "unknown keys"),
    ({"seeds": []}, "seeds"),
    ({"grid": {"algo_kwargs.learning_rate": 0.001}}, "grid"),
    ({"grid": {"eval_episodes": [0]}}, "trial .*eval_episodes"),
    ({"name": "../escape"}, "name"),
])
def test_bad_grids_are_refused(tmp_path: Path, fields: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        load_grid(_grid(tmp_path, **fields))


def test_a_study_file_is_a_grid_of_the_same_trials_and_folders(tmp_path: Path,
                                                                 monkeypatch: pytest.MonkeyPatch
                                                                 ) -> None:
    """`train tune --config wbc_vs_joint` runs the shipped study's trials on Ray: the same
    configs and the same folders as `train study` (absolute, for Ray's workers)."""
    from train.study import load_study

    monkeypatch.chdir(tmp_path)
    name, trials, cpus = load_grid("wbc_vs_joint")
    study_name, study_trials = load_study("wbc_vs_joint")
    assert (name, cpus) == (study_name, 2.0) and len(trials) == len(study_trials) == 6
    for trial, study_trial in zip(trials, study_trials, strict=True):
        assert trial.name == study_trial.name
        assert trial.folder == tmp_path / study_trial.folder and trial.folder.is_absolute()
        assert trial.config == study_trial.config
    assert {t.config.env.id for t in trials} == {"BonnieWalk-v2", "BonnieJointWalk-v2"}


@pytest.mark.parametrize(("fields", "message"), [
    ({"base": "smoke_ppo"}, "not both"),
    ({"cpus_per_trial": 0}, "cpus_per_trial"),
    ({"colour": 1}, "unknown keys"),
])
def test_bad_study_files_are_refused_as_grids(tmp_path: Path, fields: dict,
                                              message: str) -> None:
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump({"configs": ["smoke_ppo"], "seeds": [0], **fields}))
    with pytest.raises(ValueError, match=message):
        load_grid(path)


def test_a_study_trial_run_as_ray_runs_it_is_finished_for_train_study(tmp_path: Path) -> None:
    """One folder, two commands: a study trial trained through `run_trial` (what Ray calls)
    is done for `train study`, which then skips it."""
    from train.study import finished, load_study, run_study

    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump({"name": "tiny", "configs": ["smoke_ppo"], "seeds": [3],
                                    "total_timesteps": 128,
                                    "runs_dir": str(tmp_path / "runs")}))
    _, trials, _ = load_grid(path)
    assert run_trial(trials[0].config, trials[0].folder)["timesteps"] == 128
    _, study_trials = load_study(path)
    assert study_trials[0].folder.resolve() == trials[0].folder
    assert finished(study_trials[0])
    stamp = (trials[0].folder / run_folder.MODEL).stat().st_mtime_ns
    run_study(path)  # skips the finished trial: nothing trained again
    assert (trials[0].folder / run_folder.MODEL).stat().st_mtime_ns == stamp
    assert "resumes" not in run_folder.read_meta(trials[0].folder)


def test_a_trial_resumes_its_run_folder(tmp_path: Path) -> None:
    _, trials, _ = load_grid(_grid(tmp_path, total_timesteps=256, seeds=[0],
                                   grid={"eval_every": [64]}))
    trial = trials[0]
    import dataclasses

    from train.train import train

    # A trial stopped halfway (as a killed one leaves it: a complete save at 128 steps).
    train(dataclasses.replace(trial.config, total_timesteps=128), trial.folder,
          progress_bar=False)
    result = run_trial(trial.config, trial.folder)
    assert result["timesteps"] == 256
    meta = run_folder.read_meta(trial.folder)
    assert [r["at_timesteps"] for r in meta["resumes"]] == [128]
    assert run_trial(trial.config, trial.folder)["timesteps"] == 256  # finished: left alone
    assert len(run_folder.read_meta(trial.folder)["resumes"]) == 1
    # The grid file edited after the trial started: its folder would resume on the old
    # settings beside new trials on the new ones; refused, naming the field. The budget
    # alone may change (a longer study resumes its trials).
    edited = dataclasses.replace(trial.config, eval_episodes=3)
    with pytest.raises(ValueError, match=r"\['eval_episodes'\]"):
        run_trial(edited, trial.folder)
    longer = dataclasses.replace(trial.config, total_timesteps=320)
    assert run_trial(longer, trial.folder)["timesteps"] >= 320


def test_a_trial_killed_before_its_selection_is_not_done(tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    """A kill after the final save but before the end-of-training selection leaves a model at
    the budget and no selection: the trial must not count as finished, and resuming it runs
    the selection without training a step more."""
    import dataclasses

    from train import selection
    from train.study import Trial, finished
    from train.train import train

    _, trials, _ = load_grid(_grid(tmp_path, seeds=[0], grid={"eval_every": [64]}))
    trial = trials[0]
    study_trial = Trial("t", "smoke_ppo", trial.folder, trial.config)
    assert trial.config.select_episodes > 0
    select = selection.select_best

    def killed(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt("killed as the selection starts")

    monkeypatch.setattr(selection, "select_best", killed)
    with pytest.raises(KeyboardInterrupt):
        train(trial.config, trial.folder, progress_bar=False)
    assert run_folder.resume_point(trial.folder)[2] == 128
    assert not (trial.folder / selection.SELECTION_JSON).exists()
    assert not selection.is_complete(trial.folder, trial.config)
    assert not finished(study_trial)
    monkeypatch.setattr(selection, "select_best", select)
    result = run_trial(trial.config, trial.folder)
    assert result["timesteps"] == 128 and "best_fall_rate" in result  # nothing more trained
    assert manifest.matches(trial.folder, trial.folder / selection.SELECTION_JSON)
    assert selection.is_complete(trial.folder, trial.config) and finished(study_trial)
    # A selection older than the last save (a run resumed to a bigger budget, killed again
    # before its selection) is stale.
    longer = dataclasses.replace(trial.config, total_timesteps=256)
    monkeypatch.setattr(selection, "select_best", killed)
    with pytest.raises(KeyboardInterrupt):
        train(longer, trial.folder, resume=True, progress_bar=False, total_timesteps=256)
    monkeypatch.setattr(selection, "select_best", select)
    assert run_folder.resume_point(trial.folder)[2] == 256
    assert not selection.is_complete(trial.folder, longer)
    assert run_trial(longer, trial.folder)["timesteps"] == 256
    assert selection.is_complete(trial.folder, longer)


@pytest.mark.skipif(importlib.util.find_spec("ray") is None,
                    reason='Ray Tune is the optional extra: pip install -e ".[tune]"')
def test_a_tiny_grid_on_ray_writes_run_folders(tmp_path: Path) -> None:
    from train.tune import tune

    grid = _grid(tmp_path, grid={"algo_kwargs.learning_rate": [0.001]})
    results = tune(grid)
    assert sorted(r["timesteps"] for r in results) == [128, 128]
    for result in results:
        folder = Path(result["run_folder"])
        manifest.check(folder, folder / run_folder.CONFIG, folder / run_folder.MODEL)
        assert run_folder.resume_point(folder)[2] == 128
    results = tune(grid)  # run again: restored, nothing trained twice
    assert sorted(r["timesteps"] for r in results) == [128, 128]
