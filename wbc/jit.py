"""Optional ahead-of-use compilation of the hot kernels with numba.

The controller's per-tick work is a few hundred floating-point operations; in CPython it is
dominated by interpreter and call overhead (about 100 us per tick), in compiled code it takes a
few microseconds. numba compiles the plain-Python kernels (``wbc.kernels``, the native solver,
``wbc.locomotion``, ``wbc.estimation``, and the simulator's loop in ``bonnie_env``) on first use
and caches the machine code, so a 1 kHz loop (and a simulator running many of them) stays fast
without a C build step, and the same source runs uncompiled when numba is missing or disabled.

**The cache is keyed by the code.** numba checks a cached function only against its own file's
timestamp, not against the files of the kernels it calls and inlines: after an update that
changes only a callee, it would run the old machine code. So unless ``NUMBA_CACHE_DIR`` is set,
the cache lives in ``~/.cache/bonnie_wbc/numba-<hash>``, the hash covering every source file of
``wbc`` and ``bonnie_env`` and numba's version: changed code compiles afresh (about 30 s).
Old folders there can be deleted at any time.

``WBC_DISABLE_NUMBA=1`` (or numba's own ``NUMBA_DISABLE_JIT=1``) runs the kernels as Python:
slow, but the same arithmetic, for debugging and for platforms without numba.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

try:
    if os.environ.get("WBC_DISABLE_NUMBA", "") == "1":
        raise ImportError("disabled by WBC_DISABLE_NUMBA")
    import numba
except ImportError:
    numba = None

def _cache_folder(numba_version: str) -> Path:
    """``~/.cache/bonnie_wbc/numba-<hash of the sources of wbc and bonnie_env, numba>``."""
    digest = hashlib.sha256(numba_version.encode())
    root = Path(__file__).resolve().parent.parent
    for package in ("wbc", "bonnie_env"):
        for source in sorted((root / package).rglob("*.py")):
            digest.update(str(source.relative_to(root)).encode())
            digest.update(source.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return base / "bonnie_wbc" / f"numba-{digest.hexdigest()[:16]}"


if numba is not None and not os.environ.get("NUMBA_CACHE_DIR"):
    try:
        _folder = _cache_folder(numba.__version__)
        _folder.mkdir(parents=True, exist_ok=True)
        # Read when each kernel's cache is created (at decoration), so this applies even if
        # numba was imported before wbc.
        numba.config.CACHE_DIR = str(_folder)
    except OSError:  # no writable home: numba's default, beside the sources
        pass

#: Whether the kernels run compiled.
COMPILED: bool = numba is not None and os.environ.get("NUMBA_DISABLE_JIT", "") != "1"


def njit(function: F) -> F:
    """Compile ``function`` in nopython mode (cached on disk), or return it unchanged.

    ``error_model="numpy"``: a division by zero gives inf or NaN instead of raising, as numpy
    does; every kernel checks its outputs for finiteness, which catches both.
    """
    if numba is None:
        return function
    return numba.njit(cache=True, nogil=True, error_model="numpy")(function)
