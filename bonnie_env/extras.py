"""A readable error for a missing optional extra (``pip install -e ".[sim]"``).

``wbc`` needs only the core install; ``bonnie_env`` needs the ``sim`` extra (MuJoCo,
Gymnasium) and ``train`` the ``train`` extra (Stable-Baselines3 and friends). Without them a
bare ``ModuleNotFoundError: No module named 'mujoco'`` does not say what to install.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Iterable


class MissingExtra(ModuleNotFoundError):
    """An optional extra of ``bonnie-wbc`` is not installed; the message names the command."""


def require_extra(package: str, extra: str, modules: Iterable[str]) -> None:
    """Raise :class:`MissingExtra` naming ``pip install -e ".[extra]"`` if a module is missing.

    Looks the modules up without importing them (``importlib.util.find_spec``), so checking
    costs nothing and imports nothing heavy.

    Parameters
    ----------
    package
        The package that needs them, for the message (``"bonnie_env"``).
    extra
        The extra of ``pyproject.toml`` that installs them (``"sim"``).
    modules
        Top-level import names (``"mujoco"``, ``"yaml"``).
    """
    missing = [name for name in modules if importlib.util.find_spec(name) is None]
    if missing:
        raise MissingExtra(
            f"{package} needs {', '.join(missing)}, from the {extra!r} extra: run "
            f"pip install -e \".[{extra}]\" in the repository (or make install, which installs "
            f"every extra into .venv)", name=missing[0])
