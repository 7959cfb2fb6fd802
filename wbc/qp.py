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
    return _qp_matrices(
        a, as_array("b_d", b_d, (6,)), as_array("u_prev", u_prev, (8,)), s, regulariser, beta_w_p
    )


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


def _qp_matrices(a, b_d, u_prev, s, regulariser, beta_w_p):
    s_a = s @ a
    hessian = a.T @ s_a
    hessian += regulariser
    linear = -(b_d @ s_a)
    linear -= beta_w_p @ u_prev
    return hessian, linear
