"""Loading a Stable-Baselines3 ``model.zip`` without unpickling anything in it.

SB3 stores the objects of a model that JSON cannot hold (the policy class, the spaces, the
learning-rate schedule, the last observation, ...) as base64 cloudpickle under
``":serialized:"`` in the zip's ``data`` entry, and ``PPO.load`` unpickles them: a crafted file
runs code. The weights (``policy.pth`` and the other ``.pth`` files) SB3 reads with
``torch.load(weights_only=True)``, which refuses code.

:func:`load_model` reads ``data`` as JSON first and gives SB3 a replacement (``custom_objects``)
for every ``:serialized:`` entry, so none is ever decoded:

- ``observation_space``, ``action_space``: rebuilt from their readable fields (type, dtype,
  shape, low, high), so that the space check still compares the model's spaces with the env's;
  only ``Box`` spaces are rebuilt;
- ``policy_class``: the algorithm's ``MlpPolicy``; ``lr_schedule`` and ``clip_range``: constant
  schedules of the stored numbers (the run's config where the file holds none);
- ``train_freq``: the run's config (SAC); buffers and the last observation: ``None``, which SB3
  rebuilds on the next ``learn``.

Any other ``:serialized:`` entry raises :class:`UnsafeModelError`: the loader does not know how
to rebuild it, and will not unpickle it.
"""

from __future__ import annotations

import io
import json
import re
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm

try:
    from stable_baselines3.common.utils import ConstantSchedule, FloatSchedule
except ImportError:  # SB3 < 2.6 had functions for schedules
    from stable_baselines3.common.utils import get_schedule_fn

    def FloatSchedule(schedule: Any) -> Any:  # noqa: N802 - stands in for the class
        return schedule

    def ConstantSchedule(value: float) -> Any:  # noqa: N802 - stands in for the class
        return get_schedule_fn(value)

SERIALIZED = ":serialized:"
TYPE = ":type:"
#: Entries that SB3 rebuilds itself when they are ``None``.
_NONE_IS_FINE = frozenset({"_last_obs", "_last_episode_starts", "_last_original_obs",
                           "ep_info_buffer", "ep_success_buffer", "rollout_buffer_class",
                           "replay_buffer_class", "action_noise"})
_CONSTANT = re.compile(r"ConstantSchedule\(val=([-+0-9.eE]+|inf)\)")
#: SB3's defaults, for a model file whose own number and config are both missing.
_DEFAULTS = {"learning_rate": 3e-4, "clip_range": 0.2, "train_freq": 1}


class UnsafeModelError(ValueError):
    """A model file holds a pickled object this loader cannot rebuild without unpickling."""


