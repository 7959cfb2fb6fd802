"""A study: several training configs x seeds, each trial an ordinary run folder, run in turn.

``python -m train study --config wbc_vs_joint [--only joint_ppo]`` (study files live in
``train/studies/``; the configs they name in ``train/configs/``)

The study file names the configs to compare, the seeds and the budget::

    name: wbc_vs_joint               # trials go to <runs_dir>/<name>/<config>_seed=<seed>
    configs: [walk_v2_ppo_study, joint_ppo]   # names in train/configs, or paths
    seeds: [0, 1, 2]
    total_timesteps: 3000000         # optional: overrides each config's budget
    runs_dir: runs/study             # optional (default runs/study; relative to the
                                     # working directory, for `train tune` as for this)
    cpus_per_trial: 2                # optional: Ray's cores per trial, for `train tune`
    grid:                            # optional: dotted config keys -> values, every
      algo_kwargs.learning_rate: [0.0003, 0.0001]   # combination for every config

Trials run one after another on this machine (each one's environments already fill the
cores). A trial whose folder holds a finished run is skipped, an unfinished one resumes from
its last complete checkpoint (``train.train.train`` with ``resume``), so the command run again
after a kill continues where it stopped. Every trial's config is built and checked before the
first one starts. ``python -m train tune --config <study>`` runs the same trials, into the same
folders, on Ray Tune: on this machine, or on a cluster with ``--address``
(:mod:`train.tune`).
"""

from __future__ import annotations

import dataclasses
import itertools
import re
from pathlib import Path
from typing import Any

import yaml

from train.config import TrainConfig, from_dict, load_config
from train.tune import set_dotted

#: Where study files are found by name.
STUDY_DIR = Path(__file__).resolve().parent / "studies"
#: Keys a study file may have.
STUDY_KEYS = {"name", "configs", "seeds", "total_timesteps", "runs_dir", "grid",
              "cpus_per_trial"}
_NAME = re.compile(r"[A-Za-z0-9_.-]+")


@dataclasses.dataclass(frozen=True)
class Trial:
    """One config of the study with one seed (and grid values), and its run folder."""

    name: str
    base: str
    folder: Path
    config: TrainConfig


def _integer_list(path: Path, key: str, value: Any) -> list[int]:
    if not isinstance(value, list) or not value or not all(
            isinstance(v, int) and not isinstance(v, bool) for v in value):
        raise ValueError(f"{path}: {key}: expected a non-empty list of integers, got {value!r}")
    return value


def find_study(path: str | Path) -> Path:
    """``path`` itself, or, where no such file exists, the study of that name in
    ``train/studies`` (``wbc_vs_joint`` -> ``train/studies/wbc_vs_joint.yaml``)."""
    path = Path(path)
    if not path.is_file() and (STUDY_DIR / f"{path}.yaml").is_file():
        return STUDY_DIR / f"{path}.yaml"
    return path


def load_study(path: str | Path) -> tuple[str, list[Trial]]:
    """Read a study file: ``(study name, trials)``, every trial's config validated.

    Raises
    ------
    ValueError
        For unknown keys, no configs or seeds, a bad grid, a budget that is not a positive
        integer, or a trial whose config is invalid (the message names the trial).
    FileNotFoundError
        If the file, or a config it names, does not exist.
    """
    path = find_study(path)
    data = yaml.safe_load(path.read_text())
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping of study keys")
    unknown = set(data) - STUDY_KEYS
    if unknown:
        raise ValueError(f"{path}: unknown keys {sorted(unknown)}; known: {sorted(STUDY_KEYS)}")
    name = str(data.get("name", path.stem))
    if not _NAME.fullmatch(name):
        raise ValueError(f"{path}: name {name!r}: letters, digits, '_', '.', '-' only")
    configs = data.get("configs")
    if not isinstance(configs, list) or not configs or not all(
            isinstance(c, str) for c in configs):
        raise ValueError(f"{path}: configs: expected a non-empty list of config names, got "
                         f"{configs!r}")
    seeds = _integer_list(path, "seeds", data.get("seeds"))
    budget = data.get("total_timesteps")
    if budget is not None and (isinstance(budget, bool) or not isinstance(budget, int)
                               or budget < 1):
        raise ValueError(f"{path}: total_timesteps: expected a positive integer, got {budget!r}")
    grid = data.get("grid") or {}
    if not isinstance(grid, dict) or not all(isinstance(v, list) and v for v in grid.values()):
        raise ValueError(f"{path}: grid: expected a mapping of dotted keys to non-empty lists")
    runs_dir = Path(data.get("runs_dir", "runs/study")) / name
    keys = list(grid)
    trials: list[Trial] = []
    for base_name in configs:
        base = load_config(base_name)
        for values in itertools.product(*(grid[k] for k in keys)):
            label = "".join(f"_{k.rsplit('.', 1)[-1]}={v}"
                            for k, v in zip(keys, values, strict=True))
            for seed in seeds:
                trial = re.sub(r"[^A-Za-z0-9_.=-]", "-", f"{base.name}{label}_seed={seed}")
                config_data = base.to_dict()
                for key, value in zip(keys, values, strict=True):
                    set_dotted(config_data, key, value)
                config_data.update(seed=seed, name=trial)
                if budget is not None:
                    config_data["total_timesteps"] = budget
                try:
                    config = from_dict(config_data)
                except ValueError as error:
                    raise ValueError(f"{path}: trial {trial}: {error}") from None
                trials.append(Trial(trial, base.name, runs_dir / trial, config))
    names = [t.name for t in trials]
    if len(set(names)) != len(names):
        raise ValueError(f"{path}: two trials share a folder name: {sorted(names)}")
    return name, trials


