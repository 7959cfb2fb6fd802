"""quadprog: Goldfarb-Idnani dual active-set method (a C port of the Fortran original).

quadprog takes ``C^T x >= b`` with equalities first, so the finite bounds of each contact state
are stacked once: equal bounds become equalities, and every other finite bound one inequality
row. It has no
warm start; it is exact to round-off like DAQP and about twice as slow here.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import quadprog
from numpy.typing import NDArray

from wbc.exceptions import SolverFailure
from wbc.solvers.backend import QPBackend


class QuadprogBackend(QPBackend):
    """The controller's QP solved by ``quadprog.solve_qp``."""

    name = "quadprog"

    def prepare_bounds(
        self, lower: NDArray[np.float64], upper: NDArray[np.float64]
    ) -> Any:
        c = self.constraint_matrix
        equal = lower == upper
        has_lower = np.isfinite(lower) & ~equal
        has_upper = np.isfinite(upper) & ~equal
        rows = np.concatenate([c[equal], c[has_lower], -c[has_upper]])
        values = np.concatenate([lower[equal], lower[has_lower], -upper[has_upper]])
        return rows.T.copy(), values, int(equal.sum())

    def solve(
        self, hessian: NDArray[np.float64], linear: NDArray[np.float64], bounds: Any
    ) -> NDArray[np.float64]:
        rows_t, values, n_equal = bounds
        try:
            x = quadprog.solve_qp(hessian, -linear, rows_t, values, n_equal, **self.options)[0]
        except Exception as error:
            raise SolverFailure(f"quadprog: {type(error).__name__}: {error}") from error
        return np.asarray(x, dtype=float)
