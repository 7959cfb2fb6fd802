"""The seed's constraints: friction pyramid, unilateral normal force, and legs in the air.

Per foot, with the wrench ``[f_x, f_y, f_z, tau_z]``::

    M_c = [ 1  0 mu 0]     u_low = [0 0 0 0 f_z^low tau_z^low]
          [-1  0 mu 0]     u_upp = [inf inf inf inf f_z^upp tau_z^upp]
          [ 0  1 mu 0]
          [ 0 -1 mu 0]     u_low <= blkdiag(M_c, M_c) u <= u_upp
          [ 0  0  1 0]
          [ 0  0  0 1]

A leg in the air has both bounds of its ``f_z`` and ``tau_z`` set to 0; the friction rows
``mu f_z +- f_x >= 0`` then pin its ``f_x`` and ``f_y`` to 0 as well.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from wbc._checks import as_scalar
from wbc.exceptions import InvalidInput
from wbc.jit import njit

#: Rows of ``M_c``: four friction-pyramid faces, then ``f_z`` and ``tau_z``.
ROWS_PER_FOOT = 6
#: Index of the ``f_z`` and ``tau_z`` rows inside one foot's block of six.
FZ_ROW, TAU_ROW = 4, 5


def friction_matrix(mu: float) -> NDArray[np.float64]:
    """The seed's per-foot 6x4 constraint matrix ``M_c`` for friction coefficient ``mu``."""
    mu = as_scalar("mu", mu, minimum=0.0, strict=True)
    return np.array([
        [1.0, 0.0, mu, 0.0],
        [-1.0, 0.0, mu, 0.0],
        [0.0, 1.0, mu, 0.0],
        [0.0, -1.0, mu, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ])


def constraint_matrix(mu: float) -> NDArray[np.float64]:
    """``blkdiag(M_c, M_c)``, shape (12, 8): the right foot's rows first."""
    m_c = friction_matrix(mu)
    out = np.zeros((2 * ROWS_PER_FOOT, 8))
    out[:ROWS_PER_FOOT, :4] = m_c
    out[ROWS_PER_FOOT:, 4:] = m_c
    return out


def constraint_bounds(
    contact: Sequence[bool],
    fz_min_n: float,
    fz_max_n: float,
    tau_z_min_nm: float,
    tau_z_max_nm: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Lower and upper bounds ``(u_low, u_upp)``, each shape (12,), for a contact state.

    Parameters
    ----------
    contact
        ``(right_in_stance, left_in_stance)``. A foot not in stance gets zero bounds on its
        ``f_z`` and ``tau_z``.
    fz_min_n, fz_max_n, tau_z_min_nm, tau_z_max_nm
        Stance bounds (N, N m); each pair must be ordered.

    Returns
    -------
    lower, upper
        The friction rows have lower bound 0 and upper bound ``+inf``.
    """
    stance = as_contact(contact)
    for low_name, low, high_name, high in (
        ("fz_min_n", fz_min_n, "fz_max_n", fz_max_n),
        ("tau_z_min_nm", tau_z_min_nm, "tau_z_max_nm", tau_z_max_nm),
    ):
        if not as_scalar(low_name, low) <= as_scalar(high_name, high):
            raise InvalidInput(f"{low_name}, {high_name}: bounds out of order ({low} > {high})")
    return _constraint_bounds(stance, fz_min_n, fz_max_n, tau_z_min_nm, tau_z_max_nm)


def as_contact(contact: Sequence[bool]) -> tuple[bool, bool]:
    """Check a contact state ``(right_in_stance, left_in_stance)`` and return it as two bools.

    Booleans (Python or numpy) and numbers exactly equal to 0 or 1 are accepted; anything else,
    such as a policy's 0.3, is ambiguous and must be thresholded by the caller.
    """
    try:
        items = list(contact)
    except TypeError:
        raise InvalidInput(f"contact: expected two booleans, got {contact!r}") from None
    if len(items) != 2:
        raise InvalidInput(f"contact: expected two booleans (right, left), got {len(items)}")
    out = []
    for side, item in zip(("right", "left"), items, strict=True):
        numeric = isinstance(item, (bool, int, float, np.bool_, np.integer, np.floating))
        if numeric and item in (0, 1):
            out.append(bool(item))
        else:
            raise InvalidInput(f"contact[{side}]: expected a boolean, got {item!r}")
    return out[0], out[1]


def _constraint_bounds(stance, fz_min, fz_max, tau_min, tau_max):
    lower = np.zeros(2 * ROWS_PER_FOOT)
    upper = np.full(2 * ROWS_PER_FOOT, np.inf)
    for foot, in_stance in enumerate(stance):
        base = ROWS_PER_FOOT * foot
        if in_stance:
            lower[base + FZ_ROW], upper[base + FZ_ROW] = fz_min, fz_max
            lower[base + TAU_ROW], upper[base + TAU_ROW] = tau_min, tau_max
        else:
            upper[base + FZ_ROW] = upper[base + TAU_ROW] = 0.0
    return lower, upper


@njit
def wrench_within(m_c: NDArray[np.float64], lower: NDArray[np.float64],
                  upper: NDArray[np.float64], tolerance: float,
                  wrench: NDArray[np.float64]) -> bool:
    """Whether one foot's wrench (4,) satisfies ``lower - tol <= M_c w <= upper + tol`` (each
    bound (6,)); NaN fails every comparison, so a non-finite wrench is refused."""
    for i in range(ROWS_PER_FOOT):
        value = (m_c[i, 0] * wrench[0] + m_c[i, 1] * wrench[1] + m_c[i, 2] * wrench[2]
                 + m_c[i, 3] * wrench[3])
        if not (lower[i] - tolerance <= value <= upper[i] + tolerance):
            return False
    return True


@njit
def refused_foot(m_c: NDArray[np.float64], lower: NDArray[np.float64],
                 upper: NDArray[np.float64], tolerance: float, stance: NDArray[np.float64],
                 u: NDArray[np.float64]) -> int:
    """Both feet's :func:`wrench_within` on ``u`` (8,), each foot's rows of ``lower`` and
    ``upper`` (12,); returns the first foot (0 = right) whose wrench is refused, or -1. When
    neither is refused, a swing foot's entries (``stance[foot] == 0``) are set to exact zeros.
    One call for a backend's answer (the check costs less than a call from Python)."""
    for foot in range(2):
        rows = slice(ROWS_PER_FOOT * foot, ROWS_PER_FOOT * (foot + 1))
        if not wrench_within(m_c, lower[rows], upper[rows], tolerance, u[4 * foot:4 * foot + 4]):
            return foot
    for foot in range(2):
        if stance[foot] == 0.0:
            u[4 * foot:4 * foot + 4] = 0.0
    return -1


@njit
def one_sided_rows(m_c: NDArray[np.float64], lower: NDArray[np.float64],
                   upper: NDArray[np.float64], rows: NDArray[np.float64],
                   bounds: NDArray[np.float64], first_row: int, first_column: int) -> int:
    """One foot's ``lower <= M_c w <= upper`` as rows ``G w >= h`` (what a dual active-set
    solver takes), written into ``rows`` and ``bounds`` from ``first_row``, the foot's four
    columns from ``first_column``: each finite lower bound gives ``M_c[i] w >= lower[i]``, each
    finite upper bound ``-M_c[i] w >= -upper[i]``. Returns the number of rows written."""
    r = first_row
    for i in range(ROWS_PER_FOOT):
        for sign, bound in ((1.0, lower[i]), (-1.0, upper[i])):
            if np.isfinite(bound):
                for k in range(4):
                    rows[r, first_column + k] = sign * m_c[i, k]
                bounds[r] = sign * bound
                r += 1
    return r - first_row
