"""The swing leg's hip-yaw target (``wbc.locomotion.swing.swing_hip_yaw_target``): by hand, through
the controller's torques, and the gain's validation. The physics (the lift-off kick it removes)
is in ``tests/env/test_env.py``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from wbc import InvalidInput
from wbc.locomotion import LocomotionController, LocomotionGains, RobotDescription
from wbc.locomotion.action import command_from_action, physical_to_action
from wbc.locomotion.controller import make_state
from wbc.locomotion.swing import SWING_YAW_LIMIT_RAD, swing_hip_yaw_target

_DESCRIPTION = Path(__file__).resolve().parents[2] / "models" / "bonnie_description.json"
DT_S = 0.002


@pytest.fixture(scope="module")
def robot() -> RobotDescription:
    with open(_DESCRIPTION) as file:
        return RobotDescription.from_dict(json.load(file))


def _yaw(angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _command(yaw_offset_rad: float = 0.0, yaw_rate_radps: float = 0.0):
    """The scripted stepping gait (period 0.5 s, duty 0.6) with a yaw offset and yaw rate."""
    physical = np.array([0, 0, 0, 0, 0, yaw_offset_rad, 0.5, 0.6, 0, 0, 0.04])
    return command_from_action(np.clip(physical_to_action(physical), -1, 1),
                               np.array([0.0, 0.0, yaw_rate_radps]))


@pytest.mark.parametrize(("heading", "offset", "trunk_yaw", "expected", "moving"), [
    (0.0, 0.0, 0.1, -0.1, True),  # the trunk turned left: the foot turns right of it, back to 0
    (0.2, 0.05, 0.1, 0.1, True),  # the heading less the trunk's yaw; the yaw offset left out
    (0.0, 0.0, -1.0, SWING_YAW_LIMIT_RAD, False),  # clipped to the joint's safe range, still
    (0.0, 0.0, 1.0, -SWING_YAW_LIMIT_RAD, False),
    (3.0, 0.0, -3.0, 6.0 - 2.0 * math.pi, True),  # wrapped: 6 rad of error is -0.283 rad
])
def test_world_target_by_hand(heading: float, offset: float, trunk_yaw: float,
                              expected: float, moving: bool) -> None:
    command = _command(yaw_offset_rad=offset, yaw_rate_radps=0.3)
    assert command.yaw_offset_rad == pytest.approx(offset, abs=1e-6)
    omega = np.array([0.0, 0.0, 0.5])
    gains = LocomotionGains(swing_yaw_world=1.0)
    angle, rate = swing_hip_yaw_target(gains, command, heading, _yaw(trunk_yaw), omega)
    assert angle == pytest.approx(expected, abs=1e-12)
    # The commanded yaw rate less the trunk's; 0 where the clipped target stands still.
    assert rate == pytest.approx(0.3 - 0.5 if moving else 0.0, abs=1e-12)
    # A blend scales both; 0 is the v1/v2 law, the joint held at zero.
    half = swing_hip_yaw_target(LocomotionGains(swing_yaw_world=0.5), command, heading,
                                _yaw(trunk_yaw), omega)
    assert half == pytest.approx((0.5 * angle, 0.5 * rate), abs=1e-12)
    assert swing_hip_yaw_target(LocomotionGains(), command, heading, _yaw(trunk_yaw),
                                omega) == (0.0, 0.0)


def _tilted(yaw_rad: float, roll_rad: float, pitch_rad: float) -> np.ndarray:
    """``R_z(yaw) R_y(pitch) R_x(roll)``."""
    cr, sr, cp, sp = math.cos(roll_rad), math.sin(roll_rad), math.cos(pitch_rad), \
        math.sin(pitch_rad)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    return _yaw(yaw_rad) @ ry @ rx


@pytest.mark.parametrize("side", [0, 1], ids=["right", "left"])
@pytest.mark.parametrize("world", [0.0, 1.0])
def test_swing_hip_yaw_torque_is_the_pd_to_the_target(robot: RobotDescription, world: float,
                                                      side: int) -> None:
    """The tick's torque on the swinging leg's hip yaw, against the PD written out here:
    ``-kp (q - q*) - kd (qd - qd*)`` with ``q* = heading - yaw_trunk`` and ``qd* = wz_command -
    omega_z`` (world frame: the gyro is in the base frame of a rolled and pitched trunk; both
    0 at ``swing_yaw_world`` 0), the yaw offset ignored."""
    gains = LocomotionGains(swing_yaw_world=world)
    controller = LocomotionController(robot, gains=gains)
    controller.reset(heading_rad=0.0, phase=0.1 if side == 0 else 0.6)  # that leg swings
    R = _tilted(0.15, 0.05, -0.08)
    gyro = np.array([0.3, -0.2, -0.2])
    q_yaw, qd_yaw = -0.05, 0.4
    q = np.array(robot.q_stand_rad, dtype=float)
    qd = np.zeros(10)
    q[5 * side], qd[5 * side] = q_yaw, qd_yaw
    base = np.array([0.0, 0.0, 0.5])
    contact = np.array([0.0, 1.0]) if side == 0 else np.array([1.0, 0.0])
    state = make_state(R_body_to_world=R, gyro_body_radps=gyro, q_rad=q, qd_radps=qd,
                       p_base_world_m=base, v_base_world_mps=np.zeros(3),
                       p_com_world_m=base, v_com_world_mps=np.zeros(3), foot_contact=contact)
    command = _command(yaw_offset_rad=0.1, yaw_rate_radps=0.1)
    torque = controller.step(state, command, DT_S)
    assert controller.contact == ((False, True) if side == 0 else (True, False))
    heading = 0.1 * DT_S  # the clock integrated the yaw-rate command once
    trunk_yaw = math.atan2(R[1, 0], R[0, 0])
    omega_z = (R @ gyro)[2]
    target = world * (heading - trunk_yaw)
    rate = world * (0.1 - omega_z)
    expected = -gains.hip_yaw_kp * (q_yaw - target) - gains.hip_yaw_kd * (qd_yaw - rate)
    assert abs(target) < SWING_YAW_LIMIT_RAD
    assert torque[5 * side] == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize("value", [-0.1, 1.5, float("nan")])
def test_swing_yaw_world_outside_zero_one_is_refused(robot: RobotDescription,
                                                     value: float) -> None:
    with pytest.raises(InvalidInput, match="swing_yaw_world"):
        LocomotionController(robot, gains=LocomotionGains(swing_yaw_world=value))
