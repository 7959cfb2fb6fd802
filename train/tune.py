"""A grid of training configs x seeds on Ray Tune, locally or on a Ray cluster.

``python -m train tune --config grid.yaml [--address ray://head:10001]``

The grid file names a base config and what to vary::

    name: lr_study                 # the study: trials go to <runs_dir>/<name>/<trial>
    base: walk_ppo                 # a config name in train/configs, or a path
    seeds: [0, 1, 2]
    total_timesteps: 3000000       # optional: overrides the base's budget
    cpus_per_trial: 2              # Ray resources per trial (default 2: the env workers)
    runs_dir: runs/tune            # optional (default runs/tune)
    grid:                          # dotted keys of the config -> values; all combinations
      algo_kwargs.learning_rate: [0.0003, 0.0001]

Each trial is an ordinary training run (``train.train.train``) into its own run folder, named
after its overrides and seed, so everything that reads run folders (eval, select, export,
ship) works on it. A trial whose folder already holds a run resumes it (``--resume``), so a
killed trial, or the whole command run again after a kill, continues from the last complete
checkpoint; a finished trial is not trained again. Ray's own experiment state
(``<runs_dir>/<name>/ray``) is restored too when it exists, so errored and unfinished trials
are rescheduled. On a cluster, ``runs_dir`` must be a path every node sees (a shared file
system): the trials write their run folders there.

A study file (:mod:`train.study`: ``configs`` in place of ``base``, found by name in
``train/studies``) is a grid too: ``python -m train tune --config wbc_vs_joint`` runs that
study's trials on Ray, into the same folders that ``python -m train study`` writes, so either
command continues a study the other started. Its ``cpus_per_trial`` defaults to 2 as here.

Ray is an optional extra: ``pip install -e ".[tune]"``.
"""

from __future__ import annotations

import dataclasses
import itertools
import re
from pathlib import Path
from typing import Any

import yaml

from train.config import TrainConfig, from_dict, load_config

#: Keys a grid file may have.
GRID_KEYS = {"name", "base", "seeds", "total_timesteps", "cpus_per_trial", "runs_dir", "grid"}


@dataclasses.dataclass(frozen=True)
class Trial:
    """One config of the grid with one seed, and the run folder it trains into."""

    name: str
    folder: Path
    config: TrainConfig


def set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    """``data["a"]["b"] = value`` for ``key = "a.b"``."""
    *parents, last = key.split(".")
    for part in parents:
        child = data.setdefault(part, {})
        if not isinstance(child, dict):
            raise ValueError(f"grid: {key!r}: {part!r} is not a mapping in the config")
        data = child
    data[last] = value


def load_grid(path: str | Path) -> tuple[str, list[Trial], float]:
    """Read a grid file, or a study file: ``(study name, trials, cpus per trial)``.

    Every trial's config is built and validated here, so a typo in the grid fails before
    anything starts.

    Raises
    ------
    ValueError
        If the file has unknown keys, no seeds, or a grid entry that is not a list of values,
        or if a trial's config is invalid (the message names the trial).
    """
    from train.study import find_study, load_study

    path = find_study(path)
    data = yaml.safe_load(path.read_text())
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping")
    cpus = data.get("cpus_per_trial", 2)
    if isinstance(cpus, bool) or not isinstance(cpus, (int, float)) or cpus <= 0:
        raise ValueError(f"{path}: cpus_per_trial: expected a positive number, got {cpus!r}")
    if "configs" in data:  # a study file: its trials and folders, as `train study` runs them
        if "base" in data:
            raise ValueError(f"{path}: a grid has one base, a study a list of configs: not both")
        name, study_trials = load_study(path)
        return name, [Trial(t.name, t.folder.resolve(), t.config) for t in study_trials], \
            float(cpus)
    unknown = set(data) - GRID_KEYS
    if unknown:
        raise ValueError(f"{path}: unknown keys {sorted(unknown)}; known: {sorted(GRID_KEYS)}")
    base = load_config(data.get("base", "walk_ppo"))
    name = str(data.get("name", path.stem))
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        raise ValueError(f"{path}: name {name!r}: letters, digits, '_', '.', '-' only")
    seeds = data.get("seeds", [base.seed])
    if not isinstance(seeds, list) or not seeds or not all(
            isinstance(s, int) and not isinstance(s, bool) for s in seeds):
        raise ValueError(f"{path}: seeds: expected a non-empty list of integers, got {seeds!r}")
    grid = data.get("grid", {}) or {}
    if not isinstance(grid, dict) or not all(isinstance(v, list) and v for v in grid.values()):
        raise ValueError(f"{path}: grid: expected a mapping of dotted keys to non-empty lists")
    runs_dir = Path(data.get("runs_dir", "runs/tune")).resolve() / name
    keys = list(grid)
    trials = []
    for values in itertools.product(*(grid[k] for k in keys)):
        label = "_".join(f"{k.rsplit('.', 1)[-1]}={v}" for k, v in zip(keys, values,
                                                                     strict=True))
        for seed in seeds:
            trial_name = re.sub(r"[^A-Za-z0-9_.=-]", "-", f"{label}_seed={seed}".lstrip("_"))
            config_data = base.to_dict()
            for key, value in zip(keys, values, strict=True):
                set_dotted(config_data, key, value)
            config_data["seed"] = seed
            config_data["name"] = f"{name}-{trial_name}"
            if "total_timesteps" in data:
                config_data["total_timesteps"] = data["total_timesteps"]
            try:
                config = from_dict(config_data)
            except ValueError as error:
                raise ValueError(f"{path}: trial {trial_name}: {error}") from None
            trials.append(Trial(trial_name, runs_dir / trial_name, config))
    return name, trials, float(cpus)


