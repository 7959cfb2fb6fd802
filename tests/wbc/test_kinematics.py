"""Leg kinematics: known poses, finite differences, mirror symmetry and input checks.

numpy only: the agreement with the MJCF model is tested in tests/env/test_model.py.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from wbc.kinematics import (
    LEG_JOINT_NAMES,
    MIRRORED_JOINT_SIGNS,
    LegGeometry,
    foot_jacobian,
    foot_pose,
    foot_pose_and_jacobian,
)

STAND_Q = np.array([0.0, 0.0, -0.5, 1.0, -0.5])
MIRROR = np.diag([1.0, -1.0, 1.0])


def _random_geometry(rng: np.random.Generator) -> LegGeometry:
    """A leg with offsets in every direction, so no term of the chain vanishes by symmetry."""
    return LegGeometry(
        p_hip_yaw_base_m=rng.uniform(-0.1, 0.1, 3),
        p_hip_roll_yaw_m=rng.uniform(-0.05, 0.05, 3),
        p_hip_pitch_roll_m=rng.uniform(-0.05, 0.05, 3),
        p_knee_thigh_m=rng.uniform(-0.05, 0.05, 3) + np.array([0.0, 0.0, -0.25]),
        p_ankle_shank_m=rng.uniform(-0.05, 0.05, 3) + np.array([0.0, 0.0, -0.25]),
        p_site_foot_m=rng.uniform(-0.05, 0.05, 3),
    )


def _rotation_log(rotation: np.ndarray) -> np.ndarray:
    """Rotation vector of a rotation matrix with angle well below pi."""
    angle = math.acos(min(1.0, max(-1.0, 0.5 * (np.trace(rotation) - 1.0))))
    skew = 0.5 * np.array(
        [
            rotation[2, 1] - rotation[1, 2],
            rotation[0, 2] - rotation[2, 0],
            rotation[1, 0] - rotation[0, 1],
        ]
    )
    scale = 1.0 if angle < 1e-8 else angle / math.sin(angle)
    return scale * skew


def _finite_difference_jacobian(
    geometry: LegGeometry, q: np.ndarray, step: float = 1e-6
) -> np.ndarray:
    """Central differences: dp/dq_i, and vee(log(R(q + h e_i) R(q - h e_i)^T)) / 2h.

    ``R(q + h) R(q - h)^T`` is the base-frame rotation over the step, so its log over 2h is the
    angular velocity in the base frame, the convention of the analytic Jacobian.
    """
    jacobian = np.empty((6, 5))
    for i in range(5):
        dq = np.zeros(5)
        dq[i] = step
        p_plus, R_plus = foot_pose(geometry, q + dq)
        p_minus, R_minus = foot_pose(geometry, q - dq)
        jacobian[:3, i] = (p_plus - p_minus) / (2.0 * step)
        jacobian[3:, i] = _rotation_log(R_plus @ R_minus.T) / (2.0 * step)
    return jacobian


def test_joint_order_matches_the_model() -> None:
    assert LEG_JOINT_NAMES == ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle")


def test_bonnie_geometry_matches_the_mjcf_figures() -> None:
    right = LegGeometry.bonnie_right()
    np.testing.assert_array_equal(right.p_hip_yaw_base_m, [0.0, -0.09, -0.05])
    np.testing.assert_array_equal(right.p_hip_roll_yaw_m, [0.0, 0.0, -0.03])
    np.testing.assert_array_equal(right.p_hip_pitch_roll_m, [0.0, 0.0, -0.03])
    np.testing.assert_array_equal(right.p_knee_thigh_m, [0.0, 0.0, -0.22])
    np.testing.assert_array_equal(right.p_ankle_shank_m, [0.0, 0.0, -0.22])
    np.testing.assert_array_equal(right.p_site_foot_m, [0.0, 0.0, -0.04])
    np.testing.assert_array_equal(LegGeometry.bonnie_left().p_hip_yaw_base_m, [0.0, 0.09, -0.05])


def test_zero_pose_hangs_the_foot_straight_below_the_hip() -> None:
    p, R = foot_pose(LegGeometry.bonnie_right(), np.zeros(5))
    np.testing.assert_allclose(p, [0.0, -0.09, -0.59], atol=1e-15)
    np.testing.assert_allclose(R, np.eye(3), atol=1e-15)


def test_stand_pose_puts_the_flat_foot_below_the_hip() -> None:
    p, R = foot_pose(LegGeometry.bonnie_right(), STAND_Q)
    np.testing.assert_allclose(p, [0.0, -0.09, -(0.11 + 0.44 * math.cos(0.5) + 0.04)], atol=1e-15)
    np.testing.assert_allclose(R, np.eye(3), atol=1e-15)


def test_positive_hip_pitch_swings_the_foot_backward() -> None:
    angle = 0.3
    p, R = foot_pose(LegGeometry.bonnie_right(), [0.0, 0.0, angle, 0.0, 0.0])
    # The 0.48 m below the hip pitch axis (thigh, shank, sole) rotates about y.
    expected = [-0.48 * math.sin(angle), -0.09, -0.11 - 0.48 * math.cos(angle)]
    np.testing.assert_allclose(p, expected, atol=1e-15)
    c, s = math.cos(angle), math.sin(angle)
    np.testing.assert_allclose(R, [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]], atol=1e-15)


def test_positive_hip_roll_swings_the_foot_towards_plus_y() -> None:
    angle = 0.2
    p, _ = foot_pose(LegGeometry.bonnie_right(), [0.0, angle, 0.0, 0.0, 0.0])
    # 0.51 m from the roll axis (0.08 m below the base) to the sole.
    np.testing.assert_allclose(
        p, [0.0, -0.09 + 0.51 * math.sin(angle), -0.08 - 0.51 * math.cos(angle)], atol=1e-15
    )


@pytest.mark.parametrize("geometry_name", ["bonnie_right", "bonnie_left", "random"])
def test_jacobian_matches_finite_differences(geometry_name: str) -> None:
    rng = np.random.default_rng(7)
    for _ in range(40):
        if geometry_name == "random":
            geometry = _random_geometry(rng)
        else:
            geometry = getattr(LegGeometry, geometry_name)()
        q = rng.uniform(-math.pi, math.pi, 5)
        analytic = foot_jacobian(geometry, q)
        numeric = _finite_difference_jacobian(geometry, q)
        np.testing.assert_allclose(analytic, numeric, rtol=0.0, atol=1e-7)


def test_pose_and_jacobian_in_one_pass_agree_with_the_separate_calls() -> None:
    rng = np.random.default_rng(3)
    geometry = _random_geometry(rng)
    q = rng.uniform(-2.0, 2.0, 5)
    p, R, J = foot_pose_and_jacobian(geometry, q)
    p_alone, R_alone = foot_pose(geometry, q)
    np.testing.assert_array_equal(p, p_alone)
    np.testing.assert_array_equal(R, R_alone)
    np.testing.assert_array_equal(J, foot_jacobian(geometry, q))


def test_foot_orientation_is_a_rotation() -> None:
    rng = np.random.default_rng(11)
    for _ in range(100):
        _, R = foot_pose(_random_geometry(rng), rng.uniform(-math.pi, math.pi, 5))
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)


def test_angular_jacobian_columns_are_unit_axes() -> None:
    rng = np.random.default_rng(5)
    J = foot_jacobian(LegGeometry.bonnie_right(), rng.uniform(-1.0, 1.0, 5))
    np.testing.assert_allclose(np.linalg.norm(J[3:], axis=0), 1.0, atol=1e-15)
    np.testing.assert_array_equal(J[3:, 0], [0.0, 0.0, 1.0])
    # The three pitch joints are parallel.
    np.testing.assert_array_equal(J[3:, 2], J[3:, 3])
    np.testing.assert_array_equal(J[3:, 2], J[3:, 4])


def test_left_leg_mirrors_the_right_leg() -> None:
    right = LegGeometry.bonnie_right()
    left = LegGeometry.bonnie_left()
    for name in (field.name for field in dataclasses.fields(LegGeometry) if field.init):
        np.testing.assert_array_equal(getattr(right.mirrored(), name), getattr(left, name))
    rng = np.random.default_rng(13)
    for _ in range(20):
        q_right = rng.uniform(-1.5, 1.5, 5)
        q_left = MIRRORED_JOINT_SIGNS * q_right
        p_right, R_right = foot_pose(right, q_right)
        p_left, R_left = foot_pose(left, q_left)
        np.testing.assert_allclose(p_left, MIRROR @ p_right, atol=1e-15)
        np.testing.assert_allclose(R_left, MIRROR @ R_right @ MIRROR, atol=1e-15)
        # Velocities mirror like positions; angular velocity is a pseudovector, so it picks up
        # the reflection's determinant, -1.
        J_right = foot_jacobian(right, q_right)
        J_left = foot_jacobian(left, q_left)
        signs = np.diag(MIRRORED_JOINT_SIGNS)
        np.testing.assert_allclose(J_left[:3], MIRROR @ J_right[:3] @ signs, atol=1e-15)
        np.testing.assert_allclose(J_left[3:], -MIRROR @ J_right[3:] @ signs, atol=1e-15)


def test_dimensions_can_be_overridden() -> None:
    longer = LegGeometry.bonnie_right(thigh_length_m=0.3, sole_depth_m=0.05)
    p, _ = foot_pose(longer, np.zeros(5))
    np.testing.assert_allclose(p, [0.0, -0.09, -(0.11 + 0.3 + 0.22 + 0.05)], atol=1e-15)
    derived = dataclasses.replace(longer, p_site_foot_m=[0.01, 0.0, -0.05])
    np.testing.assert_allclose(foot_pose(derived, np.zeros(5))[0][0], 0.01, atol=1e-15)


def test_geometry_is_immutable() -> None:
    geometry = LegGeometry.bonnie_right()
    with pytest.raises(dataclasses.FrozenInstanceError):
        geometry.p_knee_thigh_m = np.zeros(3)  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        geometry.p_knee_thigh_m[2] = -0.3


@pytest.mark.parametrize(
    ("q", "message"),
    [
        (np.zeros(4), r"q_leg_rad: expected shape \(5,\), got \(4,\)"),
        (np.zeros((5, 1)), r"q_leg_rad: expected shape \(5,\)"),
        ([0.0, 0.0, math.nan, 0.0, 0.0], "q_leg_rad: contains NaN or inf"),
        ([0.0, math.inf, 0.0, 0.0, 0.0], "q_leg_rad: contains NaN or inf"),
        (["a", 0.0, 0.0, 0.0, 0.0], "q_leg_rad: cannot convert"),
    ],
)
def test_bad_joint_angles_are_rejected(q: object, message: str) -> None:
    geometry = LegGeometry.bonnie_right()
    for function in (foot_pose, foot_jacobian, foot_pose_and_jacobian):
        with pytest.raises(ValueError, match=message):
            function(geometry, q)


def test_bad_geometry_is_rejected() -> None:
    with pytest.raises(ValueError, match=r"p_knee_thigh_m: expected shape \(3,\), got \(2,\)"):
        dataclasses.replace(LegGeometry.bonnie_right(), p_knee_thigh_m=[0.0, -0.22])
    with pytest.raises(ValueError, match="p_site_foot_m: contains NaN"):
        dataclasses.replace(LegGeometry.bonnie_right(), p_site_foot_m=[0.0, 0.0, math.nan])
    with pytest.raises(ValueError, match="thigh_length_m: must be finite"):
        LegGeometry.bonnie_right(thigh_length_m=math.inf)
    with pytest.raises(ValueError, match="side: expected 'right' or 'left'"):
        LegGeometry.bonnie("middle")  # type: ignore[arg-type]