def read_data(path: str | Path) -> dict[str, Any]:
    """The ``data`` entry of an SB3 model zip, as JSON (nothing decoded)."""
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            if "data" not in names or "policy.pth" not in names:
                raise UnsafeModelError(f"{path}: not an SB3 model (no data or policy.pth)")
            data = json.loads(archive.read("data"))
    except (zipfile.BadZipFile, OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise UnsafeModelError(f"{path}: not a readable SB3 model zip ({error})") from None
    if not isinstance(data, dict):
        raise UnsafeModelError(f"{path}: its data entry is not a JSON object")
    return data


def serialized_keys(data: dict[str, Any]) -> list[str]:
    """Entries SB3 would unpickle."""
    return sorted(k for k, v in data.items() if isinstance(v, dict) and SERIALIZED in v)


def object_keys(data: dict[str, Any]) -> list[str]:
    """Entries that stand for Python objects: pickled ones, and those :func:`without_pickles`
    left as readable fields (``":type:"`` and attributes) only."""
    return sorted(k for k, v in data.items()
                  if isinstance(v, dict) and (SERIALIZED in v or TYPE in v))


def without_pickles(raw: bytes) -> bytes:
    """An SB3 model zip (bytes) with every ``:serialized:`` blob removed from ``data``.

    The readable fields SB3 writes beside each blob stay; :func:`load_model` rebuilds the
    objects from them and from the run's config. The weights are untouched.
    """
    source = zipfile.ZipFile(io.BytesIO(raw))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as target:
        for info in source.infolist():
            content = source.read(info.filename)
            if info.filename == "data":
                data = json.loads(content)
                for key in serialized_keys(data):
                    data[key] = {k: v for k, v in data[key].items() if k != SERIALIZED}
                content = json.dumps(data, indent=4).encode()
            target.writestr(info.filename, content)
    return out.getvalue()


def load_model(path: str | Path, algo: type[BaseAlgorithm], algo_kwargs: dict[str, Any],
               **kwargs: Any) -> BaseAlgorithm:
    """``algo.load(path, **kwargs)`` with every ``:serialized:`` entry replaced.

    Parameters
    ----------
    algo_kwargs
        The run's algorithm arguments (``TrainConfig.algo_kwargs``), for the numbers the file
        holds only in pickled form.

    Raises
    ------
    UnsafeModelError
        If the file is not an SB3 zip, or holds a pickled entry that cannot be rebuilt.
    """
    data = read_data(path)
    custom: dict[str, Any] = {}
    for key in object_keys(data):
        custom[key] = _rebuild(key, data, algo, algo_kwargs, path)
    for key in ("observation_space", "action_space"):
        if key not in custom:
            raise UnsafeModelError(f"{path}: no {key} entry")
    return algo.load(str(path), custom_objects=custom, **kwargs)


def _rebuild(key: str, data: dict[str, Any], algo: type[BaseAlgorithm],
             algo_kwargs: dict[str, Any], path: str | Path) -> Any:
    entry = data[key]
    if key in _NONE_IS_FINE:
        return None
    if key in ("observation_space", "action_space"):
        return box_from_fields(entry, f"{path}: {key}")
    if key == "policy_class":
        return algo.policy_aliases["MlpPolicy"]
    if key == "lr_schedule":
        return constant_schedule(_number(data, "learning_rate", algo_kwargs, path))
    if key == "learning_rate":
        return _number(data, "learning_rate", algo_kwargs, path)
    if key in ("clip_range", "clip_range_vf"):
        match = _CONSTANT.search(str(entry.get("value_schedule", "")))
        value = float(match.group(1)) if match else algo_kwargs.get(key, _DEFAULTS["clip_range"])
        return constant_schedule(float(value))
    if key == "train_freq":
        value = algo_kwargs.get("train_freq", _DEFAULTS["train_freq"])
        return tuple(value) if isinstance(value, list) else value
    raise UnsafeModelError(
        f"{path}: entry {key!r} is a pickled object that this loader does not rebuild, and it "
        f"will not unpickle it. If you trust the file, load it with trust_pickle=True "
        f"(--trust-pickle)")


def constant_schedule(value: float) -> Any:
    """SB3's own constant schedule (what it pickles for a float learning rate or clip range)."""
    return FloatSchedule(ConstantSchedule(value))


def _number(data: dict[str, Any], key: str, algo_kwargs: dict[str, Any],
            path: str | Path) -> float:
    value = data.get(key)
    if not isinstance(value, int | float) or isinstance(value, bool):
        value = algo_kwargs.get(key, _DEFAULTS[key])
    if not isinstance(value, int | float) or not np.isfinite(value):
        raise UnsafeModelError(f"{path}: {key} is not a number ({value!r})")
    return float(value)


def box_from_fields(entry: dict[str, Any], name: str) -> gym.spaces.Box:
    """A ``Box`` from the readable fields SB3 writes beside a pickled space."""
    kind = str(entry.get(":type:", ""))
    if "gymnasium.spaces.box.Box" not in kind:
        raise UnsafeModelError(f"{name}: only Box spaces are rebuilt without unpickling, "
                               f"this one is {kind!r}")
    try:
        raw_shape = entry["_shape"]
        raw_shape = json.loads(raw_shape) if isinstance(raw_shape, str) else raw_shape
        shape = tuple(int(n) for n in raw_shape)
        dtype = np.dtype(str(entry["dtype"]))
        low, high = (_parse_array(entry[k], shape) for k in ("low", "high"))
    except (KeyError, ValueError, TypeError) as error:
        raise UnsafeModelError(f"{name}: unreadable space fields ({error})") from None
    if dtype.kind != "f":
        raise UnsafeModelError(f"{name}: a Box of {dtype} is not rebuilt")
    return gym.spaces.Box(low.astype(dtype), high.astype(dtype), shape, dtype)


def _parse_array(text: Any, shape: tuple[int, ...]) -> np.ndarray:
    """numpy's ``str`` of an array (or a JSON list) back to the array (no ``...``)."""
    if isinstance(text, list):
        return np.array(text, dtype=float).reshape(shape)
    text = str(text)
    if "..." in text:
        raise ValueError("abbreviated array")
    values = np.array(text.replace("[", " ").replace("]", " ").split(), dtype=float)
    return values.reshape(shape)
