"""Which registered version a policy belongs to, and making that version without complaint.

Every shipped and retrained policy runs on the id it was trained on (its folder's
``config.yaml``), which is often not the newest one registered. The evaluation, the demo and
the benchmarks make that id on purpose; gymnasium's "out of date, consider upgrading" warning
would only tell a newcomer to leave the policy's own simulation.
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import gymnasium


@contextlib.contextmanager
def _older_version_quiet() -> Iterator[None]:
    """Within it, gymnasium's "out of date" warning is not shown: for an older id made on
    purpose (a policy's own env, the controller alone on v1), where a newer one is registered."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date", category=DeprecationWarning)
        yield


def make_quietly(env_id: str, **kwargs: Any) -> gymnasium.Env:
    """``gymnasium.make(env_id, **kwargs)`` without the "out of date" warning: the one way
    the evaluation, the demo, the scripts and the benchmarks make an id they name on purpose
    (a policy's own, or v1 for the controller alone).

    Returns
    -------
    gymnasium.Env
        The wrapped environment, as ``gymnasium.make`` returns it.
    """
    import gymnasium as gym

    with _older_version_quiet():
        return gym.make(env_id, **kwargs)


def trained_on(policy_folder: Path) -> str:
    """The Gymnasium id in the policy folder's ``config.yaml`` (``env.id``), or
    ``BonnieWalk-v1`` (the first shipped policy's) when the folder has none.

    Raises
    ------
    ValueError
        If the config has no string ``env.id``.
    """
    config = policy_folder / "config.yaml"
    if not config.is_file():
        return "BonnieWalk-v1"
    import yaml

    data = yaml.safe_load(config.read_text())
    env = data.get("env") if isinstance(data, dict) else None
    env_id = env.get("id") if isinstance(env, dict) else None
    if not isinstance(env_id, str) or not env_id:
        raise ValueError(f"{config}: env.id: expected a Gymnasium id, got {env_id!r}")
    return env_id
