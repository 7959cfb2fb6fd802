"""Training, evaluation, export and deployment over Stable-Baselines3 (``python -m train``).

Needs the ``train`` extra; importing ``train`` says so, naming the command, when it is missing.
"""

from bonnie_env.headless import choose_gl_backend

choose_gl_backend()  # before mujoco is imported (by bonnie_env or a SubprocVecEnv worker)

from bonnie_env.extras import require_extra  # noqa: E402  (runs bonnie_env's own checks)

# The train extra's import names (pyproject.toml); torch comes with stable_baselines3.
require_extra("train", "train", ("stable_baselines3", "yaml", "onnx", "onnxruntime", "imageio",
                                 "matplotlib", "tensorboard", "tqdm", "rich"))
