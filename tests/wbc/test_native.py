"""The compiled pieces: the dual active-set QP solver and the whole-tick kernel ``wbc.kernels``.

The solver is checked against quadprog (an independent Goldfarb-Idnani implementation) and by
its own KKT conditions; the kernel against :class:`wbc.SingleRigidBodyWBC` on its Python path
with DAQP, field by field, over random states and all four contact states.
"""

from __future__ import annotations

import numpy as np
import pytest
import quadprog
from wbc_testing import (
    CONTACT_IDS,
    CONTACTS,
    DAQP_PYTHON,
    random_reference,
    random_rotation,
    random_state,
)

import wbc
from wbc import kernels, so3
from wbc.jit import COMPILED
from wbc.solvers import daqp_c
from wbc.solvers import dual_active_set as das


def _random_qp(rng: np.random.Generator, n: int, m: int, active: float):
    """A strictly convex QP whose rows are feasible at a random point, about ``active`` of them
    tight there."""
    factor = rng.normal(size=(n, n))
    hessian = factor @ factor.T + 0.1 * np.eye(n)
    linear = rng.normal(size=n) * 10.0
    rows = rng.normal(size=(m, n))
    x0 = rng.normal(size=n)
    slack = np.abs(rng.normal(size=m)) * (rng.uniform(size=m) > active)
    return hessian, linear, rows, rows @ x0 - slack


def _solve(hessian, linear, rows, bounds):
    x = np.empty(len(linear))
    multipliers = np.empty(len(bounds))
    code = das.solve_dense_qp(hessian, linear, rows, bounds, x, multipliers)
    return code, x, multipliers


def test_the_kernels_are_compiled() -> None:
    """numba is a dependency: the tests must exercise the machine code, not the Python."""
    assert COMPILED
    assert hasattr(das.solve_dense_qp, "py_func")
    assert hasattr(kernels.wbc_solve, "py_func")


@pytest.mark.parametrize("n", [4, 8])
def test_solver_matches_quadprog_and_its_kkt_conditions(n: int) -> None:
    rng = np.random.default_rng(n)
    for _ in range(400):
        hessian, linear, rows, bounds = _random_qp(rng, n, 2 * n, active=0.5)
        code, x, lam = _solve(hessian, linear, rows, bounds)
        assert code == das.SOLVED
        scale = 1.0 + np.abs(x).max()
        # KKT: stationarity, primal and dual feasibility, complementarity.
        np.testing.assert_allclose(hessian @ x + linear, rows.T @ lam, atol=1e-9 * scale)
        assert (rows @ x - bounds).min() >= -1e-9 * scale
        assert lam.min() >= 0.0
        assert np.abs(lam * (rows @ x - bounds)).max() <= 1e-8 * scale
        try:
            reference = quadprog.solve_qp(hessian, -linear, rows.T, bounds)[0]
        except ValueError:  # quadprog's own round-off check on near-degenerate draws
            continue
        np.testing.assert_allclose(x, reference, atol=1e-8 * scale)


def test_solver_known_box_solution() -> None:
    """Diagonal P with bounds: the minimiser is the clipped unconstrained one."""
    p = np.array([2.0, 1.0, 4.0, 0.5])
    q = np.array([-10.0, 3.0, 1.0, -0.2])
    low, high = np.array([0.0, -1.0, -2.0, 1.0]), np.array([3.0, 1.0, 2.0, 5.0])
    rows = np.vstack([np.eye(4), -np.eye(4)])
    code, x, lam = _solve(np.diag(p), q, rows, np.concatenate([low, -high]))
    assert code == das.SOLVED
    np.testing.assert_allclose(x, np.clip(-q / p, low, high), atol=1e-14)
    # Multipliers of the bounds that hold: the gradient's magnitude there.
    np.testing.assert_allclose(lam[:4] - lam[4:], p * x + q, atol=1e-13)


