"""Where a PPO training step's wall-clock goes, against the bare ``env.step`` throughput.

Prints, from one run on the same cores:

- **bare env.step**: steps/s of ``env.step`` alone (Gaussian actions with the config's initial
  policy spread, reset on termination) in one process, and summed over ``--processes``
  independent processes running at once (default: one per core): the ceiling training can
  reach on these cores;
- **training**: steps/s of ``model.learn`` on the config (rollouts, updates, callbacks; the
  set-up and the start of the workers excluded), with its wall-clock split into the vectorised
  env step (as the trainer waits for it), of which the workers' own ``env.step`` time and the
  rest (pipes, pickling, waiting for the slowest worker), policy inference, the update, and
  everything else (normalisation, rollout buffer, callbacks);
- one in-training evaluation (``eval_episodes`` episodes), timed alone, and the steps/s with
  it amortised over ``eval_every``;
- the ratio training / bare (the issue's target is >= 0.6).

``--vec-env``, ``--n-envs``, ``--n-steps``, ``--workers`` and ``--torch-threads`` override the
config, to compare settings in one run::

    python benchmarks/training_throughput.py                       # walk_ppo as configured
    python benchmarks/training_throughput.py --vec-env subproc --n-envs 2 --n-steps 1024

About 1-2 minutes here per setting (so not in ``make bench``).
"""

from __future__ import annotations

import argparse
import dataclasses
import multiprocessing as mp
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import bonnie_env  # noqa: F401  (registers the environments)
import train.envs
import train.train as trainer
from bonnie_env.versions import make_quietly
from train.batched_vec_env import default_workers
from train.config import TrainConfig, load_config


