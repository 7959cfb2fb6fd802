"""Rewrite a run folder or shipped policy from before policy files went pickle-free.

``python -m train convert --policy runs/old --trust-pickle``: each ``vecnormalize*.pkl``
becomes an ``.npz`` (``train.normalization``), each SAC ``replay_buffer*.pkl`` an ``.npz``
(``train.replay_buffer``), each model zip loses its ``:serialized:`` entries
(``train.safe_load.without_pickles``), ``eval/evaluations.npz`` is rewritten without object
arrays, and ``manifest.json`` records every file. This unpickles the old files once: run it
only on folders you trust.
"""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np

from train import atomic, manifest, normalization, replay_buffer, run_folder, safe_load

_SKIPPED_FOLDERS = ("tb", "eval/sb3")
#: The arrays of ``eval/evaluations.npz`` that hold integers (step counts, episode lengths).
_INTEGER_ARRAYS = ("timesteps", "ep_lengths")


def convert(folder: str | Path) -> Path:
    """Convert ``folder`` in place and return it; a converted folder is left as it is."""
    folder = Path(folder)
    if not (folder / run_folder.CONFIG).exists():
        raise FileNotFoundError(f"{folder}: no {run_folder.CONFIG}; not a run or policy folder")
    if manifest.read(folder) is not None and not any(folder.rglob("*.pkl")):
        # Already converted (or never pickled): rewriting it would re-record every file as
        # it stands now, vouching for whatever changed since.
        return folder
    for stats_pickle in sorted(folder.rglob("*vecnormalize*.pkl")):
        model = _model_of(stats_pickle)
        steps = run_folder.model_timesteps(model) if model.exists() else None
        normalization.save_stats(normalization.from_legacy_pickle(stats_pickle),
                                 stats_pickle.with_suffix(".npz"), steps)
        stats_pickle.unlink()
    for buffer_pickle in sorted(folder.rglob("*replay_buffer*.pkl")):
        with open(buffer_pickle, "rb") as handle:
            buffer = pickle.load(handle)  # the caller trusts this folder
        replay_buffer.save(buffer, buffer_pickle.with_suffix(".npz"))
        buffer_pickle.unlink()
    for model in sorted(folder.rglob("*.zip")):
        if not _skipped(folder, model):
            atomic.write_bytes(model, safe_load.without_pickles(model.read_bytes()))
    history = folder / run_folder.EVALUATIONS
    if history.exists():
        with np.load(history, allow_pickle=True) as data:  # the caller trusts this folder
            # Counts are integers; everything else (returns, the metrics' fall rates, errors
            # and clock, NaN included) stays floating point.
            arrays = {name: np.array(data[name].tolist(),
                                     dtype=np.int64 if name in _INTEGER_ARRAYS else float)
                      for name in data.files}
        atomic.write_with(history, lambda handle: np.savez(handle, **arrays))
    files = [path for path in sorted(folder.rglob("*")) if path.is_file()
             and path.name != manifest.MANIFEST and not atomic.is_temporary(path)
             and not _skipped(folder, path)]
    manifest.record(folder, *files)
    run_folder.write_meta(folder, converted_from_pickle={"code": run_folder.code_revision()})
    return folder


def _model_of(stats: Path) -> Path:
    """The model zip a statistics pickle belongs to."""
    if stats.name == run_folder.LEGACY_VECNORMALIZE:
        best = stats.parent.name == "best"
        return stats.with_name("best_model.zip" if best else run_folder.MODEL)
    return stats.with_name(stats.name.replace("model_vecnormalize_", "model_")
                           .replace(".pkl", ".zip"))


def _skipped(folder: Path, path: Path) -> bool:
    relative = path.relative_to(folder).as_posix()
    return any(relative.startswith(f"{name}/") for name in _SKIPPED_FOLDERS)
