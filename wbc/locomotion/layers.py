"""The action layer of each environment version: its action space, its gains and its WBC's yaw
damping, by name, so that the robot runs the layer its policy was trained with.

A policy is trained against one action layer; on any other it meets a controller it never saw
(the shipped v2 policy with only the yaw damping raised from 30 to 150 fell in 8 of 20 command
episodes instead of 3; README, "The walking envelope"). A layer's yaw damping (``K_wd,z``)
may differ from :func:`wbc.locomotion.default_wbc_config`'s (v4's does). The environment
(``action_layer=``) and the robot-side runner (:class:`wbc.deploy.PolicyRunner`) both build
theirs from this table.

- ``v1``: :data:`wbc.locomotion.action.ACTION_TABLE`, the ground features off
  (:data:`wbc.locomotion.ground.FLAT_GROUND_GAINS`), yaw damping ``K_wd,z = 30``;
- ``v2``: the same with the ground features on (touch-down detection, the ground's height from
  the feet);
- ``v3``: the wider action space :data:`wbc.locomotion.action.ACTION_TABLE_V3` (the ranges the
  v2 policy held at a bound in a fifth to two thirds of its steps), v2's yaw damping, and v2's
  gains but one: a swing foot holds the commanded heading in the world instead of turning with
  the trunk (``swing_yaw_world = 1``, :func:`wbc.locomotion.swing.swing_hip_yaw_target`),
  which removes the hip-yaw snap at every lift-off; the scripted walker on the walking
  envelope, 20 episodes a group, fell in 107 of 140 episodes against 115 (session 14). Two
  more changes were measured and left out, because each alone made the
  controller's own stepping gait (the zero action) fall: the CoM height target at 0.47 m (where
  the v2 policy walked, against 0.50) and yaw damping ``K_wd,z`` 80 (from 30; with the v2
  policy, not retrained, it took the yaw-rate error from 0.33-0.58 to 0.19-0.31 rad/s,
  ``benchmarks/yaw_damping.py``): scripted stepping in place for 10 s fell in 5 and 9 of 10
  seeded episodes, against 0 of 10 at v2's values (0.48 m and 50: 0 of 10 each, together 7
  of 10; session 13). The policy reaches a lower CoM through the wider vertical feed-forward.
- ``v4``: v3 with the WBC's yaw damping ``K_wd,z`` at 80 (from 30). The v3 policy, not
  retrained, tracked the yaw rate within 0.14-0.24 rad/s at 80 (instantaneous, over the
  envelope's groups, the commands group the highest; 0.16-0.28 at 60, 0.23-0.41 at 30) and
  fell a little more from 8 N s pushes (5 of 20, against 2 at 30 and 60;
  ``benchmarks/yaw_damping.py``, session 17): the issue's 0.2 rad/s on the command box needs
  the higher end of the 60-80 that measurement suggested. The scripted stepping gait (the zero
  action) is marginal there: in place for 10 s on estimated state with the default sensor
  noise it fell in 6 of 10 seeds at 80, 6 at 60 and 3 at 70, none at 30 (0 with
  exact sensors at 80, where any one noise source alone removed still left 4-8 of 10
  falling; session 18), so a v4 policy starts from a prior that must learn to keep its feet.
- ``v5``: v4 with the swing path's clearance at 0.15 (``LocomotionGains.swing_clearance``,
  :func:`wbc.locomotion.swing.swing_path`): the foot lifts straight up over the first 15 % of
  its swing, crosses at full height and comes straight down over the last 15 %, where v1-v4's
  ``h sin(pi x)`` is below half its height over the first and last sixth of the swing. Blind
  stepping up meets a riser anywhere between the foot's two ends; the v3 policy, not
  retrained, fell on the envelope's 5 cm steps in 6 of 100 at 0.15 against 13 at 0 (its
  yaw-rate error 0.30 against 0.26 rad/s; ``benchmarks/swing_clearance.py``, session 23); the
  v6 policy, not retrained, in 6 against 6, with more push falls and yaw-rate error. A
  policy retrained on it (``BonnieWalk-v7``) fell on steps as often as v6's and recovered from
  pushes less (README, "The v7 retrain"): kept for that policy, not the default of a newer id.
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
    "v3": ActionLayer("v3", V3_ACTIONS, LocomotionGains(swing_yaw_world=1.0)),
    "v4": ActionLayer("v4", V3_ACTIONS, LocomotionGains(swing_yaw_world=1.0), yaw_damping=80.0),
    "v5": ActionLayer("v5", V3_ACTIONS, LocomotionGains(swing_yaw_world=1.0, swing_clearance=0.15),
                      yaw_damping=80.0),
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