class TimedEnv(gym.Wrapper):
    """Accumulates the wall-clock of its own ``step`` and ``reset`` (in the worker)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.busy_s = 0.0

    def step(self, action: Any) -> Any:
        start = time.perf_counter()
        result = self.env.step(action)
        self.busy_s += time.perf_counter() - start
        return result

    def reset(self, **kwargs: Any) -> Any:
        start = time.perf_counter()
        result = self.env.reset(**kwargs)
        self.busy_s += time.perf_counter() - start
        return result


def bare_steps(env_id: str, kwargs: dict[str, Any], steps: int, std: float, seed: int,
               queue: Any = None) -> float:
    """Steps/s of ``env.step`` alone, after 50 warm-up steps (numba's cache loaded)."""
    env = make_quietly(env_id, **kwargs)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    high = env.action_space.high
    for _ in range(50):
        env.step(np.zeros_like(high))
    actions = np.clip(rng.normal(0.0, std, (steps, *high.shape)), -high, high).astype(
        np.float32)
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    rate = steps / (time.perf_counter() - start)
    env.close()
    if queue is not None:
        queue.put(rate)
    return rate


def bare_parallel(env_id: str, kwargs: dict[str, Any], steps: int, std: float,
                  processes: int) -> float:
    """Summed steps/s of ``processes`` independent processes stepping at once."""
    context = mp.get_context("forkserver")
    queue = context.Queue()
    workers = [context.Process(target=bare_steps, args=(env_id, kwargs, steps, std, k, queue))
               for k in range(processes)]
    for worker in workers:
        worker.start()
    rates = [queue.get() for _ in workers]
    for worker in workers:
        worker.join()
    return float(sum(rates))


def _timed(owner: Any, name: str, totals: dict[str, float], key: str) -> None:
    """Replace ``owner.name`` by a wrapper adding its wall-clock to ``totals[key]``."""
    original: Callable[..., Any] = getattr(owner, name)

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            totals[key] += time.perf_counter() - start

    setattr(owner, name, wrapper)


def profile_training(config: TrainConfig, timesteps: int) -> dict[str, float]:
    """Train ``config`` for ``timesteps`` into a temporary folder and split the wall-clock."""
    totals = dict.fromkeys(("learn", "vec_step", "inference", "update", "evaluation"), 0.0)
    state: dict[str, Any] = {}
    original_make_env_fn = train.envs.make_env_fn

    def timed_make_env_fn(env: Any, seed: int, rank: int) -> Callable[[], gym.Env]:
        build = original_make_env_fn(env, seed, rank)
        return lambda: TimedEnv(build())

    original_build = trainer._build

    def build(*args: Any, **kwargs: Any) -> Any:
        model, env, callbacks = original_build(*args, **kwargs)
        _timed(env.venv, "step_async", totals, "vec_step")
        _timed(env.venv, "step_wait", totals, "vec_step")
        _timed(model.policy, "forward", totals, "inference")
        _timed(model.policy, "predict_values", totals, "inference")
        # The model's own methods are wrapped on its class: model.save would pickle
        # instance attributes.
        for name, key in (("train", "update"), ("learn", "learn")):
            state.setdefault("class_methods", []).append(
                (type(model), name, type(model).__dict__[name]))
            _timed(type(model), name, totals, key)
        for callback in callbacks:
            if isinstance(callback, trainer.EvalCallback):
                _timed(callback, "_on_step", totals, "evaluation")
        state["venv"] = env.venv
        return model, env, callbacks

    original_final_save = trainer._final_save

    def final_save(*args: Any, **kwargs: Any) -> None:
        state["busy"] = state["venv"].get_attr("busy_s")  # before the workers are closed
        original_final_save(*args, **kwargs)

    train.envs.make_env_fn = timed_make_env_fn
    trainer._build, trainer._final_save = build, final_save
    try:
        with tempfile.TemporaryDirectory() as folder:
            model = trainer.train(dataclasses.replace(config, total_timesteps=timesteps),
                                  Path(folder) / "run", progress_bar=False)
    finally:
        train.envs.make_env_fn = original_make_env_fn
        trainer._build, trainer._final_save = original_build, original_final_save
        for owner, name, method in state.get("class_methods", []):
            setattr(owner, name, method)
    venv = state["venv"]
    blocks = getattr(venv, "blocks", None) or [slice(i, i + 1) for i in range(venv.num_envs)]
    per_worker = [sum(state["busy"][block]) for block in blocks]
    totals["steps"] = float(model.num_timesteps)
    totals["worker_env_s"] = float(np.mean(per_worker))
    totals["slowest_worker_s"] = float(np.max(per_worker))
    return totals


def time_evaluation(config: TrainConfig) -> float:
    """Seconds of one in-training evaluation (``eval_episodes`` deterministic episodes) of a
    fresh policy, in-process as the EvalCallback runs it."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import VecNormalize

    venv = VecNormalize(train.envs.make_vec_env(config.env, config.seed + 10_000, n_envs=1),
                        training=False, norm_reward=False)
    model = PPO("MlpPolicy", venv, policy_kwargs=dict(config.policy_kwargs))
    start = time.perf_counter()
    evaluate_policy(model, venv, n_eval_episodes=config.eval_episodes, deterministic=True)
    elapsed = time.perf_counter() - start
    venv.close()
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default="walk_ppo")
    parser.add_argument("--vec-env", choices=["subproc", "dummy", "batched"])
    parser.add_argument("--n-envs", type=int)
    parser.add_argument("--n-steps", type=int, help="PPO n_steps per environment")
    parser.add_argument("--workers", type=int, help="worker processes (batched)")
    parser.add_argument("--torch-threads", type=int)
    parser.add_argument("--updates", type=int, default=4, help="PPO updates to time")
    parser.add_argument("--bare-steps", type=int, default=4000)
    parser.add_argument("--processes", type=int, default=default_workers(64))
    parser.add_argument("--skip-bare", action="store_true")
    args = parser.parse_args()

    config = load_config(args.config)
    env = config.env
    env = dataclasses.replace(env, **{k: v for k, v in (
        ("vec_env", args.vec_env), ("n_envs", args.n_envs), ("n_workers", args.workers))
        if v is not None})
    algo_kwargs = dict(config.algo_kwargs)
    if args.n_steps:
        algo_kwargs["n_steps"] = args.n_steps
    changes: dict[str, Any] = {"env": env, "algo_kwargs": algo_kwargs}
    if args.torch_threads:
        changes["torch_threads"] = args.torch_threads
    config = dataclasses.replace(config, **changes)
    std = float(np.exp(config.policy_kwargs.get("log_std_init", 0.0)))
    per_update = env.n_envs * algo_kwargs.get("n_steps", 2048)

    print(f"{config.name} on {env.id}: vec_env {env.vec_env}, {env.n_envs} envs, n_workers "
          f"{env.n_workers}, n_steps {algo_kwargs.get('n_steps')} ({per_update} steps per "
          f"update), torch threads {config.torch_threads}; {args.processes} cores")
    bare: list[float] = []
    if not args.skip_bare:
        one = bare_steps(env.id, env.kwargs, args.bare_steps, std, 0)
        bare.append(bare_parallel(env.id, env.kwargs, args.bare_steps, std, args.processes))
    totals = profile_training(config, per_update * args.updates)
    if not args.skip_bare:
        # Measured before and after the training: the machine's load drifts, and the mean
        # is what the training saw.
        bare.append(bare_parallel(env.id, env.kwargs, args.bare_steps, std, args.processes))
        many = float(np.mean(bare))
        print(f"bare env.step: {one:.0f} steps/s in 1 process; {bare[0]:.0f} and "
              f"{bare[1]:.0f} (before and after the training) in {args.processes} "
              f"processes together, mean {many:.0f}")
    learn, steps = totals["learn"], totals["steps"]
    rate = steps / learn
    rest = learn - totals["vec_step"] - totals["inference"] - totals["update"]
    print(f"training: {steps:.0f} steps in {learn:.1f} s = {rate:.0f} steps/s")
    for label, seconds in (
            ("vectorised env step", totals["vec_step"]),
            ("  workers' own env.step + reset (mean)", totals["worker_env_s"]),
            ("    the slowest worker's", totals["slowest_worker_s"]),
            ("  pipes, pickling, waiting", totals["vec_step"] - totals["worker_env_s"]),
            ("policy inference", totals["inference"]),
            ("update (PPO epochs)", totals["update"]),
            ("rest (normalisation, buffer, callbacks)", rest)):
        print(f"  {label:<42} {seconds:6.2f} s  {100 * seconds / learn:5.1f} %  "
              f"{1e6 * seconds / steps:7.1f} us/step")
    evaluation_s = time_evaluation(config)
    amortised = config.eval_every / (config.eval_every / rate + evaluation_s)
    print(f"one evaluation ({config.eval_episodes} episodes): {evaluation_s:.1f} s; every "
          f"{config.eval_every:,} steps that makes {amortised:.0f} steps/s")
    if not args.skip_bare:
        print(f"ratio training / bare ({args.processes} processes): {rate / many:.2f} "
              f"(with evaluations {amortised / many:.2f}); target >= 0.60")


if __name__ == "__main__":
    main()
