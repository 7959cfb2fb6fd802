"""The run folder: everything needed to reload, evaluate, resume and reproduce a training run.

Layout::

    runs/<name>/
      config.yaml          resolved TrainConfig the run was started with
      meta.json            seed, code revision (and whether the tree was dirty), versions, steps
      checkpoints/         model_<steps>_steps.zip + model_vecnormalize_<steps>_steps.pkl
      best/                best_model.zip + vecnormalize.pkl (best evaluation so far)
      tb/                  TensorBoard logs
      model.zip            final (or last interrupted) model
      vecnormalize.pkl     its observation/reward statistics

A shipped policy (``models/policies/<name>``) is the same minus ``checkpoints``, ``best`` and
``tb``, plus ``policy.onnx``.
"""

from __future__ import annotations

import importlib.metadata
import json
import platform
import re
import subprocess
from pathlib import Path
from typing import Any

MODEL = "model.zip"
VECNORMALIZE = "vecnormalize.pkl"
CONFIG = "config.yaml"
META = "meta.json"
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


def write_meta(folder: Path, **fields: Any) -> None:
    """Merge ``fields`` into ``meta.json``."""
    path = folder / META
    meta = json.loads(path.read_text()) if path.exists() else {}
    meta.update(fields)
    path.write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")


def read_meta(folder: Path) -> dict[str, Any]:
    path = Path(folder) / META
    return json.loads(path.read_text()) if path.exists() else {}


def latest_checkpoint(folder: Path) -> tuple[Path, Path, int] | None:
    """``(model, vecnormalize, steps)`` of the newest complete checkpoint, or ``None``.

    A checkpoint counts only if both files exist: a process killed while writing one leaves
    the previous checkpoint as the latest.
    """
    candidates = []
    for path in (Path(folder) / "checkpoints").glob("model_*_steps.zip"):
        match = _CHECKPOINT.search(path.name)
        if match is None:
            continue
        steps = int(match.group(1))
        stats = path.with_name(f"model_vecnormalize_{steps}_steps.pkl")
        if stats.exists():
            candidates.append((steps, path, stats))
    if not candidates:
        return None
    steps, model, stats = max(candidates)
    return model, stats, steps


def resume_point(folder: Path) -> tuple[Path, Path, int] | None:
    """Where to resume: the newest complete checkpoint, or the final save if it is newer.

    Ctrl-C and SIGTERM save ``model.zip`` and ``vecnormalize.pkl`` at the step they stopped,
    which can be up to a checkpoint interval past the last checkpoint.
    """
    folder = Path(folder)
    latest = latest_checkpoint(folder)
    final, stats = folder / MODEL, folder / VECNORMALIZE
    # "saved_timesteps" is written only with model.zip; "timesteps" also follows checkpoints.
    steps = int(read_meta(folder).get("saved_timesteps", -1))
    if final.exists() and stats.exists() and steps >= 0 and (latest is None or steps > latest[2]):
        return final, stats, steps
    return latest


def policy_files(path: Path) -> tuple[Path, Path]:
    """Model and ``VecNormalize`` files of a run folder or shipped policy folder.

    A run folder's final model is preferred; else its best; else its latest checkpoint.
    """
    path = Path(path)
    if path.is_file() and path.suffix == ".zip":
        match = _CHECKPOINT.search(path.name)  # a checkpoint's statistics carry its step count
        stats = path.with_name(f"model_vecnormalize_{match.group(1)}_steps.pkl" if match
                               else VECNORMALIZE)
        return path, stats
    for model, stats in ((path / MODEL, path / VECNORMALIZE),
                         (path / "best" / "best_model.zip", path / "best" / VECNORMALIZE)):
        if model.exists() and stats.exists():
            return model, stats
    latest = latest_checkpoint(path)
    if latest is not None:
        return latest[0], latest[1]
    raise FileNotFoundError(f"{path}: no model.zip + vecnormalize.pkl, best/ or checkpoint")
