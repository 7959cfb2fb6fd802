"""SO(3) maps: hat/vee, exp/log round trips and edge cases, quaternions, scipy as the reference.

scipy's ``Rotation`` is an independent implementation; its quaternions are scalar LAST
``(x, y, z, w)``, ours scalar first ``(w, x, y, z)``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation
from wbc_testing import random_rotation

import wbc
from wbc import so3

AXES = np.eye(3)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _random_axes(seed: int, n: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.array([_unit(rng.normal(size=3)) for _ in range(n)])


def _scipy_log(rotation: np.ndarray) -> np.ndarray:
    return Rotation.from_matrix(rotation).as_rotvec()


def _assert_valid_log(rotation: np.ndarray, atol: float) -> np.ndarray:
    """log R is finite, has norm <= pi, and exp(log R) reproduces R: the sign-free checks."""
    w = so3.log(rotation)
    assert w.shape == (3,)
    assert np.isfinite(w).all()
    assert np.linalg.norm(w) <= math.pi * (1.0 + 1e-15)
    np.testing.assert_allclose(so3.exp(w), rotation, rtol=0.0, atol=atol)
    return w


# ---------------------------------------------------------------------------------------------
# hat and vee


def test_hat_is_the_cross_product_matrix(rng: np.random.Generator) -> None:
    for _ in range(50):
        w, v = rng.normal(size=3), rng.normal(size=3)
        h = so3.hat(w)
        np.testing.assert_allclose(h @ v, np.cross(w, v), rtol=1e-14, atol=1e-15)
        np.testing.assert_array_equal(h, -h.T)


def test_hat_by_hand() -> None:
    np.testing.assert_array_equal(
        so3.hat([1.0, 2.0, 3.0]), [[0.0, -3.0, 2.0], [3.0, 0.0, -1.0], [-2.0, 1.0, 0.0]]
    )


def test_vee_inverts_hat(rng: np.random.Generator) -> None:
    for _ in range(50):
        w = rng.normal(size=3) * 10.0
        np.testing.assert_array_equal(so3.vee(so3.hat(w)), w)


def test_vee_takes_the_skew_part() -> None:
    # A matrix skew only up to a symmetric perturbation maps to the vector of its skew part.
    s = so3.hat([0.1, -0.2, 0.3]) + np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 5.0], [3.0, 5.0, 6.0]])
    np.testing.assert_allclose(so3.vee(s), [0.1, -0.2, 0.3], rtol=0.0, atol=1e-15)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3),
       st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3))
def test_hat_vee_property(w: list[float], v: list[float]) -> None:
    h = so3.hat(w)
    np.testing.assert_array_equal(so3.vee(h), w)
    np.testing.assert_allclose(h @ v, np.cross(w, v), rtol=1e-12, atol=1e-9)


# ---------------------------------------------------------------------------------------------
# exp


def test_exp_matches_scipy(rng: np.random.Generator) -> None:
    for _ in range(100):
        w = _unit(rng.normal(size=3)) * rng.uniform(0.0, 2.0 * math.pi)
        np.testing.assert_allclose(so3.exp(w), Rotation.from_rotvec(w).as_matrix(),
                                   rtol=0.0, atol=1e-14)


@pytest.mark.parametrize("angle", [0.0, 1e-12, 1e-8, 1e-6 * 0.999, 1e-6 * 1.001, 1e-3, 1.0, 3.0])
def test_exp_is_a_rotation_across_the_series_switch(angle: float) -> None:
    w = _unit(np.array([0.3, -0.5, 0.8])) * angle
    r = so3.exp(w)
    np.testing.assert_allclose(r @ r.T, np.eye(3), rtol=0.0, atol=1e-15)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(r, Rotation.from_rotvec(w).as_matrix(), rtol=0.0, atol=4e-16)


def test_exp_of_zero_is_exactly_identity() -> None:
    np.testing.assert_array_equal(so3.exp(np.zeros(3)), np.eye(3))


# ---------------------------------------------------------------------------------------------
# log: generic rotations against scipy


def test_log_matches_scipy_for_random_rotations(rng: np.random.Generator) -> None:
    for _ in range(300):
        r = Rotation.random(random_state=rng).as_matrix()
        reference = _scipy_log(r)
        if np.linalg.norm(reference) < math.pi - 1e-6:
            np.testing.assert_allclose(so3.log(r), reference, rtol=1e-11, atol=1e-13)
        else:
            _assert_valid_log(r, 1e-12)


def test_log_inverts_exp(rng: np.random.Generator) -> None:
    for _ in range(200):
        w = _unit(rng.normal(size=3)) * rng.uniform(0.0, math.pi - 1e-3)
        np.testing.assert_allclose(so3.log(so3.exp(w)), w, rtol=1e-12, atol=1e-15)


def test_log_of_identity_is_exactly_zero() -> None:
    np.testing.assert_array_equal(so3.log(np.eye(3)), np.zeros(3))


@pytest.mark.parametrize("angle", np.logspace(-12, -3, 10))
def test_log_small_angles(angle: float) -> None:
    for axis in _random_axes(1, 5):
        w = axis * angle
        r = Rotation.from_rotvec(w).as_matrix()
        # Relative accuracy: a naive theta / sin(theta) would lose every digit at 1e-12.
        np.testing.assert_allclose(so3.log(r), w, rtol=1e-9, atol=0.0)
        np.testing.assert_allclose(so3.log(r), _scipy_log(r), rtol=1e-9, atol=0.0)


# ---------------------------------------------------------------------------------------------
# log: half turns and their neighbourhood, where the seed's formula has no axis


@pytest.mark.parametrize("diagonal", [(1.0, -1.0, -1.0), (-1.0, 1.0, -1.0), (-1.0, -1.0, 1.0)])
def test_log_seed_diagonal_case(diagonal: tuple[float, float, float]) -> None:
    r = np.diag(diagonal)
    seed = math.pi / 2.0 * (np.array(diagonal) + 1.0)  # pi/2 [r11 + 1, r22 + 1, r33 + 1]
    np.testing.assert_allclose(so3.log(r), seed, rtol=0.0, atol=1e-15)


@pytest.mark.parametrize("axis", list(AXES) + list(-AXES), ids=lambda a: str(a.tolist()))
def test_log_exactly_pi_about_coordinate_axes(axis: np.ndarray) -> None:
    r = Rotation.from_rotvec(math.pi * axis).as_matrix()
    w = _assert_valid_log(r, 1e-15)
    assert np.linalg.norm(w) == pytest.approx(math.pi, abs=1e-15)
    # +pi a and -pi a are the same rotation; the axis must be +-a.
    assert abs(abs(w @ axis) - math.pi) < 1e-14


@pytest.mark.parametrize("axis", _random_axes(2, 12), ids=lambda a: np.array2string(a, 2))
def test_log_exactly_pi_about_random_axes(axis: np.ndarray) -> None:
    # A half turn written exactly as 2 a a^T - I, and as scipy and so3.exp build it.
    for r in (2.0 * np.outer(axis, axis) - np.eye(3), Rotation.from_rotvec(math.pi * axis)
              .as_matrix(), so3.exp(math.pi * axis)):
        w = _assert_valid_log(r, 1e-14)
        assert np.linalg.norm(w) == pytest.approx(math.pi, abs=1e-13)
        assert abs(abs(_unit(w) @ axis) - 1.0) < 1e-13
        # scipy agrees up to the sign ambiguity at pi.
        assert min(np.linalg.norm(w - _scipy_log(r)), np.linalg.norm(w + _scipy_log(r))) < 1e-12


@pytest.mark.parametrize("gap", [1e-12, 1e-10, 1e-8, 1e-6, 1e-4, 1e-2 * 0.999, 1e-2 * 1.001,
                                 1e-2])
def test_log_near_pi_random_axes(gap: float) -> None:
    for axis in _random_axes(3, 10):
        w = axis * (math.pi - gap)
        r = so3.exp(w)
        got = _assert_valid_log(r, 1e-14)
        # Below pi the sign is defined by the skew part, which survives rounding here.
        np.testing.assert_allclose(got, w, rtol=0.0, atol=1e-12)
        if math.pi - gap < math.pi - 1e-6:
            np.testing.assert_allclose(got, _scipy_log(r), rtol=0.0, atol=1e-12)
        else:
            reference = _scipy_log(r)
            assert min(np.linalg.norm(got - reference), np.linalg.norm(got + reference)) < 1e-9


# ---------------------------------------------------------------------------------------------
# log: matrices orthonormal only to float precision


def test_log_of_a_long_product_of_rotations(rng: np.random.Generator) -> None:
    drift = 0.0
    for _ in range(20):
        r = np.eye(3)
        for _ in range(50):
            r = r @ Rotation.random(random_state=rng).as_matrix()
        drift = max(drift, float(np.abs(r @ r.T - np.eye(3)).max()))
        got = _assert_valid_log(r, 1e-13)
        reference = _scipy_log(r)
        if np.linalg.norm(reference) < math.pi - 1e-6:
            np.testing.assert_allclose(got, reference, rtol=0.0, atol=1e-12)
    assert drift > 1e-16  # the products did drift off SO(3), so this tested what it claims


@pytest.mark.parametrize("gap", [None, 1e-12, 1e-8, 1e-3, 1e-2 * 0.99, 1e-2 * 1.01, 0.1, 1.0,
                                 math.pi - 1e-3, math.pi - 1e-9])
def test_log_with_noise_on_the_matrix(gap: float | None) -> None:
    """A rotation perturbed by 1e-10 noise: finite, |w| <= pi, close to the nearest rotation's log.

    The bound is 1000x the noise. Measured: about 2x everywhere except just below the switch to
    the near-pi branch (``pi - 1e-2``), where the axis ``l / |l|`` with ``|l| = 2 sin(theta)``
    amplifies the noise by up to ~400x (scipy, which projects first, stays at ~1x).
    """
    noise = 1e-10
    noise_rng = np.random.default_rng(4)
    for axis in _random_axes(5, 30):
        base = (Rotation.random(random_state=noise_rng).as_matrix() if gap is None
                else so3.exp(axis * (math.pi - gap)))
        r = base + noise * noise_rng.uniform(-1.0, 1.0, (3, 3))
        got = _assert_valid_log(r, 1000.0 * noise)
        nearest = so3.log(scipy.linalg.polar(r)[0])
        if np.linalg.norm(nearest) > math.pi - 1e-6:
            error = min(np.linalg.norm(got - nearest), np.linalg.norm(got + nearest))
        else:
            error = np.linalg.norm(got - nearest)
        assert error < 1000.0 * noise


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(
    lambda q: np.linalg.norm(q) > 1e-3))
def test_log_is_always_finite_and_inverts_exp(q: list[float]) -> None:
    quaternion = np.array(q) / np.linalg.norm(q)
    r = so3.quat_to_matrix(quaternion)
    w = _assert_valid_log(r, 1e-13)
    reference = _scipy_log(r)
    if np.linalg.norm(reference) < math.pi - 1e-6:
        np.testing.assert_allclose(w, reference, rtol=0.0, atol=1e-11)
    else:
        assert min(np.linalg.norm(w - reference), np.linalg.norm(w + reference)) < 1e-6


@settings(max_examples=100, deadline=None)
@given(st.sampled_from([0, 1, 2]), st.floats(0.0, 1e-5), st.floats(-1.0, 1.0),
       st.floats(-1.0, 1.0))
def test_log_near_half_turns_property(k: int, gap: float, a: float, b: float) -> None:
    """Axes near a coordinate axis and angles near pi: the hardest inputs for the pivot choice."""
    axis = np.eye(3)[k] + 1e-3 * np.array([a, b, a * b])
    axis = _unit(axis)
    r = so3.exp(axis * (math.pi - gap))
    w = _assert_valid_log(r, 1e-13)
    assert abs(abs(_unit(w) @ axis) - 1.0) < 1e-12


# ---------------------------------------------------------------------------------------------
# rotation_error


def test_rotation_error_is_a_world_frame_rotation_vector(rng: np.random.Generator) -> None:
    for _ in range(50):
        r_cur = random_rotation(rng, math.pi)
        delta = _unit(rng.normal(size=3)) * rng.uniform(0.0, 3.0)
        r_d = so3.exp(delta) @ r_cur  # the error rotation multiplies R_cur from the left
        np.testing.assert_allclose(so3.rotation_error(r_d, r_cur), delta, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(so3.rotation_error(r_d, r_cur), so3.log(r_d @ r_cur.T),
                                   rtol=0.0, atol=1e-15)


def test_rotation_error_of_equal_rotations_is_zero(rng: np.random.Generator) -> None:
    r = random_rotation(rng, math.pi)
    np.testing.assert_allclose(so3.rotation_error(r, r), np.zeros(3), rtol=0.0, atol=1e-15)


# ---------------------------------------------------------------------------------------------
# quaternions


def test_quat_to_matrix_matches_scipy(rng: np.random.Generator) -> None:
    for _ in range(100):
        q = _unit(rng.normal(size=4))  # (w, x, y, z)
        expected = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()  # scipy: (x, y, z, w)
        np.testing.assert_allclose(so3.quat_to_matrix(q), expected, rtol=0.0, atol=1e-14)


def test_quat_to_matrix_by_hand() -> None:
    c = math.cos(math.pi / 4)  # 90 degrees about z
    np.testing.assert_allclose(so3.quat_to_matrix([c, 0.0, 0.0, c]),
                               [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], atol=1e-15)


def test_quat_to_matrix_normalises_a_nearly_unit_quaternion() -> None:
    q = np.array([1.0, 2.0, 3.0, 4.0]) / math.sqrt(30.0)
    r = so3.quat_to_matrix(q * (1.0 + 5e-7))
    np.testing.assert_allclose(r @ r.T, np.eye(3), rtol=0.0, atol=1e-15)
    np.testing.assert_allclose(r, so3.quat_to_matrix(q), rtol=0.0, atol=1e-15)


def _half_turns_and_neighbours() -> list[np.ndarray]:
    """Rotations that select each of the four pivots of Shepperd's method, and their borders."""
    out = [np.eye(3)]
    for axis in list(AXES) + list(_random_axes(6, 6)):
        for angle in (math.pi, math.pi - 1e-9, 2.0 * math.pi / 3.0, 1e-9):
            out.append(so3.exp(axis * angle))
    return out


