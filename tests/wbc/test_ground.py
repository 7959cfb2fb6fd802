"""The action layer on uneven ground (``wbc.locomotion.ground``), without a simulator: touch-down
detection, the ground height filter, and what depends on it (CoM target, foothold height,
observation)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from wbc.locomotion import LocomotionController, LocomotionGains, RobotDescription
from wbc.locomotion.action import command_from_action, physical_to_action
from wbc.locomotion.controller import make_state
from wbc.locomotion.observation import OBSERVATION_SIZE, observe_from_tuples
from wbc.locomotion.swing import raibert_foothold
from wbc.locomotion.tick import legs_in_world

DT_S = 0.002
_DESCRIPTION = Path(__file__).resolve().parents[2] / "models" / "bonnie_description.json"


@pytest.fixture(scope="module")
def robot() -> RobotDescription:
    with open(_DESCRIPTION) as file:
        return RobotDescription.from_dict(json.load(file))


def _state(robot: RobotDescription, sole_height_m: float, contact: tuple[float, float]):
    """The standing pose with its soles at ``sole_height_m`` (m, world z)."""
    base = np.array([0.0, 0.0, 0.5])
    state = make_state(R_body_to_world=np.eye(3), gyro_body_radps=np.zeros(3),
                       q_rad=robot.q_stand_rad, qd_radps=np.zeros(10), p_base_world_m=base,
                       v_base_world_mps=np.zeros(3),
                       p_com_world_m=base + np.array([0.0, 0.0, 0.02]),
                       v_com_world_mps=np.zeros(3), foot_contact=contact)
    feet, jacobians = np.zeros((2, 3)), np.zeros((2, 6, 5))
    legs_in_world(robot.record(), state, feet, jacobians)
    shift = sole_height_m - feet[:, 2].mean()
    state.p_base_world_m[2] += shift
    state.p_com_world_m[2] += shift
    return state


def _command(period_s: float = 0.5, duty: float = 0.6):
    action = physical_to_action(np.array([0, 0, 0, 0, 0, 0, period_s, duty, 0, 0, 0.04]))
    return command_from_action(np.clip(action, -1, 1), np.zeros(3))


def test_the_ground_follows_the_sensed_stance_feet_through_its_filter(robot) -> None:
    controller = LocomotionController(robot)
    state = _state(robot, 0.05, (1.0, 1.0))
    stand = _command(duty=1.0)
    alpha = DT_S / controller.gains.ground_time_constant_s
    for n in range(1, 11):
        controller.step(state, stand, DT_S)
        # A first-order filter from 0 towards a constant: g_n = z (1 - (1 - alpha)^n).
        assert controller.ground_height_m == pytest.approx(0.05 * (1 - (1 - alpha) ** n),
                                                          abs=2e-12)
    for _ in range(3000):
        controller.step(state, stand, DT_S)
    assert controller.ground_height_m == pytest.approx(0.05, abs=1e-6)
    # The CoM height target is above that ground.
    reference_height = controller.outputs.reference[0, 2]
    assert reference_height == pytest.approx(0.05 + controller.gains.com_height_m, abs=1e-6)


def test_without_contact_or_with_the_v1_gains_the_ground_stays_where_it_was_reset(robot) -> None:
    stand = _command(duty=1.0)
    for gains, contact in ((LocomotionGains(), (0.0, 0.0)),
                           (LocomotionGains(ground_from_feet=0.0), (1.0, 1.0))):
        controller = LocomotionController(robot, gains=gains)
        controller.reset(ground_height_m=-0.01)
        state = _state(robot, 0.05, contact)
        for _ in range(200):
            controller.step(state, stand, DT_S)
        assert controller.ground_height_m == -0.01
        assert controller.outputs.reference[0, 2] == pytest.approx(-0.01 + gains.com_height_m)


@pytest.mark.parametrize(("phase", "sensed", "stance"), [
    (0.30, 1.0, True),  # progress 0.75 and sensed: landed early
    (0.30, 0.0, False),  # progress 0.75, not sensed: still swinging
    (0.10, 1.0, False),  # progress 0.25: a brush at lift-off, not a landing
])
def test_a_swing_foot_sensed_late_in_its_swing_has_touched_down(robot, phase, sensed,
                                                                stance) -> None:
    controller = LocomotionController(robot)
    controller.reset(phase=phase)
    state = _state(robot, 0.0, (sensed, 1.0))
    controller.step(state, _command(), DT_S)
    # The right leg swings for the first 40 % of its cycle (duty 0.6).
    assert controller.contact[0] is stance
    assert controller.contact[1] is True


def test_touchdown_detection_is_off_with_a_progress_above_one(robot) -> None:
    controller = LocomotionController(robot, gains=LocomotionGains(touchdown_progress=2.0))
    controller.reset(phase=0.35)
    controller.step(_state(robot, 0.0, (1.0, 1.0)), _command(), DT_S)
    assert controller.contact == (False, True)


def test_the_foothold_lies_on_the_ground_it_is_given() -> None:
    out = np.zeros(3)
    raibert_foothold.py_func(np.array([0.1, -0.1, 0.4]), np.array([0.3, 0.0, 0.0]),
                             np.array([0.3, 0.0, 0.0]), 0.3, 0.25, np.zeros(2), 0.037, out)
    np.testing.assert_allclose(out, [0.1 + 0.5 * 0.3 * 0.3, -0.1, 0.037])


def test_the_observed_com_height_is_above_the_ground(robot) -> None:
    state = _state(robot, 0.05, (1.0, 1.0))
    out = np.zeros(OBSERVATION_SIZE)
    args = (tuple(robot.record()), tuple(state), robot.q_stand_rad, np.ones(2), 0.0, 0.0)
    rest = (np.zeros(3), np.zeros(11), np.zeros((2, 3)), np.zeros((2, 6, 5)), out)
    observe_from_tuples(*args, 0.0, *rest)
    on_zero = out[9]
    observe_from_tuples(*args, 0.05, *rest)
    assert on_zero == pytest.approx(state.p_com_world_m[2])
    assert out[9] == pytest.approx(state.p_com_world_m[2] - 0.05)
