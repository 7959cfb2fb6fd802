"""The controller: its answer is the optimum of the QP that the public functions describe.

For every backend, over random states and all four contact states, the returned ``u`` is checked
against the QP rebuilt from the public API (``wbc_testing.public_qp``): primal feasibility, KKT
stationarity with sign-correct multipliers found independently (NNLS), and the objective against a
quadprog solve of the reduced problem that each sample also certifies by its own KKT residual.

Tolerances are relative to the robot's weight ``W = m |g|`` (forces, N) or to ``|q|``
(stationarity), per kind of solver, each about 10x or more above what 1000 random ticks per
backend measured:

- active-set solvers (DAQP, quadprog) are exact to round-off: objective ~1e-12 relative,
  violation ~5e-13 W, stationarity ~7e-14;
- OSQP and ProxQP stop at a tolerance: OSQP (eps 1e-7) lands up to ~2e-7 W outside a bound,
  objective within ~7e-7;
- interior-point solvers (Clarabel, PIQP) stop strictly inside, up to ~1e-4 W from an active
  bound, so a row counts as active within 1e-3 W for them; objective within ~8e-7. HiGHS
  reaches ~1e-10 in the objective but wanders ~3e-3 N along the QP's flat directions, and is
  grouped with them.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import typing
import warnings
import zlib

import numpy as np
import pytest
import scipy.linalg
import wbc_testing
from wbc_testing import (
    CONTACT_IDS,
    CONTACTS,
    DAQP_PYTHON,
    NOMINAL_COM_M,
    NOMINAL_FEET_M,
    kkt_check,
    public_qp,
    random_reference,
    random_state,
    reference_solution,
    weight_n,
)

import wbc
from wbc.result import WBCStatus

# ---------------------------------------------------------------------------------------------
# backends and their honest tolerances


@dataclasses.dataclass(frozen=True)
class Tolerance:
    feasibility: float  # max violation of lower <= C u <= upper, relative to W
    active: float  # slack (relative to W) below which a row counts as active
    stationarity: float  # |P u + q + C^T y| / max(|q|, |P u|, 1)
    objective: float  # (J(u) - J*) / max(J*, 1), with J the seed's cost


EXACT = Tolerance(feasibility=1e-10, active=1e-9, stationarity=1e-10, objective=1e-9)
ITERATIVE = Tolerance(feasibility=1e-6, active=1e-4, stationarity=1e-5, objective=1e-5)
INTERIOR = Tolerance(feasibility=1e-6, active=1e-3, stationarity=2e-5, objective=1e-5)


@dataclasses.dataclass(frozen=True)
class Backend:
    name: str
    tolerance: Tolerance
    samples: int  # per contact state; the generic qpsolvers path is slower
    options: dict = dataclasses.field(default_factory=dict)


# qpsolvers passes no tolerances of its own: OSQP's defaults (1e-3) land outside the controller's
# acceptance test on about half the ticks, and ProxQP's miss a few, so those two get tight ones.
_TIGHT_OSQP = {"eps_abs": 1e-7, "eps_rel": 1e-7}
_TIGHT_PROXQP = {"eps_abs": 1e-9, "eps_rel": 0.0}

BACKENDS = [
    Backend("native", EXACT, 40),
    Backend("daqp", EXACT, 40),
    Backend("daqp", EXACT, 40, DAQP_PYTHON),
    Backend("quadprog", EXACT, 40),
    Backend("osqp", ITERATIVE, 40),
    Backend("proxqp", ITERATIVE, 40),
    Backend("clarabel", INTERIOR, 15),
    Backend("highs", INTERIOR, 8),
    Backend("piqp", INTERIOR, 15),
    Backend("qpsolvers:daqp", EXACT, 15),
    Backend("qpsolvers:quadprog", EXACT, 8),
    Backend("qpsolvers:osqp", ITERATIVE, 8, _TIGHT_OSQP),
    Backend("qpsolvers:proxqp", ITERATIVE, 8, _TIGHT_PROXQP),
    Backend("qpsolvers:clarabel", INTERIOR, 8),
    Backend("qpsolvers:highs", INTERIOR, 8),
    Backend("qpsolvers:piqp", INTERIOR, 8),
]
# Any other installed backend (cvxopt, ...) is tested too, with the loosest tolerances.
BACKENDS += [Backend(name, INTERIOR, 8) for name in wbc.available_solvers
             if name not in {b.name for b in BACKENDS}]
BACKEND_PARAMS = [
    pytest.param(b, id=b.name + ("-python" if b.options is DAQP_PYTHON else ""),
                 marks=pytest.mark.skipif(b.name not in wbc.available_solvers,
                                          reason=f"{b.name} is not installed"))
    for b in BACKENDS
]
DIRECT = ("native", "daqp", "osqp", "quadprog", "proxqp")


def _config(backend: Backend, **overrides: object) -> wbc.WBCConfig:
    return wbc.WBCConfig(solver=backend.name, solver_options=backend.options, **overrides)


@pytest.fixture(autouse=True)
def _ignore_third_party_warnings():
    # qpsolvers converts dense matrices for sparse solvers with a warning on every call, and
    # OSQP 1.1 announces a future default; neither is what these tests are about.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        yield


def _assert_feasible(qp, u: np.ndarray, tolerance: float) -> None:
    cu = qp.C @ u
    assert np.all(cu >= qp.lower - tolerance), (cu - qp.lower).min()
    assert np.all(cu <= qp.upper + tolerance), (qp.upper - cu).min()


def _check_tick(backend: Backend, config: wbc.WBCConfig, state: wbc.RigidBodyState,
                reference: wbc.Reference, contact: tuple[bool, bool], u_prev: np.ndarray,
                result: wbc.WBCResult, worst: dict[str, float]) -> int:
    """Every check on one tick; returns the number of active inequality rows."""
    tol = backend.tolerance
    w = weight_n(config)
    assert result.status is WBCStatus.SOLVED, result.message
    assert result.solved and result.message == ""
    u = np.array(result.u)
    assert u.shape == (8,) and np.isfinite(u).all()
    assert not result.u.flags.writeable

    qp = public_qp(config, state, reference, contact, u_prev)
    # The hot path's b_d, residual and desired accelerations are the public functions'.
    np.testing.assert_allclose(result.a_com_desired_world_mps2, qp.a_desired, rtol=1e-13,
                               atol=1e-12)
    np.testing.assert_allclose(result.omegadot_desired_world_radps2, qp.omegadot_desired,
                               rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(result.b_d, qp.b_d, rtol=1e-13, atol=1e-10)
    np.testing.assert_allclose(result.residual, qp.A @ u - qp.b_d, rtol=1e-12, atol=1e-9)
    np.testing.assert_array_equal(result.wrench_right, u[0:4])
    np.testing.assert_array_equal(result.wrench_left, u[4:8])
    for foot, in_stance in enumerate(contact):
        if not in_stance:
            assert np.all(u[4 * foot:4 * foot + 4] == 0.0), u  # exactly, not approximately

    report = kkt_check(qp, u, tol.active * w)
    assert report.violation <= tol.feasibility * w, report
    assert report.stationarity <= tol.stationarity, report

    reference_u = reference_solution(qp)
    certificate = kkt_check(qp, reference_u, 1e-9 * w)
    assert certificate.violation <= 1e-10 * w and certificate.stationarity <= 1e-10, certificate
    optimum = qp.seed_cost(reference_u)
    error = (qp.seed_cost(u) - optimum) / max(optimum, 1.0)
    # |error|: a point a hair outside the bounds (OSQP) may cost slightly less than the optimum.
    assert abs(error) <= tol.objective, error
    worst["objective"] = max(worst["objective"], abs(error))
    worst["violation"] = max(worst["violation"], report.violation / w)
    return report.n_active_inequalities


# ---------------------------------------------------------------------------------------------
# the answer is the QP's optimum


@pytest.mark.parametrize("contact", CONTACTS, ids=CONTACT_IDS)
@pytest.mark.parametrize("backend", BACKEND_PARAMS)
def test_solution_is_the_qp_optimum(backend: Backend, contact: tuple[bool, bool],
                                    record_property) -> None:
    config = _config(backend)
    controller = wbc.SingleRigidBodyWBC(config)
    rng = np.random.default_rng([zlib.crc32(backend.name.encode()), CONTACTS.index(contact)])
    worst = {"objective": 0.0, "violation": 0.0}
    with_active = 0
    for i in range(backend.samples):
        state, reference = random_state(rng), random_reference(rng, large=i % 2 == 0)
        u_prev = controller.u_prev
        result = controller.solve(state, reference, contact)
        active = _check_tick(backend, config, state, reference, contact, u_prev, result, worst)
        with_active += active > 0
        np.testing.assert_array_equal(controller.u_prev, result.u)
    for key, value in worst.items():  # in --junitxml reports: the measured accuracy
        record_property(f"max_relative_{key}", value)
    if any(contact):
        # The samples did put the solution on friction, f_z or tau_z bounds.
        assert with_active >= backend.samples // 4, with_active


@pytest.mark.parametrize("backend", BACKEND_PARAMS)
def test_contact_switches_are_solved_optimally(backend: Backend) -> None:
    """A gait-like sequence: touchdown and lift-off ticks start from a u_prev of another state.

    On the first tick after a lift-off, ``u_prev`` still holds the lifted foot's stance wrench,
    so the beta term pulls on variables the constraints pin to zero.
    """
    config = _config(backend)
    controller = wbc.SingleRigidBodyWBC(config)
    rng = np.random.default_rng(11)
    gait = [(True, True), (True, False), (True, True), (False, True), (False, False),
            (True, True), (False, True), (True, False), (False, False), (True, False)]
    worst = {"objective": 0.0, "violation": 0.0}
    for i in range(3 * len(gait) if backend.samples >= 40 else len(gait)):
        contact = gait[i % len(gait)]
        state, reference = random_state(rng), random_reference(rng, large=i % 3 == 0)
        u_prev = controller.u_prev
        result = controller.solve(state, reference, contact)
        _check_tick(backend, config, state, reference, contact, u_prev, result, worst)


def test_reference_solution_is_certified_on_a_hand_case() -> None:
    """The reference solver itself, on a case whose optimum is known in closed form.

    One foot in stance under the CoM and a demand of pure vertical acceleration: with W_c = W_p
    = I and u_prev = 0 the optimum is f_z = s_z b_z / (s_z + alpha + beta), everything else 0.
    """
    config = wbc.WBCConfig(alpha=0.1, beta=0.2)
    state = wbc.RigidBodyState([0.0, -0.1, 0.5], np.zeros(3), np.eye(3), np.zeros(3),
                               NOMINAL_FEET_M)
    reference = wbc.Reference([0.0, -0.1, 0.5], a_com_feedforward_world_mps2=[0.0, 0.0, 1.0])
    qp = public_qp(config, state, reference, (True, False), np.zeros(8))
    b_z = config.mass_kg * (1.0 + 9.81)
    expected = np.zeros(8)
    expected[2] = b_z / (1.0 + 0.1 + 0.2)
    np.testing.assert_allclose(reference_solution(qp), expected, rtol=1e-12, atol=1e-12)
    result = wbc.SingleRigidBodyWBC(config).solve(state, reference, (True, False))
    np.testing.assert_allclose(result.u, expected, rtol=1e-12, atol=1e-12)


def test_kkt_check_rejects_wrong_signs_and_suboptimal_points() -> None:
    """The checker itself can fail: a point on a bound whose gradient points inside is rejected.

    Toy QP ``min 1/2 |u - t|^2`` with the real constraints: right f_z has target 100 N (inside
    [0, 300]) and the left f_z target 400 N (beyond 300 N).
    """
    config = wbc.WBCConfig()
    lower, upper = wbc.constraint_bounds((True, True), 0.0, 300.0, -3.0, 3.0)
    target = np.array([0.0, 0.0, 100.0, 0.0, 0.0, 0.0, 400.0, 0.0])
    qp = wbc_testing.PublicQP(np.zeros((6, 8)), np.zeros(6), np.eye(8), -target,
                              wbc.constraint_matrix(0.5), lower, upper, np.zeros(8), config,
                              np.zeros(3), np.zeros(3))
    optimum = np.array([0.0, 0.0, 100.0, 0.0, 0.0, 0.0, 300.0, 0.0])
    assert kkt_check(qp, optimum, 1e-9).stationarity < 1e-15
    # f_z,r on its upper bound with the gradient pushing down: a multiplier would need y < 0.
    wrong_sign = optimum.copy()
    wrong_sign[2] = 300.0
    report = kkt_check(qp, wrong_sign, 1e-9)
    assert report.violation == 0.0 and report.n_active_inequalities == 2
    assert report.stationarity > 0.1
    # Slightly off the optimum, inside the bounds.
    assert kkt_check(qp, optimum + 1e-3 * np.eye(8)[0], 1e-9).stationarity > 1e-7
    # Outside the bounds.
    assert kkt_check(qp, optimum + 1.0 * np.eye(8)[6], 1e-9).violation == pytest.approx(1.0)


# ---------------------------------------------------------------------------------------------
# statics


@pytest.mark.parametrize("backend", [b for b in BACKEND_PARAMS
                                     if b.values[0].name in ("daqp", "quadprog", "osqp",
                                                             "proxqp", "clarabel")])
def test_statics_carry_the_weight(backend: Backend,
                                  standing_state: wbc.RigidBodyState) -> None:
    """Symmetric stand, zero error, no feed-forward: sum f_z = m g, no tangential force.

    With ``alpha = 1e-8, beta = 0`` the regulariser moves the sum by ``alpha / 2`` relative.
    """
    config = _config(backend, alpha=1e-8, beta=0.0)
    result = wbc.SingleRigidBodyWBC(config).solve(
        standing_state, wbc.Reference(NOMINAL_COM_M), (True, True))
    w = weight_n(config)
    u = np.array(result.u)
    assert u[2] + u[6] == pytest.approx(w, rel=1e-6)
    assert u[2] == pytest.approx(u[6], rel=1e-6)
    np.testing.assert_allclose(u[[0, 1, 3, 4, 5, 7]], 0.0, atol=1e-6 * w)


def test_statics_with_default_regularisation_exactly(standing_state: wbc.RigidBodyState) -> None:
    """The default alpha, beta shift the support by a known amount, then beta's share decays.

    Per foot the cost is ``(2 f - W)^2 + 2 alpha f^2 + 2 beta (f - f_prev)^2`` (s_z = 1, W_c = W_p
    = I), so ``f = (W + beta f_prev) / (2 + alpha + beta)``: the first tick carries
    ``W / (1 + (alpha + beta) / 2)`` and the fixed point ``W / (1 + alpha / 2)``.
    """
    config = wbc.WBCConfig()
    alpha, beta, w = config.alpha, config.beta, weight_n(config)
    controller = wbc.SingleRigidBodyWBC(config)
    reference = wbc.Reference(NOMINAL_COM_M)
    f_prev = 0.0
    for tick in range(6):
        u = controller.solve(standing_state, reference, (True, True)).u
        f = (w + beta * f_prev) / (2.0 + alpha + beta)
        assert u[2] == pytest.approx(f, rel=1e-12) and u[6] == pytest.approx(f, rel=1e-12)
        f_prev = f
        if tick == 0:
            assert u[2] + u[6] == pytest.approx(w / (1.0 + (alpha + beta) / 2.0), rel=1e-12)
    assert u[2] + u[6] == pytest.approx(w / (1.0 + alpha / 2.0), rel=1e-9)
    assert abs(u[2] + u[6] - w) > 1e-4 * w  # the shift is real: 0.1 % of the weight


def test_single_stance_under_the_com_carries_the_weight() -> None:
    config = wbc.WBCConfig(alpha=1e-8, beta=0.0)
    state = wbc.RigidBodyState([0.0, 0.1, 0.5], np.zeros(3), np.eye(3), np.zeros(3),
                               NOMINAL_FEET_M)
    result = wbc.SingleRigidBodyWBC(config).solve(
        state, wbc.Reference([0.0, 0.1, 0.5]), (False, True))
    np.testing.assert_array_equal(result.u[0:4], 0.0)
    assert result.u[6] == pytest.approx(weight_n(config), rel=1e-6)
    np.testing.assert_allclose(result.residual, 0.0, atol=1e-6 * weight_n(config))


# ---------------------------------------------------------------------------------------------
# u_prev and the beta term


def test_u_prev_follows_the_output_and_reset_clears_it(
    rng: np.random.Generator, standing_state: wbc.RigidBodyState,
) -> None:
    controller = wbc.SingleRigidBodyWBC()
    np.testing.assert_array_equal(controller.u_prev, np.zeros(8))
    for _ in range(3):
        result = controller.solve(random_state(rng), random_reference(rng, False), (True, True))
        np.testing.assert_array_equal(controller.u_prev, result.u)
    copy = controller.u_prev
    copy[:] = 1e6  # a copy: changing it does not change the controller
    np.testing.assert_array_equal(controller.u_prev, result.u)
    controller.reset()
    np.testing.assert_array_equal(controller.u_prev, np.zeros(8))
    controller.reset(np.arange(8.0))
    np.testing.assert_array_equal(controller.u_prev, np.arange(8.0))
    with pytest.raises(wbc.InvalidInput, match="u_prev"):
        controller.reset(np.zeros(7))
    with pytest.raises(wbc.InvalidInput, match="u_prev"):
        controller.reset([np.nan] * 8)


def test_u_prev_changes_the_next_answer(standing_state: wbc.RigidBodyState) -> None:
    config = wbc.WBCConfig(beta=1.0)
    reference = wbc.Reference(NOMINAL_COM_M)
    fresh = wbc.SingleRigidBodyWBC(config).solve(standing_state, reference, (True, True)).u
    controller = wbc.SingleRigidBodyWBC(config)
    controller.reset([0.0, 0.0, 200.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    pulled = controller.solve(standing_state, reference, (True, True)).u
    assert pulled[2] > fresh[2] + 1.0 and pulled[6] < fresh[6] - 1.0


def _feasible_u(rng: np.random.Generator, contact: tuple[bool, bool]) -> np.ndarray:
    u = np.zeros(8)
    for foot, in_stance in enumerate(contact):
        if in_stance:
            fz = rng.uniform(20.0, 150.0)
            u[4 * foot:4 * foot + 4] = [rng.uniform(-0.4, 0.4) * fz, rng.uniform(-0.4, 0.4) * fz,
                                        fz, rng.uniform(-2.0, 2.0)]
    return u


def test_large_beta_holds_the_previous_solution(rng: np.random.Generator) -> None:
    """With beta = 1e6 the answer moves from a feasible u_prev by at most 2 |grad F(u_prev)| / beta.

    The objective F is beta-strongly convex and u_prev is feasible, so
    ``beta/2 |u* - u_prev|^2 <= F(u_prev) - F(u*) <= |grad F(u_prev)| |u* - u_prev|``; at u_prev the
    beta term has zero gradient, so the bound uses the data and alpha terms only.
    """
    beta = 1e6
    config = wbc.WBCConfig(beta=beta)
    controller = wbc.SingleRigidBodyWBC(config)
    for i in range(20):
        contact = CONTACTS[i % 4]
        u_prev = _feasible_u(rng, contact)
        controller.reset(u_prev)
        state, reference = random_state(rng), random_reference(rng, large=True)
        u = np.array(controller.solve(state, reference, contact).u)
        qp = public_qp(config, state, reference, contact, u_prev)
        gradient = qp.P @ u_prev + qp.q  # the beta term's gradient vanishes at u_prev
        bound = 2.0 * np.linalg.norm(gradient) / beta
        assert np.linalg.norm(u - u_prev) <= bound * (1.0 + 1e-6) + 1e-9
        assert np.linalg.norm(u - u_prev) < 0.1  # N: it barely moves


def test_distance_to_u_prev_shrinks_as_beta_grows(rng: np.random.Generator) -> None:
    """For min f(u) + beta/2 |u - u_prev|^2 over a convex set, |u*(beta) - u_prev| is
    non-increasing in beta (compare the optimality of u*(beta1) and u*(beta2))."""
    for i in range(10):
        contact = CONTACTS[i % 3]
        u_prev = _feasible_u(rng, contact)
        state, reference = random_state(rng), random_reference(rng, large=i % 2 == 0)
        distances = []
        for beta in (1e-3, 1e-2, 1e-1, 1.0, 10.0, 100.0):
            controller = wbc.SingleRigidBodyWBC(wbc.WBCConfig(beta=beta))
            controller.reset(u_prev)
            distances.append(np.linalg.norm(controller.solve(state, reference, contact).u - u_prev))
        assert all(b <= a + 1e-9 for a, b in itertools.pairwise(distances)), distances
        assert distances[-1] < 0.5 * distances[0], distances


# ---------------------------------------------------------------------------------------------
# set up once, warm start


@pytest.mark.parametrize(("name", "attribute"), [("daqp", "_model"), ("osqp", "_solver"),
                                                 ("proxqp", "_qp")])
def test_backend_is_set_up_once(name: str, attribute: str, rng: np.random.Generator) -> None:
    options = DAQP_PYTHON if name == "daqp" else {}
    controller = wbc.SingleRigidBodyWBC(wbc.WBCConfig(solver=name, solver_options=options))
    backend = controller._backend
    controller.solve(random_state(rng), random_reference(rng, False), (True, True))
    model = getattr(backend, attribute)
    assert model is not None
    for i in range(12):
        result = controller.solve(random_state(rng), random_reference(rng, i % 2 == 0),
                                  CONTACTS[i % 4])
        assert result.solved, result.message
        assert controller._backend is backend
        assert getattr(backend, attribute) is model  # updated in place, never rebuilt
    controller.reset()
    assert getattr(backend, attribute) is None  # reset drops the warm start


@pytest.mark.parametrize("name", ["quadprog", "clarabel", "qpsolvers:daqp"])
def test_backend_object_is_reused(name: str, rng: np.random.Generator) -> None:
    controller = wbc.SingleRigidBodyWBC(wbc.WBCConfig(solver=name))
    backend = controller._backend
    for i in range(4):
        controller.solve(random_state(rng), random_reference(rng, False), CONTACTS[i])
        assert controller._backend is backend
    # The generic path names itself by the route it takes ("qpsolvers:clarabel").
    assert controller.solver_name in (name, f"qpsolvers:{name}")


@pytest.mark.parametrize(("name", "atol"), [("daqp", 1e-9), ("osqp", 1e-3), ("proxqp", 1e-5)])
def test_warm_start_gives_the_cold_answer(name: str, atol: float,
                                          rng: np.random.Generator) -> None:
    """The warm-started backend agrees with a fresh one solving the same QP (same u_prev).
    (DAQP through its Python interface: in the compiled tick it starts cold every solve.)"""
    config = wbc.WBCConfig(solver=name, solver_options=DAQP_PYTHON if name == "daqp" else {})
    warm = wbc.SingleRigidBodyWBC(config)
    assert warm._backend is not None
    for i in range(30):
        contact = CONTACTS[(i // 3) % 4]
        state, reference = random_state(rng), random_reference(rng, i % 2 == 0)
        cold = wbc.SingleRigidBodyWBC(config)
        cold.reset(warm.u_prev)
        np.testing.assert_allclose(warm.solve(state, reference, contact).u,
                                   cold.solve(state, reference, contact).u, rtol=0.0, atol=atol)


# ---------------------------------------------------------------------------------------------
# output sanity and robustness


def test_result_fields(standing_state: wbc.RigidBodyState) -> None:
    result = wbc.SingleRigidBodyWBC().solve(standing_state, wbc.Reference(NOMINAL_COM_M),
                                            (True, True))
    assert isinstance(result, wbc.WBCResult)
    assert math.isfinite(result.solve_time_s) and 0.0 < result.solve_time_s < 1.0
    assert result.b_d.shape == (6,) and result.residual.shape == (6,)
    with pytest.raises(ValueError):
        result.u[0] = 1.0
    with pytest.raises(AttributeError):
        result.u = np.zeros(8)  # type: ignore[misc]


_EXTREME = {
    "huge_feedforward": {"a_ff": [1e6, -1e6, 1e6], "w_ff": [1e7, 1e7, -1e7]},
    "free_fall_demand": {"a_ff": [0.0, 0.0, -1e3]},
    "coincident_feet": {"feet": [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]},
    "com_over_right_foot": {"com": [0.0, -0.1, 0.5]},
    "com_at_ground": {"com": [0.0, 0.0, 0.0]},
    "feet_50m_apart": {"feet": [[0.0, -50.0, 0.0], [0.0, 50.0, 0.0]]},
    "far_from_origin": {"com": [1e5, 1e5, 1e5],
                        "feet": [[1e5, 1e5 - 0.1, 1e5 - 0.5], [1e5, 1e5 + 0.1, 1e5 - 0.5]]},
    "upside_down": {"R": np.diag([1.0, -1.0, -1.0])},
    "spinning": {"omega": [1e4, 1e4, 1e4]},
}


@pytest.mark.parametrize("case", list(_EXTREME), ids=list(_EXTREME))
@pytest.mark.parametrize("backend", [p for p in BACKEND_PARAMS if p.values[0].name
                                     in (*DIRECT, "clarabel", "qpsolvers:osqp")])
def test_extreme_inputs_give_a_finite_feasible_answer(backend: Backend, case: str) -> None:
    """SOLVED or FALLBACK, but never NaN, never an exception, never outside the constraints."""
    if backend.name == "proxqp" and case == "far_from_origin":
        pytest.skip("ProxQP spends ~10 s per tick here: see test_proxqp_work_per_tick_is_bounded")
    spec = _EXTREME[case]
    config = wbc.WBCConfig(solver=backend.name)  # qpsolvers:osqp with its loose defaults
    controller = wbc.SingleRigidBodyWBC(config)
    state = wbc.RigidBodyState(spec.get("com", NOMINAL_COM_M), np.zeros(3),
                               spec.get("R", np.eye(3)), spec.get("omega", np.zeros(3)),
                               spec.get("feet", NOMINAL_FEET_M))
    reference = wbc.Reference(NOMINAL_COM_M,
                              a_com_feedforward_world_mps2=spec.get("a_ff", np.zeros(3)),
                              omegadot_feedforward_world_radps2=spec.get("w_ff", np.zeros(3)))
    tolerance = 1e-6 * max(1.0, config.fz_max_n, weight_n(config))  # the controller's own
    for contact in CONTACTS:
        result = controller.solve(state, reference, contact)
        u = np.array(result.u)
        assert np.isfinite(u).all()
        assert np.isfinite(result.b_d).all() and np.isfinite(result.residual).all()
        qp = public_qp(config, state, reference, contact, np.zeros(8))
        _assert_feasible(qp, u, tolerance)
        for foot, in_stance in enumerate(contact):
            if not in_stance:
                assert np.all(u[4 * foot:4 * foot + 4] == 0.0)
        assert (result.message == "") == result.solved


# ---------------------------------------------------------------------------------------------
# bad input

_GOOD_STATE = {"p_com_world_m": [0.0, 0.0, 0.5], "v_com_world_mps": [0.0, 0.0, 0.0],
               "R_body_to_world": np.eye(3), "omega_world_radps": [0.0, 0.0, 0.0],
               "p_foot_world_m": NOMINAL_FEET_M}
_GOOD_REFERENCE = {"p_com_world_m": [0.0, 0.0, 0.5]}
_BAD_VALUES = {
    "nan": lambda shape: np.full(shape, np.nan),
    "inf": lambda shape: np.full(shape, np.inf),
    "one_inf": lambda shape: np.where(np.arange(np.prod(shape)).reshape(shape) == 0, -np.inf, 0.0),
    "wrong_shape": lambda shape: np.zeros((4,) if len(shape) == 1 else (3, 2)),
    "not_numbers": lambda shape: "zero",
    "none": lambda shape: None,
}
_SHAPES = {"p_com_world_m": (3,), "v_com_world_mps": (3,), "R_body_to_world": (3, 3),
           "omega_world_radps": (3,), "p_foot_world_m": (2, 3),
           "a_com_feedforward_world_mps2": (3,), "omegadot_feedforward_world_radps2": (3,)}


@pytest.mark.parametrize("bad", list(_BAD_VALUES))
@pytest.mark.parametrize("field", list(_GOOD_STATE))
def test_state_bad_field_raises_naming_it(field: str, bad: str) -> None:
    with pytest.raises(wbc.InvalidInput, match=rf"RigidBodyState\.{field}"):
        wbc.RigidBodyState(**{**_GOOD_STATE, field: _BAD_VALUES[bad](_SHAPES[field])})


@pytest.mark.parametrize("bad", list(_BAD_VALUES))
@pytest.mark.parametrize("field", ["p_com_world_m", "v_com_world_mps", "R_body_to_world",
                                   "omega_world_radps", "a_com_feedforward_world_mps2",
                                   "omegadot_feedforward_world_radps2"])
def test_reference_bad_field_raises_naming_it(field: str, bad: str) -> None:
    with pytest.raises(wbc.InvalidInput, match=rf"Reference\.{field}"):
        wbc.Reference(**{**_GOOD_REFERENCE, field: _BAD_VALUES[bad](_SHAPES[field])})


@pytest.mark.parametrize("rotation", [np.diag([1.0, 1.0, -1.0]), 1.01 * np.eye(3),
                                      np.ones((3, 3)), np.zeros((3, 3))],
                         ids=["reflection", "scaled", "ones", "zeros"])
def test_non_rotation_raises(rotation: np.ndarray) -> None:
    with pytest.raises(wbc.InvalidInput, match=r"RigidBodyState\.R_body_to_world"):
        wbc.RigidBodyState(**{**_GOOD_STATE, "R_body_to_world": rotation})
    with pytest.raises(wbc.InvalidInput, match=r"Reference\.R_body_to_world"):
        wbc.Reference(**{**_GOOD_REFERENCE, "R_body_to_world": rotation})


def test_state_and_reference_are_read_only_copies() -> None:
    com = np.array([0.0, 0.0, 0.5])
    state = wbc.RigidBodyState(**{**_GOOD_STATE, "p_com_world_m": com})
    com[2] = 99.0
    assert state.p_com_world_m[2] == 0.5
    for field in _GOOD_STATE:
        assert not getattr(state, field).flags.writeable
        assert getattr(state, field).dtype == np.float64
    reference = wbc.Reference([0, 0, 1])
    for field in ("p_com_world_m", "R_body_to_world", "a_com_feedforward_world_mps2"):
        assert not getattr(reference, field).flags.writeable


def test_solve_rejects_wrong_types(standing_state: wbc.RigidBodyState) -> None:
    controller = wbc.SingleRigidBodyWBC()
    reference = wbc.Reference(NOMINAL_COM_M)
    with pytest.raises(wbc.InvalidInput, match="state"):
        controller.solve(dict(_GOOD_STATE), reference, (True, True))  # type: ignore[arg-type]
    with pytest.raises(wbc.InvalidInput, match="reference"):
        controller.solve(standing_state, standing_state, (True, True))  # type: ignore[arg-type]
    with pytest.raises(wbc.InvalidInput, match="config"):
        wbc.SingleRigidBodyWBC({"mass_kg": 10.0})  # type: ignore[arg-type]
    np.testing.assert_array_equal(controller.u_prev, np.zeros(8))  # nothing was sent


@pytest.mark.parametrize("contact", [(True,), (True, True, False), (0.3, 1.0), (True, 0.5),
                                     (2, 0), ("1", "0"), None, 1, (None, True), "ab",
                                     (np.nan, 1.0)],
                         ids=repr)
def test_bad_contact_raises(contact: object, standing_state: wbc.RigidBodyState) -> None:
    with pytest.raises(wbc.InvalidInput, match="contact"):
        wbc.SingleRigidBodyWBC().solve(standing_state, wbc.Reference(NOMINAL_COM_M), contact)


@pytest.mark.parametrize("contact", [(1, 0), (1.0, 0.0), [True, False], (np.True_, np.False_),
                                     np.array([True, False]), np.array([1, 0]),
                                     (np.int64(1), np.float32(0.0))], ids=repr)
def test_contact_spellings_are_equivalent(contact: object,
                                          standing_state: wbc.RigidBodyState) -> None:
    reference = wbc.Reference(NOMINAL_COM_M, a_com_feedforward_world_mps2=[0.5, 0.0, 0.0])
    expected = wbc.SingleRigidBodyWBC().solve(standing_state, reference, (True, False)).u
    got = wbc.SingleRigidBodyWBC().solve(standing_state, reference, contact).u
    np.testing.assert_array_equal(got, expected)
    assert np.all(got[4:] == 0.0) and got[2] > 0.0


# ---------------------------------------------------------------------------------------------
# the safe fallback


def _assert_safe_fallback(result: wbc.WBCResult, contact: tuple[bool, bool],
                          config: wbc.WBCConfig, state: wbc.RigidBodyState) -> None:
    assert result.status is WBCStatus.FALLBACK and not result.solved
    assert result.message
    u = np.array(result.u)
    assert np.isfinite(u).all() and not result.u.flags.writeable
    qp = public_qp(config, state, wbc.Reference(NOMINAL_COM_M), contact, np.zeros(8))
    _assert_feasible(qp, u, 0.0)  # exactly feasible, no tolerance needed
    for foot, in_stance in enumerate(contact):
        block = u[4 * foot:4 * foot + 4]
        if in_stance:
            assert block[0] == block[1] == block[3] == 0.0
        else:
            assert np.all(block == 0.0)
    expected = wbc.static_support_wrench(contact, state.p_com_world_m, state.p_foot_world_m,
                                         weight_n(config), config.fz_min_n, config.fz_max_n)
    np.testing.assert_array_equal(u, expected)


@pytest.fixture
def quarter_state() -> wbc.RigidBodyState:
    """CoM a quarter of the way from the right foot to the left (and a little forward)."""
    return wbc.RigidBodyState([0.03, -0.05, 0.5], np.zeros(3), np.eye(3), np.zeros(3),
                              NOMINAL_FEET_M)


def _lever_rule_check(u: np.ndarray, contact: tuple[bool, bool], w: float) -> None:
    # By hand: right foot y = -0.1, left y = 0.1, CoM y = -0.05 -> left share 0.25.
    expected_fz = {(True, True): (0.75 * w, 0.25 * w), (True, False): (w, 0.0),
                   (False, True): (0.0, w), (False, False): (0.0, 0.0)}[contact]
    assert u[2] == pytest.approx(expected_fz[0], rel=1e-12)
    assert u[6] == pytest.approx(expected_fz[1], rel=1e-12)


class _Raises:
    def __init__(self, error: Exception) -> None:
        self.error = error

    def __call__(self, *args: object, **kwargs: object) -> None:
        raise self.error


@pytest.mark.parametrize("contact", CONTACTS, ids=CONTACT_IDS)
@pytest.mark.parametrize("backend_name", (*DIRECT, "daqp-python", "clarabel"))
def test_backend_solver_failure_falls_back(backend_name: str, contact: tuple[bool, bool],
                                          quarter_state: wbc.RigidBodyState,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    if backend_name == "daqp-python":
        config = wbc.WBCConfig(solver="daqp", solver_options=DAQP_PYTHON)
    else:
        config = wbc.WBCConfig(solver=backend_name)
    controller = wbc.SingleRigidBodyWBC(config)
    compiled = controller._backend is None
    expected = "boom"
    if compiled:
        # The whole tick is one compiled call: make its QP fail from the inside, with a
        # regulariser that leaves P indefinite (the config itself refuses one).
        constants = controller._constants._replace(regulariser=-1e6 * np.eye(8))
        monkeypatch.setattr(controller, "_constants_tuple", tuple(constants))
        expected = f"{backend_name}: P is not positive definite"
    else:
        monkeypatch.setattr(controller._backend, "solve", _Raises(wbc.SolverFailure("boom")))
    result = controller.solve(quarter_state, wbc.Reference(NOMINAL_COM_M), contact)
    if compiled and contact == (False, False):
        assert result.solved  # no QP at all in flight: u = 0 exactly
        assert (result.u == 0.0).all()
        return
    _assert_safe_fallback(result, contact, config, quarter_state)
    assert expected in result.message
    _lever_rule_check(np.array(result.u), contact, weight_n(config))
    np.testing.assert_array_equal(controller.u_prev, result.u)  # the sent wrench is u_prev


_BAD_ANSWERS = {
    "nan": np.full(8, np.nan),
    "inf": np.array([0.0, 0.0, np.inf, 0.0, 0.0, 0.0, 1.0, 0.0]),
    "pulling_foot": np.array([0.0, 0.0, -10.0, 0.0, 0.0, 0.0, 100.0, 0.0]),
    "outside_friction": np.array([60.0, 0.0, 100.0, 0.0, 0.0, 0.0, 100.0, 0.0]),
    "too_much_yaw": np.array([0.0, 0.0, 100.0, 5.0, 0.0, 0.0, 100.0, 0.0]),
    "too_much_fz": np.array([0.0, 0.0, 400.0, 0.0, 0.0, 0.0, 100.0, 0.0]),
    "short": np.zeros(7),
    "matrix": np.zeros((8, 1)),
    "none": None,
}


@pytest.mark.parametrize("answer", list(_BAD_ANSWERS))
def test_bad_backend_answer_falls_back(answer: str, quarter_state: wbc.RigidBodyState,
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    config = wbc.WBCConfig(solver_options=DAQP_PYTHON)
    controller = wbc.SingleRigidBodyWBC(config)
    monkeypatch.setattr(controller._backend, "solve", lambda *args: _BAD_ANSWERS[answer])
    for contact in CONTACTS:
        result = controller.solve(quarter_state, wbc.Reference(NOMINAL_COM_M), contact)
        _assert_safe_fallback(result, contact, config, quarter_state)
        _lever_rule_check(np.array(result.u), contact, weight_n(config))


@pytest.mark.parametrize("compiled", [True, False])
def test_refused_foot_agrees_with_the_bounds_evaluated_by_numpy(
        compiled: bool, rng: np.random.Generator) -> None:
    """The acceptance check of a backend's answer against ``lower - tol <= blkdiag(M_c, M_c) u
    <= upper + tol`` evaluated by numpy, on random wrenches near the bounds in every contact
    state, compiled and as its ``py_func``; an accepted answer's swing foot is zeroed."""
    from wbc.constraints import _constraint_bounds, refused_foot

    config = wbc.WBCConfig()
    check = refused_foot if compiled else refused_foot.py_func
    controller = wbc.SingleRigidBodyWBC(config)
    m_c, tol = controller._constants.m_c, controller._tolerance
    outcomes = set()
    for contact in CONTACTS:
        lower, upper = _constraint_bounds(contact, config.fz_min_n, config.fz_max_n,
                                          config.tau_z_min_nm, config.tau_z_max_nm)
        for _ in range(300):
            u = rng.normal(0.0, 1.0, 8) * np.tile([20.0, 20.0, 80.0, 2.0], 2) \
                + np.tile([0.0, 0.0, 60.0, 0.0], 2)
            if rng.random() < 0.2:
                u[rng.integers(8)] = np.nan
            if rng.random() < 0.3:  # a swing foot's round-off
                for foot in (0, 1):
                    if not contact[foot]:
                        u[4 * foot:4 * foot + 4] = rng.normal(0.0, 1e-12, 4)
            values = [m_c @ u[4 * f:4 * f + 4] for f in (0, 1)]
            ok = [bool(np.all((lower[6 * f:6 * f + 6] - tol <= values[f])
                              & (values[f] <= upper[6 * f:6 * f + 6] + tol))) for f in (0, 1)]
            expected = -1 if all(ok) else ok.index(False)
            answer = u.copy()
            assert check(m_c, lower, upper, tol, np.array(contact, float), answer) == expected
            outcomes.add(expected)
            if expected == -1:
                for foot in (0, 1):
                    want = u[4 * foot:4 * foot + 4] if contact[foot] else np.zeros(4)
                    np.testing.assert_array_equal(answer[4 * foot:4 * foot + 4], want)
    assert outcomes == {-1, 0, 1}


