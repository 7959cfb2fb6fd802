"""The action layer of each environment version: its action space, its gains and its WBC's yaw
damping, by name, so that the robot runs the layer its policy was trained with.

A policy is trained against one action layer; on any other it meets a controller it never saw
(the shipped v2 policy with only the yaw damping raised from 30 to 150 fell in 8 of 20 command
episodes instead of 3; README, "The walking envelope"). The environment (``action_layer=``) and
the robot-side runner (:class:`wbc.deploy.PolicyRunner`) both build theirs from this table.

- ``v1``: :data:`wbc.locomotion.action.ACTION_TABLE`, the ground features off
  (:data:`wbc.locomotion.ground.FLAT_GROUND_GAINS`), yaw damping ``K_wd,z = 30``;
- ``v2``: the same with the ground features on (touch-down detection, the ground's height from
  the feet);
- ``v3``: the wider action space :data:`wbc.locomotion.action.ACTION_TABLE_V3`, the CoM height
  target 0.47 m (the v2 policy held its CoM at 0.467 m on average, 3.3 cm under v2's 0.50 m
  target, with a vertical feed-forward at its -3 m/s^2 bound in 69 % of its steps), and yaw
  damping ``K_wd,z = 80``. With the v2 policy, not retrained, the instantaneous yaw-rate error
  across the envelope's groups was 0.33-0.58 rad/s at 30, 0.19-0.31 at 80 and 0.11-0.19 at 150
  (``benchmarks/yaw_damping.py``); but 150 made the scripted walker's yaw diverge on the
  protocol's commands group (1.5 rad/s of error, 20 of 20 episodes fallen, against 0.48 and 17
  at 30), where 80 kept it at 0.28 rad/s (19 fallen; on rough ground 15 fallen at 80 and 17
  at 150, against 13 at 30; 20 seeded episodes each, session 13).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from wbc.config import WBCConfig
from wbc.locomotion.action import DEFAULT_ACTIONS, V3_ACTIONS, ActionSpace
from wbc.locomotion.ground import FLAT_GROUND_GAINS
from wbc.locomotion.records import LocomotionGains
from wbc.locomotion.robot import RobotDescription
from wbc.locomotion.wbc_config import default_wbc_config


@dataclasses.dataclass(frozen=True)
class ActionLayer:
    """What an environment version puts between the policy and the motors.

    Attributes
    ----------
    name
        ``"v1"``, ``"v2"``, ...: the environment version that introduced it.
    actions
        The action space (normalised action -> :class:`wbc.locomotion.Command`).
    gains
        The action layer's gains.
    yaw_damping
        The WBC's yaw-rate gain ``K_wd,z`` (1/s^2 per rad/s: ``WBCConfig.k_wd[2, 2]``); None
        keeps :func:`wbc.locomotion.default_wbc_config`'s.
    """

    name: str
    actions: ActionSpace
    gains: LocomotionGains
    yaw_damping: float | None = None

    def wbc_config(self, robot: RobotDescription, solver: str = "native") -> WBCConfig:
        """:func:`wbc.locomotion.default_wbc_config` of ``robot`` with this layer's yaw
        damping."""
        config = default_wbc_config(robot, solver)
        if self.yaw_damping is None:
            return config
        k_wd = np.array(config.k_wd, dtype=float)
        k_wd[2, 2] = self.yaw_damping
        return dataclasses.replace(config, k_wd=k_wd)


#: The layer an environment or a runner gets when none is named.
DEFAULT_ACTION_LAYER = "v2"
#: Every environment version's action layer, by name.
ACTION_LAYERS: dict[str, ActionLayer] = {
    "v1": ActionLayer("v1", DEFAULT_ACTIONS, FLAT_GROUND_GAINS),
    "v2": ActionLayer("v2", DEFAULT_ACTIONS, LocomotionGains()),
    "v3": ActionLayer("v3", V3_ACTIONS, LocomotionGains(com_height_m=0.47), 80.0),
}


def action_layer(name: str | ActionLayer) -> ActionLayer:
    """The layer called ``name`` (an :class:`ActionLayer` is returned as it is).

    Raises
    ------
    ValueError
        If there is no layer of that name.
    """
    if isinstance(name, ActionLayer):
        return name
    try:
        return ACTION_LAYERS[name]
    except (KeyError, TypeError):
        raise ValueError(f"action_layer: expected one of {sorted(ACTION_LAYERS)}, got "
                         f"{name!r}") from None
