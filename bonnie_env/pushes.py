"""Random pushes on the trunk: when they come, how hard, and from where."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from bonnie_env.loop import PushState


class PushProcess:
    """One push every ``uniform(*interval_s)`` seconds, of impulse ``uniform(0, impulse_ns)``
    (N s) in a random horizontal direction, spread evenly over ``steps`` physics steps.

    :attr:`state` (a :class:`bonnie_env.loop.PushState`) is what the physics loop reads
    (:func:`bonnie_env.loop.apply_push`); the impulse is exactly force times duration because
    it is counted in physics steps.
    """

    def __init__(self, interval_s: tuple[float, float] | None, impulse_ns: float, steps: int,
                 timestep_s: float) -> None:
        self.interval_s, self.impulse_ns = interval_s, impulse_ns
        self.steps, self.timestep_s = steps, timestep_s
        self.state = PushState(np.zeros(1), np.zeros(1), np.zeros(3))
        #: The same record as a plain tuple, for compiled calls (wbc.locomotion.tick.records).
        self.state_tuple = tuple(self.state)
        self.next_s = math.inf
        #: Factor (0..1) on the random pushes' largest impulse (a curriculum's difficulty).
        self.scale = 1.0

    def reset(self, rng: np.random.Generator) -> None:
        """No push under way; draw the time of the first one."""
        self.state.steps_left[0] = self.state.active[0] = 0.0
        self.state.force_n[:] = 0.0
        self.next_s = self._next_time(rng, 0.0)

    def _next_time(self, rng: np.random.Generator, now_s: float) -> float:
        if self.interval_s is None or self.impulse_ns <= 0.0:
            return math.inf
        return now_s + rng.uniform(*self.interval_s)

    def start_due(self, rng: np.random.Generator, now_s: float) -> None:
        """Draw the push that is due at ``now_s`` (direction, size) and the time of the next."""
        angle = rng.uniform(0.0, 2.0 * math.pi)
        impulse = rng.uniform(0.0, self.impulse_ns * self.scale)
        self.state.force_n[:] = impulse / (self.steps * self.timestep_s) * np.array(
            [math.cos(angle), math.sin(angle), 0.0])
        self.state.steps_left[0] = self.steps
        self.next_s = self._next_time(rng, now_s)

    def apply(self, impulse_world_ns: NDArray[np.float64]) -> None:
        """Start a push of ``impulse_world_ns`` (N s, world) now."""
        self.state.force_n[:] = np.asarray(impulse_world_ns, dtype=float) / (
            self.steps * self.timestep_s)
        self.state.steps_left[0] = self.steps
