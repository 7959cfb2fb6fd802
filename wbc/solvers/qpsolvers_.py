"""Any other backend, through ``qpsolvers.solve_qp``.

This is how every solver that qpsolvers knows (Clarabel, HiGHS, PIQP, CVXOPT, ...) works through
``WBCConfig.solver``. The two-sided rows ``lower <= C x <= upper`` are rewritten as qpsolvers'
``G x <= h`` and ``A x = b`` by :func:`wbc.solvers.backend.one_sided_rows`; the previous solution
is passed as ``initvals`` to the solvers that use it. The conversion and
qpsolvers' own checks cost tens of microseconds, so the fast solvers have direct backends beside
this one; the name ``"qpsolvers:NAME"`` forces this path for any of them, for comparison.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import qpsolvers
from numpy.typing import NDArray

from wbc.exceptions import InvalidInput, SolverFailure
from wbc.solvers.backend import QPBackend, one_sided_rows

PREFIX = "qpsolvers:"
#: Tolerances qpsolvers would otherwise leave at the solvers' own defaults: OSQP's 1e-3 made a
#: third of the ticks fail the controller's feasibility check (tests/wbc measured 321 of 1000).
DEFAULT_OPTIONS: dict[str, dict[str, Any]] = {
    "osqp": {"eps_abs": 1e-7, "eps_rel": 1e-7, "polishing": False, "max_iter": 10000},
    "proxqp": {"eps_abs": 1e-9, "eps_rel": 0.0, "max_iter": 200},
}
#: Solvers that take no warm start: qpsolvers warns on every call that is given one.
NO_WARM_START = frozenset({"highs"})


class QpsolversBackend(QPBackend):
    """The controller's QP solved by ``qpsolvers.solve_qp(..., solver=solver)``."""

    def __init__(
        self, constraint_matrix: NDArray[np.float64], options: Mapping[str, Any], solver: str
    ) -> None:
        super().__init__(constraint_matrix, {**DEFAULT_OPTIONS.get(solver, {}), **options})
        self.solver = solver
        self.name = PREFIX + solver
        self._warm_start = solver not in NO_WARM_START
        self._previous: NDArray[np.float64] | None = None
        # Options reach the solver only in a solve: try them on a 1-variable problem now.
        try:
            qpsolvers.solve_qp(np.eye(1), np.zeros(1), lb=-np.ones(1), ub=np.ones(1),
                               solver=solver, **self.options)
        except (TypeError, ValueError, AttributeError, KeyError) as error:
            raise InvalidInput(f"solver_options: {solver} rejected {self.options}: {error}") \
                from None

    def reset(self) -> None:
        self._previous = None

    def prepare_bounds(
        self, lower: NDArray[np.float64], upper: NDArray[np.float64]
    ) -> Any:
        e_rows, e_values, g_rows, h_values = one_sided_rows(self.constraint_matrix, lower, upper)
        if len(e_values) == 0:
            return g_rows, h_values, None, None
        return g_rows, h_values, e_rows, e_values

    def solve(
        self, hessian: NDArray[np.float64], linear: NDArray[np.float64], bounds: Any
    ) -> NDArray[np.float64]:
        g, h, a_eq, b_eq = bounds
        try:
            x = qpsolvers.solve_qp(
                hessian, linear, g, h, a_eq, b_eq,
                solver=self.solver, initvals=self._previous if self._warm_start else None,
                **self.options,
            )
        except Exception as error:
            self._previous = None
            raise SolverFailure(f"{self.name}: {type(error).__name__}: {error}") from error
        if x is None:
            self._previous = None
            raise SolverFailure(f"{self.name}: no solution returned")
        self._previous = np.asarray(x, dtype=float)
        return self._previous
