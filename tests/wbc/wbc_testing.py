"""Helpers shared by the ``wbc`` tests: random states, the QP rebuilt from the public functions,
an independent reference solver, and a KKT check with independently found multipliers.

A module of its own, not ``conftest.py``: with no ``__init__.py`` files every test folder's
``conftest`` is imported under the same module name, so ``from conftest import ...`` would pick up
whichever folder's conftest pytest loaded last (``pytest tests/wbc tests/env`` does exactly that).

Nothing here calls the controller's private kernels: every matrix is rebuilt from the public
functions (``wbc.dynamics_matrix``, ``wbc.dynamics_target``, ``wbc.desired_*``,
``wbc.qp_matrices``, ``wbc.constraint_*``), so a test that compares the controller with them checks
the hot path against the documented equations.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import quadprog
import scipy.optimize
from scipy.spatial.transform import Rotation

import wbc

#: The four contact states ``(right_in_stance, left_in_stance)``, with readable test ids.
CONTACTS = ((True, True), (True, False), (False, True), (False, False))
CONTACT_IDS = ("double", "right_only", "left_only", "flight")

#: DAQP's own default iteration limit as an option: the same answers, but an option routes
#: DAQP through its Python interface (``wbc.solvers.daqp_.DAQPBackend``); without one it runs
#: inside the compiled tick where its C solver binds (``wbc.solvers.daqp_c``).
DAQP_PYTHON = {"iter_limit": 10000}

NOMINAL_COM_M = np.array([0.0, 0.0, 0.5])
NOMINAL_FEET_M = np.array([[0.0, -0.1, 0.0], [0.0, 0.1, 0.0]])


def random_rotation(rng: np.random.Generator, max_angle_rad: float) -> np.ndarray:
    """A rotation about a uniformly random axis by an angle uniform in ``[0, max_angle_rad]``."""
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    return Rotation.from_rotvec(axis * rng.uniform(0.0, max_angle_rad)).as_matrix()


def random_state(rng: np.random.Generator) -> wbc.RigidBodyState:
    """A plausible standing or stepping state: CoM offsets, velocities, tilt up to 0.5 rad."""
    return wbc.RigidBodyState(
        p_com_world_m=NOMINAL_COM_M + rng.uniform(-0.05, 0.05, 3),
        v_com_world_mps=rng.uniform(-0.5, 0.5, 3),
        R_body_to_world=random_rotation(rng, 0.5),
        omega_world_radps=rng.uniform(-1.0, 1.0, 3),
        p_foot_world_m=NOMINAL_FEET_M + rng.uniform(-0.05, 0.05, (2, 3)),
    )


def random_reference(rng: np.random.Generator, large: bool) -> wbc.Reference:
    """A reference near the nominal stand; ``large`` feed-forwards drive constraints active.

    30 m/s^2 of CoM feed-forward exceeds what the friction pyramid (``mu = 0.5``) and the 300 N
    normal-force bound allow, and 200 rad/s^2 of angular feed-forward exceeds the +-3 N m yaw
    moments, so with ``large`` most solutions sit on several constraints.
    """
    a_ff = rng.uniform(-30.0, 30.0, 3) if large else rng.uniform(-2.0, 2.0, 3)
    w_ff = rng.uniform(-200.0, 200.0, 3) if large else rng.uniform(-5.0, 5.0, 3)
    return wbc.Reference(
        p_com_world_m=NOMINAL_COM_M + rng.uniform(-0.05, 0.05, 3),
        v_com_world_mps=rng.uniform(-0.3, 0.3, 3),
        R_body_to_world=random_rotation(rng, 0.2),
        omega_world_radps=rng.uniform(-0.5, 0.5, 3),
        a_com_feedforward_world_mps2=a_ff,
        omegadot_feedforward_world_radps2=w_ff,
    )


@dataclasses.dataclass
class PublicQP:
    """The controller's QP for one tick, rebuilt from the public functions only."""

    A: np.ndarray
    b_d: np.ndarray
    P: np.ndarray
    q: np.ndarray
    C: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    u_prev: np.ndarray
    config: wbc.WBCConfig
    a_desired: np.ndarray
    omegadot_desired: np.ndarray

    def objective(self, u: np.ndarray) -> float:
        """``1/2 u^T P u + q^T u``."""
        return float(0.5 * u @ self.P @ u + self.q @ u)

    def seed_cost(self, u: np.ndarray) -> float:
        """The seed's ``J`` (with its constant): positive, so a relative error is meaningful."""
        c = self.config
        return wbc.seed_cost(u, self.A, self.b_d, self.u_prev, c.weight_s, c.alpha, c.weight_c,
                             c.beta, c.weight_p)


