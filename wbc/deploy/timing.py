"""Tick timing of a real-time loop: period jitter and missed deadlines.

Both sides of the deploy link record each tick with :class:`PeriodRecorder` (the simulator's
1 kHz physics steps, the controller's 500 Hz ticks), and ``benchmarks/realtime_loop.py`` prints
their summaries side by side.
"""

from __future__ import annotations

from typing import Any

import numpy as np


class PeriodRecorder:
    """Start times and deadlines of a loop's ticks (monotonic clock, s).

    Parameters
    ----------
    period_s
        The nominal tick period (s).
    """

    def __init__(self, period_s: float) -> None:
        self.period_s = float(period_s)
        self._periods: list[float] = []
        self._busy: list[float] = []
        self.ticks = 0
        self.missed = 0
        self._last_began: float | None = None

    def restart(self) -> None:
        """The loop paused on purpose (a new episode): the next period is not measured."""
        self._last_began = None

    def record(self, began: float, ended: float, due_by: float) -> None:
        """A tick that began and ended at these times (s) and had to end by ``due_by``."""
        if self._last_began is not None:
            self._periods.append(began - self._last_began)
        self._last_began = began
        self._busy.append(ended - began)
        self.ticks += 1
        self.missed += ended > due_by

    def summary(self) -> dict[str, Any]:
        """Jitter (|period - nominal|, us: p50, p99, max), busy time per tick (us: p50, p99,
        max), the ticks and the missed deadlines (count and percent)."""
        jitter = np.abs(np.array(self._periods) - self.period_s) * 1e6
        busy = np.array(self._busy) * 1e6

        def quantiles(values: np.ndarray) -> dict[str, float]:
            if values.size == 0:
                return {"p50": float("nan"), "p99": float("nan"), "max": float("nan")}
            return {"p50": float(np.percentile(values, 50)),
                    "p99": float(np.percentile(values, 99)), "max": float(values.max())}

        return {"period_us": 1e6 * self.period_s, "ticks": self.ticks,
                "jitter_us": quantiles(jitter), "busy_us": quantiles(busy),
                "missed": self.missed,
                "missed_percent": 100.0 * self.missed / self.ticks if self.ticks else 0.0}


def format_summary(name: str, summary: dict[str, Any]) -> str:
    """One line of a :meth:`PeriodRecorder.summary`."""
    j, b = summary["jitter_us"], summary["busy_us"]
    return (f"{name}: {summary['ticks']} ticks of {summary['period_us']:.0f} us; period jitter "
            f"p50 {j['p50']:.0f} us, p99 {j['p99']:.0f} us, max {j['max']:.0f} us; busy p50 "
            f"{b['p50']:.0f} us, p99 {b['p99']:.0f} us, max {b['max']:.0f} us; missed deadlines "
            f"{summary['missed']} ({summary['missed_percent']:.2f} %)")
