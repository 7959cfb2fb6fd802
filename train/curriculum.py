"""A difficulty curriculum: pushes and terrain grow with the training steps.

The walking task of ``BonnieWalk-v2`` meets pushes of up to 10 N s and steps, slopes and bumps
from the first episode. A policy that starts from the scripted gait falls on most of them and
learns little from the falls; :class:`Curriculum` scales both by a difficulty (the env's
:meth:`bonnie_env.BonnieEnv.set_difficulty`) that rises linearly from ``start`` to 1 over
``full_at_steps`` environment steps. The level follows from the step count alone, so a resumed
run continues where it stopped. Evaluations always run at full difficulty.
"""

from __future__ import annotations

from typing import Any

from stable_baselines3.common.callbacks import BaseCallback


def difficulty(steps: int, start: float, full_at_steps: int) -> float:
    """The level after ``steps`` environment steps: ``start`` at 0, 1 from ``full_at_steps``."""
    if full_at_steps <= 0:
        return 1.0
    return min(1.0, start + (1.0 - start) * steps / full_at_steps)


def check_curriculum(settings: dict[str, Any]) -> dict[str, Any]:
    """``{"start": s, "full_at_steps": n}`` with ``0 <= s <= 1`` and ``n >= 1`` (or ``{}``,
    no curriculum); ``ValueError`` names a bad field."""
    if not settings:
        return {}
    unknown = set(settings) - {"start", "full_at_steps"}
    if unknown:
        raise ValueError(f"curriculum: unknown fields {sorted(unknown)}")
    start, full = settings.get("start", 0.0), settings.get("full_at_steps")
    if isinstance(start, bool) or not isinstance(start, (int, float)) or not 0.0 <= start <= 1.0:
        raise ValueError(f"curriculum.start: expected a number in [0, 1], got {start!r}")
    if isinstance(full, bool) or not isinstance(full, int) or full < 1:
        raise ValueError(f"curriculum.full_at_steps: expected a positive integer, got {full!r}")
    return {"start": float(start), "full_at_steps": full}


class Curriculum(BaseCallback):
    """Before each rollout, set the training environments' difficulty from the step count."""

    def __init__(self, start: float, full_at_steps: int) -> None:
        super().__init__()
        self.start, self.full_at_steps = start, full_at_steps
        self.level = -1.0

    def _on_rollout_start(self) -> None:
        level = difficulty(self.num_timesteps, self.start, self.full_at_steps)
        if level != self.level:
            self.training_env.env_method("set_difficulty", level)
            self.level = level
            self.logger.record("curriculum/difficulty", level)

    def _on_step(self) -> bool:
        return True
