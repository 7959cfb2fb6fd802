"""Pictures of the simulation: offscreen frames (``rgb_array``) or MuJoCo's passive viewer
(``human``), created on first use."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

RENDER_MODES = ("human", "rgb_array")


class SceneRenderer:
    """Renders ``data`` of ``model`` from the ``track`` camera (``rgb_array``) or syncs a viewer
    window (``human``)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, mode: str | None,
                 width: int, height: int) -> None:
        if mode not in (None, *RENDER_MODES):
            raise ValueError(f"render_mode: {mode!r} not in {list(RENDER_MODES)}")
        self.model, self.data, self.mode = model, data, mode
        self.width, self.height = width, height
        self._renderer: mujoco.Renderer | None = None
        self._viewer: Any = None

    def render(self) -> NDArray[np.uint8] | None:
        """An (height, width, 3) frame in ``rgb_array`` mode; None otherwise."""
        if self.mode == "rgb_array":
            if self._renderer is None:
                self._renderer = mujoco.Renderer(self.model, self.height, self.width)
            self._renderer.update_scene(self.data, camera="track")
            return self._renderer.render()
        if self.mode == "human":
            if self._viewer is None:
                from mujoco import viewer

                self._viewer = viewer.launch_passive(self.model, self.data)
            self._viewer.sync()
        return None

    def close(self) -> None:
        """Free the offscreen context and close the viewer."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
