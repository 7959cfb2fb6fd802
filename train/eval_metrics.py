"""The in-training evaluation, with each episode's fall and forward-speed error and the clock.

SB3's ``EvalCallback`` keeps returns and episode lengths. A learning curve of a walking
policy needs more: whether each evaluation episode fell, how far its forward speed was from
the command, and when (in training wall-clock) the evaluation ran, so that curves can be
drawn against steps and against time (``scripts/study_figure.py``). :class:`MetricsEval`
records them; ``train.train`` writes them into ``eval/evaluations.npz`` beside SB3's arrays:

=====================  =====================  ============================================
array                  shape                  meaning
=====================  =====================  ============================================
``timesteps``          (evaluations,)         training steps at the evaluation
``results``            (evaluations, eps)     episode returns
``ep_lengths``         (evaluations, eps)     episode lengths (policy steps)
``falls``              (evaluations, eps)     1.0 where the episode fell (or went unstable)
``forward_error_mps``  (evaluations, eps)     mean ``|vx_cmd - vx|`` over the episode (m/s,
                                              heading frame), as ``train.evaluate`` measures
``elapsed_s``          (evaluations,)         training wall-clock at the evaluation (s),
                                              summed over resumes
=====================  =====================  ============================================

A history written before these arrays existed is continued with NaN rows.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import EvalCallback

#: The arrays this module adds to ``eval/evaluations.npz``.
METRIC_ARRAYS = ("falls", "forward_error_mps", "elapsed_s")


class MetricsEval(EvalCallback):
    """``EvalCallback`` that also records each episode's fall and forward-speed error, and
    the training wall-clock of each evaluation (see the module docstring).

    Parameters
    ----------
    clock
        Seconds, monotonic (``time.monotonic``; tests pass their own).
    args, kwargs
        Those of ``EvalCallback``.
    """

    def __init__(self, *args: Any, clock: Callable[[], float] = time.monotonic,
                 **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.clock = clock
        self.evaluations_falls: list[list[float]] = []
        self.evaluations_forward_error: list[list[float]] = []
        self.evaluations_elapsed_s: list[float] = []
        #: Wall-clock of earlier processes of the run (s), restored on resume.
        self.elapsed_before_s = 0.0
        self._start_s = 0.0
        self._falls: list[float] = []
        self._errors: list[float] = []
        self._running: dict[int, list[float]] = {}

    def _init_callback(self) -> None:
        super()._init_callback()
        self._start_s = self.clock()

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            self._falls, self._errors, self._running = [], [], {}
        keep_going = super()._on_step()
        self.record_metrics()  # when no callback_after_eval ran it (see _on_event)
        return keep_going

    def _on_event(self) -> bool:
        # SB3 runs callback_after_eval (which saves the history) here, after its own arrays
        # have the new evaluation: the metrics must be in by then.
        self.record_metrics()
        return super()._on_event()

    def record_metrics(self) -> None:
        """Append the evaluation just run, once (the episodes SB3 counted: its callback sees
        exactly those, ``evaluate_policy``); a second call for the same evaluation does
        nothing. The history's writers call it first (``train.train``)."""
        if len(self.evaluations_elapsed_s) < len(self.evaluations_timesteps):
            self.evaluations_falls.append(self._falls)
            self.evaluations_forward_error.append(self._errors)
            self.evaluations_elapsed_s.append(self.elapsed_before_s + self.clock()
                                              - self._start_s)

    def _log_success_callback(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
        super()._log_success_callback(locals_, globals_)
        info, env_index = locals_["info"], int(locals_["i"])
        if "velocity_heading" in info and not info.get("unstable", False):
            self._running.setdefault(env_index, []).append(
                abs(float(info["command"][0]) - float(info["velocity_heading"][0])))
        if locals_["done"]:
            self._falls.append(float(bool(info.get("fall") or info.get("unstable"))))
            errors = self._running.pop(env_index, [])
            self._errors.append(float(np.mean(errors)) if errors else math.nan)

    def arrays(self) -> dict[str, np.ndarray]:
        """The history as the arrays of ``eval/evaluations.npz`` (the module docstring)."""
        return {"timesteps": np.array(self.evaluations_timesteps, dtype=np.int64),
                "results": np.array(self.evaluations_results, dtype=float),
                "ep_lengths": np.array(self.evaluations_length, dtype=np.int64),
                "falls": np.array(self.evaluations_falls, dtype=float),
                "forward_error_mps": np.array(self.evaluations_forward_error, dtype=float),
                "elapsed_s": np.array(self.evaluations_elapsed_s, dtype=float)}

    def restore(self, history: dict[str, np.ndarray], best_after: int | None = None) -> None:
        """Continue from a saved history (``arrays()``'s, perhaps without the metric arrays:
        those rows become NaN). ``best_after`` (steps): only the evaluations after it set the
        score a new best must beat (a branched run's: the rows before its branch point are
        the source's, on the source's task)."""
        results = history["results"]
        self.evaluations_timesteps = [int(t) for t in history["timesteps"]]
        self.evaluations_results = [list(r) for r in results]
        self.evaluations_length = [list(r) for r in history["ep_lengths"]]
        shape = np.shape(results)
        if all(name in history for name in METRIC_ARRAYS) and len(history["elapsed_s"]) == len(
                results):
            self.evaluations_falls = [list(r) for r in history["falls"]]
            self.evaluations_forward_error = [list(r) for r in history["forward_error_mps"]]
            self.evaluations_elapsed_s = [float(t) for t in history["elapsed_s"]]
        elif len(results):
            self.evaluations_falls = [[math.nan] * shape[1] for _ in range(shape[0])]
            self.evaluations_forward_error = [[math.nan] * shape[1] for _ in range(shape[0])]
            self.evaluations_elapsed_s = [math.nan] * shape[0]
        finite = [t for t in self.evaluations_elapsed_s if math.isfinite(t)]
        self.elapsed_before_s = max(finite) if finite else 0.0
        own = np.ones(len(results), bool) if best_after is None else (
            np.asarray(history["timesteps"]) > best_after)
        if len(results) and own.any():
            self.best_mean_reward = float(np.max(np.mean(np.asarray(results)[own], axis=1)))
