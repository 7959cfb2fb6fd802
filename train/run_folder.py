"""The run folder: everything needed to reload, evaluate, resume and reproduce a training run.

Layout::

    runs/<name>/
      config.yaml          resolved TrainConfig the run was started with
      meta.json            seed, code revision (and whether the tree was dirty), versions, steps
      manifest.json        sha256 of every file below (train.manifest)
      checkpoints/         model_<steps>_steps.zip + model_vecnormalize_<steps>_steps.npz
                           (+ model_replay_buffer_<steps>_steps.npz for SAC)
      best/                best_model.zip + vecnormalize.npz (best evaluation so far)
      eval/                evaluations.npz (every evaluation: steps, returns, lengths)
      tb/                  TensorBoard logs
      model.zip            final (or last interrupted) model
      vecnormalize.npz     its observation/reward statistics

A shipped policy (``models/policies/<name>``) is the same minus ``checkpoints``, ``best``,
``eval`` and ``tb``, plus ``policy.onnx``. No file is a pickle (``train.safe_load``,
``train.normalization``); every file is written atomically (``train.atomic``) and then
recorded in the manifest, and a model and its statistics are used only if both match it.
Folders from before (``vecnormalize.pkl``, no manifest) load only with ``trust_pickle``.
"""

from __future__ import annotations

import importlib.metadata
import json
import platform
import re
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from train import atomic, manifest, normalization

MODEL = "model.zip"
VECNORMALIZE = "vecnormalize.npz"
LEGACY_VECNORMALIZE = "vecnormalize.pkl"
CONFIG = "config.yaml"
META = "meta.json"
EVALUATIONS = "eval/evaluations.npz"
BEST_MODEL = "best/best_model.zip"
_CHECKPOINT = re.compile(r"model_(\d+)_steps\.zip$")


def code_revision(repo: Path | None = None) -> dict[str, Any]:
    """Git commit of the code and whether the work tree had uncommitted changes."""
    repo = repo or Path(__file__).resolve().parent.parent
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True,
                                text=True, check=True, timeout=10).stdout.strip()
        dirty = bool(subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                                    cwd=repo, capture_output=True, text=True, check=True,
                                    timeout=10).stdout.strip())
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    return {"commit": commit, "dirty": dirty}


def versions() -> dict[str, str]:
    """Versions of Python and the packages a run's results depend on.

    Read from the installed distributions' metadata: daqp, for one, has no ``__version__``.
    """
    out = {"python": platform.python_version()}
    for name in ("numpy", "mujoco", "gymnasium", "stable_baselines3", "torch", "daqp"):
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "missing"
    return out


def write_meta(folder: Path, drop: tuple[str, ...] = (), **fields: Any) -> None:
    """Merge ``fields`` into ``meta.json`` and remove the keys ``drop`` (atomically, then
    recorded in the manifest)."""
    folder = Path(folder)
    meta = read_meta(folder)
    for key in drop:
        meta.pop(key, None)
    meta.update(fields)
    atomic.write_text(folder / META, json.dumps(meta, indent=2, sort_keys=True) + "\n")
    manifest.record(folder, folder / META)


def read_meta(folder: Path) -> dict[str, Any]:
    """``meta.json`` of ``folder`` (empty if there is none).

    Raises
    ------
    ValueError
        If the file is not a JSON object.
    """
    path = Path(folder) / META
    if not path.exists():
        return {}
    try:
        meta = json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError) as error:
        raise ValueError(f"{path}: not valid JSON ({error})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: expected a JSON object")
    return meta


def evaluations_up_to(path: Path, steps: int) -> dict[str, Any]:
    """The arrays of an evaluation history (``eval/evaluations.npz``) with only the
    evaluations at or before ``steps``; plain arrays only (no pickle is read).

    Raises
    ------
    OSError, ValueError, KeyError, TypeError
        If the file cannot be read, has no ``timesteps`` or a malformed one.
    """
    with np.load(path, allow_pickle=False) as history:
        arrays = {name: history[name] for name in history.files}
    kept = np.asarray(arrays["timesteps"]) <= steps
    return {name: np.asarray(value)[kept] if np.ndim(value) and len(value) == len(kept)
            else value for name, value in arrays.items()}


def checkpoint_files(folder: Path, steps: int) -> tuple[Path, Path, Path]:
    """``(model, statistics, replay buffer)`` of the checkpoint at ``steps``."""
    checkpoints = Path(folder) / "checkpoints"
    return (checkpoints / f"model_{steps}_steps.zip",
            checkpoints / f"model_vecnormalize_{steps}_steps.npz",
            checkpoints / f"model_replay_buffer_{steps}_steps.npz")


def model_timesteps(path: Path) -> int | None:
    """``num_timesteps`` recorded in a model zip (read as JSON), or ``None`` if unreadable."""
    try:
        with zipfile.ZipFile(path) as archive:
            if archive.testzip() is not None or "policy.pth" not in archive.namelist():
                return None
            steps = json.loads(archive.read("data")).get("num_timesteps")
    except (zipfile.BadZipFile, OSError, KeyError, ValueError, UnicodeDecodeError):
        return None
    return steps if isinstance(steps, int) and not isinstance(steps, bool) else None


def valid_pair(folder: Path, model: Path, stats: Path, steps: int | None = None) -> bool:
    """Whether ``model`` and ``stats`` are complete, listed in the manifest with their digests,
    and (with ``steps``) saved at that step count.

    Truncated, empty, half-written and foreign files all fail this; a caller then falls back
    to an earlier save.
    """
    if not (manifest.matches(folder, model) and manifest.matches(folder, stats)):
        return False
    saved = model_timesteps(model)
    if saved is None or (steps is not None and saved != steps):
        return False
    try:
        stats_steps = normalization.load(stats).get("timesteps")
    except normalization.StatisticsError:
        return False
    return stats_steps is None or stats_steps == saved


