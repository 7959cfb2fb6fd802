"""``VecNormalize`` statistics as a plain ``.npz`` file (no pickle).

SB3's ``VecNormalize.save`` pickles the whole wrapper, and unpickling a file runs whatever code
it names. The statistics are a handful of arrays and numbers, so they are stored as such and
read back with ``np.load(..., allow_pickle=False)``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from train import atomic

#: The arrays of a statistics file: running mean, variance and count of the observations and
#: of the discounted returns, and the wrapper's settings.
FIELDS = ("obs_mean", "obs_var", "obs_count", "ret_mean", "ret_var", "ret_count", "clip_obs",
          "clip_reward", "gamma", "epsilon", "norm_obs", "norm_reward")


class StatisticsError(ValueError):
    """A statistics file is unreadable, incomplete, or holds non-finite numbers."""


def save(venv: VecNormalize, path: str | Path, timesteps: int | None = None) -> None:
    """Write ``venv``'s statistics to ``path`` (atomically), with the step count of the model
    they belong to (checked on resume: a kill between the two files must not pair them)."""
    save_stats(statistics(venv), path, timesteps)


def statistics(venv: VecNormalize) -> dict[str, Any]:
    """``venv``'s statistics as :func:`load` returns them."""
    obs, ret = venv.obs_rms, venv.ret_rms
    arrays = {
        "obs_mean": obs.mean, "obs_var": obs.var, "obs_count": obs.count,
        "ret_mean": ret.mean, "ret_var": ret.var, "ret_count": ret.count,
        "clip_obs": venv.clip_obs, "clip_reward": venv.clip_reward, "gamma": venv.gamma,
        "epsilon": venv.epsilon, "norm_obs": venv.norm_obs, "norm_reward": venv.norm_reward,
    }
    return {k: np.array(v, dtype=float) if k.endswith(("mean", "var")) else v
            for k, v in arrays.items()}


def load(path: str | Path) -> dict[str, Any]:
    """The statistics in ``path``: arrays for the means and variances, floats and bools else.

    Raises
    ------
    StatisticsError
        If the file is not an ``.npz`` of the expected, finite fields (a pickled array is
        refused: ``allow_pickle=False``).
    """
    try:
        with np.load(path, allow_pickle=False) as data:
            raw = {name: np.array(data[name], dtype=float) for name in FIELDS}
            timesteps = int(data["timesteps"]) if "timesteps" in data else None
    except (OSError, ValueError, KeyError, EOFError) as error:
        raise StatisticsError(f"{path}: not a complete statistics file ({error})") from None
    for name, value in raw.items():
        if not np.isfinite(value).all():
            raise StatisticsError(f"{path}: {name} is not finite")
    if raw["obs_mean"].shape != raw["obs_var"].shape or (raw["obs_var"] < 0).any():
        raise StatisticsError(f"{path}: obs_mean and obs_var do not match")
    out: dict[str, Any] = {name: raw[name] for name in ("obs_mean", "obs_var", "ret_mean",
                                                        "ret_var")}
    for name in ("obs_count", "ret_count", "clip_obs", "clip_reward", "gamma", "epsilon"):
        out[name] = float(raw[name])
    out["norm_obs"], out["norm_reward"] = bool(raw["norm_obs"]), bool(raw["norm_reward"])
    out["timesteps"] = timesteps
    return out


def wrap(venv: VecEnv, stats: dict[str, Any], training: bool = True) -> VecNormalize:
    """``venv`` in a ``VecNormalize`` with the settings and running statistics ``stats``."""
    env = VecNormalize(venv, training=training, norm_obs=stats["norm_obs"],
                       norm_reward=stats["norm_reward"], clip_obs=stats["clip_obs"],
                       clip_reward=stats["clip_reward"], gamma=stats["gamma"],
                       epsilon=stats["epsilon"])
    if env.obs_rms.mean.shape != stats["obs_mean"].shape:
        raise StatisticsError(f"statistics for observations of shape {stats['obs_mean'].shape}"
                              f", the environment's are {env.obs_rms.mean.shape}")
    env.obs_rms.mean, env.obs_rms.var = stats["obs_mean"].copy(), stats["obs_var"].copy()
    env.obs_rms.count = stats["obs_count"]
    env.ret_rms.mean, env.ret_rms.var = stats["ret_mean"].copy(), stats["ret_var"].copy()
    env.ret_rms.count = stats["ret_count"]
    return env


def from_legacy_pickle(path: str | Path) -> dict[str, Any]:
    """Read an old ``vecnormalize.pkl`` (unpickles it: only for files you trust)."""
    import pickle

    with open(path, "rb") as handle:
        old = pickle.load(handle)  # the caller passed trust_pickle
    return {
        "obs_mean": np.asarray(old.obs_rms.mean, dtype=float),
        "obs_var": np.asarray(old.obs_rms.var, dtype=float),
        "obs_count": float(old.obs_rms.count),
        "ret_mean": np.asarray(old.ret_rms.mean, dtype=float),
        "ret_var": np.asarray(old.ret_rms.var, dtype=float),
        "ret_count": float(old.ret_rms.count), "clip_obs": float(old.clip_obs),
        "clip_reward": float(old.clip_reward), "gamma": float(old.gamma),
        "epsilon": float(old.epsilon), "norm_obs": bool(old.norm_obs),
        "norm_reward": bool(old.norm_reward),
    }


def save_stats(stats: dict[str, Any], path: str | Path, timesteps: int | None = None) -> None:
    """Write a statistics dict (as :func:`load` returns) to ``path`` (atomically)."""
    arrays = {k: np.asarray(stats[k], dtype=float) for k in FIELDS}
    if timesteps is not None:
        arrays["timesteps"] = np.asarray(int(timesteps), dtype=np.int64)
    atomic.write_with(path, lambda handle: np.savez(handle, **arrays))
