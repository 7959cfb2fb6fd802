"""SAC's replay buffer as a plain ``.npz`` file (SB3's ``save_replay_buffer`` pickles it)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from stable_baselines3.common.buffers import ReplayBuffer

from train import atomic

#: The buffer's arrays; ``next_observations`` is absent with ``optimize_memory_usage``.
ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def save(buffer: ReplayBuffer, path: str | Path) -> None:
    """Write ``buffer``'s arrays and position to ``path`` (atomically)."""
    arrays = {name: getattr(buffer, name) for name in ARRAYS
              if getattr(buffer, name, None) is not None}
    arrays["pos"] = np.asarray(buffer.pos, dtype=np.int64)
    arrays["full"] = np.asarray(buffer.full)
    atomic.write_with(path, lambda handle: np.savez(handle, **arrays))


def load(buffer: ReplayBuffer, path: str | Path) -> None:
    """Fill ``buffer`` from ``path``; the shapes must be the buffer's own.

    Raises
    ------
    ValueError
        If the file is unreadable or its arrays do not fit ``buffer``.
    """
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except (OSError, ValueError, EOFError) as error:
        raise ValueError(f"{path}: not a replay buffer file ({error})") from None
    for name in ARRAYS:
        mine = getattr(buffer, name, None)
        if mine is None:
            continue
        if name not in arrays or arrays[name].shape != mine.shape:
            raise ValueError(f"{path}: {name} does not fit this buffer ({mine.shape})")
    for name in ARRAYS:
        if getattr(buffer, name, None) is not None:
            getattr(buffer, name)[...] = arrays[name]
    buffer.pos, buffer.full = int(arrays["pos"]), bool(arrays["full"])
