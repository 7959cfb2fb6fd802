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
        self._model: daqp.Model | None = None
        self._sense = np.zeros(self.constraint_matrix.shape[0], dtype=np.int32)

        self._bounds_set: Any = None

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
