"""Atomic file writes: a reader (or a resumed run) sees the old file or the new one, never half.

Every file of a run folder is written here: into a temporary file in the same folder, flushed
and ``fsync``-ed, then renamed over the target (``os.replace``, atomic on POSIX), and the folder
``fsync``-ed so that the rename itself survives a power cut. A process killed at any moment
leaves at most a stray ``.<name>.tmp-<pid>`` file, which loaders ignore.
"""

from __future__ import annotations

import contextlib
import io
import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import BinaryIO

TEMPORARY_MARK = ".tmp-"


@contextlib.contextmanager
def atomic_open(path: str | Path) -> Iterator[BinaryIO]:
    """``with atomic_open(path) as handle:`` write bytes; ``path`` appears only on success.

    If the body raises, the temporary file is removed and ``path`` keeps its old content.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}{TEMPORARY_MARK}{os.getpid()}")
    handle = open(temporary, "wb")  # closed below, before the rename
    try:
        yield handle
        handle.flush()
        os.fsync(handle.fileno())
        handle.close()
        os.replace(temporary, path)
    except BaseException:
        handle.close()
        with contextlib.suppress(OSError):
            temporary.unlink()
        raise
    _fsync_folder(path.parent)


def write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_open(path) as handle:
        handle.write(data)


def write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    write_bytes(path, text.encode("utf-8"))


def write_with(path: str | Path, writer: Callable[[BinaryIO], object]) -> None:
    """Let ``writer(handle)`` write into memory, then write the bytes to ``path`` atomically.

    For writers that seek (``zipfile`` in SB3's ``save``, ``np.savez``).
    """
    buffer = io.BytesIO()
    writer(buffer)
    write_bytes(path, buffer.getvalue())


def is_temporary(path: Path) -> bool:
    """Whether ``path`` is a leftover of an interrupted :func:`atomic_open`."""
    return path.name.startswith(".") and TEMPORARY_MARK in path.name


def _fsync_folder(folder: Path) -> None:
    try:
        descriptor = os.open(folder, os.O_RDONLY)
    except OSError:  # a platform without directory handles: the rename is what there is
        return
    try:
        os.fsync(descriptor)
    except OSError:
        pass
    finally:
        os.close(descriptor)
