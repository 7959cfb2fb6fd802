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

import collections
import hashlib
import os
import sys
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
    """``~/.cache/bonnie_wbc/numba-<hash of the sources of wbc and bonnie_env, numba>``.

    A cache is safe to share between processes with and without DAQP's C binding: the symbol
    the compiled tick links always resolves (:mod:`wbc.solvers.daqp_c`)."""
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


def reference_record(name: str, fields: tuple[str, ...], module: str, doc: str) -> type:
    """A record of named ``fields`` that compiled code receives as one reference.

    Calling a compiled function from Python costs numba the typing and unboxing of every
    array it is handed (about 0.15 us each: a tick's records hold some 80); a numba
    ``StructRef`` is typed and unboxed once, whatever it holds (about 1 us). Build the record
    once, keep it, and pass it each call; its fields (arrays, floats, NamedTuples of them)
    are the arrays it was built from, not copies, so updates in place reach both sides.

    With numba this returns a ``StructRefProxy`` class, registered in ``module`` as ``name``'s
    numba type class ``<name>Type`` (the disk cache finds the type by that name). Construct
    it inside compiled code (``name(*values)`` in an ``@njit`` function of ``module``: cached,
    where numba's own Python-side constructor compiles anew in each process). Without numba
    it is a ``typing.NamedTuple`` of the same fields, which the uncompiled kernels read alike.
    Python code never reads the fields back through it: it keeps the records it built it from.
    """
    if not COMPILED:
        record = collections.namedtuple(name, fields)
        record.__module__, record.__doc__ = module, doc
        return record
    from numba.core import types
    from numba.experimental import structref

    def preprocess_fields(self: Any, members: Any) -> tuple:
        # Literal ints and strings would make a new type per value.
        return tuple((field, types.unliteral(kind)) for field, kind in members)

    owner = sys.modules[module]
    type_class = type(f"{name}Type", (types.StructRef,),
                      {"preprocess_fields": preprocess_fields, "__module__": module})
    structref.register(type_class)
    proxy = type(name, (structref.StructRefProxy,), {"__module__": module, "__doc__": doc})
    structref.define_proxy(proxy, type_class, list(fields))
    setattr(owner, type_class.__name__, type_class)
    return proxy
