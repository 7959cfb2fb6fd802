"""Loading a trained policy with its normalisation, and checking it fits an environment."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from numpy.typing import NDArray
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm

from train import manifest, normalization, run_folder, safe_load
from train.config import TrainConfig, load_config


class SpaceMismatchError(ValueError):
    """A model's observation or action space differs from the environment's."""


def check_spaces(model: BaseAlgorithm, env: gym.Env | Any) -> None:
    """Raise :class:`SpaceMismatchError` unless ``model`` was trained on ``env``'s spaces.

    The spaces must be of the same type and equal: shape, dtype and bounds of a ``Box``,
    ``n`` of a ``Discrete``, ``nvec`` of a ``MultiDiscrete`` (comparing shapes only let a
    ``MultiDiscrete`` env pass for a ``Box`` model).
    """
    for kind in ("observation_space", "action_space"):
        expected, actual = getattr(model, kind), getattr(env, kind)
        if type(expected) is not type(actual) or expected != actual:
            raise SpaceMismatchError(
                f"{kind} mismatch: the model was trained with {expected} but the environment "
                f"has {actual}. Was it trained on another environment or version?"
            )


class TrainedPolicy:
    """A trained SB3 model plus the observation statistics it was trained with.

    ``predict(observation)`` takes a raw observation from ``gymnasium.make`` and returns the
    deterministic action, exactly as ``model.predict`` on the normalised observation.
    """

    def __init__(self, model: BaseAlgorithm, obs_mean: NDArray[np.float64],
                 obs_var: NDArray[np.float64], clip_obs: float, epsilon: float,
                 config: TrainConfig | None = None) -> None:
        self.model = model
        self.obs_mean, self.obs_var = obs_mean, obs_var
        self.clip_obs, self.epsilon = clip_obs, epsilon
        self.config = config

    def normalize(self, observation: NDArray[np.float32]) -> NDArray[np.float32]:
        """``clip((obs - mean) / sqrt(var + eps), -clip, clip)``, as ``VecNormalize`` does."""
        normalized = (observation - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon)
        return np.clip(normalized, -self.clip_obs, self.clip_obs).astype(np.float32)

    def predict(self, observation: NDArray[np.float32], state: object = None,
                episode_start: object = None, deterministic: bool = True,
                ) -> tuple[NDArray[np.float32], None]:
        action, _ = self.model.predict(self.normalize(observation), deterministic=deterministic)
        return action, None


def load_policy(path: str | Path, env: gym.Env | None = None,
                trust_pickle: bool = False) -> TrainedPolicy:
    """Load a run folder, a shipped policy folder or a model ``.zip`` with its statistics.

    Nothing is unpickled (``train.safe_load``, ``train.normalization``), and the files must
    match the folder's ``manifest.json``. ``trust_pickle`` loads folders written before that
    (``vecnormalize.pkl``, SB3's own unpickling, no manifest): only for files you trust, since
    unpickling a crafted file runs its code.

    Raises
    ------
    SpaceMismatchError
        If ``env`` is given and its spaces differ from the model's.
    train.manifest.ManifestError
        If the manifest is missing or a file's digest differs from it.
    train.safe_load.UnsafeModelError
        If the model file holds a pickled object that cannot be rebuilt without unpickling.
    """
    model_path, stats_path = run_folder.policy_files(Path(path), trust_pickle=trust_pickle)
    folder = run_folder.manifest_folder(model_path)
    config_path = folder / run_folder.CONFIG
    if not trust_pickle and config_path.exists():
        manifest.check(folder, config_path)
    config = load_config(config_path) if config_path.exists() else None
    algo = {"ppo": PPO, "sac": SAC}[config.algo if config else "ppo"]
    # One observation at a time through a 128x128 MLP: torch's thread pool only costs here,
    # and next to simulator processes its spinning threads slowed inference 50-fold (measured:
    # 28 ms per predict with 2 threads on a loaded 2-core machine).
    torch.set_num_threads(1)
    if trust_pickle and safe_load.serialized_keys(safe_load.read_data(model_path)):
        model = algo.load(str(model_path), device="cpu")
        stats = (normalization.from_legacy_pickle(stats_path) if stats_path.suffix == ".pkl"
                 else normalization.load(stats_path))
    else:
        model = safe_load.load_model(model_path, algo, config.algo_kwargs if config else {},
                                     device="cpu")
        stats = (normalization.from_legacy_pickle(stats_path) if stats_path.suffix == ".pkl"
                 else normalization.load(stats_path))
    if env is not None:
        check_spaces(model, env)
    return TrainedPolicy(model, stats["obs_mean"].copy(), stats["obs_var"].copy(),
                         float(stats["clip_obs"]), float(stats["epsilon"]), config)
