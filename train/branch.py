"""A new run that starts from another run's checkpoint: the same training, a changed task.

Why: a change of task partway through training (here, more episodes on the terrain a policy
falls on) is a curriculum step. Training the first part again from scratch repeats what an
existing run already did with the same config and seed; branching continues from that run's
checkpoint instead, so the new run's steps count on from it and its budget is the total of
both parts (``walk_v9_ppo``: ``walk_v6_ppo``'s first 5 M steps, then 5 M on the v8 task).

    python -m train train --config walk_v9_ppo \\
        --branch-from runs/walk_v6_ppo/checkpoints/model_5000000_steps.zip

The new folder gets the source checkpoint (model, ``VecNormalize`` statistics and, for SAC,
the replay buffer, copied under their own names and recorded in its manifest), the source's
evaluations up to that step (the learning curve covers the whole 0..N; a new best must beat
the branch's own evaluations only, since the earlier ones were on the source's task), a
``branched_from`` entry in ``meta.json`` (the source folder, the step count, the model's path
and sha256, and every setting that differs), and its config, written last: until it exists
the folder is not a run, so a branch stopped halfway is branched into again, never resumed
as a fresh start. Training then goes on as a resume of that folder (``meta.json``'s
``resumes`` begins at the branch point), and ``--resume`` after a kill continues it as any run.

Only a checkpoint the source's manifest vouches for is branched from, and only into a config
whose algorithm, network, algorithm settings, reward normalization and number of
environments are the source's: SB3 restores the saved model's settings over the config's (the
learning rate goes on at the checkpoint's, which ``adaptive_lr`` moves), the statistics keep
their own normalization, and the rollout buffer is sized by the saved ``n_envs``. The
environment (its id and keywords), the budget, the curriculum and the schedules may differ;
the observation and action spaces are checked when the model is loaded.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from train import atomic, manifest, run_folder
from train.config import TrainConfig, load_config, save_config

#: Settings the copied files fix (dotted, as in ``branched_from.changed``): a branch into a
#: config that changes one of them would not run what it says.
_SAME = ("algo", "policy_kwargs", "algo_kwargs", "normalize_reward", "env.n_envs")
_REPO = Path(__file__).resolve().parents[1]


def _differences(source: dict[str, Any], new: dict[str, Any], prefix: str = ""
                 ) -> dict[str, Any]:
    """``{"env.id": [source's, new], ...}``: the settings that differ, by dotted name."""
    changed: dict[str, Any] = {}
    for key in sorted(set(source) | set(new)):
        a, b = source.get(key), new.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            changed.update(_differences(a, b, f"{prefix}{key}."))
        elif a != b:
            changed[f"{prefix}{key}"] = [a, b]
    return changed


def _fixed(name: str) -> bool:
    return any(name == key or name.startswith(f"{key}.") for key in _SAME)


def _shown(path: Path) -> str:
    """``path`` relative to the repository when it lies inside it (as the run folders do),
    else absolute: the same record whichever directory the command ran in."""
    absolute = Path(os.path.abspath(path))
    try:
        return absolute.relative_to(_REPO).as_posix()
    except ValueError:
        return absolute.as_posix()


def branch_run(config: TrainConfig, folder: str | Path, source_model: str | Path) -> int:
    """Make ``folder`` a new run of ``config`` whose resume point is ``source_model``.

    Parameters
    ----------
    config
        The new run's configuration; ``total_timesteps`` counts from zero (the source's
        steps are part of it).
    folder
        The new run folder; it must hold no run (no config, manifest or checkpoints) yet.
    source_model
        A checkpoint ``.../checkpoints/model_<steps>_steps.zip`` of another run folder.

    Returns
    -------
    int
        The step count the new run resumes at (the checkpoint's).

    Raises
    ------
    FileExistsError
        If ``folder`` already holds a run, or is the source folder or inside it.
    FileNotFoundError
        If ``source_model`` is not a checkpoint file of a run folder with a config.
    train.manifest.ManifestError
        If the checkpoint or its statistics do not match the source's manifest.
    ValueError
        If ``config`` changes a setting the copied files fix (``_SAME``), or its budget is
        not past the checkpoint's step count.
    """
    # abspath, not resolve: a checkpoint that is a link (git-annex) is still named by its
    # place in the source's checkpoints/ folder.
    folder, source_model = Path(os.path.abspath(folder)), Path(os.path.abspath(source_model))
    source = run_folder.manifest_folder(source_model)
    steps = run_folder.model_timesteps(source_model) if source_model.is_file() else None
    if (source_model.parent.name != "checkpoints" or steps is None
            or not (source / run_folder.CONFIG).is_file()):
        raise FileNotFoundError(f"{source_model}: not a checkpoint of a run folder (expected "
                                f"RUN/checkpoints/model_<steps>_steps.zip beside RUN/config.yaml)")
    model, stats, buffer = run_folder.checkpoint_files(source, steps)
    if model != source_model or not run_folder.valid_pair(source, model, stats, steps):
        raise manifest.ManifestError(f"{source_model}: not a checkpoint (with its statistics "
                                     f"{stats.name}) that {source}/manifest.json vouches for")
    source_config = load_config(source / run_folder.CONFIG)
    old, new = source_config.to_dict(), config.to_dict()
    changed = _differences(old, new)
    fixed = {name: values for name, values in changed.items() if _fixed(name)}
    if fixed:
        raise ValueError(f"{sorted(fixed)}: {fixed} differ from the source's ({source}); the "
                         f"checkpoint's files fix them (the new values would not take effect)")
    if config.total_timesteps <= steps:
        raise ValueError(f"total_timesteps {config.total_timesteps} is not past the checkpoint's "
                         f"{steps} steps: the budget counts from zero, the branch's steps in it")
    if folder == source or source in folder.parents:
        raise FileExistsError(f"{folder}: the source run's folder or inside it; branch into a "
                              f"folder of its own (--run-dir)")
    copied_model, copied_stats, copied_buffer = run_folder.checkpoint_files(folder, steps)
    # A folder with files of another run is refused; one with only this branch's own
    # checkpoint (a branch stopped before its config was written) is branched into again.
    others = sorted(path.name for path in (folder / "checkpoints").glob("*")
                    if path not in (copied_model, copied_stats, copied_buffer)
                    and not atomic.is_temporary(path))
    if (folder / run_folder.CONFIG).exists() or others:
        raise FileExistsError(f"{folder} already holds a run ({run_folder.CONFIG} or "
                              f"checkpoints {others[:3]}): branch into another --run-dir")
    folder.mkdir(parents=True, exist_ok=True)
    copied_model.parent.mkdir(exist_ok=True)
    pairs = [(model, copied_model), (stats, copied_stats)]
    if config.algo == "sac" and manifest.matches(source, buffer):
        pairs.append((buffer, copied_buffer))  # an off-policy run goes on with its memory
    for src, dst in pairs:
        with src.open("rb") as read, atomic.atomic_open(dst) as write:
            shutil.copyfileobj(read, write)  # streamed: a replay buffer can be large
    manifest.record(folder, *(dst for _, dst in pairs))
    history = source / run_folder.EVALUATIONS
    if history.is_file():
        if not manifest.matches(source, history):
            print(f"{history}: not in {source}'s manifest; read as plain arrays and copied "
                  f"all the same (the branch's curve up to {steps} steps)")
        # The source's evaluations up to the branch point are this run's too (its curve).
        arrays = run_folder.evaluations_up_to(history, steps)
        target = folder / run_folder.EVALUATIONS
        target.parent.mkdir(parents=True, exist_ok=True)
        atomic.write_with(target, lambda handle: np.savez(handle, **arrays))
        manifest.record(folder, target)
    run_folder.write_meta(
        folder, seed=config.seed, code=run_folder.code_revision(),
        versions=run_folder.versions(), timesteps=steps,
        branched_from={"run": _shown(source), "timesteps": steps,
                       "model": model.relative_to(source).as_posix(),
                       "sha256": manifest.sha256(model), "changed": changed})
    # Last: a folder with a config is a run (resume reads it, a new branch refuses it).
    save_config(config, folder / run_folder.CONFIG)
    manifest.record(folder, folder / run_folder.CONFIG)
    return steps

