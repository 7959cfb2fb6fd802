"""DAQP's C solver, callable from numba-compiled code: the compiled tick with ``solver="daqp"``.

Through its Python interface a DAQP solve costs the tick about 30 us of Python (typing the
arrays, the ``Model`` call, the acceptance check and two compiled halves around it), against a
native tick of about 12 us in all: the environment with DAQP ran at 3.7-4.2x its bare physics,
native at about 2x. The ``daqp`` wheel's extension module exports the library's C functions, so
the compiled tick calls ``daqp_quadprog`` directly (:func:`dense_qp`), on the same reduced
problem the native solver gets (the stance feet's wrenches, one-sided rows ``N x >= b``), and
the whole tick, the environment's compiled loop included, runs without Python with either
solver.

``daqp_quadprog`` takes its problem and result as C structs. Their layout (:class:`Problem`,
:class:`Result`) is that of DAQP 0.11's ``types.h`` and ``api.h``; the binding is used only
with a ``daqp`` of that minor version (:data:`LAYOUT_VERSION`), whose extension exports the
symbol, and when the symbol numba will call is that extension's own. Otherwise
:data:`AVAILABLE` is False with the reason in :data:`REASON`, and ``solver="daqp"`` solves
through the Python interface (:class:`wbc.solvers.daqp_.DAQPBackend`) between the tick's two
compiled halves, with the same answers. A solve here starts cold (``daqp_quadprog`` sets up
and frees its workspace each call): on the 8-variable problem that costs less than the Python
interface's warm start saves.

Settings: DAQP's defaults (``settings = NULL``). A ``solver_options`` for DAQP selects the
Python interface, which applies them; so does ``WBC_DAQP_C=0`` in the environment.
"""

from __future__ import annotations

import ctypes
import importlib.metadata
import os

import numpy as np
from numpy.typing import NDArray

from wbc.jit import COMPILED, njit
from wbc.solvers.dual_active_set import (
    INFEASIBLE,
    ITERATION_LIMIT,
    NOT_FINITE,
    NOT_POSITIVE_DEFINITE,
    SOLVED,
)

#: The ``daqp`` minor version whose struct layout :class:`Problem` and :class:`Result` copy.
LAYOUT_VERSION = "0.11"
#: DAQP's bound for "unbounded" (``DAQP_INF``).
DAQP_INF = 1e30


class Problem(ctypes.Structure):
    """``DAQPProblem`` (DAQP 0.11, ``types.h``): ``min 1/2 x'Hx + f'x`` s.t.
    ``blower <= A x <= bupper``; ``ms`` simple bounds first (none here)."""

    _fields_ = [("n", ctypes.c_int), ("m", ctypes.c_int), ("ms", ctypes.c_int),
                ("H", ctypes.c_void_p), ("f", ctypes.c_void_p), ("A", ctypes.c_void_p),
                ("bupper", ctypes.c_void_p), ("blower", ctypes.c_void_p),
                ("sense", ctypes.c_void_p), ("break_points", ctypes.c_void_p),
                ("nh", ctypes.c_int), ("problem_type", ctypes.c_int)]


class Result(ctypes.Structure):
    """``DAQPResult`` (DAQP 0.11, ``api.h``)."""

    _fields_ = [("x", ctypes.c_void_p), ("lam", ctypes.c_void_p), ("fval", ctypes.c_double),
                ("soft_slack", ctypes.c_double), ("exitflag", ctypes.c_int),
                ("iter", ctypes.c_int), ("nodes", ctypes.c_int),
                ("solve_time", ctypes.c_double), ("setup_time", ctypes.c_double)]


