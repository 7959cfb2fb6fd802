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

The configuration reaches the kernels as one named record, :class:`WBCConstants`
(:func:`pack_config`). Its ``qp_solver`` picks the compiled QP solver: the native one, or
DAQP's C solver (:mod:`wbc.solvers.daqp_c`) for ``solver="daqp"`` where that binding is
available; both get the same reduced problem and their answers the same acceptance check.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from wbc.config import WBCConfig
from wbc.constraints import (
    ROWS_PER_FOOT,
    _constraint_bounds,
    friction_matrix,
    one_sided_rows,
    wrench_within,
)
from wbc.desired import pd_law
from wbc.dynamics import fill_dynamics_matrix, fill_dynamics_target
from wbc.fallback import _static_support
from wbc.jit import njit
from wbc.qp import fill_qp_matrices
from wbc.so3 import orientation_error
from wbc.solvers import daqp_c, dual_active_set
from wbc.solvers.dual_active_set import SOLVED, solve_dense_qp

#: :func:`wbc_solve` return codes besides the solver's own (``SOLVED`` and the negative ones).
INVALID_INPUT = -10
#: The solver's answer failed the acceptance test (the fallback was sent).
REJECTED = -5
#: What each negative return code of :func:`wbc_solve` means.
REASONS = {**dual_active_set.REASONS, REJECTED: "the answer failed the acceptance check"}
#: :attr:`WBCConstants.qp_solver`: the native dual active-set solver, or DAQP's C solver.
QP_NATIVE, QP_DAQP = 0, 1



class WBCConstants(NamedTuple):
    """A :class:`wbc.WBCConfig` as the kernels read it.

    Attributes
    ----------
    mass_kg, mu, fz_min_n, fz_max_n, tau_z_min_nm, tau_z_max_nm
        As in :class:`wbc.WBCConfig`.
    tolerance_n
        Slack of the acceptance check (N, N m): ``1e-6 max(1, fz_max, m g)``.
    weight_n
        ``m |g|`` (N), which the static-support fallback carries.
    gravity_mps2, inertia_body_kgm2
        (3,) and (3, 3).
    k_xp, k_xd, k_wp, k_wd
        (3, 3) PD gains.
    weight_s
        (6, 6) ``S``.
    regulariser, beta_w_p
        (8, 8) ``alpha W_c + beta W_p`` and ``beta W_p``.
    m_c, stance_lower, stance_upper
        (6, 4) the seed's ``M_c`` and a stance foot's bounds on ``M_c w`` (6,)
        (:mod:`wbc.constraints`).
    qp_solver
        :data:`QP_NATIVE` or :data:`QP_DAQP` (:func:`compiled_solver`).
    """

    mass_kg: float
    mu: float
    fz_min_n: float
    fz_max_n: float
    tau_z_min_nm: float
    tau_z_max_nm: float
    tolerance_n: float
    weight_n: float
    gravity_mps2: NDArray[np.float64]
    inertia_body_kgm2: NDArray[np.float64]
    k_xp: NDArray[np.float64]
    k_xd: NDArray[np.float64]
    k_wp: NDArray[np.float64]
    k_wd: NDArray[np.float64]
    weight_s: NDArray[np.float64]
    regulariser: NDArray[np.float64]
    beta_w_p: NDArray[np.float64]
    m_c: NDArray[np.float64]
    stance_lower: NDArray[np.float64]
    stance_upper: NDArray[np.float64]
    qp_solver: int


def compiled_solver(config: WBCConfig) -> int | None:
    """The compiled QP solver that runs ``config``'s (:data:`QP_NATIVE`, :data:`QP_DAQP`), or
    None where its solver runs only from Python: another backend, DAQP with
    ``solver_options`` (the C call uses DAQP's defaults), or DAQP without its C binding
    (:data:`wbc.solvers.daqp_c.REASON`)."""
    if config.solver == "native":
        return QP_NATIVE
    if config.solver == "daqp" and not config.solver_options and daqp_c.AVAILABLE:
        return QP_DAQP
    return None