@pytest.mark.parametrize("rotation", _half_turns_and_neighbours())
def test_matrix_to_quat_round_trip_edge_cases(rotation: np.ndarray) -> None:
    q = so3.matrix_to_quat(rotation)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)
    assert q[0] >= 0.0
    np.testing.assert_allclose(so3.quat_to_matrix(q), rotation, rtol=0.0, atol=1e-14)


def test_matrix_to_quat_round_trip_random(rng: np.random.Generator) -> None:
    for _ in range(200):
        q = _unit(rng.normal(size=4))
        q = q if q[0] >= 0.0 else -q
        got = so3.matrix_to_quat(so3.quat_to_matrix(q))
        np.testing.assert_allclose(got, q, rtol=0.0, atol=1e-14)
        scipy_q = Rotation.from_matrix(so3.quat_to_matrix(q)).as_quat()  # (x, y, z, w)
        scipy_q = np.roll(scipy_q, 1)
        scipy_q = scipy_q if scipy_q[0] >= 0.0 else -scipy_q
        np.testing.assert_allclose(got, scipy_q, rtol=0.0, atol=1e-13)


# ---------------------------------------------------------------------------------------------
# bad input

_REFLECTION = np.diag([1.0, 1.0, -1.0])
_NAN3 = np.full((3, 3), np.nan)