def checkpoint_steps(folder: Path) -> list[int]:
    """The step counts of the checkpoint models in ``folder/checkpoints``, newest first
    (whether or not they are valid)."""
    steps = []
    for path in (Path(folder) / "checkpoints").glob("model_*_steps.zip"):
        match = _CHECKPOINT.search(path.name)
        if match is not None:
            steps.append(int(match.group(1)))
    return sorted(steps, reverse=True)


def latest_checkpoint(folder: Path) -> tuple[Path, Path, int] | None:
    """``(model, vecnormalize, steps)`` of the newest valid checkpoint, or ``None``.

    A checkpoint counts only if :func:`valid_pair`: a process killed while writing one, or a
    file damaged since, leaves the previous checkpoint as the latest.
    """
    for steps in checkpoint_steps(folder):
        model, stats, _ = checkpoint_files(folder, steps)
        if valid_pair(folder, model, stats, steps):
            return model, stats, steps
    return None


def resume_point(folder: Path) -> tuple[Path, Path, int] | None:
    """Where to resume: the newest valid checkpoint, or the final save if it is valid and newer.

    Ctrl-C and SIGTERM save ``model.zip`` and ``vecnormalize.npz`` at the step they stopped,
    which can be up to a checkpoint interval past the last checkpoint. The step count of the
    final save is read from the model file itself.
    """
    folder = Path(folder)
    latest = latest_checkpoint(folder)
    final, stats = folder / MODEL, folder / VECNORMALIZE
    if final.exists() and stats.exists() and valid_pair(folder, final, stats):
        steps = model_timesteps(final)
        if steps is not None and (latest is None or steps > latest[2]):
            return final, stats, steps
    return latest


def manifest_folder(model: Path) -> Path:
    """The folder whose manifest covers ``model``: a checkpoint's or best model's run folder."""
    parent = model.parent
    return parent.parent if parent.name in ("best", "checkpoints") else parent


def policy_files(path: Path, trust_pickle: bool = False) -> tuple[Path, Path]:
    """Model and ``VecNormalize`` files of a run folder, shipped policy folder or model zip.

    A folder's final model is preferred; else its best; else its latest checkpoint. Without
    ``trust_pickle`` only valid pairs (:func:`valid_pair`) count; with it, old folders'
    ``vecnormalize.pkl`` count too and nothing is checked.

    Raises
    ------
    FileNotFoundError
        If there is no such pair.
    train.manifest.ManifestError
        If the files exist but the manifest is missing or does not match.
    """
    path = Path(path)
    if path.is_file() and path.suffix == ".zip":
        match = _CHECKPOINT.search(path.name)  # a checkpoint's statistics carry its step count
        name = f"model_vecnormalize_{match.group(1)}_steps" if match else "vecnormalize"
        pairs = [(path, path.with_name(f"{name}.npz"))]
        if trust_pickle:
            pairs.append((path, path.with_name(f"{name}.pkl")))
    else:
        pairs = [(path / MODEL, path / VECNORMALIZE),
                 (path / BEST_MODEL, path / "best" / VECNORMALIZE)]
        latest = latest_checkpoint(path) if not trust_pickle else None
        if latest is not None:
            pairs.append((latest[0], latest[1]))
        if trust_pickle:
            pairs += [(path / MODEL, path / LEGACY_VECNORMALIZE),
                      (path / BEST_MODEL, path / "best" / LEGACY_VECNORMALIZE)]
    existing = [(model, stats) for model, stats in pairs if model.exists() and stats.exists()]
    if trust_pickle and existing:
        return existing[0]
    for model, stats in existing:
        if valid_pair(manifest_folder(model), model, stats):
            return model, stats
    if existing:
        model, stats = existing[0]
        manifest.check(manifest_folder(model), model, stats)  # raises, naming the problem
        raise manifest.ManifestError(f"{model}, {stats}: incomplete or saved at different "
                                     f"steps")
    raise FileNotFoundError(f"{path}: no model.zip + vecnormalize.npz, best/ or checkpoint")


def folder_choice_note(path: Path, model: Path) -> str | None:
    """What a user pointing at a run folder should know about the model it gave, or ``None``.

    A folder gives its final model (:func:`policy_files`), the one resuming continues from;
    the model a training run recommends is ``best/`` (the selection's winner). Evaluating the
    folder therefore measures the final model, which is easy to mistake for the selected one
    (session 14's envelope table did), so the commands say which they loaded.
    """
    path, best = Path(path), Path(path) / BEST_MODEL
    if not path.is_dir() or model == best or not best.exists():
        return None
    return (f"{path} gives its {'final' if model == path / MODEL else 'latest'} model "
            f"({model.relative_to(path)}); the selected one is {best}: pass that file to use it")


def chosen_model(policy: str, trust_pickle: bool) -> str:
    """The model file ``--policy`` loads, so that a table names it; a run folder's choice is
    said on stderr (:func:`folder_choice_note`). A path that does not resolve is returned as
    given: loading it raises the error that says why."""
    try:
        model, _ = policy_files(Path(policy), trust_pickle=trust_pickle)
    except (FileNotFoundError, ValueError):  # train.manifest.ManifestError is a ValueError
        return policy
    note = folder_choice_note(Path(policy), model)
    if note:
        print(f"note: {note}", file=sys.stderr)
    return str(model)
