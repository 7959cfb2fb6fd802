"""The swing foot's path (``wbc.locomotion.swing.swing_path``): its ends, its velocity against
finite differences of its position, the v1-v4 path by its closed form, the clearing path's
full height over every point between lift-off and touch-down, and the gain's validation."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from wbc import InvalidInput
from wbc.locomotion import LocomotionController, LocomotionGains, RobotDescription
from wbc.locomotion.swing import MAX_SWING_CLEARANCE, swing_path

_DESCRIPTION = Path(__file__).resolve().parents[2] / "models" / "bonnie_description.json"
LIFTOFF = np.array([0.10, -0.08, 0.02])
TOUCHDOWN = np.array([0.32, -0.05, 0.07])  # 22 cm ahead, onto a 5 cm riser
HEIGHT_M, DURATION_S = 0.06, 0.2


def _path(progress: float, clearance: float, *, compiled: bool = True
          ) -> tuple[np.ndarray, np.ndarray]:
    position, velocity = np.empty(3), np.empty(3)
    function = swing_path if compiled else swing_path.py_func
    function(LIFTOFF, TOUCHDOWN, progress, HEIGHT_M, DURATION_S, clearance, position, velocity)
    return position, velocity


@pytest.mark.parametrize("clearance", [0.0, 0.1, 0.25, MAX_SWING_CLEARANCE])
def test_the_path_starts_and_ends_at_rest_on_its_points(clearance: float) -> None:
    for progress, point in ((0.0, LIFTOFF), (1.0, TOUCHDOWN), (-0.3, LIFTOFF), (1.4, TOUCHDOWN)):
        position, velocity = _path(progress, clearance)
        np.testing.assert_allclose(position, point, atol=1e-12)
        # sin(pi x)'s vertical speed is not zero at the ends (v1-v4: the foot lifts and lands
        # moving); the horizontal one is, and the clearing path's vertical one too.
        np.testing.assert_allclose(velocity[:2], 0.0, atol=1e-12)
        if clearance > 0.0:
            assert velocity[2] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("clearance", [0.0, 0.05, 0.15, 0.3, MAX_SWING_CLEARANCE])
@pytest.mark.parametrize("compiled", [True, False])
def test_the_velocity_is_the_positions_time_derivative(clearance: float,
                                                       compiled: bool) -> None:
    step = 1e-6
    for progress in np.linspace(0.01, 0.99, 37):
        if min(abs(progress - clearance), abs(progress - (1.0 - clearance))) < 1e-4:
            continue  # the rise's end: a kink in neither, but the difference straddles it
        ahead, _ = _path(progress + step, clearance, compiled=compiled)
        behind, _ = _path(progress - step, clearance, compiled=compiled)
        _, velocity = _path(progress, clearance, compiled=compiled)
        np.testing.assert_allclose(velocity, (ahead - behind) / (2 * step * DURATION_S),
                                   rtol=1e-5, atol=1e-6)


def test_no_clearance_is_the_sine_over_a_smoothstep() -> None:
    """The v1-v4 path, from its closed form (the documented one, written out here)."""
    for x in np.linspace(0.0, 1.0, 21):
        s = 3 * x**2 - 2 * x**3
        expected = LIFTOFF + s * (TOUCHDOWN - LIFTOFF)
        expected[2] += HEIGHT_M * math.sin(math.pi * x)
        np.testing.assert_allclose(_path(x, 0.0)[0], expected, atol=1e-12)


@pytest.mark.parametrize("clearance", [0.1, 0.2, MAX_SWING_CLEARANCE])
def test_clearing_keeps_the_full_height_wherever_the_foot_moves(clearance: float) -> None:
    """Wherever the foot is strictly between its two points horizontally, it is the whole swing
    height above the line joining them; before that it only rises, after it only descends. The
    sine path is below half its height over 7 % of the way at each end."""
    horizontal = np.linalg.norm((TOUCHDOWN - LIFTOFF)[:2])
    for x in np.linspace(0.0, 1.0, 401):
        position, velocity = _path(x, clearance)
        along = np.linalg.norm((position - LIFTOFF)[:2]) / horizontal
        line_z = LIFTOFF[2] + along * (TOUCHDOWN[2] - LIFTOFF[2])
        if 1e-9 < along < 1.0 - 1e-9:
            assert position[2] - line_z == pytest.approx(HEIGHT_M, abs=1e-12)
        elif x < 0.5:
            assert along <= 1e-9 and velocity[2] >= 0.0
        else:
            assert along >= 1.0 - 1e-9 and velocity[2] <= 0.0
    sine_low = [x for x in np.linspace(0.0, 1.0, 601) if 0.0 < x < 1.0
                and _path(x, 0.0)[0][2] - _line_z(x) < 0.5 * HEIGHT_M]
    assert max(x for x in sine_low if x < 0.5) == pytest.approx(1 / 6, abs=2e-3)


def _line_z(x: float) -> float:
    s = 3 * x**2 - 2 * x**3
    return LIFTOFF[2] + s * (TOUCHDOWN[2] - LIFTOFF[2])


@pytest.mark.parametrize("value", [-0.1, 0.01, 0.45, float("nan")])
def test_swing_clearance_outside_its_range_is_refused(value: float) -> None:
    with open(_DESCRIPTION) as file:
        robot = RobotDescription.from_dict(json.load(file))
    with pytest.raises(InvalidInput, match="swing_clearance"):
        LocomotionController(robot, gains=LocomotionGains(swing_clearance=value))
