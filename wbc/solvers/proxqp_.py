"""ProxQP (proxsuite), dense interface: an augmented-Lagrangian solver with a dense backend.

Set up once with ``proxsuite.proxqp.dense.QP`` and updated each call; it warm-starts from its
previous solution. It handles ``l <= C x <= u`` natively.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import proxsuite
from numpy.typing import NDArray

from wbc.exceptions import InvalidInput, SolverFailure
from wbc.solvers.backend import QPBackend

# max_iter bounds the work of one tick: with an absolute 1e-9 tolerance an absurd demand (a CoM
# 1e5 m off its target) otherwise ran ProxQP's default caps, seconds per tick, before failing.
DEFAULT_OPTIONS: dict[str, Any] = {"eps_abs": 1e-9, "eps_rel": 0.0, "max_iter": 200}
_PROX_INF = 1e20


class ProxQPBackend(QPBackend):
    """The controller's QP solved by a persistent ``proxsuite.proxqp.dense.QP``."""

    name = "proxqp"

    def __init__(self, constraint_matrix: NDArray[np.float64], options: Mapping[str, Any]) -> None:
        super().__init__(constraint_matrix, {**DEFAULT_OPTIONS, **options})
        settings = proxsuite.proxqp.Settings()
        unknown = sorted(key for key in self.options if not hasattr(settings, key))
        if unknown:
            raise InvalidInput(f"solver_options: proxqp has no settings {unknown}")
        self._qp = None

    def reset(self) -> None:
        self._qp = None

    def prepare_bounds(
        self, lower: NDArray[np.float64], upper: NDArray[np.float64]
    ) -> Any:
        return (np.maximum(lower, -_PROX_INF), np.minimum(upper, _PROX_INF))

    def solve(
        self, hessian: NDArray[np.float64], linear: NDArray[np.float64], bounds: Any
    ) -> NDArray[np.float64]:
        lower, upper = bounds
        dense = proxsuite.proxqp.dense
        try:
            if self._qp is None:
                m, n = self.constraint_matrix.shape
                qp = dense.QP(n, 0, m)
                for key, value in self.options.items():
                    setattr(qp.settings, key, value)
                guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
                qp.settings.initial_guess = guess
                qp.init(hessian, linear, None, None, self.constraint_matrix, lower, upper)
                self._qp = qp
            else:
                self._qp.update(H=hessian, g=linear, l=lower, u=upper)
            self._qp.solve()
            status = self._qp.results.info.status
        except Exception as error:
            self._qp = None
            raise SolverFailure(f"proxqp: {type(error).__name__}: {error}") from error
        if status != proxsuite.proxqp.PROXQP_SOLVED:
            self._qp = None
            raise SolverFailure(f"proxqp: status {status}")
        return np.array(self._qp.results.x, dtype=float)
