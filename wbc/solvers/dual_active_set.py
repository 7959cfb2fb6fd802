"""A dense dual active-set QP solver (Goldfarb and Idnani, 1983), compiled with numba.

It solves ::

    min 1/2 x^T P x + q^T x   subject to   N x >= b

for a symmetric positive definite ``P`` (n x n) and ``m`` one-sided rows, the shape of the
controller's problem once the rows of a leg in the air are dropped (n = 4 or 8, m = 8 or 16).

Why a solver of our own: the problem is tiny, so a general solver's cost is its call overhead
(argument checks, conversions, a C boundary). Compiled together with the rest of the control
tick (``wbc.kernels``) this one costs a few microseconds, and it is exact to round-off for the
same reason DAQP is: an active-set method stops on the optimal working set, not at a tolerance.

The method starts from the unconstrained minimiser ``x = -P^{-1} q`` (dual feasible with no
active row) and adds the most violated row ``p`` at each outer iteration. With the working set
``W`` (linearly independent rows, multipliers ``lam_W >= 0``) the step that raises ``p``'s
multiplier by ``t`` keeps ``P x + q = N_W^T lam_W + n_p lam_p`` and ``N_W x = b_W``::

    z = P^{-1} (n_p - N_W^T r),   r = (N_W P^{-1} N_W^T)^{-1} N_W P^{-1} n_p
    x += t z,   lam_W -= t r,   lam_p += t

``t`` is the smaller of the full step ``(b_p - n_p^T x) / (n_p^T z)``, which makes ``p`` active,
and the largest dual-feasible step ``min lam_j / r_j`` over ``r_j > 0``, which drops that row
``j`` from ``W`` (then the step for ``p`` is recomputed). ``n_p^T z = 0`` means ``n_p`` depends
linearly on ``W``: only the dual step is taken. Neither step possible means the rows are
infeasible, unless ``p`` misses its bound by round-off only (the second row of an equality
written as two rows): it is then satisfied. Instead of the paper's QR updates, each step
solves its small systems afresh with ``Y = L^{-1} N^T`` (``P = L L^T``):
``N_W P^{-1} N_W^T = Y_W^T Y_W``, at most 8 x 8, which for these sizes is cheaper than
bookkeeping and has no accumulated round-off.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wbc.jit import njit

#: Return codes of :func:`solve_dense_qp`.
SOLVED, NOT_POSITIVE_DEFINITE, INFEASIBLE, ITERATION_LIMIT, NOT_FINITE = 1, -1, -2, -3, -4
#: What each failure code means.
REASONS = {
    NOT_POSITIVE_DEFINITE: "P is not positive definite",
    INFEASIBLE: "the constraints are infeasible",
    ITERATION_LIMIT: "iteration limit",
    NOT_FINITE: "non-finite input or result",
}


@njit
def _cholesky(a: NDArray[np.float64], out: NDArray[np.float64], size: int) -> bool:
    """Lower-triangular ``out`` with ``out out^T = a[:size, :size]``; False unless positive
    definite (a pivot that is not > 0, NaN included)."""
    for j in range(size):
        total = a[j, j]
        for k in range(j):
            total -= out[j, k] * out[j, k]
        if not total > 0.0:
            return False
        pivot = np.sqrt(total)
        out[j, j] = pivot
        for i in range(j + 1, size):
            value = a[i, j]
            for k in range(j):
                value -= out[i, k] * out[j, k]
            out[i, j] = value / pivot
        for i in range(j):
            out[i, j] = 0.0
    return True


@njit
def _forward(lower: NDArray[np.float64], rhs: NDArray[np.float64], size: int) -> None:
    """``rhs <- L^{-1} rhs`` in place (first ``size`` entries)."""
    for i in range(size):
        value = rhs[i]
        for k in range(i):
            value -= lower[i, k] * rhs[k]
        rhs[i] = value / lower[i, i]


@njit
def _backward(lower: NDArray[np.float64], rhs: NDArray[np.float64], size: int) -> None:
    """``rhs <- L^{-T} rhs`` in place (first ``size`` entries)."""
    for i in range(size - 1, -1, -1):
        value = rhs[i]
        for k in range(i + 1, size):
            value -= lower[k, i] * rhs[k]
        rhs[i] = value / lower[i, i]


@njit
def solve_dense_qp(
    hessian: NDArray[np.float64],
    linear: NDArray[np.float64],
    rows: NDArray[np.float64],
    bounds: NDArray[np.float64],
    x: NDArray[np.float64],
    multipliers: NDArray[np.float64],
) -> int:
    """Solve ``min 1/2 x^T P x + q^T x`` s.t. ``N x >= b``; the minimiser is written to ``x``.

    Parameters
    ----------
    hessian
        ``P``, (n, n), symmetric positive definite (only its lower triangle is read).
    linear
        ``q``, (n,).
    rows, bounds
        ``N`` (m, n) and ``b`` (m,). Rows of zeros with ``b <= 0`` are allowed.
    x
        Output, (n,).
    multipliers
        Output, (m,): ``lam >= 0`` with ``P x + q = N^T lam`` and ``lam_i (N_i x - b_i) = 0``.

    Returns
    -------
    int
        :data:`SOLVED`, or a negative code: :data:`NOT_POSITIVE_DEFINITE`, :data:`INFEASIBLE`,
        :data:`ITERATION_LIMIT` or :data:`NOT_FINITE` (a non-finite input or result).
    """
    n = hessian.shape[0]
    m = rows.shape[0]
    factor = np.zeros((n, n))
    if not _cholesky(hessian, factor, n):
        return NOT_POSITIVE_DEFINITE
    for i in range(n):
        if not np.isfinite(linear[i]):
            return NOT_FINITE
    # x = -P^{-1} q, the unconstrained minimiser.
    for i in range(n):
        x[i] = -linear[i]
    _forward(factor, x, n)
    _backward(factor, x, n)
    # Each row scaled to unit 1-norm (with its bound), so that one tolerance fits every row:
    # a row of tiny coefficients is otherwise "satisfied" by its absolute tolerance alone.
    # Y = L^{-1} N^T of the scaled rows, one column per row.
    unit = np.zeros((m, n))
    level = np.empty(m)
    norms = np.empty(m)
    y = np.empty((n, m))
    column = np.empty(n)
    for i in range(m):
        norm = 0.0
        for k in range(n):
            norm += abs(rows[i, k])
        if bounds[i] != bounds[i] or not np.isfinite(norm):
            return NOT_FINITE
        norms[i] = norm
        if norm > 0.0:
            for k in range(n):
                unit[i, k] = rows[i, k] / norm
            level[i] = bounds[i] / norm
        elif bounds[i] > 0.0:
            return INFEASIBLE  # 0 >= b > 0
        else:
            level[i] = -np.inf  # 0 >= b <= 0 always holds
        if not np.isfinite(level[i]) and level[i] > 0.0:
            return INFEASIBLE  # N_i x >= +inf
        for k in range(n):
            column[k] = unit[i, k]
        _forward(factor, column, n)
        for k in range(n):
            y[k, i] = column[k]
    for i in range(m):
        multipliers[i] = 0.0

    working = np.empty(n, dtype=np.int64)
    lam_w = np.empty(n)
    in_working = np.zeros(m, dtype=np.bool_)
    # Rows that depend on the working set and miss their bound by round-off only (the second
    # row of an equality written as two, u >= c and -u >= -c): satisfied, not infeasible. The
    # flags are cleared whenever a row leaves the working set, since x can then move.
    settled = np.zeros(m, dtype=np.bool_)
    size = 0
    schur = np.empty((n, n))
    schur_factor = np.empty((n, n))
    r = np.empty(n)
    z = np.empty(n)
    iterations = 0
    limit = 8 * (m + n) + 10
    while True:
        # The most violated row, relative to its scale (round-off grows with |N_i| |x|).
        x_size = 0.0
        for k in range(n):
            x_size = max(x_size, abs(x[k]))
        worst = 0.0
        p = -1
        for i in range(m):
            if in_working[i] or settled[i] or not np.isfinite(level[i]):
                continue
            slack = -level[i]
            for k in range(n):
                slack += unit[i, k] * x[k]
            tolerance = 1e-12 * (1.0 + abs(level[i]) + x_size)
            if slack < -tolerance and slack < worst:
                worst = slack
                p = i
            elif not np.isfinite(slack):
                return NOT_FINITE
        if p < 0:
            break
        lam_p = 0.0
        while True:
            iterations += 1
            if iterations > limit:
                return ITERATION_LIMIT
            # r = (Y_W^T Y_W)^{-1} Y_W^T y_p and z = L^{-T} (y_p - Y_W r).
            for a in range(size):
                ia = working[a]
                for c in range(a + 1):
                    ic = working[c]
                    total = 0.0
                    for k in range(n):
                        total += y[k, ia] * y[k, ic]
                    schur[a, c] = total
                total = 0.0
                for k in range(n):
                    total += y[k, ia] * y[k, p]
                r[a] = total
            if size > 0:
                if not _cholesky(schur, schur_factor, size):
                    return NOT_POSITIVE_DEFINITE  # W lost independence to round-off
                _forward(schur_factor, r, size)
                _backward(schur_factor, r, size)
            norm_p = 0.0
            for k in range(n):
                value = y[k, p]
                norm_p += value * value
                for a in range(size):
                    value -= y[k, working[a]] * r[a]
                z[k] = value
            # n_p^T z = |(I - proj_W) y_p|^2 before the back-substitution.
            along = 0.0
            for k in range(n):
                along += z[k] * z[k]
            _backward(factor, z, n)
            # Largest dual step: the first working multiplier to reach zero.
            t_dual = np.inf
            drop = -1
            for a in range(size):
                if r[a] > 1e-14 * (1.0 + abs(lam_w[a])):
                    ratio = lam_w[a] / r[a]
                    if ratio < t_dual:
                        t_dual, drop = ratio, a
            t_primal = np.inf
            if size < n and along > 1e-13 * norm_p:
                slack = -level[p]
                for k in range(n):
                    slack += unit[p, k] * x[k]
                t_primal = -slack / along
            if t_primal == np.inf and t_dual == np.inf:
                slack = -level[p]
                for k in range(n):
                    slack += unit[p, k] * x[k]
                if lam_p == 0.0 and slack >= -1e-9 * (1.0 + abs(level[p]) + x_size):
                    settled[p] = True
                    break
                return INFEASIBLE
            step = min(t_primal, t_dual)
            if not np.isfinite(step):
                return NOT_FINITE
            if t_primal < np.inf:
                for k in range(n):
                    x[k] += step * z[k]
            for a in range(size):
                lam_w[a] -= step * r[a]
            lam_p += step
            if t_primal <= t_dual:
                working[size] = p
                lam_w[size] = lam_p
                in_working[p] = True
                size += 1
                break
            # Drop the row whose multiplier reached zero and retry the same p.
            in_working[working[drop]] = False
            settled[:] = False
            for a in range(drop, size - 1):
                working[a] = working[a + 1]
                lam_w[a] = lam_w[a + 1]
            size -= 1
    for a in range(size):
        multipliers[working[a]] = max(lam_w[a], 0.0) / norms[working[a]]
    for k in range(n):
        if not np.isfinite(x[k]):
            return NOT_FINITE
    return SOLVED
