"""DAQP's C solver called from compiled code (:mod:`wbc.solvers.daqp_c`), against DAQP's own
Python interface (the same library through its wrapper), the native solver and the KKT
conditions."""

from __future__ import annotations

import importlib.metadata
import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import wbc
from wbc import kernels
from wbc.jit import COMPILED
from wbc.solvers import daqp_c
from wbc.solvers import dual_active_set as das

daqp = pytest.importorskip("daqp")

REPO = Path(__file__).resolve().parents[2]
#: Where the binding must load: a Linux wheel of the daqp version whose layout it copies
#: (elsewhere it may or may not; the Python interface then serves).
EXPECTED = (COMPILED and platform.system() == "Linux" and os.environ.get("WBC_DAQP_C") != "0"
            and importlib.metadata.version("daqp").startswith(daqp_c.LAYOUT_VERSION + "."))
needs_binding = pytest.mark.skipif(not daqp_c.AVAILABLE, reason=daqp_c.REASON or "unavailable")


def test_the_binding_loads_where_it_should() -> None:
    if EXPECTED:
        assert daqp_c.AVAILABLE, daqp_c.REASON
    assert (daqp_c.REASON == "") == daqp_c.AVAILABLE


def _problem(rng: np.random.Generator, n: int, m: int) -> tuple[np.ndarray, ...]:
    factor = rng.normal(size=(n, n))
    hessian = factor @ factor.T + 0.1 * np.eye(n)
    rows = rng.normal(size=(m, n))
    # Feasible by construction: a point that meets every row with some slack.
    bounds = rows @ rng.normal(size=n) - rng.uniform(0.0, 1.0, m)
    return hessian, 5.0 * rng.normal(size=n), rows, bounds


@needs_binding
@pytest.mark.parametrize(("n", "m"), [(4, 6), (8, 12), (8, 1), (3, 9)])
def test_solutions_match_daqps_python_interface_and_the_native_solver(n: int, m: int) -> None:
    rng = np.random.default_rng(n * 100 + m)
    active = 0
    for _ in range(100):
        hessian, linear, rows, bounds = _problem(rng, n, m)
        x, lam = np.full(n, np.nan), np.full(m, np.nan)
        assert daqp_c.dense_qp(hessian, linear, rows, bounds, x, lam) == das.SOLVED
        # DAQP's Python interface: blower <= A x <= bupper, multipliers signed by the side.
        x_py, _, flag, info = daqp.solve(hessian, linear, rows, np.full(m, 1e30), bounds,
                                         np.zeros(m, dtype=np.int32))
        assert flag == 1
        np.testing.assert_allclose(x, x_py, rtol=0, atol=1e-12)
        np.testing.assert_allclose(lam, -info["lam"], rtol=0, atol=1e-12)
        x_native, lam_native = np.empty(n), np.empty(m)
        assert das.solve_dense_qp(hessian, linear, rows, bounds, x_native,
                                  lam_native) == das.SOLVED
        np.testing.assert_allclose(x, x_native, rtol=0, atol=1e-8)
        # KKT: stationarity, dual and primal feasibility, complementarity.
        scale = max(1.0, np.abs(linear).max())
        np.testing.assert_allclose(hessian @ x + linear, rows.T @ lam, rtol=0, atol=1e-9 * scale)
        assert (lam >= -1e-12).all()
        slack = rows @ x - bounds
        assert (slack >= -1e-9).all()
        assert np.abs(lam * slack).max() < 1e-8 * scale
        active += int((lam > 1e-9).any())
    assert active > 20  # the constraints matter in most of these problems


