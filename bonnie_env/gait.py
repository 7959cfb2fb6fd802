"""The contact schedule: a gait clock that says which foot is in stance, and how far a swing is.

One cycle of period ``T`` holds a stance and a swing of each leg; the left leg runs half a cycle
behind the right. With duty factor ``D`` (the fraction of a cycle a foot is on the ground) each
swing lasts ``(1 - D) T``; ``D > 0.5`` gives double-support phases between the swings, and
``D = 1`` is standing (no swing at all).
"""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass
class GaitClock:
    """Phase of the gait cycle in [0, 1), advanced by the control loop.

    Attributes
    ----------
    phase
        Current phase of the right leg's cycle; the left leg's is ``phase + 0.5``.
    """

    phase: float = 0.0

    def advance(self, dt_s: float, period_s: float) -> None:
        """Move the phase on by ``dt_s`` at cycle period ``period_s`` (s)."""
        self.phase = (self.phase + dt_s / period_s) % 1.0

    def leg_phase(self, side: int) -> float:
        """Phase of leg ``side`` (0 right, 1 left) in its own cycle, [0, 1)."""
        return (self.phase + 0.5 * side) % 1.0

    def schedule(self, duty: float) -> tuple[tuple[bool, bool], tuple[float, float]]:
        """``(stance_right, stance_left)`` and each leg's swing progress in [0, 1].

        A leg swings during the first ``1 - duty`` of its cycle; its progress runs from 0 at
        lift-off to 1 at touch-down and is 0 in stance.
        """
        swing_fraction = 1.0 - duty
        stance: list[bool] = []
        progress: list[float] = []
        for side in (0, 1):
            phi = self.leg_phase(side)
            if swing_fraction > 1e-6 and phi < swing_fraction:
                stance.append(False)
                progress.append(phi / swing_fraction)
            else:
                stance.append(True)
                progress.append(0.0)
        return (stance[0], stance[1]), (progress[0], progress[1])
