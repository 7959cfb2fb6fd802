"""The whole WBC tick as one compiled kernel, for loops that compile their own control code.

:func:`wbc_solve` does what :meth:`wbc.SingleRigidBodyWBC.solve` does (the seed's PD laws, ``A``
and ``b_d``, ``P`` and ``q``, the QP, the acceptance check and the fallback) on plain arrays,
with the ``native`` solver (:mod:`wbc.solvers.dual_active_set`). A leg in the air is removed
from the QP instead of being pinned by zero bounds: its four entries of ``u`` are exactly zero
either way, and the smaller problem has no linearly dependent active rows.

It is what :class:`wbc.SingleRigidBodyWBC` runs (after validating its inputs) when
``config.solver == "native"``, and what a compiled control loop (``bonnie_env``'s action layer,
a robot's 1 kHz loop) calls directly:
numba inlines one kernel into another, so the tick costs no Python call at all. The inputs are
not validated here beyond finiteness; :class:`wbc.RigidBodyState` and :class:`wbc.Reference`
are the validated interface. The tests hold this kernel to the Python path of
:class:`wbc.SingleRigidBodyWBC` with DAQP and quadprog.

Layout of ``scalars`` (from :func:`pack_config`): mass (kg), mu, fz_min, fz_max (N), tau_z_min,
tau_z_max (N m), acceptance tolerance (N), weight m |g| (N).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wbc._jit import njit
from wbc.config import WBCConfig
from wbc.desired import orientation_error, pd_law
from wbc.dynamics import fill_dynamics_matrix, fill_dynamics_target
from wbc.fallback import _static_support
from wbc.qp import fill_qp_matrices
from wbc.solvers import dual_active_set
from wbc.solvers.dual_active_set import SOLVED, solve_dense_qp

#: :func:`wbc_solve` return codes besides the solver's own (``SOLVED`` and the negative ones).
INVALID_INPUT = -10
#: The solver's answer failed the acceptance test (the fallback was sent).
REJECTED = -5
#: What each negative return code of :func:`wbc_solve` means.
REASONS = {**dual_active_set.REASONS, REJECTED: "the answer failed the acceptance check"}



def pack_config(config: WBCConfig) -> tuple[NDArray[np.float64], ...]:
    """The constant arrays :func:`wbc_solve` takes, from a validated configuration.

    Returns
    -------
    scalars, gravity, inertia, gains, weight_s, regulariser, beta_w_p
        ``gains`` stacks ``K_xp, K_xd, K_wp, K_wd`` (4, 3, 3); ``regulariser`` is
        ``alpha W_c + beta W_p`` and ``beta_w_p`` is ``beta W_p`` (8, 8).
    """
    c = config
    tolerance = 1e-6 * max(1.0, c.fz_max_n, c.mass_times_gravity_n)
    scalars = np.array([c.mass_kg, c.mu, c.fz_min_n, c.fz_max_n, c.tau_z_min_nm, c.tau_z_max_nm,
                        tolerance, c.mass_times_gravity_n])
    gains = np.stack([c.k_xp, c.k_xd, c.k_wp, c.k_wd]).astype(float)
    beta_w_p = c.beta * c.weight_p
    regulariser = c.alpha * c.weight_c + beta_w_p
    return (scalars, np.array(c.gravity_mps2, dtype=float),
            np.array(c.inertia_body_kgm2, dtype=float), np.ascontiguousarray(gains),
            np.array(c.weight_s, dtype=float), np.array(regulariser), np.array(beta_w_p))


@njit
def _all_finite(values: NDArray[np.float64]) -> bool:
    for value in values.ravel():
        if not np.isfinite(value):
            return False
    return True


@njit
def _acceptable(scalars: NDArray[np.float64], u: NDArray[np.float64], foot: int) -> bool:
    """The acceptance test of ``SingleRigidBodyWBC._accept`` for one stance foot (NaN fails)."""
    mu, tol = scalars[1], scalars[6]
    fx, fy, fz, tau = u[4 * foot], u[4 * foot + 1], u[4 * foot + 2], u[4 * foot + 3]
    return bool(mu * fz - abs(fx) >= -tol and mu * fz - abs(fy) >= -tol
                and scalars[2] - tol <= fz <= scalars[3] + tol
                and scalars[4] - tol <= tau <= scalars[5] + tol)


@njit
def assemble(
    scalars: NDArray[np.float64],
    gravity: NDArray[np.float64],
    inertia: NDArray[np.float64],
    gains: NDArray[np.float64],
    weight_s: NDArray[np.float64],
    regulariser: NDArray[np.float64],
    beta_w_p: NDArray[np.float64],
    p_com: NDArray[np.float64],
    v_com: NDArray[np.float64],
    rotation: NDArray[np.float64],
    omega: NDArray[np.float64],
    feet: NDArray[np.float64],
    reference: NDArray[np.float64],
    u_prev: NDArray[np.float64],
    a: NDArray[np.float64],
    b_d: NDArray[np.float64],
    hessian: NDArray[np.float64],
    linear: NDArray[np.float64],
    desired: NDArray[np.float64],
) -> bool:
    """The seed's equations up to the QP: the PD laws (into ``desired`` rows 2-3), ``A`` (6, 8),
    ``b_d`` (6,), and ``P`` (8, 8), ``q`` (8,) of ``min 1/2 u^T P u + q^T u``.

    Arguments as in :func:`wbc_solve`. Returns False, writing nothing useful, if an input is not
    finite. :class:`wbc.SingleRigidBodyWBC` calls this for every backend; :func:`wbc_solve`
    adds the native QP, the check and the fallback.
    """
    if not (_all_finite(p_com) and _all_finite(v_com) and _all_finite(rotation)
            and _all_finite(omega) and _all_finite(feet) and _all_finite(reference)
            and _all_finite(desired[0:2]) and _all_finite(u_prev)):
        return False
    error = np.empty(3)
    rate = np.empty(3)
    for i in range(3):
        error[i] = reference[0, i] - p_com[i]
        rate[i] = reference[1, i] - v_com[i]
    a_desired = desired[2]
    pd_law(gains[0], gains[1], error, rate, desired[0], a_desired)
    orientation_error(reference[2:5], rotation, error)
    for i in range(3):
        rate[i] = reference[5, i] - omega[i]
    omegadot_desired = desired[3]
    pd_law(gains[2], gains[3], error, rate, desired[1], omegadot_desired)
    fill_dynamics_matrix(p_com, feet, a)
    fill_dynamics_target(scalars[0], inertia, gravity, rotation, a_desired, omegadot_desired,
                         b_d)
    fill_qp_matrices(a, b_d, u_prev, weight_s, regulariser, beta_w_p, hessian, linear)
    return True


@njit
def wbc_solve(
    scalars: NDArray[np.float64],
    gravity: NDArray[np.float64],
    inertia: NDArray[np.float64],
    gains: NDArray[np.float64],
    weight_s: NDArray[np.float64],
    regulariser: NDArray[np.float64],
    beta_w_p: NDArray[np.float64],
    p_com: NDArray[np.float64],
    v_com: NDArray[np.float64],
    rotation: NDArray[np.float64],
    omega: NDArray[np.float64],
    feet: NDArray[np.float64],
    reference: NDArray[np.float64],
    right: bool,
    left: bool,
    u_prev: NDArray[np.float64],
    u: NDArray[np.float64],
    b_d: NDArray[np.float64],
    residual: NDArray[np.float64],
    desired: NDArray[np.float64],
) -> int:
    """One WBC tick on arrays; the answer goes to ``u``.

    Parameters
    ----------
    scalars, gravity, inertia, gains, weight_s, regulariser, beta_w_p
        From :func:`pack_config`.
    p_com, v_com, rotation, omega, feet
        Measured state, world frame: CoM (m), CoM velocity (m/s), ``R_body_to_world`` (3, 3),
        angular velocity (rad/s), sole points (2, 3) (m), right foot first.
    reference
        (6, 3): desired CoM position, CoM velocity, then ``R_desired`` as rows 2-4, then the
        desired angular velocity; the feed-forwards are rows of ``desired`` on input (see below).
    right, left
        Stance flags.
    u_prev
        The previous ``u`` (8,), for the ``beta`` term.
    u, b_d, residual
        Outputs (8,), (6,), (6,): wrenches, ``b_d`` and ``A u - b_d``.
    desired
        (4, 3). On input rows 0-1 hold the CoM acceleration feed-forward (m/s^2) and the angular
        acceleration feed-forward (rad/s^2); on output rows 2-3 hold the desired CoM and angular
        accelerations (the PD laws' results).

    Returns
    -------
    int
        ``SOLVED`` (1); :data:`INVALID_INPUT` (nothing written but zeros in ``u``); or the
        solver's negative code, in which case ``u`` is the static support wrench (fallback).
    """
    u[:] = 0.0
    a = np.empty((6, 8))
    p_full = np.empty((8, 8))
    q_full = np.empty(8)
    if not assemble(scalars, gravity, inertia, gains, weight_s, regulariser, beta_w_p, p_com,
                    v_com, rotation, omega, feet, reference, u_prev, a, b_d, p_full, q_full,
                    desired):
        return INVALID_INPUT
    # The QP over the stance feet's entries.
    free = np.empty(8, dtype=np.int64)
    n = 0
    for foot, stance in ((0, right), (1, left)):
        if stance:
            for k in range(4):
                free[n] = 4 * foot + k
                n += 1
    if n > 0:
        hessian = np.empty((n, n))
        linear = np.empty(n)
        for i in range(n):
            for j in range(n):
                hessian[i, j] = p_full[free[i], free[j]]
            linear[i] = q_full[free[i]]
        # Per stance foot: four friction faces, f_z low and high, tau_z low and high.
        rows = np.zeros((2 * n, n))
        bounds = np.zeros(2 * n)
        mu = scalars[1]
        for block in range(n // 4):
            r0, c0 = 8 * block, 4 * block
            for face in range(4):
                rows[r0 + face, c0 + 2] = mu
            rows[r0, c0], rows[r0 + 1, c0] = 1.0, -1.0
            rows[r0 + 2, c0 + 1], rows[r0 + 3, c0 + 1] = 1.0, -1.0
            rows[r0 + 4, c0 + 2], bounds[r0 + 4] = 1.0, scalars[2]
            rows[r0 + 5, c0 + 2], bounds[r0 + 5] = -1.0, -scalars[3]
            rows[r0 + 6, c0 + 3], bounds[r0 + 6] = 1.0, scalars[4]
            rows[r0 + 7, c0 + 3], bounds[r0 + 7] = -1.0, -scalars[5]
        x = np.empty(n)
        multipliers = np.empty(2 * n)
        status = solve_dense_qp(hessian, linear, rows, bounds, x, multipliers)
        if status == SOLVED:
            for i in range(n):
                u[free[i]] = x[i]
            for foot, stance in ((0, right), (1, left)):
                if stance and not _acceptable(scalars, u, foot):
                    status = REJECTED
        if status != SOLVED:
            _static_support(right, left, p_com, feet, scalars[7], scalars[2], scalars[3], u)
    else:
        status = SOLVED
    for i in range(6):
        total = -b_d[i]
        for j in range(8):
            total += a[i, j] * u[j]
        residual[i] = total
    return status