class _FailingModel:
    """Stands in for daqp.Model; fails inside the library call."""

    settings: typing.ClassVar[dict] = {}

    def setup(self, *args: object) -> tuple[int, None]:
        raise RuntimeError("daqp exploded in setup")

    def update(self, *args: object, **kwargs: object) -> None:
        pass

    def solve(self) -> None:
        raise RuntimeError("daqp exploded in solve")


def test_daqp_library_error_falls_back(quarter_state: wbc.RigidBodyState,
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    import daqp

    config = wbc.WBCConfig(solver="daqp", solver_options=DAQP_PYTHON)
    reference = wbc.Reference(NOMINAL_COM_M)
    controller = wbc.SingleRigidBodyWBC(config)
    assert controller.solve(quarter_state, reference, (True, True)).solved
    # An error inside an existing model's solve (the update path)...
    monkeypatch.setattr(controller._backend, "_model", _FailingModel())
    result = controller.solve(quarter_state, reference, (True, True))
    _assert_safe_fallback(result, (True, True), config, quarter_state)
    assert "RuntimeError" in result.message and "exploded in solve" in result.message
    # ...and inside setup, on the model the backend builds after dropping the failed one.
    monkeypatch.setattr(daqp, "Model", _FailingModel)
    result = controller.solve(quarter_state, reference, (True, False))
    _assert_safe_fallback(result, (True, False), config, quarter_state)
    assert "exploded in setup" in result.message
    monkeypatch.undo()
    # The controller recovers on the next tick once the library works again.
    assert controller.solve(quarter_state, reference, (True, True)).solved


def test_osqp_library_error_falls_back(quarter_state: wbc.RigidBodyState,
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    import osqp

    config = wbc.WBCConfig(solver="osqp")
    controller = wbc.SingleRigidBodyWBC(config)
    reference = wbc.Reference(NOMINAL_COM_M)
    assert controller.solve(quarter_state, reference, (True, True)).solved
    monkeypatch.setattr(osqp.OSQP, "solve", _Raises(RuntimeError("osqp exploded")))
    result = controller.solve(quarter_state, reference, (True, True))
    _assert_safe_fallback(result, (True, True), config, quarter_state)
    assert "osqp exploded" in result.message
    monkeypatch.undo()
    assert controller.solve(quarter_state, reference, (True, True)).solved


@pytest.mark.parametrize(("name", "module", "function"),
                         [("quadprog", "quadprog", "solve_qp"),
                          ("clarabel", "qpsolvers", "solve_qp"),
                          ("qpsolvers:daqp", "qpsolvers", "solve_qp")])
def test_library_function_error_falls_back(name: str, module: str, function: str,
                                           quarter_state: wbc.RigidBodyState,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    import importlib

    config = wbc.WBCConfig(solver=name)
    controller = wbc.SingleRigidBodyWBC(config)
    monkeypatch.setattr(importlib.import_module(module), function,
                        _Raises(ZeroDivisionError("library bug")))
    result = controller.solve(quarter_state, wbc.Reference(NOMINAL_COM_M), (True, True))
    _assert_safe_fallback(result, (True, True), config, quarter_state)
    assert "ZeroDivisionError" in result.message


def _hard_reference() -> wbc.Reference:
    """Several constraints active at the optimum: friction, f_z and yaw bounds."""
    return wbc.Reference(NOMINAL_COM_M, a_com_feedforward_world_mps2=[25.0, -20.0, 30.0],
                         omegadot_feedforward_world_radps2=[80.0, -60.0, 150.0])


def test_hard_reference_needs_several_active_constraints(quarter_state: wbc.RigidBodyState,
                                                         ) -> None:
    config = wbc.WBCConfig()
    qp = public_qp(config, quarter_state, _hard_reference(), (True, True), np.zeros(8))
    report = kkt_check(qp, reference_solution(qp), 1e-9 * weight_n(config))
    assert report.n_active_inequalities >= 3


@pytest.mark.parametrize(("name", "options"), [("daqp", {"iter_limit": 2}),
                                               ("osqp", {"max_iter": 1}),
                                               ("proxqp", {"max_iter": 1})])
def test_real_solver_failure_falls_back(name: str, options: dict,
                                        quarter_state: wbc.RigidBodyState) -> None:
    config = wbc.WBCConfig(solver=name, solver_options=options)
    controller = wbc.SingleRigidBodyWBC(config)
    for contact in CONTACTS[:3]:
        result = controller.solve(quarter_state, _hard_reference(), contact)
        _assert_safe_fallback(result, contact, config, quarter_state)
        assert name in result.message


def test_static_support_wrench_by_hand() -> None:
    feet = np.array(NOMINAL_FEET_M)
    w = 100.0
    quarter = np.array([0.03, -0.05, 0.5])
    np.testing.assert_array_equal(
        wbc.static_support_wrench((True, True), quarter, feet, w, 0.0, 300.0),
        [0.0, 0.0, 75.0, 0.0, 0.0, 0.0, 25.0, 0.0])
    # Beyond the left foot: all of it on the left (the share is clamped to [0, 1]).
    beyond = np.array([0.0, 0.3, 0.5])
    np.testing.assert_array_equal(
        wbc.static_support_wrench((True, True), beyond, feet, w, 0.0, 300.0),
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 100.0, 0.0])
    # Coincident feet: half each.
    same = np.zeros((2, 3))
    np.testing.assert_array_equal(
        wbc.static_support_wrench((True, True), quarter, same, w, 0.0, 300.0),
        [0.0, 0.0, 50.0, 0.0, 0.0, 0.0, 50.0, 0.0])
    # Clipped into [fz_min, fz_max].
    np.testing.assert_array_equal(
        wbc.static_support_wrench((True, True), quarter, feet, w, 30.0, 60.0),
        [0.0, 0.0, 60.0, 0.0, 0.0, 0.0, 30.0, 0.0])
    np.testing.assert_array_equal(
        wbc.static_support_wrench((False, True), quarter, feet, 400.0, 0.0, 300.0),
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 300.0, 0.0])
    np.testing.assert_array_equal(
        wbc.static_support_wrench((False, False), quarter, feet, w, 10.0, 300.0), np.zeros(8))


@pytest.mark.parametrize("name", ["daqp", "osqp", "quadprog", "proxqp", "clarabel"])
def test_misspelled_solver_option_is_reported(name: str, standing_state: wbc.RigidBodyState,
                                              ) -> None:
    """A typo in solver_options must not silently leave the robot on the fallback forever.

    It may raise when the config or controller is built, or at the latest on the first solve,
    but it must raise a wbc error naming the option rather than return FALLBACK on every tick
    (or, for DAQP, be ignored).
    """
    with pytest.raises(wbc.WBCError, match="no_such_option"):
        config = wbc.WBCConfig(solver=name, solver_options={"no_such_option": 1})
        controller = wbc.SingleRigidBodyWBC(config)
        result = controller.solve(standing_state, wbc.Reference(NOMINAL_COM_M), (True, True))
        pytest.fail(f"no error; status {result.status}, message {result.message!r}")


def test_proxqp_work_per_tick_is_bounded(monkeypatch: pytest.MonkeyPatch) -> None:
    """One tick must not run for a long time, whatever the input.

    A huge demand (10^6 m/s^2, 10^7 rad/s^2 of feed-forward) makes |q| ~ 1e8. With the backend's
    ``eps_abs = 1e-9, eps_rel = 0`` ProxQP cannot reach its tolerance in float64 and runs into its
    default cap of 10000 iterations (~0.15 s here) before giving up; with the CoM 1e5 m from its
    reference it takes ~3e6 inner iterations, ~10 s, for one tick. Typical ticks take 7 (median)
    to ~400 iterations. Counted in iterations, not seconds, so the check does not depend on the
    machine; 2000 iterations is already several 2 ms ticks.
    """
    import proxsuite

    created = []
    original = proxsuite.proxqp.dense.QP

    def recording_qp(*args: object) -> object:
        created.append(original(*args))
        return created[-1]

    monkeypatch.setattr(proxsuite.proxqp.dense, "QP", recording_qp)
    config = wbc.WBCConfig(solver="proxqp")
    state = wbc.RigidBodyState(NOMINAL_COM_M, np.zeros(3), np.eye(3), np.zeros(3),
                               NOMINAL_FEET_M)
    reference = wbc.Reference(NOMINAL_COM_M, a_com_feedforward_world_mps2=[1e6, -1e6, 1e6],
                              omegadot_feedforward_world_radps2=[1e7, 1e7, -1e7])
    result = wbc.SingleRigidBodyWBC(config).solve(state, reference, (True, True))
    assert np.isfinite(result.u).all()
    assert len(created) == 1
    assert created[0].results.info.iter <= 2000, (created[0].results.info.iter, result.message)


# ---------------------------------------------------------------------------------------------
# quiet on the hot path


def test_osqp_prints_nothing(capfd: pytest.CaptureFixture[str], rng: np.random.Generator,
                             standing_state: wbc.RigidBodyState) -> None:
    """OSQP 1.1 prints "Polishing not needed" to stdout when polishing finds nothing active."""
    controller = wbc.SingleRigidBodyWBC(wbc.WBCConfig(solver="osqp"))
    capfd.readouterr()
    # The standing problem has no active constraint: the case that would print.
    for _ in range(5):
        assert controller.solve(standing_state, wbc.Reference(NOMINAL_COM_M), (True, True)).solved
    for i in range(30):
        controller.solve(random_state(rng), random_reference(rng, i % 2 == 0), CONTACTS[i % 4])
    controller.reset()
    controller.solve(standing_state, wbc.Reference(NOMINAL_COM_M), (True, True))
    out, err = capfd.readouterr()
    assert out == ""
    assert err == ""


def test_capfd_sees_c_level_output(capfd: pytest.CaptureFixture[str]) -> None:
    """The check above can fail: OSQP with polishing on does print from C."""
    import osqp
    import scipy.sparse as sparse

    capfd.readouterr()
    solver = osqp.OSQP()
    solver.setup(sparse.csc_matrix(np.eye(2)), np.zeros(2), sparse.csc_matrix(np.eye(2)),
                 -np.ones(2), np.ones(2), verbose=False, polishing=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        solver.solve()
    out, _ = capfd.readouterr()
    assert "Polish" in out


@pytest.mark.parametrize("name", (*DIRECT, "daqp-python"))
def test_direct_backends_emit_no_warnings(name: str, rng: np.random.Generator) -> None:
    """A warning per tick at 500 Hz is noise in every log (and OSQP's announces a change)."""
    config = (wbc.WBCConfig(solver="daqp", solver_options=DAQP_PYTHON) if name == "daqp-python"
              else wbc.WBCConfig(solver=name))
    controller = wbc.SingleRigidBodyWBC(config)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for i in range(8):
            controller.solve(random_state(rng), random_reference(rng, i % 2 == 0),
                             CONTACTS[i % 4])
    assert [str(w.message) for w in caught] == []


def test_block_structure_of_the_public_constraint_matrix() -> None:
    """The controller is built on blkdiag(M_c, M_c): the tests' QP uses the same matrix."""
    config = wbc.WBCConfig()
    m_c = wbc.friction_matrix(config.mu)
    np.testing.assert_array_equal(wbc.constraint_matrix(config.mu),
                                  scipy.linalg.block_diag(m_c, m_c))


@pytest.mark.parametrize("name", ["daqp", "daqp-python", "osqp"])
def test_solve_assembled_gives_the_exact_minimiser(name: str,
                                                   rng: np.random.Generator) -> None:
    """``solve_assembled`` on ``P`` and ``q`` built from the public functions: quadprog's exact
    minimiser, for DAQP whose ``solve`` runs compiled too (its Python interface serves here);
    ``native`` refuses, since it has no backend outside the compiled tick."""
    options = {"daqp-python": DAQP_PYTHON, "osqp": {"eps_abs": 1e-9, "eps_rel": 1e-9}}
    config = wbc.WBCConfig(solver=name.removesuffix("-python"),
                           solver_options=options.get(name, {}))
    controller = wbc.SingleRigidBodyWBC(config)
    atol = 1e-3 if name == "osqp" else 1e-8
    for i in range(12):
        contact = CONTACTS[i % 4]
        state, reference = random_state(rng), random_reference(rng, i % 2 == 0)
        qp = public_qp(config, state, reference, contact, np.zeros(8))
        u, status, message = controller.solve_assembled(qp.P, qp.q, contact, state.p_com_world_m,
                                                        state.p_foot_world_m)
        assert status is wbc.WBCStatus.SOLVED, message
        np.testing.assert_allclose(u, reference_solution(qp), atol=atol)
    with pytest.raises(wbc.InvalidInput, match="native"):
        wbc.SingleRigidBodyWBC(wbc.WBCConfig(solver="native")).solve_assembled(
            qp.P, qp.q, contact, state.p_com_world_m, state.p_foot_world_m)
