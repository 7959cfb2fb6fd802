"""The sha256 manifest of a run folder or shipped policy, written after and checked before use.

``manifest.json`` maps each file's path, relative to the folder, to its sha256. Every write of
a run folder is followed by an update of its entry (both atomic), so a file whose digest does
not match was truncated, was being replaced when the process died, or was changed by someone
else; loaders refuse it (:class:`ManifestError`) and resuming falls back to an earlier
checkpoint.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from train import atomic

MANIFEST = "manifest.json"


class ManifestError(ValueError):
    """A file is missing from the manifest, or its content differs from the recorded digest."""


def sha256(path: str | Path) -> str:
    """Hex sha256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def read(folder: str | Path) -> dict[str, str] | None:
    """The manifest of ``folder`` (``None`` if it has none).

    Raises
    ------
    ManifestError
        If ``manifest.json`` is not a JSON object of strings.
    """
    path = Path(folder) / MANIFEST
    if not path.exists():
        return None
    try:
        entries = json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError) as error:
        raise ManifestError(f"{path}: not valid JSON ({error})") from None
    if not isinstance(entries, dict) or not all(
            isinstance(k, str) and isinstance(v, str) for k, v in entries.items()):
        raise ManifestError(f"{path}: expected an object of path -> sha256")
    return entries


def record(folder: str | Path, *paths: str | Path) -> None:
    """Add or update the entries of ``paths`` (files inside ``folder``)."""
    folder = Path(folder)
    entries = read(folder) or {}
    for path in paths:
        entries[_relative(folder, path)] = sha256(path)
    atomic.write_text(folder / MANIFEST, json.dumps(entries, indent=1, sort_keys=True) + "\n")


def forget(folder: str | Path, *paths: str | Path) -> None:
    """Remove the entries of ``paths`` (a file that is about to be replaced or removed)."""
    folder = Path(folder)
    entries = read(folder) or {}
    for path in paths:
        entries.pop(_relative(folder, path), None)
    atomic.write_text(folder / MANIFEST, json.dumps(entries, indent=1, sort_keys=True) + "\n")


def matches(folder: str | Path, path: str | Path) -> bool:
    """Whether ``path`` exists and its digest is the one ``folder``'s manifest records."""
    try:
        check(folder, path)
    except (ManifestError, OSError):
        return False
    return True


def check(folder: str | Path, *paths: str | Path) -> None:
    """Raise :class:`ManifestError` unless each of ``paths`` is recorded with its digest."""
    folder = Path(folder)
    entries = read(folder)
    if entries is None:
        raise ManifestError(
            f"{folder}: no {MANIFEST}. Folders written before policy files went pickle-free "
            f"have none: convert it with `python -m train convert --policy {folder} "
            f"--trust-pickle` if you trust where it came from")
    for path in paths:
        name = _relative(folder, path)
        if name not in entries:
            raise ManifestError(f"{path}: not listed in {folder / MANIFEST}")
        if sha256(path) != entries[name]:
            raise ManifestError(f"{path}: its sha256 differs from {folder / MANIFEST} "
                                f"(truncated, interrupted or changed)")


def _relative(folder: Path, path: str | Path) -> str:
    return Path(path).resolve().relative_to(folder.resolve()).as_posix()
