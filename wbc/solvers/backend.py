"""The interface every QP backend implements.

The problem is always the controller's: ``min 1/2 x^T P x + q^T x`` subject to
``lower <= C x <= upper``, with ``n = 8`` variables and the constant ``m x n`` matrix ``C``
(``blkdiag(M_c, M_c)``) fixed when the backend is built. ``P``, ``q`` and the bounds change on
every call. Bounds use ``+-inf`` for "unbounded"; equal bounds mean an equality. The controller has
only four sets of bounds (one per contact state), so it hands each to
:meth:`QPBackend.prepare_bounds` once and passes the prepared object on every call: conversions
to a backend's own format stay off the hot path. A backend sets itself up once, warm-starts
from its previous call, and raises :class:`wbc.exceptions.SolverFailure` for every failure.
"""

from __future__ import annotations

import abc
import math
import numbers
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wbc.exceptions import InvalidInput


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
        self.options = check_option_values(self.name, options)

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


def check_option_values(solver: str, options: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of ``options`` whose names are strings and whose values are plain settings.

    Solvers take numbers, bools, strings and ``None``; anything else, and NaN, is a mistake
    that most of them would pass on silently (OSQP accepted ``rho=nan``) and that would then
    send every tick to the fallback.

    Raises
    ------
    InvalidInput
        Naming the option.
    """
    out = {}
    for key, value in dict(options).items():
        if not isinstance(key, str):
            raise InvalidInput(f"solver_options: {solver} option names are strings, got {key!r}")
        plain = value is None or isinstance(value, bool | str | numbers.Real)
        if not plain or (isinstance(value, numbers.Real) and not isinstance(value, bool)
                         and isinstance(value, float) and math.isnan(value)):
            raise InvalidInput(f"solver_options[{key!r}]: {solver} takes a number, bool or "
                               f"string, got {value!r}")
        out[key] = value
    return out


def one_sided_rows(
    constraint_matrix: NDArray[np.float64], lower: NDArray[np.float64], upper: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Rewrite ``lower <= C x <= upper`` as equalities ``E x = e`` and inequalities ``G x <= h``.

    For solvers that take one-sided constraints (quadprog, and qpsolvers' ``G x <= h, A x = b``).
    ``C`` is the controller's ``blkdiag(M_c, M_c)``: six rows and four columns per foot. A foot
    whose ``f_z`` bounds are both zero (a leg in the air) is pinned by four equalities on its
    wrench instead of its six rows. That is the same set, without the linearly dependent active
    rows (``f_z = 0`` together with ``mu f_z +- f_x >= 0``) on which Goldfarb-Idnani solvers report
    "constraints are inconsistent".
    """
    n = constraint_matrix.shape[1]
    keep = np.ones(len(lower), dtype=bool)
    pinned: list[int] = []
    for foot in range(len(lower) // 6):
        fz_row = 6 * foot + 4
        if lower[fz_row] == 0.0 and upper[fz_row] == 0.0:
            keep[6 * foot : 6 * foot + 6] = False
            pinned += range(4 * foot, 4 * foot + 4)
    equal = keep & (lower == upper)
    has_lower = keep & np.isfinite(lower) & ~equal
    has_upper = keep & np.isfinite(upper) & ~equal
    e_rows = np.vstack([np.eye(n)[pinned], constraint_matrix[equal]])
    e_values = np.concatenate([np.zeros(len(pinned)), lower[equal]])
    g_rows = np.vstack([-constraint_matrix[has_lower], constraint_matrix[has_upper]])
    h_values = np.concatenate([-lower[has_lower], upper[has_upper]])
    return e_rows, e_values, g_rows, h_values
