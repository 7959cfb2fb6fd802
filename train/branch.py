"""A new run that starts from another run's checkpoint: the same training, a changed task.

Why: a change of task partway through training (here, more episodes on the terrain a policy
falls on) is a curriculum step. Training the first part again from scratch repeats what an
existing run already did with the same config and seed; branching continues from that run's
checkpoint instead, so the new run's steps count on from it and its budget is the total of
both parts (``walk_v9_ppo``: ``walk_v6_ppo``'s first 5 M steps, then 5 M on the v8 task).

    python -m train train --config walk_v9_ppo \
        --branch-from runs/walk_v6_ppo/checkpoints/model_5000000_steps.zip

The new folder gets its own config, the source checkpoint (model and ``VecNormalize``
statistics, copied under their own names and recorded in its manifest), the source's
evaluations up to that step (the learning curve covers the whole 0..N), and a
``branched_from`` entry in ``meta.json`` naming the source folder, step count, config and
the checkpoint's digest. Training then goes on as a resume of that folder, and ``--resume``
after a kill continues it as any run.

Only a checkpoint the source's manifest vouches for is branched from, and only into a config
whose algorithm and network are the source's (the weights are loaded as they are); the
environment, its version and every other setting may differ, and the differences are listed
in ``meta.json`` (the spaces are checked when the model is loaded).
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np

from train import atomic, manifest, run_folder
from train.config import TrainConfig, load_config, save_config

#: Settings the copied weights depend on: a branch into a config that changes them is refused.
_SAME = ("algo", "policy_kwargs")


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


def branch_run(config: TrainConfig, folder: str | Path, source_model: str | Path) -> int:
    """Make ``folder`` a new run of ``config`` whose resume point is ``source_model``.

    Parameters
    ----------
    config
        The new run's configuration; ``total_timesteps`` counts from zero (the source's
        steps are part of it).
    folder
        The new run folder; it must not hold a run yet.
    source_model
        A checkpoint ``.../checkpoints/model_<steps>_steps.zip`` of another run folder.

    Returns
    -------
    int
        The step count the new run resumes at (the checkpoint's).

    Raises
    ------
    FileExistsError
        If ``folder`` already holds a run.
    FileNotFoundError
        If ``source_model`` is not a checkpoint file of a run folder with a config.
    train.manifest.ManifestError
        If the checkpoint or its statistics do not match the source's manifest.
    ValueError
        If ``config`` changes the algorithm or the network, or its budget is not past the
        checkpoint's step count.
    """
    folder, source_model = Path(folder), Path(source_model)
    source = run_folder.manifest_folder(source_model)
    steps = run_folder.model_timesteps(source_model) if source_model.is_file() else None
    if (source_model.parent.name != "checkpoints" or steps is None
            or not (source / run_folder.CONFIG).is_file()):
        raise FileNotFoundError(f"{source_model}: not a checkpoint of a run folder (expected "
                                f"RUN/checkpoints/model_<steps>_steps.zip beside RUN/config.yaml)")
    model, stats, _ = run_folder.checkpoint_files(source, steps)
    if model.resolve() != source_model.resolve() or not run_folder.valid_pair(
            source, model, stats, steps):
        raise manifest.ManifestError(f"{source_model}: not a checkpoint (with its statistics "
                                     f"{stats.name}) that {source}/manifest.json vouches for")
    source_config = load_config(source / run_folder.CONFIG)
    old, new = source_config.to_dict(), config.to_dict()
    for key in _SAME:
        if old[key] != new[key]:
            raise ValueError(f"{key}: {new[key]!r} is not the source's {old[key]!r} ({source}); "
                             f"the checkpoint's weights are for the source's")
    if config.total_timesteps <= steps:
        raise ValueError(f"total_timesteps {config.total_timesteps} is not past the checkpoint's "
                         f"{steps} steps: the budget counts from zero, the branch's steps in it")
    if (folder / run_folder.CONFIG).exists():
        raise FileExistsError(f"{folder} already holds a run: branch into another --run-dir")
    folder.mkdir(parents=True, exist_ok=True)
    save_config(config, folder / run_folder.CONFIG)
    manifest.record(folder, folder / run_folder.CONFIG)
    copied_model, copied_stats, _ = run_folder.checkpoint_files(folder, steps)
    copied_model.parent.mkdir(exist_ok=True)
    for src, dst in ((model, copied_model), (stats, copied_stats)):
        shutil.copyfile(src, dst)
    manifest.record(folder, copied_model, copied_stats)
    history = source / run_folder.EVALUATIONS
    if history.is_file() and manifest.matches(source, history):
        # The source's evaluations up to the branch point are this run's too (its curve).
        arrays = run_folder.evaluations_up_to(history, steps)
        target = folder / run_folder.EVALUATIONS
        target.parent.mkdir(parents=True, exist_ok=True)
        atomic.write_with(target, lambda handle: np.savez(handle, **arrays))
        manifest.record(folder, target)
    run_folder.write_meta(
        folder, seed=config.seed, code=run_folder.code_revision(),
        versions=run_folder.versions(), timesteps=steps,
        branched_from={"run": str(source), "timesteps": steps,
                       "model": model.relative_to(source).as_posix(),
                       "sha256": manifest.sha256(model),
                       "changed": _differences(old, new)})
    return steps
