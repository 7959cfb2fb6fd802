"""The seed's QP: cost matrices of ``J`` and the objective, in the standard form of QP solvers.

``J = (A u - b_d)^T S (A u - b_d) + alpha u^T W_c u + beta (u - u_prev)^T W_p (u - u_prev)``
expands, without its constant and divided by 2, to ``J/2 = 1/2 u^T P u + q^T u`` with ::

    P = A^T S A + alpha W_c + beta W_p
    q = -(A^T S b_d + beta W_p u_prev)

(the seed writes ``q^T`` as the row ``-b_d^T S A - beta u_prev^T W_p``; ``S`` and ``W_p`` are
symmetric). The QP is ``min 1/2 u^T P u + q^T u`` subject to ``u_low <= blkdiag(M_c, M_c) u <=
u_upp``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc._checks import as_array, as_gain, as_scalar
from wbc.jit import njit


def qp_matrices(
    A: ArrayLike,
    b_d: ArrayLike,
    u_prev: ArrayLike,
    weight_s: ArrayLike,
    alpha: float,
    weight_c: ArrayLike,
    beta: float,
    weight_p: ArrayLike,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The seed's ``P`` (8x8, symmetric) and ``q`` (8,) from ``A``, ``b_d`` and the weights."""
    a = as_array("A", A, (6, 8))
    s = as_gain("weight_s", weight_s, 6)
    alpha = as_scalar("alpha", alpha, minimum=0.0)
    beta = as_scalar("beta", beta, minimum=0.0)
    beta_w_p = beta * as_gain("weight_p", weight_p, 8)
    regulariser = alpha * as_gain("weight_c", weight_c, 8) + beta_w_p
    hessian, linear = np.empty((8, 8)), np.empty(8)
    fill_qp_matrices(a, as_array("b_d", b_d, (6,)), as_array("u_prev", u_prev, (8,)), s,
                     regulariser, beta_w_p, hessian, linear)
    return hessian, linear


def seed_cost(
    u: ArrayLike,
    A: ArrayLike,
    b_d: ArrayLike,
    u_prev: ArrayLike,
    weight_s: ArrayLike,
    alpha: float,
    weight_c: ArrayLike,
    beta: float,
    weight_p: ArrayLike,
) -> float:
    """The seed's cost ``J`` itself (not halved, with its constant), for checks and logging."""
    u = as_array("u", u, (8,))
    residual = as_array("A", A, (6, 8)) @ u - as_array("b_d", b_d, (6,))
    change = u - as_array("u_prev", u_prev, (8,))
    return float(
        residual @ as_gain("weight_s", weight_s, 6) @ residual
        + alpha * u @ as_gain("weight_c", weight_c, 8) @ u
        + beta * change @ as_gain("weight_p", weight_p, 8) @ change
    )


@njit
def fill_qp_matrices(a: NDArray[np.float64], b_d: NDArray[np.float64],
                     u_prev: NDArray[np.float64], weight_s: NDArray[np.float64],
                     regulariser: NDArray[np.float64], beta_w_p: NDArray[np.float64],
                     hessian: NDArray[np.float64], linear: NDArray[np.float64]) -> None:
    """``P = A^T S A + alpha W_c + beta W_p`` into ``hessian`` (8, 8) and ``q = -(A^T S b_d +
    beta W_p u_prev)`` into ``linear`` (8,); ``regulariser`` is ``alpha W_c + beta W_p`` and
    ``beta_w_p`` is ``beta W_p``. ``S A`` and ``S b_d`` by loops that skip S's zeros: BLAS calls
    cost more than the arithmetic at this size."""
    sa = np.zeros((6, 8))
    sb = np.zeros(6)
    for i in range(6):
        for k in range(6):
            s_ik = weight_s[i, k]
            if s_ik != 0.0:
                for j in range(8):
                    sa[i, j] += s_ik * a[k, j]
                sb[i] += s_ik * b_d[k]
    for i in range(8):
        for j in range(8):
            total = regulariser[i, j]
            for k in range(6):
                total += a[k, i] * sa[k, j]
            hessian[i, j] = total
        total = 0.0
        for k in range(6):
            total += a[k, i] * sb[k]
        for j in range(8):
            total += beta_w_p[i, j] * u_prev[j]
        linear[i] = -total