def pack_config(config: WBCConfig) -> WBCConstants:
    """The kernels' constants from a validated configuration (``qp_solver`` from
    :func:`compiled_solver`; native where that is None, for :func:`assemble`'s callers)."""
    c = config

    def matrix(value: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.ascontiguousarray(value, dtype=float)

    beta_w_p = c.beta * c.weight_p
    lower, upper = _constraint_bounds((True, True), c.fz_min_n, c.fz_max_n, c.tau_z_min_nm,
                                      c.tau_z_max_nm)
    return WBCConstants(
        mass_kg=float(c.mass_kg), mu=float(c.mu), fz_min_n=float(c.fz_min_n),
        fz_max_n=float(c.fz_max_n), tau_z_min_nm=float(c.tau_z_min_nm),
        tau_z_max_nm=float(c.tau_z_max_nm),
        tolerance_n=1e-6 * max(1.0, c.fz_max_n, c.mass_times_gravity_n),
        weight_n=float(c.mass_times_gravity_n), gravity_mps2=matrix(c.gravity_mps2),
        inertia_body_kgm2=matrix(c.inertia_body_kgm2), k_xp=matrix(c.k_xp), k_xd=matrix(c.k_xd),
        k_wp=matrix(c.k_wp), k_wd=matrix(c.k_wd), weight_s=matrix(c.weight_s),
        regulariser=matrix(c.alpha * c.weight_c + beta_w_p), beta_w_p=matrix(beta_w_p),
        m_c=friction_matrix(c.mu), stance_lower=lower[:ROWS_PER_FOOT],
        stance_upper=upper[:ROWS_PER_FOOT],
        qp_solver=QP_DAQP if compiled_solver(c) == QP_DAQP else QP_NATIVE)


@njit
def all_finite(values: NDArray[np.float64]) -> bool:
    """Whether every entry of ``values`` (any shape) is finite."""
    for value in values.ravel():
        if not np.isfinite(value):
            return False
    return True


@njit
def _acceptable(constants: WBCConstants, u: NDArray[np.float64], foot: int) -> bool:
    """The acceptance test of a stance foot's wrench (:func:`wbc.constraints.wrench_within`)."""
    return wrench_within(constants.m_c, constants.stance_lower, constants.stance_upper,
                         constants.tolerance_n, u[4 * foot:4 * foot + 4])


@njit
def assemble(
    constants: WBCConstants,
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
    if not (all_finite(p_com) and all_finite(v_com) and all_finite(rotation)
            and all_finite(omega) and all_finite(feet) and all_finite(reference)
            and all_finite(desired[0:2]) and all_finite(u_prev)):
        return False
    error = np.empty(3)
    rate = np.empty(3)
    for i in range(3):
        error[i] = reference[0, i] - p_com[i]
        rate[i] = reference[1, i] - v_com[i]
    a_desired = desired[2]
    pd_law(constants.k_xp, constants.k_xd, error, rate, desired[0], a_desired)
    orientation_error(reference[2:5], rotation, error)
    for i in range(3):
        rate[i] = reference[5, i] - omega[i]
    omegadot_desired = desired[3]
    pd_law(constants.k_wp, constants.k_wd, error, rate, desired[1], omegadot_desired)
    fill_dynamics_matrix(p_com, feet, a)
    fill_dynamics_target(constants.mass_kg, constants.inertia_body_kgm2, constants.gravity_mps2,
                         rotation, a_desired, omegadot_desired, b_d)
    fill_qp_matrices(a, b_d, u_prev, constants.weight_s, constants.regulariser,
                     constants.beta_w_p, hessian, linear)
    return True


@njit
def wbc_solve(
    constants: WBCConstants,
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
    constants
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
    if not assemble(constants, p_com,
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
        # Per stance foot: the rows of M_c with a finite bound, one-sided.
        per_foot = 0
        for i in range(constants.stance_lower.shape[0]):
            # int(): numpy's bool + bool is a logical or in Python (the py_func path).
            per_foot += int(np.isfinite(constants.stance_lower[i])) + int(np.isfinite(
                constants.stance_upper[i]))
        m = per_foot * (n // 4)
        rows = np.zeros((m, n))
        bounds = np.zeros(m)
        for block in range(n // 4):
            one_sided_rows(constants.m_c, constants.stance_lower, constants.stance_upper, rows,
                           bounds, per_foot * block, 4 * block)
        x = np.empty(n)
        multipliers = np.empty(m)
        if constants.qp_solver == QP_DAQP:
            status = daqp_c.dense_qp(hessian, linear, rows, bounds, x, multipliers)
        else:
            status = solve_dense_qp(hessian, linear, rows, bounds, x, multipliers)
        if status == SOLVED:
            for i in range(n):
                u[free[i]] = x[i]
            for foot, stance in ((0, right), (1, left)):
                if stance and not _acceptable(constants, u, foot):
                    status = REJECTED
        if status != SOLVED:
            _static_support(right, left, p_com, feet, constants.weight_n, constants.fz_min_n,
                            constants.fz_max_n, u)
    else:
        status = SOLVED
    for i in range(6):
        total = -b_d[i]
        for j in range(8):
            total += a[i, j] * u[j]
        residual[i] = total
    return status


@njit
def wbc_solve_from_tuple(constants: tuple, p_com: NDArray[np.float64],
                         v_com: NDArray[np.float64], rotation: NDArray[np.float64],
                         omega: NDArray[np.float64], feet: NDArray[np.float64],
                         reference: NDArray[np.float64], right: bool, left: bool,
                         u_prev: NDArray[np.float64], u: NDArray[np.float64],
                         b_d: NDArray[np.float64], residual: NDArray[np.float64],
                         desired: NDArray[np.float64]) -> int:
    """:func:`wbc_solve` with ``tuple(constants)``, for calls from Python: numba types a plain
    tuple from a fingerprint in C but a NamedTuple through Python (several us per call); the
    record is rebuilt here at no cost."""
    return wbc_solve(WBCConstants(*constants), p_com, v_com, rotation, omega, feet, reference,
                     right, left, u_prev, u, b_d, residual, desired)


@njit
def assemble_from_tuple(constants: tuple, p_com: NDArray[np.float64],
                        v_com: NDArray[np.float64], rotation: NDArray[np.float64],
                        omega: NDArray[np.float64], feet: NDArray[np.float64],
                        reference: NDArray[np.float64], u_prev: NDArray[np.float64],
                        a: NDArray[np.float64], b_d: NDArray[np.float64],
                        hessian: NDArray[np.float64], linear: NDArray[np.float64],
                        desired: NDArray[np.float64]) -> bool:
    """:func:`assemble` with ``tuple(constants)`` (see :func:`wbc_solve_from_tuple`)."""
    return assemble(WBCConstants(*constants), p_com, v_com, rotation, omega, feet, reference,
                    u_prev, a, b_d, hessian, linear, desired)
