"""The policy's action: eleven numbers in [-1, 1], mapped onto a :class:`Command`.

Each entry's physical value is ``clip(nominal + scale * a, low, high)``: a zero action is the
scripted stepping gait (a good prior for a policy), and the clip keeps every value physical.
The robot and the simulator map actions with this same table: :data:`ACTION_TABLE` for the v1
and v2 environments, :data:`ACTION_TABLE_V3` for v3 and v4 (:class:`ActionSpace`, chosen with
the rest of an environment version's action layer in :mod:`wbc.locomotion.layers`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc.locomotion.records import Command

#: Action layout: index -> (name, nominal, scale, low, high), in the units of the name. The
#: action space of the v1 and v2 environments.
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


def _with_rows(table: tuple[tuple[str, float, float, float, float], ...],
               **rows: tuple[float, float, float, float],
               ) -> tuple[tuple[str, float, float, float, float], ...]:
    """``table`` with the named rows' (nominal, scale, low, high) replaced."""
    return tuple((row[0], *rows[row[0]]) if row[0] in rows else row for row in table)


#: The v3 action space: the ranges the shipped v2 policy pressed against, widened
#: (``scripts/action_bounds.py``, 20 episodes of each envelope group, session 13: share of its
#: steps at a bound): the vertical CoM feed-forward's -3 m/s^2 (69 %: the policy held its CoM at
#: 0.467 m against the 0.50 m target) to -5 m/s^2; roll +-0.2 (16 % and 16 %) and pitch +0.2
#: (33 %) to +-0.3 rad; the period's 0.3 s (34 %) to 0.25 s; the footholds' lateral -0.05 m
#: (63 %, inwards) to -0.06 m and +0.05 m to +0.10 m (inwards, the hips are 0.09 m off the
#: midline and the soles 0.015 m capsules, which the model does not let collide: -0.06 m leaves
#: 3 cm between the feet, where -0.10 m would cross them, a gait the simulator allows and a
#: robot cannot walk); the swing height's 0.02 m (22 %) and 0.08 m (5 %) to 0.01..0.10 m. Kept:
#: the duty's 0.5 (64 %: below it both feet would leave the ground, a run, not a walk). Every
#: nominal value is v2's, so a zero action asks for the same stepping gait.
ACTION_TABLE_V3 = _with_rows(
    ACTION_TABLE,
    a_com_z_mps2=(0.0, 5.0, -5.0, 3.0),
    roll_rad=(0.0, 0.3, -0.3, 0.3),
    pitch_rad=(0.0, 0.3, -0.3, 0.3),
    period_s=(0.5, 0.25, 0.25, 0.7),
    foothold_y_m=(0.0, 0.1, -0.06, 0.1),
    swing_height_m=(0.04, 0.06, 0.01, 0.10),
)
ACTION_SIZE = len(ACTION_TABLE)
#: A duty within this of 1 is standing: float32 actions cannot hit 1.0 exactly.
STAND_DUTY_TOLERANCE = 1e-6
_NAMES = tuple(row[0] for row in ACTION_TABLE)


class ActionSpace:
    """An action layout (rows of :data:`ACTION_TABLE`'s form) and its maps.

    Parameters
    ----------
    table
        Index -> (name, nominal, scale, low, high): the names and order of
        :data:`ACTION_TABLE`, any nominal, a positive scale and ``low <= nominal <= high``.

    Raises
    ------
    ValueError
        If the table's names, order or numbers are not as above.
    """

    def __init__(self, table: tuple[tuple[str, float, float, float, float], ...]) -> None:
        if tuple(row[0] for row in table) != _NAMES:
            raise ValueError(f"action table: expected the entries {_NAMES}, got "
                             f"{tuple(row[0] for row in table)}")
        for name, nominal, scale, low, high in table:
            if not (scale > 0.0 and low <= nominal <= high):
                raise ValueError(f"action table: {name}: expected scale > 0 and low <= "
                                 f"nominal <= high, got {(nominal, scale, low, high)}")
        self.table = table
        self._nominal, self._scale, self._low, self._high = (
            np.array([row[i] for row in table], dtype=float) for i in (1, 2, 3, 4))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, ActionSpace) and other.table == self.table

    def __hash__(self) -> int:
        return hash(self.table)

    def to_physical(self, action: ArrayLike) -> NDArray[np.float64]:
        """Map a normalised action in [-1, 1] onto physical values."""
        values = self._nominal + self._scale * np.asarray(action, dtype=float)
        # minimum/maximum rather than np.clip, which costs several times more on 11 numbers.
        np.minimum(values, self._high, out=values)
        return np.maximum(values, self._low, out=values)

    def to_action(self, values: ArrayLike) -> NDArray[np.float32]:
        """A normalised action that maps onto ``values`` (clipped to [-1, 1])."""
        action = (np.asarray(values, dtype=float) - self._nominal) / self._scale
        return np.clip(action, -1.0, 1.0).astype(np.float32)

    def command(self, action: NDArray[np.float64],
                velocity_command: NDArray[np.float64]) -> Command:
        """The :class:`Command` for a (finite, clipped) action and the velocity command (3,)."""
        v = self.to_physical(action)
        roll, pitch, yaw, period, duty, height = (v[3], v[4], v[5], v[6], v[7], v[10])
        return Command(v[0:3], roll, pitch, yaw, period,
                       1.0 if duty > 1.0 - STAND_DUTY_TOLERANCE else duty, v[8:10], height,
                       velocity_command)

    def standing(self) -> NDArray[np.float64]:
        """The action that stands (duty 1, nominal period and swing height): an episode's
        "previous action" before its first step."""
        return self.to_action(np.array([0, 0, 0, 0, 0, 0, 0.5, 1.0, 0, 0, 0.04])).astype(float)


#: The v1 and v2 action space (:data:`ACTION_TABLE`), which the functions below map.
DEFAULT_ACTIONS = ActionSpace(ACTION_TABLE)
#: The v3 action space (:data:`ACTION_TABLE_V3`).
V3_ACTIONS = ActionSpace(ACTION_TABLE_V3)


def action_to_physical(action: ArrayLike) -> NDArray[np.float64]:
    """Map a normalised action in [-1, 1] onto physical values (:data:`ACTION_TABLE`)."""
    return DEFAULT_ACTIONS.to_physical(action)


def physical_to_action(values: ArrayLike) -> NDArray[np.float32]:
    """A normalised action that maps onto ``values`` (clipped to [-1, 1]; :data:`ACTION_TABLE`)."""
    return DEFAULT_ACTIONS.to_action(values)


def command_from_action(action: NDArray[np.float64],
                        velocity_command: NDArray[np.float64]) -> Command:
    """The :class:`Command` for a (finite, clipped) action and the velocity command (3,),
    through :data:`ACTION_TABLE`."""
    return DEFAULT_ACTIONS.command(action, velocity_command)


def standing_action() -> NDArray[np.float64]:
    """The action that stands in :data:`ACTION_TABLE` (duty 1, nominal period and swing height)."""
    return DEFAULT_ACTIONS.standing()
