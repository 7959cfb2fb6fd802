"""``native``: the project's own dual active-set solver (:mod:`wbc.solvers.dual_active_set`).

The measured default (README, "Choice of solver"). It needs nothing beyond numpy (numba makes it
fast), it is exact to round-off like DAQP and quadprog, and :mod:`wbc.kernels` compiles it into
the whole control tick. A leg in the air is dropped from the problem (its entries of ``x`` are
exactly zero), so the working set never holds the dependent rows ``f_z = 0`` and
``mu f_z +- f_x >= 0`` together.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wbc.exceptions import InvalidInput, SolverFailure
from wbc.solvers import dual_active_set as das
from wbc.solvers.backend import QPBackend

_REASONS = das.REASONS


class NativeBackend(QPBackend):
    """The controller's QP solved by :func:`wbc.solvers.dual_active_set.solve_dense_qp`."""

    name = "native"

    def __init__(self, constraint_matrix: NDArray[np.float64], options: Mapping[str, Any]) -> None:
        super().__init__(constraint_matrix, options)
        if self.options:
            raise InvalidInput(f"solver_options: native takes no options, got {sorted(options)}")

    def prepare_bounds(self, lower: NDArray[np.float64], upper: NDArray[np.float64]) -> Any:
        """``(free variables, N, b)`` with ``N x_free >= b``: each finite bound one row."""
        c = self.constraint_matrix
        n = c.shape[1]
        pinned = np.zeros(n, dtype=bool)
        keep = np.ones(len(lower), dtype=bool)
        for foot in range(len(lower) // 6):
            fz_row = 6 * foot + 4
            if lower[fz_row] == 0.0 and upper[fz_row] == 0.0:
                pinned[4 * foot: 4 * foot + 4] = True
                keep[6 * foot: 6 * foot + 6] = False
        free = np.flatnonzero(~pinned)
        rows: list[NDArray[np.float64]] = []
        values: list[float] = []
        for i in np.flatnonzero(keep):
            if np.isfinite(lower[i]):
                rows.append(c[i, free])
                values.append(float(lower[i]))
            if np.isfinite(upper[i]):
                rows.append(-c[i, free])
                values.append(-float(upper[i]))
        matrix = np.array(rows, dtype=float).reshape(len(rows), len(free))
        return free, np.ascontiguousarray(matrix), np.array(values, dtype=float)

    def solve(
        self, hessian: NDArray[np.float64], linear: NDArray[np.float64], bounds: Any
    ) -> NDArray[np.float64]:
        free, rows, values = bounds
        out = np.zeros(hessian.shape[0])
        if len(free) == 0:
            return out
        if len(free) == hessian.shape[0]:
            p, q = np.ascontiguousarray(hessian, dtype=float), np.asarray(linear, dtype=float)
        else:
            p, q = hessian[np.ix_(free, free)], linear[free]
        x = np.empty(len(free))
        code = das.solve_dense_qp(p, q, rows, values, x, np.empty(len(values)))
        if code != das.SOLVED:
            raise SolverFailure(f"native: {_REASONS.get(code, f'code {code}')}")
        out[free] = x
        return out