def run_trial(config: TrainConfig, folder: str | Path) -> dict[str, Any]:
    """Train (or resume, or leave alone if finished) one trial's run folder; its figures.

    What Ray runs for each trial, and callable without Ray.
    """
    from train import run_folder
    from train.selection import is_complete
    from train.study import check_folder_config
    from train.train import train

    folder = Path(folder)
    if (folder / run_folder.CONFIG).exists():
        check_folder_config(config, folder)
        if not is_complete(folder, config):  # short of its budget, or of its selection
            train(config, folder, resume=True, progress_bar=False,
                  total_timesteps=config.total_timesteps)
    else:
        train(config, folder, progress_bar=False)
    meta = run_folder.read_meta(folder)
    result: dict[str, Any] = {"timesteps": int(meta.get("timesteps", 0)),
                              "run_folder": str(folder)}
    chosen = meta.get("best_selection")
    if isinstance(chosen, dict):
        result.update(best_fall_rate=chosen["falls"] / chosen["episodes"],
                      # None where the choice was not by return (scripts/envelope_select.py)
                      best_mean_return=(float(chosen["mean_return"])
                                        if chosen.get("mean_return") is not None else None),
                      best_timesteps=int(chosen["timesteps"]))
    return result


def _ray_trainable(spec: dict[str, Any]) -> dict[str, Any]:
    """Ray's function trainable: the grid point is the whole trial (config and folder)."""
    trial = spec["trial"]
    return run_trial(from_dict(trial["config"]), trial["folder"])


def tune(grid_path: str | Path, address: str | None = None) -> list[dict[str, Any]]:
    """Run every trial of the grid on Ray Tune; the trials' results.

    ``address`` is a Ray cluster (``ray://head:10001``, or ``auto`` on a cluster node);
    without it Ray starts on this machine, with its cores.

    Raises
    ------
    ImportError
        If Ray Tune is not installed (the message says how to install it).
    """
    try:
        import ray
        from ray import tune as ray_tune
    except ImportError:
        raise ImportError('Ray Tune is an optional extra: pip install -e ".[tune]"') from None

    from train import run_folder
    from train.study import check_folder_config

    name, trials, cpus = load_grid(grid_path)
    # Every existing trial folder against the grid before Ray starts: an edited grid file
    # stops here, not as errors of some trials after others trained.
    for trial in trials:
        if (trial.folder / run_folder.CONFIG).exists():
            check_folder_config(trial.config, trial.folder)
    runs_dir = trials[0].folder.parent
    runs_dir.mkdir(parents=True, exist_ok=True)
    ray.init(address=address, ignore_reinit_error=True, include_dashboard=False,
             log_to_driver=False)
    try:
        trainable = ray_tune.with_resources(_ray_trainable, {"cpu": cpus})
        storage = runs_dir / "ray"
        space = {"trial": ray_tune.grid_search(
            [{"name": t.name, "folder": str(t.folder), "config": t.config.to_dict()}
             for t in trials])}
        if ray_tune.Tuner.can_restore(str(storage / name)):
            tuner = ray_tune.Tuner.restore(str(storage / name), trainable,
                                           resume_unfinished=True, resume_errored=True,
                                           param_space=space)
        else:
            tuner = ray_tune.Tuner(
                trainable, param_space=space,
                run_config=ray_tune.RunConfig(name=name, storage_path=str(storage),
                                              verbose=1))
        results = tuner.fit()
        errors = [r.error for r in results if r.error is not None]
        if errors:
            raise RuntimeError(f"{len(errors)} of {len(trials)} trials failed; the first: "
                               f"{errors[0]}")
        return [dict(r.metrics) for r in results]
    finally:
        ray.shutdown()
