"""Train a policy with Stable-Baselines3: configs in, a run folder out; resumable.

``python -m train train --config walk_ppo [--run-dir runs/walk_ppo] [--resume]``
"""

from __future__ import annotations

import dataclasses
import shutil
import signal
import sys
import threading
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback
from stable_baselines3.common.vec_env import SubprocVecEnv, VecNormalize

from train import run_folder
from train.config import TrainConfig, load_config, save_config
from train.envs import make_vec_env
from train.policy import check_spaces
from train.progress import ProgressLog

ALGORITHM_CLASSES: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC}
#: SAC's replay buffer beside the final model (checkpoints keep their own).
REPLAY_BUFFER = "replay_buffer.pkl"


class TrainingInterrupted(KeyboardInterrupt):
    """Raised after a run stopped by Ctrl-C or SIGTERM has been saved; ``signum`` says which."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"training stopped by signal {signum}; the run was saved")
        self.signum = signum


class _SaveStatsOnBest(BaseCallback):
    """Writes the training ``VecNormalize`` statistics next to each new best model."""

    def __init__(self, folder: Path) -> None:
        super().__init__()
        self.folder = folder

    def _on_step(self) -> bool:
        env = self.model.get_vec_normalize_env()
        if env is not None:
            env.save(str(self.folder / run_folder.VECNORMALIZE))
        return True


class _MetaOnCheckpoint(BaseCallback):
    """Records the step count in ``meta.json`` as checkpoints are written."""

    def __init__(self, folder: Path, every: int) -> None:
        super().__init__()
        self.folder, self.every, self._last = folder, every, 0

    def _on_training_start(self) -> None:
        self._last = self.num_timesteps  # a resumed run counts from where it stands

    def _on_step(self) -> bool:
        if self.num_timesteps - self._last >= self.every:
            self._last = self.num_timesteps
            run_folder.write_meta(self.folder, timesteps=int(self.num_timesteps))
        return True


def train(config: TrainConfig, folder: str | Path, resume: bool = False,
          progress_bar: bool = True, verbose: int = 0,
          total_timesteps: int | None = None) -> BaseAlgorithm:
    """Train ``config`` into ``folder``; with ``resume``, continue from its last checkpoint.

    On resume the run's own ``config.yaml`` is used (``config`` is ignored), except that
    ``total_timesteps``, when given, extends or shortens its budget.

    ``progress_bar`` shows SB3's bar on a terminal; when stdout is a file or a pipe, where the
    bar stays blank until the end, it prints a :class:`train.progress.ProgressLog` line per
    ``checkpoint_every`` steps instead.

    Ctrl-C and SIGTERM save the model and statistics (``model.zip``, ``vecnormalize.pkl``) and
    then raise :class:`TrainingInterrupted`; a killed process loses at most
    ``checkpoint_every`` steps.

    Raises
    ------
    FileExistsError
        If ``folder`` already holds a run and ``resume`` is false.
    FileNotFoundError
        If ``resume`` is true and ``folder`` has no checkpoint.
    """
    folder = Path(folder)
    if resume:
        config = load_config(folder / run_folder.CONFIG)  # the run's own config, not a new one
        if total_timesteps is not None:
            config = dataclasses.replace(config, total_timesteps=total_timesteps)
            run_folder.write_meta(folder, total_timesteps=total_timesteps)
        latest = run_folder.resume_point(folder)
        if latest is None:
            raise FileNotFoundError(f"{folder}: nothing to resume (no complete checkpoint)")
        # Each resume records the code it ran: the environment may have changed in between.
        resumes = run_folder.read_meta(folder).get("resumes", [])
        resumes.append({"at_timesteps": latest[2], "code": run_folder.code_revision()})
        run_folder.write_meta(folder, resumes=resumes)
    else:
        if (folder / run_folder.CONFIG).exists():
            raise FileExistsError(f"{folder} already holds a run: pass --resume or another dir")
        folder.mkdir(parents=True, exist_ok=True)
        save_config(config, folder / run_folder.CONFIG)
        run_folder.write_meta(folder, seed=config.seed, code=run_folder.code_revision(),
                              versions=run_folder.versions(), timesteps=0)
        latest = None

    algo_class = ALGORITHM_CLASSES[config.algo]
    gamma = float(config.algo_kwargs.get("gamma", 0.99))
    venv = make_vec_env(config.env, config.seed)
    eval_env = make_vec_env(config.env, config.seed + 10_000, n_envs=1)
    if latest is None:
        env = VecNormalize(venv, norm_obs=True, norm_reward=config.normalize_reward, gamma=gamma)
        model = algo_class("MlpPolicy", env, seed=config.seed, verbose=verbose,
                           tensorboard_log=str(folder / "tb"),
                           policy_kwargs=dict(config.policy_kwargs), **config.algo_kwargs)
    else:
        model_path, stats_path, _ = latest
        env = VecNormalize.load(str(stats_path), venv)
        env.training = True
        model = algo_class.load(str(model_path), tensorboard_log=str(folder / "tb"))
        check_spaces(model, env)  # our message, before SB3's own in set_env
        model.set_env(env)
    eval_env = VecNormalize(eval_env, training=False, norm_obs=True, norm_reward=False)

    n = config.env.n_envs
    best = folder / "best"
    evaluation = EvalCallback(eval_env, n_eval_episodes=config.eval_episodes,
                              eval_freq=max(1, config.eval_every // n),
                              best_model_save_path=str(best), log_path=str(folder / "eval"),
                              deterministic=True, callback_on_new_best=_SaveStatsOnBest(best))
    if latest is not None:
        _restore_evaluations(evaluation, folder / "eval" / "evaluations.npz")
    callbacks: list[BaseCallback] = [
        CheckpointCallback(save_freq=max(1, config.checkpoint_every // n),
                           save_path=str(folder / "checkpoints"), name_prefix="model",
                           save_vecnormalize=True, save_replay_buffer=config.algo == "sac"),
        evaluation,
        _MetaOnCheckpoint(folder, config.checkpoint_every),
    ]
    if progress_bar and not sys.stdout.isatty():
        # The bar prints nothing into a file or pipe until the end: a line per checkpoint.
        progress_bar = False
        callbacks.append(ProgressLog(config.checkpoint_every, config.total_timesteps, evaluation))
    if config.algo == "sac" and latest is not None:
        if latest[0].name == run_folder.MODEL:
            buffer = folder / REPLAY_BUFFER
        else:
            buffer = latest[0].with_name(latest[0].name.replace("model_", "model_replay_buffer_")
                                         .replace(".zip", ".pkl"))
        if buffer.exists():
            model.load_replay_buffer(str(buffer))
    remaining = config.total_timesteps - model.num_timesteps
    stopped_by: int | None = None
    # Ctrl-C and SIGTERM (a scheduler's kill) both end in the save below. A process started in
    # the background by a shell has SIGINT ignored, so the handler is installed explicitly.
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, _interrupt)
        signal.signal(signal.SIGTERM, _interrupt)
    try:
        if remaining > 0:
            model.learn(total_timesteps=remaining, callback=callbacks,
                        reset_num_timesteps=latest is None, progress_bar=progress_bar,
                        tb_log_name="run")
    except KeyboardInterrupt as error:
        print(f"interrupted at {model.num_timesteps} steps: saving {folder}")
        stopped_by = getattr(error, "signum", signal.SIGINT)
    finally:
        if threading.current_thread() is threading.main_thread():
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        model.save(str(folder / run_folder.MODEL))
        env.save(str(folder / run_folder.VECNORMALIZE))
        if config.algo == "sac":
            model.save_replay_buffer(str(folder / REPLAY_BUFFER))
        run_folder.write_meta(folder, timesteps=int(model.num_timesteps),
                              saved_timesteps=int(model.num_timesteps))
        for vec_env in (env, eval_env):
            _close(vec_env)
    if stopped_by is not None:
        raise TrainingInterrupted(int(stopped_by))
    return model


def _close(vec_env: Any) -> None:
    """Close a vectorised env, also after an interrupt in the middle of a step.

    An interrupt can land between the results of two workers; SubprocVecEnv.close would then
    wait for a result that was already read. Not waiting, then stopping any worker that did not
    exit, avoids the hang.
    """
    inner = vec_env
    while hasattr(inner, "venv"):
        inner = inner.venv
    if isinstance(inner, SubprocVecEnv):
        inner.waiting = False
    try:
        vec_env.close()
    except (OSError, EOFError):  # workers already gone: nothing to free
        pass
    for process in getattr(inner, "processes", []):
        if process.is_alive():
            process.terminate()


def _interrupt(signum: int, frame: object) -> None:
    error = KeyboardInterrupt(f"signal {signum}")
    error.signum = signum  # type: ignore[attr-defined]
    raise error


def _restore_evaluations(callback: EvalCallback, path: Path) -> None:
    """Give a resumed run's EvalCallback its history and best score.

    Without this the first evaluation after a resume would count as a new best (and replace
    ``best/``) however poor, and ``evaluations.npz`` would lose the earlier evaluations.
    """
    if not path.exists():
        return
    history = np.load(path)
    callback.evaluations_timesteps = list(history["timesteps"])
    callback.evaluations_results = [list(r) for r in history["results"]]
    callback.evaluations_length = [list(r) for r in history["ep_lengths"]]
    if len(history["results"]):
        callback.best_mean_reward = float(np.max(np.mean(history["results"], axis=1)))


def ship(folder: str | Path, destination: str | Path, use_best: bool = True) -> Path:
    """Copy a run's policy (best or final) with its config and metadata to ``destination``,
    and export it there as ``policy.onnx`` (what the deployment loop and the demo run)."""
    folder, destination = Path(folder), Path(destination)
    destination.mkdir(parents=True, exist_ok=True)
    model, stats = ((folder / "best" / "best_model.zip", folder / "best" / run_folder.VECNORMALIZE)
                    if use_best and (folder / "best" / "best_model.zip").exists()
                    else run_folder.policy_files(folder))
    shutil.copy(model, destination / run_folder.MODEL)
    shutil.copy(stats, destination / run_folder.VECNORMALIZE)
    for name in (run_folder.CONFIG, run_folder.META):
        shutil.copy(folder / name, destination / name)
    history = folder / "eval" / "evaluations.npz"
    if model.parent.name == "best" and history.exists():
        evaluations = np.load(history)
        best = int(np.argmax(evaluations["results"].mean(axis=1)))
        run_folder.write_meta(destination, policy="best evaluation",
                              policy_timesteps=int(evaluations["timesteps"][best]))
    from train.export import export_onnx

    export_onnx(destination, destination / "policy.onnx")
    return destination

