"""Optional ahead-of-use compilation of the hot kernels with numba.

The controller's per-tick work is a few hundred floating-point operations; in CPython it is
dominated by interpreter and call overhead (about 100 us per tick), in compiled code it takes a
few microseconds. numba compiles the plain-Python kernels of :mod:`wbc.kernels` and
:mod:`wbc.solvers.dual_active_set` on first use and caches the machine code next to the
sources, so a 1 kHz loop (and a simulator running many of them) stays fast without a C build
step, and the same source runs uncompiled when numba is missing or disabled.

``WBC_DISABLE_NUMBA=1`` (or numba's own ``NUMBA_DISABLE_JIT=1``) runs the kernels as Python:
slow, but the same arithmetic, for debugging and for platforms without numba.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

try:
    if os.environ.get("WBC_DISABLE_NUMBA", "") == "1":
        raise ImportError("disabled by WBC_DISABLE_NUMBA")
    import numba
except ImportError:
    numba = None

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
