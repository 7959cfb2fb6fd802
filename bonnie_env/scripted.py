"""A scripted controller (no learning) that drives the environment's action interface.

It proves the WBC and the environment work before any training, and it is the baseline a trained
policy must beat. Three behaviours, each a fixed action (the action layer does the rest):

- ``stand``: double support (duty 1), no feed-forward;
- ``step``: stepping in place, cycle 0.5 s, duty 0.6, 4 cm swings;
- ``walk``: the same gait while the environment's velocity command (forward) is tracked by the
  WBC's velocity PD and the Raibert footholds.

The gait figures were chosen by measurement (README, "The scripted controller").
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray

from wbc.locomotion import ActionLayer, action_layer
from wbc.locomotion.layers import DEFAULT_ACTION_LAYER

Behaviour = Literal["stand", "step", "walk"]

_GAITS: dict[str, tuple[float, float, float]] = {
    # period (s), duty, swing height (m)
    "stand": (0.5, 1.0, 0.04),
    "step": (0.5, 0.6, 0.04),
    "walk": (0.5, 0.6, 0.04),
}


class ScriptedController:
    """Fixed-gait policy: ``predict(observation) -> action``, like an SB3 model.

    Parameters
    ----------
    behaviour
        ``"stand"``, ``"step"`` or ``"walk"``.
    layer
        The action layer of the environment it drives (:data:`wbc.locomotion.ACTION_LAYERS`),
        whose action space maps the gait's values.
    """

    def __init__(self, behaviour: Behaviour = "stand",
                 layer: str | ActionLayer = DEFAULT_ACTION_LAYER) -> None:
        if behaviour not in _GAITS:
            raise ValueError(f"behaviour: expected one of {sorted(_GAITS)}, got {behaviour!r}")
        self.behaviour = behaviour
        #: The action layer whose action space the gait is written in.
        self.layer = action_layer(layer)
        period, duty, height = _GAITS[behaviour]
        self.action = self.layer.actions.to_action(
            np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, period, duty, 0.0, 0.0, height]))

    def predict(self, observation: NDArray[np.float32], state: object = None,
                episode_start: object = None, deterministic: bool = True,
                ) -> tuple[NDArray[np.float32], None]:
        """The behaviour's action (the observation is not needed: the WBC closes the loop)."""
        del observation, state, episode_start, deterministic
        return self.action.copy(), None
