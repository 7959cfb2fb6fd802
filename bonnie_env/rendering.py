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

    def terrain_changed(self, hfield_id: int | None) -> None:
        """The model's height field ``hfield_id`` was rewritten: upload it to the offscreen
        context or the viewer (MuJoCo's collision reads ``hfield_data`` directly; a renderer
        keeps its own copy). None: there is no height field."""
        if hfield_id is None:
            return
        if self._renderer is not None:
            # The renderer's own context (mujoco.Renderer keeps it private; it has no upload).
            self._renderer._gl_context.make_current()
            mujoco.mjr_uploadHField(self.model, self._renderer._mjr_context, hfield_id)
        if self._viewer is not None:
            self._viewer.update_hfield(hfield_id)

    def close(self) -> None:
        """Free the offscreen context and close the viewer."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
