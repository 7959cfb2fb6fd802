"""DAQP: a dual active-set solver written for small dense QPs in real-time control.

The measured default (README, "Choice of solver"): on the controller's 8-variable problem it is the
fastest installed backend and exact to round-off, because an active-set method terminates on the
optimal working set rather than at a tolerance. Its ``Model`` interface allocates once and keeps
the working set between calls, which is the warm start (a standing robot's QP usually needs zero
or one active-set change per tick).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import daqp
import numpy as np
from numpy.typing import NDArray

from wbc.exceptions import InvalidInput, SolverFailure
from wbc.solvers.backend import QPBackend

#: DAQP's own "infinity" for bounds (``DAQP_INF``).
_DAQP_INF = 1e30


class DAQPBackend(QPBackend):
    """The controller's QP solved by ``daqp.Model``; options go to ``Model.settings``."""

    name = "daqp"

    def __init__(self, constraint_matrix: NDArray[np.float64], options: Mapping[str, Any]) -> None:
        super().__init__(constraint_matrix, options)
        # DAQP ignores unknown settings silently; a typo must not pass unnoticed.
        unknown = sorted(set(self.options) - set(daqp.Model().settings))
        if unknown:
            raise InvalidInput(f"solver_options: daqp has no settings {unknown}")
        bad = sorted(key for key, value in self.options.items()
                     if isinstance(value, bool | str) or value is None)
        if bad:
            raise InvalidInput(f"solver_options: daqp's settings are numbers, not {bad}")
        negative = sorted(key for key, value in self.options.items()
                          if key.endswith("_tol") and value < 0)
        if negative:
            raise InvalidInput(f"solver_options: daqp's tolerances must be >= 0: {negative}")
        self._model: daqp.Model | None = None
        self._check_on_a_test_problem()
        self._sense = np.zeros(self.constraint_matrix.shape[0], dtype=np.int32)

        self._bounds_set: Any = None

    def _check_on_a_test_problem(self) -> None:
        """Solve ``min 1/2 |x|^2 + 0.01 1^T x`` within ``-1 <= C x <= 1`` with the options.

        DAQP takes any number for any setting (a negative tolerance, a negative iteration
        limit) and reports the failure only when it solves: without this check such options
        would send every control tick to the fallback.
        """
        n = self.constraint_matrix.shape[1]
        rows = self.constraint_matrix.shape[0]
        model = daqp.Model()
        try:
            if self.options:
                model.settings = dict(self.options)
            flag, _ = model.setup(np.eye(n), np.full(n, 0.01), self.constraint_matrix,
                                  np.ones(rows), -np.ones(rows), np.zeros(rows, dtype=np.int32))
            x, _, flag, _ = model.solve() if flag >= 0 else (None, None, flag, None)
        except Exception as error:
            raise InvalidInput(f"solver_options: daqp rejected {self.options}: "
                               f"{type(error).__name__}: {error}") from error
        if flag < 1 or not np.isfinite(x).all():
            raise InvalidInput(f"solver_options: with {self.options} daqp fails a small test "
                               f"problem (exit flag {flag})")

    def reset(self) -> None:
        self._model = None

    def prepare_bounds(
        self, lower: NDArray[np.float64], upper: NDArray[np.float64]
    ) -> Any:
        return (np.maximum(lower, -_DAQP_INF), np.minimum(upper, _DAQP_INF))

    def solve(
        self, hessian: NDArray[np.float64], linear: NDArray[np.float64], bounds: Any
    ) -> NDArray[np.float64]:
        lower, upper = bounds
        try:
            if self._model is None:
                model = daqp.Model()
                if self.options:
                    model.settings = dict(self.options)
                flag, _ = model.setup(
                    hessian, linear, self.constraint_matrix, upper, lower, self._sense
                )
                if flag < 0:
                    raise SolverFailure(f"daqp: setup failed with exit flag {flag}")
                self._model = model
            elif bounds is self._bounds_set:
                self._model.update(H=hessian, f=linear)
            else:
                self._model.update(H=hessian, f=linear, bupper=upper, blower=lower)
            self._bounds_set = bounds
            x, _, flag, _ = self._model.solve()
        except SolverFailure:
            self.reset()
            raise
        except Exception as error:
            self.reset()
            raise SolverFailure(f"daqp: {type(error).__name__}: {error}") from error
        if flag < 1:
            # The working set after a failure is not a useful warm start.
            self.reset()
            raise SolverFailure(f"daqp: exit flag {flag} (1 and 2 mean solved)")
        return x