def finished(trial: Trial) -> bool:
    """Whether ``trial``'s folder holds a run saved at (or past) its budget, with its
    end-of-training selection made after that save (:func:`train.selection.is_complete`)."""
    from train.selection import is_complete

    return is_complete(trial.folder, trial.config)


def check_folder_config(config: TrainConfig, folder: Path) -> None:
    """Refuse to resume a trial folder whose ``config.yaml`` differs from the study's
    ``config`` (the budget aside).

    A resumed run trains on its folder's own config; a study file edited after some trials
    started would otherwise train the old trials on the old settings and the new ones on the
    new, under one name.

    Raises
    ------
    ValueError
        Naming the fields that differ.
    """
    from train import run_folder
    from train.config import differing_fields, load_config

    fields = differing_fields(load_config(folder / run_folder.CONFIG), config)
    if fields:
        raise ValueError(f"{folder}: its config.yaml differs from the study's in {fields}: "
                         f"resuming it would mix settings within the study. Restore the study "
                         f"file, or move the trial folder away to train it again")


def run_trial(trial: Trial, hold_signals: bool = False) -> None:
    """Train ``trial`` into its folder, resume it, or leave it alone if finished. A folder at
    its budget without its selection resumes with nothing left to train: the save and the
    selection run again. ``hold_signals`` goes to :func:`train.train.train` (a command that
    exits when a trial is interrupted)."""
    from train import run_folder
    from train.train import train

    if finished(trial):
        return
    if (trial.folder / run_folder.CONFIG).exists():
        train(trial.config, trial.folder, resume=True, progress_bar=False,
              total_timesteps=trial.config.total_timesteps, hold_signals=hold_signals)
    else:
        train(trial.config, trial.folder, progress_bar=False, hold_signals=hold_signals)


def run_study(path: str | Path, only: str | None = None,
              hold_signals: bool = False) -> list[Trial]:
    """Run (or resume) every trial of the study at ``path`` in turn; ``only`` keeps the
    trials of one config; ``hold_signals`` as in :func:`run_trial`. Returns the trials.
    A signal stops the study at its current trial (:class:`train.train.TrainingInterrupted`
    after that trial's save)."""
    name, trials = load_study(path)
    if only is not None:
        trials = [t for t in trials if t.base == only]
        if not trials:
            raise ValueError(f"--only {only!r}: no trial of the study {name} uses that config")
    from train import run_folder

    # Every existing trial folder against the study file first: an edited study stops before
    # it trains anything, not halfway through.
    for trial in trials:
        if (trial.folder / run_folder.CONFIG).exists():
            check_folder_config(trial.config, trial.folder)
    for index, trial in enumerate(trials, 1):
        state = "done" if finished(trial) else "running"
        print(f"study {name}: trial {index}/{len(trials)} {trial.name} ({state}) -> "
              f"{trial.folder}", flush=True)
        run_trial(trial, hold_signals=hold_signals)
    return trials
