"""A learning rate that holds PPO's policy change per update near a target KL divergence.

Why: the ``walk_v3_ppo`` run (constant 3e-4) measured, per million steps, a mean KL divergence
(SB3's ``train/approx_kl``: over every minibatch of an update's epochs, the KL between the
policy that collected the rollout and the policy at that minibatch, in nats) of 0.026, 0.035,
0.048, ..., 0.17, 0.19, and a clip fraction from 0.26 to 0.60: the action noise the policy
learns shrinks (its std from 0.33 to 0.11), so the same step in the weights moves the policy
further each update, and its evaluations slipped over the last 1.5 M steps. The rule of
legged_gym's trainer (rsl_rl's adaptive schedule, Rudin et al. 2021) keeps the KL in a band
instead: the rate is divided by ``factor`` when the KL was above twice the target and
multiplied by it when below half, within ``[min_lr, max_lr]``. rsl_rl adapts after every
minibatch on the exact Gaussian KL; here it is once per update, on SB3's estimate, which
averages over the update and so reads lower than the KL at its end.

The rate lives in the model itself (``model.learning_rate`` and a constant ``lr_schedule``),
which SB3 saves with every checkpoint as a number: a resumed run continues at the rate it
stopped with (:func:`train.safe_load.load_model` rebuilds the schedule from that number).
"""

from __future__ import annotations

import math
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from train.safe_load import constant_schedule

_FIELDS = ("target_kl", "min_lr", "max_lr", "factor")


def check_adaptive_lr(settings: dict[str, Any]) -> dict[str, Any]:
    """The settings of a config's ``adaptive_lr``, checked, as floats.

    Parameters
    ----------
    settings
        ``{"target_kl": t, "min_lr": a, "max_lr": b, "factor": f}``: the target KL (nats),
        the bounds of the rate (Adam's step size) and the factor it moves by (optional, 1.5),
        with ``t > 0``, ``0 < a <= b`` and ``f > 1``; ``{}`` is no adaptation.

    Raises
    ------
    ValueError
        Naming the bad field.
    """
    if not settings:
        return {}
    unknown = set(settings) - set(_FIELDS)
    if unknown:
        raise ValueError(f"adaptive_lr: unknown fields {sorted(unknown)}; known: {_FIELDS}")
    settings = {"factor": 1.5, **settings}
    for name in _FIELDS:
        value = settings.get(name)
        if (isinstance(value, bool) or not isinstance(value, (int, float))
                or not math.isfinite(value) or value <= 0.0):
            raise ValueError(f"adaptive_lr.{name}: expected a positive number, got {value!r}")
    if settings["min_lr"] > settings["max_lr"]:
        raise ValueError(f"adaptive_lr: min_lr {settings['min_lr']} above max_lr "
                         f"{settings['max_lr']}")
    if settings["factor"] <= 1.0:
        raise ValueError(f"adaptive_lr.factor: must be > 1, got {settings['factor']}")
    return {name: float(settings[name]) for name in _FIELDS}


def next_learning_rate(rate: float, kl: float, target_kl: float, min_lr: float,
                       max_lr: float, factor: float) -> float:
    """The rate for the next update after one whose mean KL divergence was ``kl``.

    Parameters
    ----------
    rate
        The rate the last update ran with (Adam's step size).
    kl
        That update's mean KL divergence (nats, SB3's ``train/approx_kl``).
    target_kl, min_lr, max_lr, factor
        As :func:`check_adaptive_lr` returns them.

    Returns
    -------
    float
        ``rate`` divided by ``factor`` above ``2 target_kl``, multiplied below
        ``target_kl / 2``, kept in between; always within ``[min_lr, max_lr]``. A KL that is
        not a finite number (an update that diverged) lowers the rate.
    """
    if not math.isfinite(kl) or kl > 2.0 * target_kl:
        rate /= factor
    elif kl < 0.5 * target_kl:
        rate *= factor
    return min(max(rate, min_lr), max_lr)


class AdaptiveLearningRate(BaseCallback):
    """Before each rollout, set PPO's learning rate from the last update's KL divergence.

    Reads the mean KL that SB3's PPO records for its last update (``train/approx_kl``, still
    in the logger when the next rollout starts: SB3 writes its logs after the rollout); before
    the first update of a process there is none, and the rate stays. The new rate goes into
    ``model.learning_rate`` and ``model.lr_schedule``, which PPO applies to its optimizer at
    the start of each update.

    Parameters
    ----------
    target_kl, min_lr, max_lr, factor
        As :func:`check_adaptive_lr` returns them.
    """

    def __init__(self, target_kl: float, min_lr: float, max_lr: float,
                 factor: float = 1.5) -> None:
        super().__init__()
        self.target_kl, self.min_lr, self.max_lr, self.factor = (target_kl, min_lr, max_lr,
                                                                 factor)

    def _on_training_start(self) -> None:
        # A fresh run starts at the configured rate (clamped into the band); a resumed one at
        # the rate its checkpoint saved.
        self._set(min(max(float(self.model.learning_rate), self.min_lr), self.max_lr))

    def _on_rollout_start(self) -> None:
        # At the rollout's start, not its end: SB3 writes (and clears) its logs between the
        # rollout and the update, and an evaluation callback does too, in the middle of a
        # rollout; here the last update's figures are still all there.
        kl = self.model.logger.name_to_value.get("train/approx_kl")
        if kl is None:
            return
        self._set(next_learning_rate(float(self.model.learning_rate), float(kl),
                                     self.target_kl, self.min_lr, self.max_lr, self.factor))

    def _set(self, rate: float) -> None:
        self.model.learning_rate = rate
        # SB3's own constant schedule, as it builds for a float rate: what the model saves and
        # the safe loader rebuilds.
        self.model.lr_schedule = constant_schedule(rate)

    def _on_step(self) -> bool:
        return True
