"""Headless rendering: choose MuJoCo's EGL backend when there is no display.

MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is first imported, and on Linux defaults to
GLFW, which needs an X or Wayland display: on a server, in CI or over SSH, ``env.render()``
then fails with a GLFW/OpenGL error. EGL renders offscreen without one (Mesa's ``libEGL`` on
a CPU, the driver's on a GPU).
"""

from __future__ import annotations

import os
import sys
from collections.abc import MutableMapping


def choose_gl_backend(environ: MutableMapping[str, str] | None = None,
                      platform: str | None = None) -> str | None:
    """Set ``MUJOCO_GL=egl`` on Linux when neither a display nor ``MUJOCO_GL`` is set.

    Must run before ``mujoco`` is imported (``bonnie_env`` and ``train`` call it first thing);
    subprocesses started afterwards (SubprocVecEnv workers) inherit the choice. A value the user
    set is never changed, and on macOS and Windows the native backend needs no display.

    Parameters
    ----------
    environ
        The environment to read and update; default ``os.environ``.
    platform
        ``sys.platform`` by default.

    Returns
    -------
    str or None
        ``"egl"`` if it was chosen here, else ``None``.
    """
    environ = os.environ if environ is None else environ
    platform = sys.platform if platform is None else platform
    if not platform.startswith("linux") or environ.get("MUJOCO_GL"):
        return None
    if environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"):
        return None
    environ["MUJOCO_GL"] = "egl"
    return "egl"
