"""A progress line per interval for logs: steps, steps/s and the last evaluation.

SB3's progress bar redraws one terminal line; written to a file or a pipe (``nohup``, a job
scheduler, ``| tee``) it shows nothing until training ends. :class:`ProgressLog` prints plain
lines instead, which ``train.train.train`` uses when stdout is not a terminal.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TextIO

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback


class ProgressLog(BaseCallback):
    """Print one line every ``every_steps`` environment steps, and one when training ends.

    A line reads ``steps 150,000 / 5,000,000 (3.0 %), 452 steps/s, 0:05:31 elapsed; last
    evaluation at 100,000 steps: return 1234.5 +- 12.3, episode 1000 steps``. Steps/s is the
    mean since this process started training (a resumed run counts from the resume).

    Parameters
    ----------
    every_steps
        Interval between lines (environment steps, all environments together).
    total_timesteps
        The run's budget, for the fraction done.
    evaluation
        The run's evaluation callback, whose history gives the last evaluation; ``None`` leaves
        it out.
    stream
        Where to print; default ``sys.stdout`` at the time of each line.
    clock
        Seconds, monotonic (``time.monotonic``; tests pass their own).
    """

    def __init__(self, every_steps: int, total_timesteps: int,
                 evaluation: EvalCallback | None = None, stream: TextIO | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__()
        if every_steps < 1:
            raise ValueError(f"every_steps: must be >= 1, got {every_steps}")
        self.every_steps, self.total_timesteps = int(every_steps), int(total_timesteps)
        self.evaluation, self.stream, self.clock = evaluation, stream, clock
        self._start_s, self._start_steps, self._next, self._logged_at = 0.0, 0, 0, -1

    def _on_training_start(self) -> None:
        self._start_s, self._start_steps = self.clock(), self.num_timesteps
        self._next = (self.num_timesteps // self.every_steps + 1) * self.every_steps

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            self._print()
            self._next = (self.num_timesteps // self.every_steps + 1) * self.every_steps
        return True

    def _on_training_end(self) -> None:
        if self._logged_at != self.num_timesteps:
            self._print()

    def line(self) -> str:
        """The progress line for the current step count."""
        elapsed_s = max(self.clock() - self._start_s, 1e-9)
        rate = (self.num_timesteps - self._start_steps) / elapsed_s
        minutes, seconds = divmod(round(elapsed_s), 60)
        done = 100.0 * self.num_timesteps / max(self.total_timesteps, 1)
        text = (f"steps {self.num_timesteps:,} / {self.total_timesteps:,} ({done:.1f} %), "
                f"{rate:.0f} steps/s, {minutes // 60}:{minutes % 60:02d}:{seconds:02d} elapsed")
        history = self.evaluation
        if history is not None and len(history.evaluations_timesteps):
            returns = np.asarray(history.evaluations_results[-1], dtype=float)
            length = float(np.mean(history.evaluations_length[-1]))
            text += (f"; last evaluation at {int(history.evaluations_timesteps[-1]):,} steps: "
                     f"return {returns.mean():.1f} +- {returns.std():.1f}, "
                     f"episode {length:.0f} steps")
        elif history is not None:
            text += "; no evaluation yet"
        return text

    def _print(self) -> None:
        print(self.line(), file=self.stream or sys.stdout, flush=True)
        self._logged_at = self.num_timesteps