# Word (8-byte) and half-word (4-byte) offsets of the fields the kernel writes and reads.
_P_WORDS = ctypes.sizeof(Problem) // 8
_P_N, _P_M, _P_MS = (Problem.n.offset // 4, Problem.m.offset // 4, Problem.ms.offset // 4)
_P_H, _P_F, _P_A = Problem.H.offset // 8, Problem.f.offset // 8, Problem.A.offset // 8
_P_UPPER, _P_LOWER = Problem.bupper.offset // 8, Problem.blower.offset // 8
_P_SENSE, _P_NH = Problem.sense.offset // 8, Problem.nh.offset // 4
_R_WORDS = ctypes.sizeof(Result) // 8
_R_X, _R_LAM, _R_FLAG = Result.x.offset // 8, Result.lam.offset // 8, Result.exitflag.offset // 4

AVAILABLE = False
#: Why the compiled DAQP is unavailable ("" when it is available).
REASON = ""


def _binding_problem() -> str:
    """Why ``daqp_quadprog`` must not be called from compiled code ("" if it may be); with
    numba present (``llvmlite`` imported below)."""
    if os.environ.get("WBC_DAQP_C", "") == "0":
        return "disabled by WBC_DAQP_C=0"
    try:
        import daqp

        version = importlib.metadata.version("daqp")
    except (ImportError, importlib.metadata.PackageNotFoundError) as error:
        return f"daqp is not installed, or has no package metadata ({error})"
    if ".".join(version.split(".")[:2]) != LAYOUT_VERSION:
        return f"daqp {version}: the binding copies the struct layout of {LAYOUT_VERSION}"
    try:
        own = ctypes.cast(ctypes.CDLL(daqp.__file__).daqp_quadprog, ctypes.c_void_p).value
    except (OSError, AttributeError) as error:
        return f"{daqp.__file__} does not export daqp_quadprog ({error})"
    llvmlite.binding.load_library_permanently(daqp.__file__)
    if llvmlite.binding.address_of_symbol("daqp_quadprog") != own:
        return "daqp_quadprog resolves to another library than the daqp package's"
    return ""


@ctypes.CFUNCTYPE(None, ctypes.c_uint64, ctypes.c_uint64, ctypes.c_uint64)
def _refuse(result: int, problem: int, settings: int) -> None:
    """What ``daqp_quadprog`` resolves to where the binding is unavailable: exit flag 0, a
    failure (the tick sends its fallback). Machine code that numba cached where DAQP was bound
    links the symbol even in its native branch; without a definition, loading it would crash
    the process (a cache shared with a process that has no daqp, or WBC_DAQP_C=0)."""
    ctypes.c_int.from_address(result + Result.exitflag.offset).value = 0


if COMPILED:
    import llvmlite.binding
    from numba import types
    from numba.core.types import ExternalFunction

    REASON = _binding_problem()
    AVAILABLE = not REASON
    if not AVAILABLE:
        # Explicitly added symbols take precedence over loaded libraries in LLVM's lookup.
        llvmlite.binding.add_symbol("daqp_quadprog", ctypes.cast(_refuse, ctypes.c_void_p).value)
    _quadprog = ExternalFunction("daqp_quadprog",
                                 types.void(types.uint64, types.uint64, types.uint64))

    # ``arrays`` are the buffers the structs point into, passed only to hold them: numba frees
    # an array after its last use in a function, and taking its address is not a use that
    # lasts.
    @njit
    def _call(result: NDArray[np.int64], problem: NDArray[np.int64], arrays: tuple) -> None:
        _quadprog(result.ctypes.data, problem.ctypes.data, 0)  # 0: DAQP's default settings
else:
    REASON = "numba is disabled or missing"

    def _call(result: NDArray[np.int64], problem: NDArray[np.int64], arrays: tuple) -> None:
        """Never reached: the controller picks this solver only where AVAILABLE. An exit flag
        of 0 reads as a failure (the fallback), not as a solution."""
        result.view(np.int32)[_R_FLAG] = 0


@njit
def dense_qp(hessian: NDArray[np.float64], linear: NDArray[np.float64],
             rows: NDArray[np.float64], bounds: NDArray[np.float64],
             x: NDArray[np.float64], multipliers: NDArray[np.float64]) -> int:
    """:func:`wbc.solvers.dual_active_set.solve_dense_qp`'s problem and codes, solved by DAQP:
    ``min 1/2 x^T P x + q^T x`` s.t. ``N x >= b``; the minimiser goes to ``x``, the
    constraints' multipliers (``>= 0``) to ``multipliers``.

    Parameters
    ----------
    hessian, linear
        ``P`` (n, n), symmetric positive definite, and ``q`` (n,).
    rows, bounds
        ``N`` (m, n) and ``b`` (m,).
    x, multipliers
        Outputs, (n,) and (m,).

    Returns
    -------
    int
        ``SOLVED``, or a negative code: ``INFEASIBLE`` (DAQP's infeasible and unbounded),
        ``ITERATION_LIMIT`` (its iteration and time limits and cycling),
        ``NOT_POSITIVE_DEFINITE`` (non-convex) or ``NOT_FINITE`` (a non-finite input or
        result, any other failure). A bound of ``-inf`` is no bound.
    """
    n, m = hessian.shape[0], rows.shape[0]
    # DAQP would ignore a NaN row or bound (tried: "solved"); the native solver refuses them.
    for values in (hessian.ravel(), rows.ravel()):
        for value in values:
            if not np.isfinite(value):
                return NOT_FINITE
    for values in (linear, bounds):
        for value in values:
            if np.isnan(value) or value == np.inf:  # a bound of -inf is "no bound"
                return NOT_FINITE
    # DAQP reads row-major, contiguous arrays; the copies also keep its inputs alive.
    h = np.ascontiguousarray(hessian)
    f = np.ascontiguousarray(linear)
    a = np.ascontiguousarray(rows)
    lower = np.empty(m)
    upper = np.full(m, DAQP_INF)
    for i in range(m):
        lower[i] = max(bounds[i], -DAQP_INF)
    sense = np.zeros(m, dtype=np.int32)
    lam = np.zeros(m)
    out = np.zeros(n)
    problem = np.zeros(_P_WORDS, dtype=np.int64)
    half = problem.view(np.int32)
    half[_P_N], half[_P_M], half[_P_MS], half[_P_NH] = n, m, 0, 0  # no hierarchy
    problem[_P_H], problem[_P_F], problem[_P_A] = h.ctypes.data, f.ctypes.data, a.ctypes.data
    problem[_P_UPPER], problem[_P_LOWER] = upper.ctypes.data, lower.ctypes.data
    problem[_P_SENSE] = sense.ctypes.data
    result = np.zeros(_R_WORDS, dtype=np.int64)
    result[_R_X], result[_R_LAM] = out.ctypes.data, lam.ctypes.data
    _call(result, problem, (h, f, a, upper, lower, sense, lam, out))
    flag = result.view(np.int32)[_R_FLAG]
    if flag == -1 or flag == -3:
        return INFEASIBLE
    if flag == -2 or flag == -4 or flag == -7:  # cycling, iteration or time limit
        return ITERATION_LIMIT
    if flag == -5:
        return NOT_POSITIVE_DEFINITE
    if flag < 1:  # 0 (the stub), -6 (overdetermined start), -8 (unsupported)
        return NOT_FINITE
    # 1 optimal, 2 soft-optimal, 4 optimal but inexact, ...: as the Python interface's
    # backend, any positive flag is an answer, and the tick's acceptance check judges it.
    for i in range(n):
        if not np.isfinite(out[i]):
            return NOT_FINITE
        x[i] = out[i]
    for i in range(m):
        # DAQP's multipliers are signed by the side that is active (negative: the lower).
        multipliers[i] = -lam[i]
    return SOLVED