def test_solver_degenerate_rows() -> None:
    """Duplicated rows and a pyramid apex (five rows through one point in 4-D) are handled."""
    mu = 0.5
    apex = np.array([[1.0, 0, mu, 0], [-1.0, 0, mu, 0], [0, 1.0, mu, 0], [0, -1.0, mu, 0],
                     [0, 0, 1.0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0], [0, 0, 0, -1.0]])
    bounds = np.array([0, 0, 0, 0, 0, 0, -1.0, -1.0])
    # Pulling down and sideways: the answer is the apex f = 0 with tau on its bound.
    code, x, lam = _solve(np.eye(4), np.array([5.0, -3.0, 10.0, -4.0]), apex, bounds)
    assert code == das.SOLVED
    np.testing.assert_allclose(x, [0.0, 0.0, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(np.eye(4) @ x + [5.0, -3.0, 10.0, -4.0], apex.T @ lam,
                               atol=1e-12)


def test_solver_failures_are_reported() -> None:
    rows, bounds = np.array([[1.0, 0.0], [-1.0, 0.0]]), np.array([1.0, 0.0])
    assert _solve(np.eye(2), np.zeros(2), rows, bounds)[0] == das.INFEASIBLE  # x >= 1, x <= 0
    singular = np.array([[1.0, 1.0], [1.0, 1.0]])
    assert _solve(singular, np.zeros(2), rows[:1], bounds[:1])[0] == das.NOT_POSITIVE_DEFINITE
    assert _solve(np.eye(2), np.array([np.nan, 0.0]), rows[:1], bounds[:1])[0] == das.NOT_FINITE
    nan_p = np.array([[np.nan, 0.0], [0.0, 1.0]])
    assert _solve(nan_p, np.zeros(2), rows[:1], bounds[:1])[0] == das.NOT_POSITIVE_DEFINITE


def test_uncompiled_solver_gives_the_same_answer() -> None:
    """The same source run as Python (``WBC_DISABLE_NUMBA=1``) agrees with the machine code."""
    rng = np.random.default_rng(7)
    for _ in range(10):
        problem = _random_qp(rng, 8, 16, active=0.5)
        code, x, _ = _solve(*problem)
        x_py, lam_py = np.empty(8), np.empty(16)
        assert das.solve_dense_qp.py_func(*problem, x_py, lam_py) == code
        np.testing.assert_allclose(x_py, x, atol=1e-12 * (1 + np.abs(x).max()))


def test_log_kernel_matches_so3_log() -> None:
    rng = np.random.default_rng(3)
    out = np.empty(3)
    rotations = [random_rotation(rng, np.pi) for _ in range(300)]
    rotations += [random_rotation(rng, 1e-7) for _ in range(20)]
    rotations += [so3.exp(np.pi * v / np.linalg.norm(v)) for v in rng.normal(size=(20, 3))]
    for rotation in rotations:
        so3.log_so3(rotation, out)
        np.testing.assert_allclose(out, so3.log(rotation), atol=1e-12)


#: The compiled QP solvers the kernel can call (DAQP's C solver where its binding loads).
QP_SOLVERS = [kernels.QP_NATIVE] + ([kernels.QP_DAQP] if daqp_c.AVAILABLE else [])


def _kernel(config: wbc.WBCConfig, state: wbc.RigidBodyState, reference: wbc.Reference,
            contact: tuple[bool, bool], u_prev: np.ndarray, qp_solver: int = kernels.QP_NATIVE):
    ref = np.vstack([reference.p_com_world_m, reference.v_com_world_mps,
                     reference.R_body_to_world, reference.omega_world_radps])
    desired = np.zeros((4, 3))
    desired[0] = reference.a_com_feedforward_world_mps2
    desired[1] = reference.omegadot_feedforward_world_radps2
    u, b_d, residual = np.empty(8), np.empty(6), np.empty(6)
    code = kernels.wbc_solve(
        kernels.pack_config(config)._replace(qp_solver=qp_solver), state.p_com_world_m,
        state.v_com_world_mps,
        state.R_body_to_world, state.omega_world_radps, state.p_foot_world_m, ref,
        contact[0], contact[1], u_prev, u, b_d, residual, desired)
    return code, u, b_d, residual, desired


@pytest.mark.parametrize("qp_solver", QP_SOLVERS)
@pytest.mark.parametrize("contact", CONTACTS, ids=CONTACT_IDS)
def test_kernel_matches_the_python_controller(contact: tuple[bool, bool],
                                              qp_solver: int) -> None:
    """The compiled tick, with either compiled solver, against the validated Python path
    (:class:`wbc.SingleRigidBodyWBC` with DAQP through its Python interface)."""
    rng = np.random.default_rng(11)
    config = wbc.WBCConfig(solver="daqp", solver_options=DAQP_PYTHON)
    controller = wbc.SingleRigidBodyWBC(config)
    for k in range(150):
        state, reference = random_state(rng), random_reference(rng, large=k % 2 == 1)
        u_prev = controller.u_prev
        expected = controller.solve(state, reference, contact)
        code, u, b_d, residual, desired = _kernel(config, state, reference, contact, u_prev,
                                                  qp_solver)
        assert code == das.SOLVED and expected.solved
        force_scale = 300.0
        np.testing.assert_allclose(u, expected.u, atol=1e-9 * force_scale)
        np.testing.assert_allclose(b_d, expected.b_d, rtol=1e-13, atol=1e-12)
        np.testing.assert_allclose(residual, expected.residual, atol=1e-9 * force_scale)
        np.testing.assert_allclose(desired[2], expected.a_com_desired_world_mps2, atol=1e-12)
        np.testing.assert_allclose(desired[3], expected.omegadot_desired_world_radps2,
                                   atol=1e-12)
        for foot, stance in enumerate(contact):
            if not stance:
                assert (u[4 * foot: 4 * foot + 4] == 0.0).all()  # exact zeros


@pytest.mark.parametrize("qp_solver", QP_SOLVERS)
def test_kernel_rejects_non_finite_state_and_falls_back_on_solver_failure(
        qp_solver: int) -> None:
    rng = np.random.default_rng(5)
    state, reference = random_state(rng), random_reference(rng, large=False)
    config = wbc.WBCConfig()
    ref = np.vstack([reference.p_com_world_m, reference.v_com_world_mps,
                     reference.R_body_to_world, reference.omega_world_radps])
    u = np.full(8, 7.0)
    v_nan = state.v_com_world_mps.copy()
    v_nan[1] = np.nan
    code = kernels.wbc_solve(kernels.pack_config(config)._replace(qp_solver=qp_solver),
                             state.p_com_world_m, v_nan,
                             state.R_body_to_world, state.omega_world_radps,
                             state.p_foot_world_m, ref, True, True, np.zeros(8), u,
                             np.empty(6), np.empty(6), np.zeros((4, 3)))
    assert code == kernels.INVALID_INPUT
    assert (u == 0.0).all()
    # A regulariser that makes P indefinite (the config forbids it; the kernel must not trust
    # that): the solver refuses, and the kernel sends the static support wrench.
    packed = kernels.pack_config(config)._replace(regulariser=-1e6 * np.eye(8),
                                                  qp_solver=qp_solver)
    u = np.empty(8)
    code = kernels.wbc_solve(packed, state.p_com_world_m, state.v_com_world_mps,
                             state.R_body_to_world, state.omega_world_radps,
                             state.p_foot_world_m, ref, True, True, np.zeros(8), u,
                             np.empty(6), np.empty(6), np.zeros((4, 3)))
    assert code == das.NOT_POSITIVE_DEFINITE
    expected = wbc.static_support_wrench((True, True), state.p_com_world_m,
                                         state.p_foot_world_m, config.mass_times_gravity_n,
                                         config.fz_min_n, config.fz_max_n)
    np.testing.assert_allclose(u, expected, atol=1e-12)


def test_solver_equality_written_as_two_rows() -> None:
    """``u >= c`` with ``-u >= -c``: once one is active the other misses its bound by round-off
    only and depends on the working set; it must count as satisfied, not infeasible."""
    rng = np.random.default_rng(21)
    for _ in range(3000):
        n = 8
        hessian, linear, rows, bounds = _random_qp(rng, n, 12, active=0.5)
        pair = rng.normal(size=n)
        value = float(pair @ rng.normal(size=n))
        rows = np.vstack([rows, pair, -pair])
        x_feasible = np.linalg.lstsq(rows[-2:-1], [value], rcond=None)[0]
        bounds = np.concatenate([np.minimum(bounds, rows[:-2] @ x_feasible), [value, -value]])
        code, x, lam = _solve(hessian, linear, rows, bounds)
        assert code == das.SOLVED
        assert abs(pair @ x - value) <= 1e-9 * (1 + abs(value) + np.abs(x).max())
        np.testing.assert_allclose(hessian @ x + linear, rows.T @ lam,
                                   atol=1e-8 * (1 + np.abs(x).max()))


def test_kernel_with_zero_yaw_moment_bounds_never_falls_back() -> None:
    """``tau_z`` pinned to 0 in stance (an equality per stance foot): same answers as DAQP."""
    rng = np.random.default_rng(4)
    config = wbc.WBCConfig(tau_z_min_nm=0.0, tau_z_max_nm=0.0, solver="daqp",
                           solver_options=DAQP_PYTHON)
    controller = wbc.SingleRigidBodyWBC(config)
    native = wbc.SingleRigidBodyWBC(wbc.WBCConfig(tau_z_min_nm=0.0, tau_z_max_nm=0.0,
                                                  solver="native"))
    for k in range(3000):
        # Large feed-forwards fill the working set, where the round-off case arises.
        state, reference = random_state(rng), random_reference(rng, large=True)
        contact = CONTACTS[k % 3]
        u_prev = controller.u_prev
        expected = controller.solve(state, reference, contact)
        code, u, *_ = _kernel(config, state, reference, contact, u_prev)
        assert code == das.SOLVED, k
        np.testing.assert_allclose(u, expected.u, atol=1e-7)
        native.reset(u_prev)
        assert native.solve(state, reference, contact).solved


def test_solver_nan_bound_is_not_finite() -> None:
    rows = np.eye(2)
    assert _solve(np.eye(2), np.zeros(2), rows, np.array([np.nan, 0.0]))[0] == das.NOT_FINITE


def test_solver_tolerances_do_not_depend_on_row_scale() -> None:
    """A row of tiny coefficients is held like any other (rows are scaled to unit norm)."""
    rows = np.array([[1.0, 0.0], [1e-15, 1e-15]])
    bounds = np.array([1.0, 3e-15])
    code, x, lam = _solve(np.eye(2), np.zeros(2), rows, bounds)
    assert code == das.SOLVED
    np.testing.assert_allclose(x, [1.5, 1.5], atol=1e-12)
    np.testing.assert_allclose(np.eye(2) @ x, rows.T @ lam, atol=1e-12)  # multipliers unscaled
    # The same problem with the second row scaled up by 1e30 has the same answer.
    code, x_big, _ = _solve(np.eye(2), np.zeros(2), rows * [[1.0], [1e30]], bounds * [1.0, 1e30])
    assert code == das.SOLVED
    np.testing.assert_allclose(x_big, x, atol=1e-12)
