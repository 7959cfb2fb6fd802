"""The gait clock and the contact schedule it implies.

One cycle of period ``T`` holds a stance and a swing of each leg; the left leg runs half a cycle
behind the right. With duty factor ``D`` (the fraction of a cycle a foot is on the ground) each
swing lasts ``(1 - D) T``; ``D > 0.5`` gives double-support phases between the swings, and
``D = 1`` is standing (no swing at all).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wbc.jit import njit
from wbc.locomotion.records import Memory

#: Below this swing fraction ``1 - duty`` a leg never swings (float32 actions cannot hit 1.0).
MIN_SWING_FRACTION = 1e-6


@njit
def advance_clock(memory: Memory, period_s: float, yaw_rate_radps: float, dt_s: float) -> None:
    """Move the heading on by ``yaw_rate dt`` (rad) and the phase by ``dt / period``."""
    memory.heading_rad[0] += yaw_rate_radps * dt_s
    memory.phase[0] = (memory.phase[0] + dt_s / period_s) % 1.0


@njit
def contact_schedule(phase: float, duty: float, contact: NDArray[np.float64],
                     progress: NDArray[np.float64]) -> None:
    """Which legs are in stance (``contact``, 1.0 or 0.0) and each swing's progress in [0, 1].

    A leg swings during the first ``1 - duty`` of its own cycle (the left leg's phase is
    ``phase + 0.5``); its progress runs from 0 at lift-off to 1 at touch-down and is 0 in stance.
    """
    swing_fraction = 1.0 - duty
    for side in range(2):
        phi = (phase + 0.5 * side) % 1.0
        if swing_fraction > MIN_SWING_FRACTION and phi < swing_fraction:
            contact[side] = 0.0
            progress[side] = phi / swing_fraction
        else:
            contact[side] = 1.0
            progress[side] = 0.0
