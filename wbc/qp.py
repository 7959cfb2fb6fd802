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
    augmented = np.column_stack([a, as_array("b_d", b_d, (6,))])
    return _qp_matrices(augmented, as_array("u_prev", u_prev, (8,)), s, regulariser, beta_w_p)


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


def _qp_matrices(
    augmented: NDArray[np.float64],
    u_prev: NDArray[np.float64],
    s: NDArray[np.float64],
    regulariser: NDArray[np.float64],
    beta_w_p: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``P, q`` from ``[A | b_d]`` (6x9): one product ``A^T S [A | b_d]`` gives both ``A^T S A``
    and ``A^T S b_d``, one numpy call fewer on the hot path.

    ``regulariser`` is ``alpha W_c + beta W_p`` and ``beta_w_p`` is ``beta W_p``.
    """
    products = augmented[:, :8].T @ (s @ augmented)
    hessian = products[:, :8] + regulariser
    linear = -products[:, 8]
    linear -= beta_w_p @ u_prev
    return hessian, linear
