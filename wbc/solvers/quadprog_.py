"""quadprog: Goldfarb-Idnani dual active-set method (a C port of the Fortran original).

quadprog takes ``C^T x >= b`` with equalities first, so the bounds of each contact state are
rewritten once by :func:`wbc.solvers.backend.one_sided_rows`. It has no
warm start; it is exact to round-off like DAQP and about twice as slow here.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import quadprog
from numpy.typing import NDArray

from wbc.exceptions import InvalidInput, SolverFailure
from wbc.solvers.backend import QPBackend, one_sided_rows


class QuadprogBackend(QPBackend):
    """The controller's QP solved by ``quadprog.solve_qp``."""

    name = "quadprog"

    def __init__(self, constraint_matrix: NDArray[np.float64], options: Mapping[str, Any]) -> None:
        super().__init__(constraint_matrix, options)
        unknown = sorted(set(self.options) - {"factorized"})
        if unknown:
            raise InvalidInput(f"solver_options: quadprog takes only 'factorized', got {unknown}")

    def prepare_bounds(
        self, lower: NDArray[np.float64], upper: NDArray[np.float64]
    ) -> Any:
        e_rows, e_values, g_rows, h_values = one_sided_rows(self.constraint_matrix, lower, upper)
        # quadprog: C^T x >= b, the first meq rows equalities.
        rows = np.vstack([e_rows, -g_rows])
        return rows.T.copy(), np.concatenate([e_values, -h_values]), len(e_values)

    def solve(
        self, hessian: NDArray[np.float64], linear: NDArray[np.float64], bounds: Any
    ) -> NDArray[np.float64]:
        rows_t, values, n_equal = bounds
        try:
            x = quadprog.solve_qp(hessian, -linear, rows_t, values, n_equal, **self.options)[0]
        except Exception as error:
            raise SolverFailure(f"quadprog: {type(error).__name__}: {error}") from error
        return np.asarray(x, dtype=float)
