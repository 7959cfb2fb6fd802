"""The policy's action: eleven numbers in [-1, 1], mapped onto a :class:`Command`.

Each entry's physical value is ``clip(nominal + scale * a, low, high)``: a zero action is the
scripted stepping gait (a good prior for a policy), and the clip keeps every value physical.
The robot and the simulator map actions with this same table.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc.locomotion.records import Command

#: Action layout: index -> (name, nominal, scale, low, high), in the units of the name.
ACTION_TABLE: tuple[tuple[str, float, float, float, float], ...] = (
    ("a_com_x_mps2", 0.0, 3.0, -3.0, 3.0),
    ("a_com_y_mps2", 0.0, 3.0, -3.0, 3.0),
    ("a_com_z_mps2", 0.0, 3.0, -3.0, 3.0),
    ("roll_rad", 0.0, 0.2, -0.2, 0.2),
    ("pitch_rad", 0.0, 0.2, -0.2, 0.2),
    ("yaw_offset_rad", 0.0, 0.3, -0.3, 0.3),
    ("period_s", 0.5, 0.2, 0.3, 0.7),
    ("duty", 0.6, 0.4, 0.5, 1.0),
    ("foothold_x_m", 0.0, 0.1, -0.1, 0.1),
    ("foothold_y_m", 0.0, 0.05, -0.05, 0.05),
    ("swing_height_m", 0.04, 0.04, 0.02, 0.08),
)
ACTION_SIZE = len(ACTION_TABLE)
_NOMINAL, _SCALE, _LOW, _HIGH = (np.array([row[i] for row in ACTION_TABLE]) for i in (1, 2, 3, 4))
#: A duty within this of 1 is standing: float32 actions cannot hit 1.0 exactly.
STAND_DUTY_TOLERANCE = 1e-6


def action_to_physical(action: ArrayLike) -> NDArray[np.float64]:
    """Map a normalised action in [-1, 1] onto physical values (:data:`ACTION_TABLE`)."""
    values = _NOMINAL + _SCALE * np.asarray(action, dtype=float)
    # minimum/maximum rather than np.clip, which costs several times more on 11 numbers.
    np.minimum(values, _HIGH, out=values)
    return np.maximum(values, _LOW, out=values)


def physical_to_action(values: ArrayLike) -> NDArray[np.float32]:
    """A normalised action that maps onto ``values`` (clipped to [-1, 1])."""
    action = (np.asarray(values, dtype=float) - _NOMINAL) / _SCALE
    return np.clip(action, -1.0, 1.0).astype(np.float32)


def command_from_action(action: NDArray[np.float64],
                        velocity_command: NDArray[np.float64]) -> Command:
    """The :class:`Command` for a (finite, clipped) action and the velocity command (3,)."""
    v = action_to_physical(action)
    roll, pitch, yaw, period, duty, height = (v[3], v[4], v[5], v[6], v[7], v[10])
    return Command(v[0:3], roll, pitch, yaw, period,
                   1.0 if duty > 1.0 - STAND_DUTY_TOLERANCE else duty, v[8:10], height,
                   velocity_command)


def standing_action() -> NDArray[np.float64]:
    """The action that stands (duty 1, nominal period and swing height): an episode's
    "previous action" before its first step."""
    return physical_to_action(np.array([0, 0, 0, 0, 0, 0, 0.5, 1.0, 0, 0, 0.04])).astype(float)
