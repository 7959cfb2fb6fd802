"""Training configuration: frozen dataclasses, read from the YAML files in ``train/configs``.

A run folder stores the resolved configuration it was started with (``config.yaml``), so a run
can always be reproduced and resumed from its own folder.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import yaml

from train import atomic

CONFIG_DIR = Path(__file__).resolve().parent / "configs"
ALGORITHMS = ("ppo", "sac")
VEC_ENVS = ("batched", "subproc", "dummy")


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """Which environment, with which keyword arguments, and how many copies in parallel.

    Attributes
    ----------
    id
        Gymnasium id, e.g. ``BonnieWalk-v1``.
    kwargs
        Keyword arguments for ``gymnasium.make`` (they override the registered defaults).
    n_envs
        Parallel environments for training.
    vec_env
        ``"batched"`` (``n_workers`` processes, each stepping a block of the environments per
        message: :class:`train.batched_vec_env.BatchedSubprocVecEnv`), ``"subproc"`` (SB3's
        ``SubprocVecEnv``, one process per environment) or ``"dummy"`` (in-process). Where
        the environments run changes the speed, not the transitions.
    n_workers
        Worker processes for ``"batched"``; ``None`` is one per available core (at most
        ``n_envs``).
    """

    id: str = "BonnieWalk-v1"
    kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)
    n_envs: int = 2
    vec_env: str = "subproc"
    n_workers: int | None = None

    def __post_init__(self) -> None:
        check_env_id(self.id, "env.id")
        if isinstance(self.n_envs, bool) or not isinstance(self.n_envs, int):
            raise ValueError(f"env.n_envs: expected an integer, got {self.n_envs!r}")
        if not isinstance(self.kwargs, dict):
            raise ValueError(f"env.kwargs: expected a mapping, got {type(self.kwargs).__name__}")
        if "action_layer" in self.kwargs:
            # The id carries its version's action layer: evaluation, the demo and deployment
            # read the layer from the id, so a policy trained on another would meet a layer
            # it never saw.
            raise ValueError("env.kwargs: action_layer belongs to the env's version; name the "
                             "id whose layer it is (BonnieWalk-v3 for v3)")
        if self.n_envs < 1:
            raise ValueError(f"env.n_envs: must be >= 1, got {self.n_envs}")
        if self.vec_env not in VEC_ENVS:
            raise ValueError(f"env.vec_env: one of {VEC_ENVS}, got {self.vec_env!r}")
        if self.n_workers is not None:
            if isinstance(self.n_workers, bool) or not isinstance(self.n_workers, int):
                raise ValueError(f"env.n_workers: expected an integer or null, got "
                                 f"{self.n_workers!r}")
            if not 1 <= self.n_workers <= self.n_envs:
                raise ValueError(f"env.n_workers: must be in 1..n_envs ({self.n_envs}), got "
                                 f"{self.n_workers}")


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Everything a training run depends on.

    Attributes
    ----------
    name
        Run name (the default run folder is ``runs/<name>``).
    algo
        ``"ppo"`` or ``"sac"``.
    total_timesteps
        Environment steps to train for, summed over the parallel environments.
    seed
        Seeds the algorithm and the environments (environment ``i`` gets ``seed + i``).
    env
        :class:`EnvConfig`.
    algo_kwargs
        Passed to the SB3 algorithm's constructor (learning rate, n_steps, ...).
    policy_kwargs
        Passed as ``policy_kwargs`` (network sizes, initial log std, ...).
    normalize_reward
        Whether ``VecNormalize`` also scales rewards (observations always are).
    checkpoint_every
        Environment steps between checkpoints (model and ``VecNormalize`` statistics).
    eval_every
        Environment steps between evaluations on a separate environment.
    eval_episodes
        Episodes per evaluation.
    select_last, select_episodes
        At the end of training, ``best/`` is chosen among the last ``select_last`` checkpoints,
        the final model and the in-training best over ``select_episodes`` seeded episodes
        (``train.selection``); ``select_episodes: 0`` keeps the in-training best.
    torch_threads
        Threads torch may use in the trainer (``torch.set_num_threads``); ``None`` keeps
        torch's default (one per core). Speed only.
    curriculum
        ``{"start": s, "full_at_steps": n}``: the training environments' difficulty (pushes
        and terrain) rises from ``s`` to 1 over ``n`` steps (:mod:`train.curriculum`); empty:
        full difficulty throughout.
    adaptive_lr
        ``{"target_kl": t, "min_lr": a, "max_lr": b}`` (and ``factor``, 1.5): PPO's learning
        rate follows the KL divergence of its updates (:mod:`train.adaptive_lr`), starting at
        ``algo_kwargs.learning_rate``; empty: that rate throughout.
    """

    name: str
    algo: str = "ppo"
    total_timesteps: int = 1_000_000
    seed: int = 0
    env: EnvConfig = dataclasses.field(default_factory=EnvConfig)
    algo_kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)
    policy_kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)
    normalize_reward: bool = True
    checkpoint_every: int = 50_000
    eval_every: int = 50_000
    eval_episodes: int = 5
    select_last: int = 5
    select_episodes: int = 100
    torch_threads: int | None = None
    curriculum: dict[str, Any] = dataclasses.field(default_factory=dict)
    adaptive_lr: dict[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.algo not in ALGORITHMS:
            raise ValueError(f"algo: expected one of {ALGORITHMS}, got {self.algo!r}")
        for name in ("total_timesteps", "checkpoint_every", "eval_every", "eval_episodes",
                     "seed", "select_last", "select_episodes"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"{name}: expected an integer, got {value!r}")
        if self.select_episodes < 0:
            raise ValueError(f"select_episodes: must be >= 0, got {self.select_episodes}")
        for name in ("total_timesteps", "checkpoint_every", "eval_every", "eval_episodes",
                     "select_last"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}: must be >= 1, got {getattr(self, name)}")
        if self.torch_threads is not None and (
                isinstance(self.torch_threads, bool) or not isinstance(self.torch_threads, int)
                or self.torch_threads < 1):
            raise ValueError(f"torch_threads: expected an integer >= 1 or null, got "
                             f"{self.torch_threads!r}")
        from train.curriculum import check_curriculum

        object.__setattr__(self, "curriculum", check_curriculum(dict(self.curriculum or {})))
        from train.adaptive_lr import check_adaptive_lr

        object.__setattr__(self, "adaptive_lr", check_adaptive_lr(dict(self.adaptive_lr or {})))
        if self.adaptive_lr and self.algo != "ppo":
            raise ValueError(f"adaptive_lr: follows PPO's KL divergence; {self.algo} has none")

    def to_dict(self) -> dict[str, Any]:
        """Plain data for ``config.yaml``; :func:`from_dict` reads it back."""
        return dataclasses.asdict(self)


def check_env_id(env_id: Any, field: str = "env") -> str:
    """``env_id`` if it names a registered Gymnasium environment, else ``ValueError``.

    ``gymnasium.make("module:Name")`` imports ``module`` first, so an id from a config file
    could run code; ids here must be registered ones (``bonnie_env`` registers its own).
    """
    import gymnasium

    import bonnie_env  # noqa: F401  (registers BonnieWalk-v1 and BonnieStand-v1)

    if not isinstance(env_id, str) or ":" in env_id or env_id not in gymnasium.registry:
        bonnie = sorted(name for name in gymnasium.registry if name.startswith("Bonnie"))
        raise ValueError(f"{field}: {env_id!r} is not a registered environment id (a "
                         f"'module:Name' id is refused: it would import the module); "
                         f"registered here: {bonnie} and Gymnasium's own")
    return env_id


def from_dict(data: dict[str, Any]) -> TrainConfig:
    """Build a :class:`TrainConfig` from plain data; unknown keys raise ``ValueError``."""
    data = dict(data)
    known = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = set(data) - known
    if unknown:
        raise ValueError(f"config: unknown keys {sorted(unknown)}; known: {sorted(known)}")
    env = data.pop("env", {}) or {}
    if not isinstance(env, dict):
        raise ValueError(f"config.env: expected a mapping, got {type(env).__name__}")
    if not isinstance(env.get("kwargs", {}) or {}, dict):
        raise ValueError(f"config.env.kwargs: expected a mapping, got "
                         f"{type(env['kwargs']).__name__}")
    env_known = {f.name for f in dataclasses.fields(EnvConfig)}
    if set(env) - env_known:
        raise ValueError(f"config.env: unknown keys {sorted(set(env) - env_known)}")
    env_kwargs = dict(env.get("kwargs", {}) or {})
    for key, value in env_kwargs.items():
        if isinstance(value, list):
            env_kwargs[key] = tuple(value)  # YAML has no tuples; ranges are tuples in the env
    env = {**env, "kwargs": env_kwargs}
    return TrainConfig(env=EnvConfig(**env), **data)


def load_config(path: str | Path) -> TrainConfig:
    """Read a YAML configuration: a path, or the name of a file in ``train/configs``."""
    path = Path(path)
    if not path.exists() and (CONFIG_DIR / path).exists():
        path = CONFIG_DIR / path
    if not path.exists() and (CONFIG_DIR / f"{path}.yaml").exists():
        path = CONFIG_DIR / f"{path}.yaml"
    with open(path) as handle:
        data = yaml.safe_load(handle)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping of config keys, got {type(data).__name__}")
    return from_dict(data)


def _plain(value: Any) -> Any:
    """``value`` as YAML writes it: tuples as lists, all the way down."""
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def save_config(config: TrainConfig, path: str | Path) -> None:
    """Write ``config`` as YAML (tuples as lists)."""
    atomic.write_text(path, yaml.safe_dump(_plain(config.to_dict()), sort_keys=False))


def differing_fields(first: TrainConfig, second: TrainConfig,
                     ignore: tuple[str, ...] = ("total_timesteps",)) -> list[str]:
    """The top-level fields in which two configs differ (as ``config.yaml`` would hold
    them), ``ignore`` aside: a study checks a trial folder's own config against the study's
    before it resumes the trial."""
    a, b = _plain(first.to_dict()), _plain(second.to_dict())
    return sorted(k for k in set(a) | set(b) if k not in ignore and a.get(k) != b.get(k))
