"""The ground the feet actually touched: touch-down detection and the ground's height.

A blind robot knows the ground only where its soles have been. Two things follow from the foot
contact sensors (:attr:`wbc.locomotion.State.foot_contact`):

- **Touch-down detection.** A swing foot sensed on the ground in the second part of its swing
  (progress >= ``LocomotionGains.touchdown_progress``, 0.5) has landed early, on ground
  higher than planned: it is treated as a stance foot for the rest of its swing (the WBC may
  load it, the swing PD stops pushing it into the ground). A foot that has not touched down
  when its swing ends becomes a stance foot as scheduled and is pressed down by the stance
  wrench. Before the second half of a swing, a sensed contact is the foot brushing the ground
  as it lifts off, not a landing.
- **Ground height.** Each foot's height (m, world z of its sole point) is followed, through a
  first-order filter, while it is in stance and sensed on the ground. Their mean is the
  ground under the robot: the CoM height target and the observation's CoM height are relative
  to it, and a swing foot aims at the height of the foot it is walking from. A robot without
  foot sensors passes zero contact and keeps the ground at its reset height (the flat-ground
  behaviour), as does ``LocomotionGains.ground_from_feet = 0``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wbc.jit import njit
from wbc.locomotion.records import LocomotionGains, Memory, State

#: Gains with both ground features off: no touch-down detection, the ground held at its reset
#: height. The action layer of the v1 environments, which the first shipped policy was
#: trained with.
FLAT_GROUND_GAINS = LocomotionGains(touchdown_progress=2.0, ground_from_feet=0.0)


@njit
def detect_touchdown(gains: LocomotionGains, state: State, contact: NDArray[np.float64],
                     progress: NDArray[np.float64]) -> None:
    """Turn a swing leg whose foot is sensed on the ground after ``gains.touchdown_progress``
    of its swing into a stance leg (``contact`` 1.0, ``progress`` 0.0), in place."""
    for side in range(2):
        if (contact[side] == 0.0 and progress[side] >= gains.touchdown_progress
                and state.foot_contact[side] != 0.0):
            contact[side] = 1.0
            progress[side] = 0.0


@njit
def record_ground(gains: LocomotionGains, state: State, contact: NDArray[np.float64],
                  p_foot_world_m: NDArray[np.float64], dt_s: float, memory: Memory) -> None:
    """Move each stance foot's ground height (m, world z) towards its sole's height while it is
    sensed on the ground, with the first-order filter ``gains.ground_time_constant_s``
    (unless ``gains.ground_from_feet`` is 0)."""
    if gains.ground_from_feet == 0.0:
        return
    alpha = min(1.0, dt_s / max(gains.ground_time_constant_s, 1e-9))
    for side in range(2):
        if contact[side] != 0.0 and state.foot_contact[side] != 0.0:
            memory.ground_z_m[side] += alpha * (p_foot_world_m[side, 2] - memory.ground_z_m[side])


@njit
def ground_height(memory: Memory) -> float:
    """Height of the ground under the robot (m, world): :func:`mean_ground_height` of the
    memory's ``ground_z_m``."""
    return mean_ground_height(memory.ground_z_m)


@njit
def mean_ground_height(ground_z_m: NDArray[np.float64]) -> float:
    """The mean of the feet's last ground heights ``ground_z_m`` (2,) (m, world z). From
    Python, this array alone is cheaper to pass than the whole :class:`Memory`."""
    return 0.5 * (ground_z_m[0] + ground_z_m[1])
