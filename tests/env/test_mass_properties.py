"""The robot's mass properties from the encoders (``wbc.mass_properties``, the robot
description read from the MJCF) against MuJoCo's own: ``xipos``, ``subtree_com``, the
``com_vel`` sensor, and the composite-rigid-body mass matrix."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from bonnie_env.robot import LEG_BODIES, SIDES, BonnieModel
from wbc.kinematics import leg_link_frames
from wbc.mass_properties import com_in_base, com_rate_in_base, composite_inertia_base


@pytest.fixture(scope="module")
def robot() -> BonnieModel:
    return BonnieModel()


def _random_states(robot: BonnieModel, count: int):
    rng = np.random.default_rng(7)
    m, d = robot.model, robot.data
    for _ in range(count):
        d.qpos[0:3] = rng.normal(size=3)
        quaternion = rng.normal(size=4)
        d.qpos[3:7] = quaternion / np.linalg.norm(quaternion)
        d.qpos[7:17] = rng.uniform(-0.6, 0.6, 10)
        d.qvel[:] = rng.normal(size=m.nv)
        mujoco.mj_forward(m, d)
        yield d.xmat[robot.base_body].reshape(3, 3), d.qpos[7:17].copy(), d.qvel[6:16].copy()


def test_link_frames_com_and_its_rate_are_mujocos(robot: BonnieModel) -> None:
    record = robot.description().record()
    m, d = robot.model, robot.data
    origins, rotations = np.empty((5, 3)), np.empty((5, 3, 3))
    com, rate = np.empty(3), np.empty(3)
    for R, q, qd in _random_states(robot, 30):
        base = d.xpos[robot.base_body]
        for side, name in enumerate(SIDES):
            leg_link_frames(record.leg_offsets[side], q[5 * side:5 * side + 5], origins,
                            rotations)
            ids = [m.body(f"{name}_{link}").id for link in LEG_BODIES]
            np.testing.assert_allclose(origins, (d.xpos[ids] - base) @ R, atol=1e-14)
            np.testing.assert_allclose(rotations, R.T @ d.xmat[ids].reshape(-1, 3, 3),
                                       atol=1e-14)
        com_in_base(record, q, com)
        np.testing.assert_allclose(base + R @ com, d.subtree_com[robot.base_body], atol=1e-14)
        com_rate_in_base(record, q, qd, rate)
        omega = R @ d.qvel[3:6]
        velocity = d.qvel[0:3] + np.cross(omega, R @ com) + R @ rate
        np.testing.assert_allclose(velocity, robot.com_velocity(), atol=1e-8)


def test_composite_inertia_is_mujocos_mass_matrix_block(robot: BonnieModel) -> None:
    """MuJoCo's mass matrix (composite rigid body algorithm) holds, at the free joint's angular
    dofs, the robot's rotational inertia about the base origin in the base frame; moved to the
    CoM by the parallel-axis theorem it is what wbc.mass_properties computes."""
    record = robot.description().record()
    m, d = robot.model, robot.data
    full, inertia, com = np.zeros((m.nv, m.nv)), np.empty((3, 3)), np.empty(3)
    for _, q, _ in _random_states(robot, 30):
        if hasattr(d, "qM"):  # MuJoCo 3: mj_fullM(m, dst, M)
            mujoco.mj_fullM(m, full, d.qM)
        else:  # MuJoCo 4: mj_fullM(m, d, dst)
            mujoco.mj_fullM(m, d, full)
        composite_inertia_base(record, q, inertia)
        com_in_base(record, q, com)
        mass = full[0, 0]
        expected = full[3:6, 3:6] - mass * (com @ com * np.eye(3) - np.outer(com, com))
        np.testing.assert_allclose(inertia, expected, atol=1e-14)