def public_qp(config: wbc.WBCConfig, state: wbc.RigidBodyState, reference: wbc.Reference,
              contact: tuple[bool, bool], u_prev: np.ndarray) -> PublicQP:
    """Assemble the seed's QP with the public API, exactly as the README describes it."""
    c = config
    a_desired = wbc.desired_com_acceleration(
        c.k_xp, c.k_xd, state.p_com_world_m, state.v_com_world_mps, reference.p_com_world_m,
        reference.v_com_world_mps, reference.a_com_feedforward_world_mps2,
    )
    omegadot_desired = wbc.desired_angular_acceleration(
        c.k_wp, c.k_wd, state.R_body_to_world, state.omega_world_radps,
        reference.R_body_to_world, reference.omega_world_radps,
        reference.omegadot_feedforward_world_radps2,
    )
    a = wbc.dynamics_matrix(state.p_com_world_m, state.p_foot_world_m)
    b_d = wbc.dynamics_target(c.mass_kg, c.inertia_body_kgm2, c.gravity_mps2,
                              state.R_body_to_world, a_desired, omegadot_desired)
    p, q = wbc.qp_matrices(a, b_d, u_prev, c.weight_s, c.alpha, c.weight_c, c.beta, c.weight_p)
    lower, upper = wbc.constraint_bounds(contact, c.fz_min_n, c.fz_max_n, c.tau_z_min_nm,
                                         c.tau_z_max_nm)
    return PublicQP(a, b_d, p, q, wbc.constraint_matrix(c.mu), lower, upper,
                    np.array(u_prev, dtype=float), c, a_desired, omegadot_desired)


def reference_solution(qp: PublicQP) -> np.ndarray:
    """Exact minimiser of the QP by quadprog, called directly, independent of ``wbc.solvers``.

    A foot whose ``f_z`` bounds are both zero has its whole wrench pinned to zero (the friction
    rows then force ``f_x = f_y = 0``), so its four variables are eliminated rather than handed to
    quadprog: five constraints active on three variables are degenerate, and Goldfarb-Idnani
    reports such a set as inconsistent. The remaining problem is nondegenerate and strictly
    convex, and quadprog's dual active-set method returns its minimiser to round-off; the tests
    certify it with :func:`kkt_check`.
    """
    x = np.zeros(8)
    keep, rows = [], []
    for foot in (0, 1):
        fz_row = 6 * foot + 4
        if qp.lower[fz_row] == 0.0 and qp.upper[fz_row] == 0.0:
            continue
        keep += list(range(4 * foot, 4 * foot + 4))
        rows += list(range(6 * foot, 6 * foot + 6))
    if not keep:
        return x
    c = qp.C[np.ix_(rows, keep)]
    lower, upper = qp.lower[rows], qp.upper[rows]
    has_lower, has_upper = np.isfinite(lower), np.isfinite(upper)
    g = np.vstack([c[has_lower], -c[has_upper]])
    h = np.concatenate([lower[has_lower], -upper[has_upper]])
    x[keep] = quadprog.solve_qp(qp.P[np.ix_(keep, keep)], -qp.q[keep], g.T.copy(), h, 0)[0]
    return x


@dataclasses.dataclass
class KKTReport:
    violation: float
    """Largest violation of ``lower <= C u <= upper`` (N or N m)."""
    stationarity: float
    """``|P u + q + C^T y|`` for the best sign-correct ``y``, relative to ``max(|q|, |P u|, 1)``."""
    n_active_inequalities: int
    """Active rows that are not equalities."""


def kkt_check(qp: PublicQP, u: np.ndarray, active_tol: float) -> KKTReport:
    """KKT conditions of ``min 1/2 u'Pu + q'u  s.t.  lower <= C u <= upper`` at ``u``.

    Multipliers are found here, not taken from a solver: with the Lagrangian
    ``1/2 u'Pu + q'u + y'C u``, an upper-active row has ``y >= 0``, a lower-active row
    ``y <= 0``, an equality row is free and an inactive row has ``y = 0``. Writing
    ``y = [y_up; -y_low; y_eq+ - y_eq-]`` with every part non-negative turns stationarity
    ``P u + q + C^T y = 0`` into a non-negative least-squares problem for ``scipy.optimize.nnls``.
    """
    cu = qp.C @ u
    violation = float(max(0.0, np.max(qp.lower - cu), np.max(cu - qp.upper)))
    gradient = qp.P @ u + qp.q
    equal = qp.lower == qp.upper
    upper_active = ~equal & (qp.upper - cu <= active_tol)
    lower_active = ~equal & (cu - qp.lower <= active_tol)
    columns = np.hstack([qp.C[upper_active].T, -qp.C[lower_active].T, qp.C[equal].T,
                         -qp.C[equal].T])
    if columns.shape[1]:
        _, residual = scipy.optimize.nnls(columns, -gradient)
    else:
        residual = float(np.linalg.norm(gradient))
    scale = max(1.0, float(np.linalg.norm(qp.q)), float(np.linalg.norm(qp.P @ u)))
    return KKTReport(violation, residual / scale, int(upper_active.sum() + lower_active.sum()))


def weight_n(config: wbc.WBCConfig) -> float:
    return config.mass_kg * float(np.linalg.norm(config.gravity_mps2))
