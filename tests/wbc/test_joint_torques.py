"""tau = -J^T w: the sign convention on a hand-derived planar leg, virtual work, rows used."""

from __future__ import annotations

import math

import numpy as np
import pytest

import wbc

THIGH_M, SHANK_M = 0.25, 0.22
HIP_M = np.array([0.0, -0.1, 0.5])  # hip pitch joint, world frame
PITCH_AXIS = np.array([0.0, 1.0, 0.0])


def _planar_leg(q_hip: float, q_knee: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hip pitch and knee, both about world +y; the leg hangs along -z at q = 0.

    Link direction after rotating (0, 0, -1) by q about +y: (-sin q, 0, -cos q). Returns the
    knee and foot points and the 6x2 geometric Jacobian [J_v; J_omega] of the foot point,
    differentiated by hand:
    ``d p / d q_hip = l1 (-cos q1, 0, sin q1) + l2 (-cos q12, 0, sin q12)``,
    ``d p / d q_knee = l2 (-cos q12, 0, sin q12)``, and both joints spin the foot about +y.
    """
    q12 = q_hip + q_knee
    knee = HIP_M + THIGH_M * np.array([-math.sin(q_hip), 0.0, -math.cos(q_hip)])
    foot = knee + SHANK_M * np.array([-math.sin(q12), 0.0, -math.cos(q12)])
    jacobian = np.zeros((6, 2))
    jacobian[0:3, 0] = (THIGH_M * np.array([-math.cos(q_hip), 0.0, math.sin(q_hip)])
                        + SHANK_M * np.array([-math.cos(q12), 0.0, math.sin(q12)]))
    jacobian[0:3, 1] = SHANK_M * np.array([-math.cos(q12), 0.0, math.sin(q12)])
    jacobian[4, :] = 1.0
    return knee, foot, jacobian


def test_planar_leg_jacobian_is_right() -> None:
    """The hand-derived Jacobian against finite differences, so the test below rests on it."""
    q, step = np.array([0.4, -0.9]), 1e-6
    _, _, jacobian = _planar_leg(*q)
    for i in range(2):
        e = np.zeros(2)
        e[i] = step
        numeric = (_planar_leg(*(q + e))[1] - _planar_leg(*(q - e))[1]) / (2 * step)
        np.testing.assert_allclose(jacobian[0:3, i], numeric, rtol=0.0, atol=1e-9)


@pytest.mark.parametrize(("q_hip", "q_knee"), [(0.4, -0.9), (-0.3, 0.8), (0.0, 0.0)])
def test_vertical_ground_force_torques_by_hand(q_hip: float, q_knee: float) -> None:
    knee, foot, jacobian = _planar_leg(q_hip, q_knee)
    force = np.array([0.0, 0.0, 60.0])  # the ground pushes the foot up
    tau = wbc.foot_wrench_to_joint_torques(jacobian, np.concatenate([force, [0.0]]))
    # The leg must push the ground with -f: each joint supplies -(r x f) . axis.
    expected = [-np.cross(foot - HIP_M, force) @ PITCH_AXIS,
                -np.cross(foot - knee, force) @ PITCH_AXIS]
    np.testing.assert_allclose(tau, expected, rtol=1e-12, atol=1e-12)


def test_vertical_force_torques_as_numbers() -> None:
    # q = (0.4, -0.9): the foot's x-offset from the hip is -(0.25 sin 0.4 + 0.22 sin(-0.5)) and
    # from the knee -0.22 sin(-0.5); each joint's torque is its offset times f_z.
    _, _, jacobian = _planar_leg(0.4, -0.9)
    tau = wbc.foot_wrench_to_joint_torques(jacobian, [0.0, 0.0, 60.0, 0.0])
    x_hip = -(0.25 * math.sin(0.4) + 0.22 * math.sin(-0.5))
    x_knee = -(0.22 * math.sin(-0.5))
    np.testing.assert_allclose(tau, [60.0 * x_hip, 60.0 * x_knee], rtol=1e-12)
    # The foot is ahead (+x) of the knee, so the ground's push turns the shank by -x f_z about +y
    # and the knee motor holds it with +x f_z: a positive torque.
    assert tau[1] > 0.0


def test_virtual_work_vanishes(rng: np.random.Generator) -> None:
    """tau . qdot + w . (J_w qdot) = 0: the joints do the work the ground's wrench undoes."""
    for n in (1, 2, 4, 5, 7):
        for _ in range(20):
            jacobian = rng.normal(size=(6, n))
            wrench = rng.normal(size=4) * 50.0
            qdot = rng.normal(size=n)
            tau = wbc.foot_wrench_to_joint_torques(jacobian, wrench)
            assert tau.shape == (n,)
            twist = jacobian[[0, 1, 2, 5]] @ qdot  # [v_x, v_y, v_z, omega_z] of the foot
            scale = 1.0 + abs(tau @ qdot)
            assert tau @ qdot + wrench @ twist == pytest.approx(0.0, abs=1e-10 * scale)


def test_uses_rows_vx_vy_vz_wz_only(rng: np.random.Generator) -> None:
    jacobian = rng.normal(size=(6, 5))
    wrench = rng.normal(size=4)
    tau = wbc.foot_wrench_to_joint_torques(jacobian, wrench)
    np.testing.assert_allclose(tau, -(jacobian[[0, 1, 2, 5]].T @ wrench), rtol=1e-14, atol=1e-14)
    changed = jacobian.copy()
    changed[3:5] = rng.normal(size=(2, 5)) * 1e3  # omega_x, omega_y rows carry no wrench
    np.testing.assert_array_equal(wbc.foot_wrench_to_joint_torques(changed, wrench), tau)
    for row in (0, 1, 2, 5):
        changed = jacobian.copy()
        changed[row] += 1.0
        assert not np.allclose(wbc.foot_wrench_to_joint_torques(changed, wrench), tau)


@pytest.mark.parametrize(
    ("jacobian", "wrench", "field"),
    [
        (np.zeros((5, 5)), np.zeros(4), "foot_jacobian_world"),
        (np.zeros(6), np.zeros(4), "foot_jacobian_world"),
        (np.zeros((6, 5, 1)), np.zeros(4), "foot_jacobian_world"),
        (np.full((6, 5), np.nan), np.zeros(4), "foot_jacobian_world"),
        ("jacobian", np.zeros(4), "foot_jacobian_world"),
        (np.zeros((6, 5)), np.zeros(3), "wrench_on_foot"),
        (np.zeros((6, 5)), np.zeros(6), "wrench_on_foot"),
        (np.zeros((6, 5)), [0.0, np.inf, 0.0, 0.0], "wrench_on_foot"),
    ],
)
def test_bad_shapes_raise_invalid_input(jacobian, wrench, field: str) -> None:
    with pytest.raises(wbc.InvalidInput, match=field):
        wbc.foot_wrench_to_joint_torques(jacobian, wrench)
