"""The velocity command an episode asks for: drawn, held, and approached at a rate limit."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wbc.locomotion.command_filter import approach

#: Default uniform ranges of ``vx`` (m/s), ``vy`` (m/s) and ``wz`` (rad/s).
DEFAULT_RANGES: dict[str, tuple[float, float]] = {"vx": (-0.3, 0.8), "vy": (-0.3, 0.3),
                                                  "wz": (-0.8, 0.8)}


class CommandProcess:
    """Draws a command per episode and every ``resample_s``, and ramps towards it.

    A drawn command is approached at ``rate_limit`` (per second, from zero at reset), as a
    joystick's filter would: a step from 0.8 to -0.3 m/s is not something a 14 kg biped can
    follow, and such steps caused most falls of the first policy. ``rate_limit=None`` switches
    in one step.

    Attributes
    ----------
    current
        The command in force (3,): vx, vy (m/s, heading frame), wz (rad/s). A new array
        whenever it changes (the action layer's last command keeps the old one).
    target
        The drawn (or set) command it approaches.
    """

    def __init__(self, ranges: dict[str, tuple[float, float]], resample_s: float,
                 rate_limit: NDArray[np.float64] | None, stand_only: bool) -> None:
        self.ranges, self.resample_s = ranges, resample_s
        self.rate_limit, self.stand_only = rate_limit, stand_only
        self.current = np.zeros(3)
        self.target = np.zeros(3)
        self.fixed = False
        self._next_s = resample_s

    def reset(self, rng: np.random.Generator) -> None:
        """A new episode: draw the first target; the current command starts at zero (or at the
        target, without a rate limit)."""
        self._next_s = self.resample_s
        self.target = self.sample(rng)
        self.current = self.target if self.rate_limit is None else np.zeros(3)
        self.fixed = False

    def sample(self, rng: np.random.Generator) -> NDArray[np.float64]:
        """A command drawn from the ranges (zero when standing only)."""
        if self.stand_only:
            return np.zeros(3)
        r = self.ranges
        return np.array([rng.uniform(*r["vx"]), rng.uniform(*r["vy"]), rng.uniform(*r["wz"])])

    def hold(self, command: NDArray[np.float64], ramp: bool) -> None:
        """Hold ``command`` for the rest of the episode; ``ramp`` approaches it at the rate
        limit, else it holds from the next step."""
        self.target = np.array(command, dtype=float)
        self.fixed = True
        if not ramp or self.rate_limit is None:
            self.current = self.target.copy()

    def advance(self, rng: np.random.Generator, time_s: float, dt_s: float) -> None:
        """After a policy step ending at ``time_s``: redraw when due, then move ``current``
        towards the target by at most ``rate_limit dt_s``."""
        if time_s >= self._next_s and not self.fixed:
            self.target = self.sample(rng)
            self._next_s += self.resample_s
        if self.rate_limit is None:
            self.current = self.target
        elif self.current.tolist() != self.target.tolist():  # np.array_equal costs 5 us
            self.current = approach(self.current, self.target, self.rate_limit, dt_s)