@needs_binding
def test_failures_get_the_native_solvers_codes() -> None:
    eye, zero = np.eye(2), np.zeros(2)
    x, lam = np.zeros(2), np.zeros(2)
    # x0 >= 1 and -x0 >= 1.
    rows, bounds = np.array([[1.0, 0.0], [-1.0, 0.0]]), np.ones(2)
    assert daqp_c.dense_qp(eye, zero, rows, bounds, x, lam) == das.INFEASIBLE
    assert das.solve_dense_qp(eye, zero, rows, bounds, x, lam) == das.INFEASIBLE
    assert daqp_c.dense_qp(-eye, zero, rows[:1], bounds[:1], x, lam[:1]) \
        == das.NOT_POSITIVE_DEFINITE
    bad = eye.copy()
    bad[1, 1] = np.nan
    assert daqp_c.dense_qp(bad, zero, rows[:1], bounds[:1], x, lam[:1]) == das.NOT_FINITE
    assert daqp_c.dense_qp(eye, np.array([np.inf, 0.0]), rows[:1], bounds[:1], x,
                           lam[:1]) == das.NOT_FINITE
    # DAQP itself would drop a NaN row or bound and call the rest solved.
    assert daqp_c.dense_qp(eye, zero, np.array([[np.nan, 0.0]]), bounds[:1], x,
                           lam[:1]) == das.NOT_FINITE
    assert daqp_c.dense_qp(eye, zero, rows[:1], np.array([np.nan]), x, lam[:1]) \
        == das.NOT_FINITE
    assert das.solve_dense_qp(eye, zero, rows[:1], np.array([np.nan]), x, lam[:1]) \
        == das.NOT_FINITE
    # A failure leaves no state behind: the next, feasible problem is solved.
    assert daqp_c.dense_qp(eye, np.array([-3.0, 0.0]), rows[:1], bounds[:1], x,
                           lam[:1]) == das.SOLVED
    np.testing.assert_allclose(x, [3.0, 0.0], atol=1e-14)


def test_which_configurations_run_compiled() -> None:
    assert kernels.compiled_solver(wbc.WBCConfig(solver="native")) == kernels.QP_NATIVE
    daqp_solver = kernels.QP_DAQP if daqp_c.AVAILABLE else None
    assert kernels.compiled_solver(wbc.WBCConfig(solver="daqp")) == daqp_solver
    # DAQP's settings go through its Python interface; other backends run from Python.
    assert kernels.compiled_solver(wbc.WBCConfig(solver="daqp",
                                                 solver_options={"iter_limit": 50})) is None
    assert kernels.compiled_solver(wbc.WBCConfig(solver="osqp")) is None
    packed = kernels.pack_config(wbc.WBCConfig(solver="osqp"))
    assert packed.qp_solver == kernels.QP_NATIVE
    packed = kernels.pack_config(wbc.WBCConfig(solver="daqp"))
    assert packed.qp_solver == (kernels.QP_DAQP if daqp_c.AVAILABLE else kernels.QP_NATIVE)


#: Runs the compiled WBC tick with both solver codes; prints the two return codes.
_TICK = """
import numpy as np
import wbc
from wbc import kernels
from wbc.solvers import daqp_c
packed = kernels.pack_config(wbc.WBCConfig(solver="native"))
ref = np.vstack([[0, 0, 0.5], np.zeros(3), np.eye(3), np.zeros(3)])
feet = np.array([[0.0, -0.1, 0.0], [0.0, 0.1, 0.0]])
codes = []
for qp_solver in (kernels.QP_NATIVE, kernels.QP_DAQP):
    u = np.zeros(8)
    codes.append(kernels.wbc_solve(packed._replace(qp_solver=qp_solver), np.array([0, 0, 0.5]),
                                   np.zeros(3), np.eye(3), np.zeros(3), feet, ref, True, True,
                                   np.zeros(8), u, np.zeros(6), np.zeros(6), np.zeros((4, 3))))
    assert np.isfinite(u).all() and u[2] > 0 and u[6] > 0, u
print(daqp_c.AVAILABLE, *codes)
"""


@needs_binding
def test_a_shared_cache_loads_where_daqp_is_not_bound(tmp_path: Path) -> None:
    """Machine code cached where DAQP's C solver was bound links its symbol; loaded where the
    binding is off (WBC_DAQP_C=0, a process without daqp), it must run, not crash: the symbol
    resolves to a stub that fails the solve, and the tick sends its fallback."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path), "PYTHONPATH": str(REPO)}
    env.pop("WBC_DISABLE_NUMBA", None)
    first = subprocess.run([sys.executable, "-c", _TICK], env=env, capture_output=True,
                           text=True, timeout=300)
    assert first.returncode == 0, first.stderr[-2000:]
    assert first.stdout.split() == ["True", "1", "1"]
    assert list(tmp_path.rglob("*.nbi")), "nothing was cached"
    second = subprocess.run([sys.executable, "-c", _TICK], env={**env, "WBC_DAQP_C": "0"},
                            capture_output=True, text=True, timeout=300)
    assert second.returncode == 0, (second.returncode, second.stderr[-2000:])
    available, native, daqp_code = second.stdout.split()
    assert available == "False" and native == "1" and int(daqp_code) < 0
