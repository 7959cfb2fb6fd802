"""The seed's equations, one public function each: hand-worked cases and independent rebuilds."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from scipy.spatial.transform import Rotation
from wbc_testing import CONTACT_IDS, CONTACTS, random_rotation

import wbc
from wbc import so3

INF = np.inf

# ---------------------------------------------------------------------------------------------
# A: the 6x8 dynamics matrix


def test_dynamics_matrix_by_hand() -> None:
    # CoM (0, 0, 0.5); right foot (0.1, -0.1, 0) -> r_r = (0.1, -0.1, -0.5);
    # left foot (-0.05, 0.12, 0) -> r_l = (-0.05, 0.12, -0.5).
    # [r]x = [[0, -rz, ry], [rz, 0, -rx], [-ry, rx, 0]].
    expected = np.array([
        # f_rx  f_ry  f_rz  tau_r  f_lx   f_ly   f_lz  tau_l
        [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        [0.0, 0.5, -0.1, 0.0, 0.0, 0.5, 0.12, 0.0],
        [-0.5, 0.0, -0.1, 0.0, -0.5, 0.0, 0.05, 0.0],
        [0.1, 0.1, 0.0, 1.0, -0.12, -0.05, 0.0, 1.0],
    ])
    got = wbc.dynamics_matrix([0.0, 0.0, 0.5], [[0.1, -0.1, 0.0], [-0.05, 0.12, 0.0]])
    assert got.shape == (6, 8)
    np.testing.assert_allclose(got, expected, rtol=0.0, atol=1e-15)


def test_dynamics_matrix_gives_net_force_and_moment_about_the_com(
    rng: np.random.Generator,
) -> None:
    for _ in range(100):
        com = rng.uniform(-1.0, 1.0, 3)
        feet = rng.uniform(-1.0, 1.0, (2, 3))
        u = rng.normal(size=8) * 100.0
        f_r, tau_r, f_l, tau_l = u[0:3], u[3], u[4:7], u[7]
        force = f_r + f_l
        moment = (np.cross(feet[0] - com, f_r) + np.cross(feet[1] - com, f_l)
                  + np.array([0.0, 0.0, tau_r + tau_l]))
        np.testing.assert_allclose(wbc.dynamics_matrix(com, feet) @ u,
                                   np.concatenate([force, moment]), rtol=1e-12, atol=1e-11)


def test_dynamics_matrix_is_a_fresh_array_each_call() -> None:
    a = wbc.dynamics_matrix([0.0, 0.0, 0.5], [[0.1, -0.1, 0.0], [-0.1, 0.1, 0.0]])
    b = wbc.dynamics_matrix([0.0, 0.0, 0.4], [[0.2, -0.1, 0.0], [-0.1, 0.1, 0.0]])
    assert a is not b
    assert a[3, 2] == -0.1  # not overwritten by the second call


# ---------------------------------------------------------------------------------------------
# b_d: the dynamics target


def test_dynamics_target_by_hand_identity_orientation() -> None:
    # m = 10 kg, g = -9.81 z, a = (1, 2, 3), I = diag(0.5, 0.4, 0.1), omegadot = (4, 5, 6):
    # b_d = [m (a - g); I omegadot] = [10, 20, 128.1, 2.0, 2.0, 0.6].
    b_d = wbc.dynamics_target(10.0, np.diag([0.5, 0.4, 0.1]), [0.0, 0.0, -9.81], np.eye(3),
                              [1.0, 2.0, 3.0], [4.0, 5.0, 6.0])
    np.testing.assert_allclose(b_d, [10.0, 20.0, 128.1, 2.0, 2.0, 0.6], rtol=1e-15, atol=1e-14)


def test_dynamics_target_by_hand_yawed_body() -> None:
    # A quarter turn about z swaps the body's x and y: R I_b R^T = diag(0.4, 0.5, 0.1).
    r = so3.exp([0.0, 0.0, math.pi / 2.0])
    b_d = wbc.dynamics_target(10.0, np.diag([0.5, 0.4, 0.1]), [0.0, 0.0, -9.81], r,
                              [0.0, 0.0, 0.0], [4.0, 5.0, 6.0])
    np.testing.assert_allclose(b_d, [0.0, 0.0, 98.1, 1.6, 2.5, 0.6], rtol=1e-14, atol=1e-14)


def test_dynamics_target_rotated_full_inertia(rng: np.random.Generator) -> None:
    for _ in range(50):
        r = random_rotation(rng, math.pi)
        half = rng.normal(size=(3, 3))
        inertia = half @ half.T + 0.1 * np.eye(3)
        mass, gravity = rng.uniform(1.0, 50.0), rng.normal(size=3)
        a, w = rng.normal(size=3), rng.normal(size=3)
        expected = np.concatenate([mass * (a - gravity), r @ inertia @ r.T @ w])
        np.testing.assert_allclose(wbc.dynamics_target(mass, inertia, gravity, r, a, w), expected,
                                   rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mass_kg": 0.0}, "mass_kg"),
        ({"mass_kg": np.nan}, "mass_kg"),
        ({"inertia_body_kgm2": -np.eye(3)}, "inertia_body_kgm2"),
        ({"gravity_mps2": [0.0, 0.0]}, "gravity_mps2"),
        ({"R_body_to_world": np.diag([1.0, 1.0, -1.0])}, "R_body_to_world"),
        ({"a_com_desired_world_mps2": [np.nan, 0.0, 0.0]}, "a_com_desired_world_mps2"),
        ({"omegadot_desired_world_radps2": [0.0] * 4}, "omegadot_desired_world_radps2"),
    ],
)
def test_dynamics_target_bad_input(kwargs: dict, field: str) -> None:
    args = {"mass_kg": 10.0, "inertia_body_kgm2": np.eye(3), "gravity_mps2": [0.0, 0.0, -9.81],
            "R_body_to_world": np.eye(3), "a_com_desired_world_mps2": np.zeros(3),
            "omegadot_desired_world_radps2": np.zeros(3)}
    args.update(kwargs)
    with pytest.raises(wbc.InvalidInput, match=field):
        wbc.dynamics_target(**args)


def test_dynamics_matrix_bad_input() -> None:
    with pytest.raises(wbc.InvalidInput, match="p_com_world_m"):
        wbc.dynamics_matrix([0.0, 0.0], np.zeros((2, 3)))
    with pytest.raises(wbc.InvalidInput, match="p_foot_world_m"):
        wbc.dynamics_matrix(np.zeros(3), np.zeros((3, 3)))
    with pytest.raises(wbc.InvalidInput, match="p_foot_world_m"):
        wbc.dynamics_matrix(np.zeros(3), [[np.nan, 0.0, 0.0], [0.0, 0.0, 0.0]])


# ---------------------------------------------------------------------------------------------
# desired accelerations


_COM_CASE = {  # x, x_d, v, v_d, a_ff
    "p_com_world_m": [0.0, 0.0, 0.5], "v_com_world_mps": [1.0, 0.0, 0.0],
    "p_com_desired_world_m": [0.1, 0.0, 0.4], "v_com_desired_world_mps": [0.0, 0.0, 1.0],
}


@pytest.mark.parametrize(
    ("k_xp", "k_xd", "expected"),
    [
        # e = x_d - x = (0.1, 0, -0.1), e_dot = v_d - v = (-1, 0, 1)
        (2.0, 3.0, [2.0 * 0.1 - 3.0, 0.0, -2.0 * 0.1 + 3.0]),
        ([1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [0.1 - 4.0, 0.0, -0.3 + 6.0]),
        # K_p = [[2, 1, 0], [1, 2, 0], [0, 0, 1]]: K_p e = (0.2, 0.1, -0.1)
        # K_d = [[1, 0, 0.5], [0, 1, 0], [0.5, 0, 1]]: K_d e_dot = (-0.5, 0, 0.5)
        (np.array([[2.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 1.0]]),
         np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.0], [0.5, 0.0, 1.0]]), [-0.3, 0.1, 0.4]),
    ],
    ids=["scalar", "diagonal", "full"],
)
def test_desired_com_acceleration_by_hand(k_xp, k_xd, expected: list[float]) -> None:
    got = wbc.desired_com_acceleration(k_xp, k_xd, **_COM_CASE)
    np.testing.assert_allclose(got, expected, rtol=1e-14, atol=1e-15)
    with_ff = wbc.desired_com_acceleration(k_xp, k_xd, **_COM_CASE,
                                           a_com_feedforward_world_mps2=[1.0, -2.0, 3.0])
    np.testing.assert_allclose(with_ff, np.add(expected, [1.0, -2.0, 3.0]), rtol=1e-14,
                               atol=1e-15)


def test_desired_angular_acceleration_by_hand() -> None:
    # R_cur tilted about x; R_d = Rz(0.3) R_cur, so the world-frame error is (0, 0, 0.3).
    r_cur = so3.exp([0.2, 0.0, 0.0])
    r_d = so3.exp([0.0, 0.0, 0.3]) @ r_cur
    got = wbc.desired_angular_acceleration(
        10.0, 2.0, r_cur, [0.1, 0.0, 0.0], r_d, [0.0, 0.0, 0.0], [1.0, 1.0, 1.0]
    )
    # 10 (0, 0, 0.3) + 2 ((0, 0, 0) - (0.1, 0, 0)) + (1, 1, 1)
    np.testing.assert_allclose(got, [0.8, 1.0, 4.0], rtol=1e-13, atol=1e-14)


def test_desired_angular_acceleration_diagonal_and_full_gains(rng: np.random.Generator) -> None:
    for _ in range(20):
        r_cur, r_d = random_rotation(rng, 1.0), random_rotation(rng, 1.0)
        omega, omega_d, ff = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        half = rng.normal(size=(3, 3))
        k_p = half @ half.T
        k_d = np.diag(rng.uniform(0.0, 10.0, 3))
        error = Rotation.from_matrix(r_d @ r_cur.T).as_rotvec()  # scipy's log, independent
        expected = k_p @ error + k_d @ (omega_d - omega) + ff
        got = wbc.desired_angular_acceleration(k_p, np.diag(k_d), r_cur, omega, r_d, omega_d, ff)
        np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-10)
        # Feed-forward defaults to zero.
        got = wbc.desired_angular_acceleration(k_p, k_d, r_cur, omega, r_d, omega_d)
        np.testing.assert_allclose(got, expected - ff, rtol=1e-10, atol=1e-10)


def test_desired_laws_reject_bad_gains_and_rotations() -> None:
    with pytest.raises(wbc.InvalidInput, match="k_xp"):
        wbc.desired_com_acceleration(-1.0, 1.0, np.zeros(3), np.zeros(3), np.zeros(3),
                                     np.zeros(3))
    with pytest.raises(wbc.InvalidInput, match="k_wd"):
        wbc.desired_angular_acceleration(1.0, np.ones((2, 2)), np.eye(3), np.zeros(3),
                                         np.eye(3), np.zeros(3))
    with pytest.raises(wbc.InvalidInput, match="R_desired_body_to_world"):
        wbc.desired_angular_acceleration(1.0, 1.0, np.eye(3), np.zeros(3), 2.0 * np.eye(3),
                                         np.zeros(3))


# ---------------------------------------------------------------------------------------------
# constraints


def test_friction_matrix_is_the_seeds_m_c() -> None:
    mu = 0.7
    seed = np.array([
        [1.0, 0.0, mu, 0.0],
        [-1.0, 0.0, mu, 0.0],
        [0.0, 1.0, mu, 0.0],
        [0.0, -1.0, mu, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ])
    np.testing.assert_array_equal(wbc.friction_matrix(mu), seed)


def test_constraint_matrix_is_blkdiag() -> None:
    m_c = wbc.friction_matrix(0.5)
    np.testing.assert_array_equal(wbc.constraint_matrix(0.5), scipy.linalg.block_diag(m_c, m_c))


@pytest.mark.parametrize("mu", [0.0, -0.5, np.nan, np.inf])
def test_friction_matrix_rejects_bad_mu(mu: float) -> None:
    with pytest.raises(wbc.InvalidInput, match="mu"):
        wbc.friction_matrix(mu)


_STANCE_LOWER = [0.0, 0.0, 0.0, 0.0, 10.0, -3.0]
_STANCE_UPPER = [INF, INF, INF, INF, 300.0, 3.0]
_SWING_LOWER = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
_SWING_UPPER = [INF, INF, INF, INF, 0.0, 0.0]


@pytest.mark.parametrize(
    ("contact", "lower", "upper"),
    [
        ((True, True), _STANCE_LOWER + _STANCE_LOWER, _STANCE_UPPER + _STANCE_UPPER),
        ((True, False), _STANCE_LOWER + _SWING_LOWER, _STANCE_UPPER + _SWING_UPPER),
        ((False, True), _SWING_LOWER + _STANCE_LOWER, _SWING_UPPER + _STANCE_UPPER),
        ((False, False), _SWING_LOWER + _SWING_LOWER, _SWING_UPPER + _SWING_UPPER),
    ],
    ids=CONTACT_IDS,
)
def test_constraint_bounds_by_hand(contact, lower, upper) -> None:
    got_lower, got_upper = wbc.constraint_bounds(contact, 10.0, 300.0, -3.0, 3.0)
    np.testing.assert_array_equal(got_lower, lower)
    np.testing.assert_array_equal(got_upper, upper)


@pytest.mark.parametrize("contact", CONTACTS, ids=CONTACT_IDS)
def test_swing_foot_bounds_pin_the_whole_wrench(contact) -> None:
    """For a swing foot, lower <= M_c w <= upper admits only w = 0 (the seed's remark)."""
    lower, upper = wbc.constraint_bounds(contact, 0.0, 300.0, -3.0, 3.0)
    c = wbc.constraint_matrix(0.5)
    rng = np.random.default_rng(7)
    for foot, in_stance in enumerate(contact):
        rows = slice(6 * foot, 6 * foot + 6)
        if in_stance:
            continue
        for _ in range(200):
            w = np.zeros(8)
            w[4 * foot:4 * foot + 4] = rng.normal(size=4) * rng.choice([1e-3, 1.0, 100.0])
            cw = (c @ w)[rows]
            assert not np.all((lower[rows] <= cw) & (cw <= upper[rows]))


def test_constraint_bounds_bad_input() -> None:
    with pytest.raises(wbc.InvalidInput, match="fz_min_n, fz_max_n"):
        wbc.constraint_bounds((True, True), 10.0, 5.0, -3.0, 3.0)
    with pytest.raises(wbc.InvalidInput, match="tau_z_min_nm, tau_z_max_nm"):
        wbc.constraint_bounds((True, True), 0.0, 5.0, 3.0, -3.0)
    with pytest.raises(wbc.InvalidInput, match="contact"):
        wbc.constraint_bounds((True,), 0.0, 5.0, -3.0, 3.0)
    with pytest.raises(wbc.InvalidInput, match="contact"):
        wbc.constraint_bounds((0.3, 1.0), 0.0, 5.0, -3.0, 3.0)


# ---------------------------------------------------------------------------------------------
# the QP's P and q against the seed's J


def _random_psd(rng: np.random.Generator, n: int, rank: int | None = None) -> np.ndarray:
    half = rng.normal(size=(n, rank or n))
    return half @ half.T


def _random_qp_data(rng: np.random.Generator) -> dict:
    return {
        "A": wbc.dynamics_matrix(rng.uniform(-0.5, 0.5, 3), rng.uniform(-0.5, 0.5, (2, 3))),
        "b_d": rng.normal(size=6) * 100.0,
        "u_prev": rng.normal(size=8) * 50.0,
        "weight_s": _random_psd(rng, 6),
        "alpha": rng.uniform(0.0, 0.1),
        "weight_c": _random_psd(rng, 8),
        "beta": rng.uniform(0.0, 0.1),
        "weight_p": _random_psd(rng, 8, rank=3),  # singular on purpose: only PSD is required
    }


def test_qp_matrices_are_half_the_seed_cost_up_to_a_constant(rng: np.random.Generator) -> None:
    for _ in range(20):
        data = _random_qp_data(rng)
        p, q = wbc.qp_matrices(**data)
        np.testing.assert_allclose(p, p.T, rtol=0.0, atol=1e-14 * np.abs(p).max())
        differences = []
        for _ in range(6):
            u = rng.normal(size=8) * 100.0
            differences.append(0.5 * u @ p @ u + q @ u - 0.5 * wbc.seed_cost(u, **data))
        # The constant is -1/2 (b_d' S b_d + beta u_prev' W_p u_prev).
        constant = -0.5 * (data["b_d"] @ data["weight_s"] @ data["b_d"]
                           + data["beta"] * data["u_prev"] @ data["weight_p"] @ data["u_prev"])
        scale = abs(constant) + max(abs(wbc.seed_cost(np.zeros(8), **data)), 1.0) + 1e6
        np.testing.assert_allclose(differences, constant, rtol=0.0, atol=1e-12 * scale)


def test_qp_gradient_matches_finite_differences_of_the_seed_cost(
    rng: np.random.Generator,
) -> None:
    step = 1e-3
    for _ in range(20):
        data = _random_qp_data(rng)
        p, q = wbc.qp_matrices(**data)
        u = rng.normal(size=8) * 100.0
        gradient = np.empty(8)
        for i in range(8):
            e = np.zeros(8)
            e[i] = step
            # Central differences are exact for a quadratic, up to round-off.
            gradient[i] = (wbc.seed_cost(u + e, **data) - wbc.seed_cost(u - e, **data)) / (4 * step)
        np.testing.assert_allclose(p @ u + q, gradient, rtol=1e-6,
                                   atol=1e-6 * np.abs(gradient).max())


def test_qp_hessian_by_hand() -> None:
    a = wbc.dynamics_matrix([0.0, 0.0, 0.5], [[0.1, -0.1, 0.0], [-0.05, 0.12, 0.0]])
    s = np.diag([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    b_d = np.arange(6.0)
    u_prev = np.arange(8.0)
    p, q = wbc.qp_matrices(a, b_d, u_prev, s, 0.1, 2.0 * np.eye(8), 0.3, np.eye(8))
    np.testing.assert_allclose(p, a.T @ s @ a + 0.2 * np.eye(8) + 0.3 * np.eye(8), rtol=1e-15)
    np.testing.assert_allclose(q, -(a.T @ s @ b_d) - 0.3 * u_prev, rtol=1e-15)


def test_seed_cost_by_hand() -> None:
    a = np.zeros((6, 8))
    a[0, 0] = 1.0
    b_d = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 2.0])
    u = np.zeros(8)
    u[0] = 3.0
    u_prev = np.zeros(8)
    u_prev[0] = 1.0
    # (3 - 1)^2 * 1 + 2^2 * 1 = 8 from S = I; alpha |u|^2 = 0.5 * 9; beta |u - u_prev|^2 = 2 * 4
    cost = wbc.seed_cost(u, a, b_d, u_prev, np.eye(6), 0.5, np.eye(8), 2.0, np.eye(8))
    assert cost == pytest.approx(8.0 + 4.5 + 8.0, rel=1e-15)


def test_qp_matrices_bad_input() -> None:
    data = _random_qp_data(np.random.default_rng(0))
    for field, value in (("A", np.zeros((6, 7))), ("b_d", np.zeros(5)),
                         ("u_prev", [np.nan] * 8), ("weight_s", -np.eye(6)),
                         ("alpha", -1.0), ("weight_c", np.ones((8, 7)))):
        with pytest.raises(wbc.InvalidInput, match=field):
            wbc.qp_matrices(**{**data, field: value})
