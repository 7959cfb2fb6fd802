"""A trained policy exported to ONNX, run with onnxruntime: what the robot's policy loop calls.

The observation normalisation is folded into the graph (``python -m train export``), so the raw
observation of :mod:`wbc.locomotion.observation` goes in and the action in [-1, 1] comes out. It
needs ``onnxruntime`` (the ``deploy`` extra), never torch or Stable-Baselines3.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: The ONNX metadata key (``metadata_props``) that names the policy's action layer.
ACTION_LAYER_KEY = "bonnie.action_layer"


class OnnxPolicy:
    """``predict(observation) -> (action, None)``, like an SB3 model, from a ``policy.onnx``.

    Parameters
    ----------
    path
        The exported ONNX file.

    Raises
    ------
    ImportError
        If onnxruntime is not installed (it names the extra to install).
    FileNotFoundError
        If ``path`` does not exist.
    """

    def __init__(self, path: str | Path) -> None:
        try:
            import onnxruntime
        except ImportError as error:
            raise ImportError("OnnxPolicy needs onnxruntime, from the 'deploy' extra: run pip "
                              "install -e \".[deploy]\" (the 'train' extra includes it)") \
                from error
        if not Path(path).is_file():
            raise FileNotFoundError(f"no ONNX policy at {path}")
        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = 1  # a 128x128 MLP gains nothing from threads
        self.session = onnxruntime.InferenceSession(str(path), options,
                                                    providers=["CPUExecutionProvider"])
        self.input_name = self.session.get_inputs()[0].name
        self.observation_size = int(self.session.get_inputs()[0].shape[-1])
        #: The action layer the policy was trained with (:mod:`wbc.locomotion.layers`), as the
        #: export wrote it into the file's metadata; None for a file without it.
        self.action_layer: str | None = self.session.get_modelmeta().custom_metadata_map.get(
            ACTION_LAYER_KEY)

    def predict(self, observation: ArrayLike, state: object = None,
                episode_start: object = None, deterministic: bool = True,
                ) -> tuple[NDArray[np.float32], None]:
        """The deterministic action for one observation."""
        del state, episode_start, deterministic
        batch = np.asarray(observation, dtype=np.float32).reshape(1, -1)
        if batch.shape[1] != self.observation_size:
            raise ValueError(f"observation: expected {self.observation_size} entries, got "
                             f"{batch.shape[1]}")
        return self.session.run(None, {self.input_name: batch})[0][0], None
