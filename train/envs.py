"""Vectorised, normalised environments for training and evaluation."""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

from train.batched_vec_env import BatchedSubprocVecEnv
from train.config import EnvConfig


def make_env_fn(env: EnvConfig, seed: int, rank: int) -> Callable[[], gym.Env]:
    """A function that builds environment ``rank``, seeded ``seed + rank``, in a Monitor."""
    def build() -> gym.Env:
        import multiprocessing
        import signal

        import bonnie_env  # noqa: F401  (registers the environments in a subprocess too)
        from bonnie_env.versions import make_quietly

        if multiprocessing.parent_process() is not None:
            # A worker of SubprocVecEnv: Ctrl-C is for the trainer, which saves and then closes
            # the workers; a worker dying of it first would break that save.
            signal.signal(signal.SIGINT, signal.SIG_IGN)

        # The config names its id on purpose (a retrain on an older version, too).
        instance = Monitor(make_quietly(env.id, **env.kwargs))
        instance.action_space.seed(seed + rank)
        return instance

    return build


def make_vec_env(env: EnvConfig, seed: int, n_envs: int | None = None) -> VecEnv:
    """``n_envs`` (default ``env.n_envs``) environments, in subprocesses or in-process."""
    n = env.n_envs if n_envs is None else n_envs
    functions = [make_env_fn(env, seed, rank) for rank in range(n)]
    if env.vec_env == "batched" and n > 1:
        workers = None if env.n_workers is None else min(env.n_workers, n)
        venv: VecEnv = BatchedSubprocVecEnv(functions, n_workers=workers)
    elif env.vec_env == "subproc" and n > 1:
        venv: VecEnv = SubprocVecEnv(functions, start_method="forkserver")
    else:
        venv = DummyVecEnv(functions)
    venv.seed(seed)  # environment i is reset with seed + i on the first reset
    return venv
