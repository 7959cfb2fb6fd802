"""The interface every QP backend implements.

The problem is always the controller's: ``min 1/2 x^T P x + q^T x`` subject to
``lower <= C x <= upper``, with ``n = 8`` variables and the constant ``m x n`` matrix ``C``
(``blkdiag(M_c, M_c)``) fixed when the backend is built. ``P``, ``q`` and the bounds change on
every call. Bounds use ``+-inf`` for "unbounded"; equal bounds mean an equality. The controller has
only four sets of bounds (one per contact state), so it hands each to
:meth:`QPBackend.prepare_bounds` once and passes the prepared object on every call: conversions to a backend's own format stay off
the hot path. A backend sets itself up once, warm-starts from its previous call, and raises
:class:`wbc.exceptions.SolverFailure` for every kind of failure.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray


class QPBackend(abc.ABC):
    """A QP solver bound to one constraint matrix, reused across control ticks.

    Parameters
    ----------
    constraint_matrix
        ``C``, shape (m, n); constant for the backend's lifetime.
    options
        Backend-specific settings, passed through to the solver. Unknown keys raise there.
    """

    #: Registry name, as in ``qpsolvers.available_solvers``.
    name: str = ""

    def __init__(self, constraint_matrix: NDArray[np.float64], options: Mapping[str, Any]) -> None:
        self.constraint_matrix = np.array(constraint_matrix, dtype=float)
        self.options = dict(options)

    def prepare_bounds(self, lower: NDArray[np.float64], upper: NDArray[np.float64]) -> Any:
        """Convert one set of bounds, shape (m,) each, to what :meth:`solve` takes."""
        return (np.array(lower, dtype=float), np.array(upper, dtype=float))

    @abc.abstractmethod
    def solve(
        self, hessian: NDArray[np.float64], linear: NDArray[np.float64], bounds: Any
    ) -> NDArray[np.float64]:
        """Return the minimiser, shape (n,), for bounds made by :meth:`prepare_bounds`.

        Raises
        ------
        SolverFailure
            If the solver raises, reports anything but success, or returns no solution.
        """

    def reset(self) -> None:  # noqa: B027 - a no-op is the right default for stateless backends
        """Forget any warm-start information."""