@pytest.mark.parametrize(
    ("call", "field", "detail"),
    [
        (lambda: so3.log(_REFLECTION), "rotation", "det"),
        (lambda: so3.log(-np.eye(3)), "rotation", "det"),
        (lambda: so3.log(2.0 * np.eye(3)), "rotation", "not a rotation"),
        (lambda: so3.log(np.eye(3) + 1e-3), "rotation", "not a rotation"),
        (lambda: so3.log(np.ones((3, 3))), "rotation", "not a rotation"),
        (lambda: so3.log(_NAN3), "rotation", "NaN"),
        (lambda: so3.log(np.diag([np.inf, 1.0, 1.0])), "rotation", "inf"),
        (lambda: so3.log(np.eye(4)), "rotation", "shape"),
        (lambda: so3.log(np.eye(3)[:2]), "rotation", "shape"),
        (lambda: so3.log("identity"), "rotation", "convert"),
        (lambda: so3.hat([1.0, 2.0]), "w", "shape"),
        (lambda: so3.hat([np.nan, 0.0, 0.0]), "w", "NaN"),
        (lambda: so3.vee(np.zeros((2, 2))), "matrix", "shape"),
        (lambda: so3.vee(_NAN3), "matrix", "NaN"),
        (lambda: so3.exp([np.inf, 0.0, 0.0]), "w", "inf"),
        (lambda: so3.exp(np.zeros((3, 1))), "w", "shape"),
        (lambda: so3.quat_to_matrix([1.0, 0.0, 0.0, 0.1]), "quaternion", "unit norm"),
        (lambda: so3.quat_to_matrix([0.0, 0.0, 0.0, 0.0]), "quaternion", "unit norm"),
        (lambda: so3.quat_to_matrix([1.0, 0.0, 0.0]), "quaternion", "shape"),
        (lambda: so3.quat_to_matrix([np.nan, 0.0, 0.0, 1.0]), "quaternion", "NaN"),
        (lambda: so3.matrix_to_quat(_REFLECTION), "rotation", "det"),
        (lambda: so3.matrix_to_quat(np.eye(3) * 1.1), "rotation", "not a rotation"),
        (lambda: so3.rotation_error(np.eye(3), _REFLECTION), "rotation_current", "det"),
        (lambda: so3.rotation_error(_REFLECTION, np.eye(3)), "rotation_desired", "det"),
        (lambda: so3.rotation_error(np.eye(3), _NAN3), "rotation_current", "NaN"),
    ],
)
def test_bad_input_raises_invalid_input_naming_the_field(call, field: str, detail: str) -> None:
    with pytest.raises(wbc.InvalidInput, match=detail) as info:
        call()
    assert isinstance(info.value, ValueError)
    assert str(info.value).startswith(f"{field}:")


def test_rotation_tolerance_accepts_float32_rotations(rng: np.random.Generator) -> None:
    # An IMU's float32 rotation is orthonormal to ~1e-7: it must be accepted, not rejected.
    r = random_rotation(rng, math.pi).astype(np.float32).astype(float)
    _assert_valid_log(r, 1e-6)
