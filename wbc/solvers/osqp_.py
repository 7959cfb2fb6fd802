"""OSQP, the operator-splitting solver named in the design, called through its own interface.

``qpsolvers.solve_qp`` would rebuild OSQP's sparse workspace on every call (about 1.3 ms here);
this backend sets it up once with a dense sparsity pattern and then only ``update``s the numbers,
which keeps OSQP's own warm start (previous primal and dual iterates) as well.

OSQP stops at a tolerance. The defaults below (``eps_abs = eps_rel = 1e-7``) make its answer agree
with an exact active-set solve to about 1e-6 relative in the objective (measured by
``benchmarks/wbc_solvers.py``). Polishing is off: OSQP 1.1 prints "Polishing not needed" to stdout
on every call where no constraint is active, whatever ``verbose`` says, which would flood a
training log at 500 Hz.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import osqp
import scipy.sparse as sparse
from numpy.typing import NDArray

from wbc.exceptions import InvalidInput, SolverFailure
from wbc.solvers.backend import QPBackend

DEFAULT_OPTIONS: dict[str, Any] = {
    "eps_abs": 1e-7,
    "eps_rel": 1e-7,
    "polishing": False,
    "max_iter": 10000,
    "verbose": False,
}
_OSQP_INF = 1e30


class OSQPBackend(QPBackend):
    """The controller's QP solved by a persistent ``osqp.OSQP`` workspace."""

    name = "osqp"

    def __init__(self, constraint_matrix: NDArray[np.float64], options: Mapping[str, Any]) -> None:
        super().__init__(constraint_matrix, {**DEFAULT_OPTIONS, **options})
        n = self.constraint_matrix.shape[1]
        # Structural pattern of P's upper triangle, fixed so update(Px=...) can be used; the
        # ones are placeholders overwritten on every call.
        upper_pattern = sparse.csc_matrix(np.triu(np.ones((n, n))))
        self._rows, self._cols = upper_pattern.nonzero()
        order = np.lexsort((self._rows, self._cols))  # CSC order: by column, then row
        self._rows, self._cols = self._rows[order], self._cols[order]
        self._pattern = upper_pattern
        self._solver: osqp.OSQP | None = None
        self._a = sparse.csc_matrix(self.constraint_matrix)
        # OSQP checks settings only in setup: try them on a 1x1 problem now, so a typo fails
        # here rather than sending every tick to the fallback.
        one = sparse.csc_matrix(np.ones((1, 1)))
        try:
            osqp.OSQP().setup(one, np.zeros(1), one, np.zeros(1), np.ones(1), **self.options)
        except Exception as error:  # osqp raises TypeError, ValueError and OSQPException
            raise InvalidInput(f"solver_options: osqp rejected {self.options}: "
                               f"{type(error).__name__}: {error}") from error

    def reset(self) -> None:
        self._solver = None

    def prepare_bounds(
        self, lower: NDArray[np.float64], upper: NDArray[np.float64]
    ) -> Any:
        return (np.maximum(lower, -_OSQP_INF), np.minimum(upper, _OSQP_INF))

    def solve(
        self, hessian: NDArray[np.float64], linear: NDArray[np.float64], bounds: Any
    ) -> NDArray[np.float64]:
        lower, upper = bounds
        values = hessian[self._rows, self._cols]
        try:
            if self._solver is None:
                p = sparse.csc_matrix((values, self._pattern.indices, self._pattern.indptr),
                                      shape=self._pattern.shape)
                solver = osqp.OSQP()
                solver.setup(p, linear, self._a, lower, upper, **self.options)
                self._solver = solver
            else:
                self._solver.update(Px=values, q=linear, l=lower, u=upper)
            # raise_error=False: the status is checked below; without it OSQP 1.1 warns on
            # every call that the default will change.
            result = self._solver.solve(raise_error=False)
        except Exception as error:
            self._solver = None
            raise SolverFailure(f"osqp: {type(error).__name__}: {error}") from error
        status = str(result.info.status)
        if status != "solved":
            self._solver = None
            raise SolverFailure(f"osqp: status {status!r} after {result.info.iter} iterations")
        return np.asarray(result.x, dtype=float)
