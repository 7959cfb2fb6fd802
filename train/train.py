"""Train a policy with Stable-Baselines3: configs in, a run folder out; resumable.

``python -m train train --config walk_ppo [--run-dir runs/walk_ppo] [--resume]``

Every file of the run folder is written atomically and recorded in its manifest
(``train.run_folder``); nothing is pickled. A process killed at any moment (SIGKILL included)
loses at most one checkpoint interval: ``--resume`` continues from the newest save that is
complete, and a folder killed before its first checkpoint starts again from its config.
"""

from __future__ import annotations

import dataclasses
import io
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.vec_env import SubprocVecEnv, VecNormalize

from train import atomic, manifest, normalization, replay_buffer, run_folder, safe_load
from train.adaptive_lr import AdaptiveLearningRate
from train.batched_vec_env import BatchedSubprocVecEnv
from train.config import TrainConfig, load_config, save_config
from train.curriculum import Curriculum, difficulty
from train.envs import make_vec_env
from train.eval_metrics import MetricsEval
from train.policy import check_spaces
from train.progress import ProgressLog

ALGORITHM_CLASSES: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC}
#: SAC's replay buffer beside the final model (checkpoints keep their own).
REPLAY_BUFFER = "replay_buffer.npz"
#: Where SB3's EvalCallback writes its own (non-atomic) copy of the evaluations; never read.
_SB3_EVAL_SCRATCH = "eval/sb3"


class TrainingInterrupted(KeyboardInterrupt):
    """Raised after a run stopped by Ctrl-C or SIGTERM has been saved; ``signum`` says which."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"training stopped by signal {signum}; the run was saved")
        self.signum = signum


def save_model(model: BaseAlgorithm, path: Path, folder: Path) -> None:
    """``model.save`` into ``path`` without its pickled entries (``safe_load``), atomically,
    then record it in ``folder``'s manifest."""
    buffer = io.BytesIO()
    model.save(buffer)
    atomic.write_bytes(path, safe_load.without_pickles(buffer.getvalue()))
    manifest.record(folder, path)


def save_statistics(env: VecNormalize, path: Path, folder: Path, timesteps: int) -> None:
    """The ``VecNormalize`` statistics (``.npz``) atomically, then in the manifest."""
    normalization.save(env, path, timesteps)
    manifest.record(folder, path)


class _Checkpoint(BaseCallback):
    """Every ``every`` steps: statistics, replay buffer (SAC), then model, each atomic and in
    the manifest, then ``meta.json``. The model comes last: a checkpoint without it (or with
    a model whose step count differs from its statistics') is never used."""

    def __init__(self, folder: Path, every: int, env: VecNormalize, sac: bool) -> None:
        super().__init__()
        self.folder, self.every, self.env, self.sac = folder, every, env, sac
        self._last = 0

    def _on_training_start(self) -> None:
        self._last = self.num_timesteps  # a resumed run counts from where it stands

    def _on_step(self) -> bool:
        if self.num_timesteps - self._last >= self.every:
            self._last = steps = int(self.num_timesteps)
            model_path, stats_path, buffer_path = run_folder.checkpoint_files(self.folder, steps)
            save_statistics(self.env, stats_path, self.folder, steps)
            if self.sac:
                replay_buffer.save(self.model.replay_buffer, buffer_path)
                manifest.record(self.folder, buffer_path)
            save_model(self.model, model_path, self.folder)
            run_folder.write_meta(self.folder, timesteps=steps)
        return True


def _write_evaluations(folder: Path, evaluation: Any) -> None:
    """``eval/evaluations.npz`` from a :class:`train.eval_metrics.MetricsEval`'s history,
    atomic and in the manifest."""
    if not isinstance(evaluation, MetricsEval):
        raise TypeError("expected the MetricsEval these callbacks run under")
    evaluation.record_metrics()  # this evaluation's falls, errors and clock, once
    path = folder / run_folder.EVALUATIONS
    arrays = evaluation.arrays()
    atomic.write_with(path, lambda handle: np.savez(handle, **arrays))
    manifest.record(folder, path)


class _SaveBest(BaseCallback):
    """On a new best evaluation: the evaluation history, then ``best/`` statistics and model,
    each atomic and in the manifest.

    SB3 runs this before ``callback_after_eval``: without the history first, a kill between
    the two would leave a ``best/`` whose score is missing from the history, and a resume would
    let a poorer evaluation replace it.
    """

    def __init__(self, folder: Path, env: VecNormalize) -> None:
        super().__init__()
        self.folder, self.env = folder, env

    def _on_step(self) -> bool:
        _write_evaluations(self.folder, self.parent)  # parent: the EvalCallback
        steps = int(self.model.num_timesteps)
        save_statistics(self.env, self.folder / "best" / run_folder.VECNORMALIZE, self.folder,
                        steps)
        save_model(self.model, self.folder / run_folder.BEST_MODEL, self.folder)
        return True


class _SaveEvaluations(BaseCallback):
    """After each evaluation: ``eval/evaluations.npz`` from the evaluation's history
    (:class:`train.eval_metrics.MetricsEval`: SB3's arrays, falls, forward error, clock)."""

    def __init__(self, folder: Path) -> None:
        super().__init__()
        self.folder = folder

    def _on_step(self) -> bool:
        _write_evaluations(self.folder, self.parent)  # parent: the EvalCallback
        return True


def train(config: TrainConfig, folder: str | Path, resume: bool = False,
          progress_bar: bool = True, verbose: int = 0,
          total_timesteps: int | None = None, hold_signals: bool = False) -> BaseAlgorithm:
    """Train ``config`` into ``folder``; with ``resume``, continue from its last valid save.

    On resume the run's own ``config.yaml`` is used (``config`` is ignored), except for its
    budget: ``total_timesteps`` when given (it extends or shortens the run, and is recorded in
    ``meta.json``), else the budget an earlier resume recorded there, else the config's. A
    folder with a config but no valid save (killed before its first checkpoint) starts again
    from that config; one with checkpoints that no longer match its manifest is refused
    (:class:`train.manifest.ManifestError`).

    ``progress_bar`` shows SB3's bar on a terminal; when stdout is a file or a pipe, where the
    bar stays blank until the end, it prints a :class:`train.progress.ProgressLog` line per
    ``checkpoint_every`` steps instead.

    Ctrl-C and SIGTERM save the model and statistics (``model.zip``, ``vecnormalize.npz``) and
    then raise :class:`TrainingInterrupted`; the handler is in place before the environments
    start, so a signal during start-up also ends in a clean, resumable folder. A killed
    process loses at most ``checkpoint_every`` steps. A signal during the end-of-training
    selection of ``best/`` stops it at once (:func:`stoppable_selection`), also with
    :class:`TrainingInterrupted`; ``--resume`` then runs the selection again.

    ``hold_signals`` is for a command that exits once the run stops: after an interrupt, SIGINT
    and SIGTERM stay remembered-and-ignored instead of getting their earlier handlers back, so
    a second signal after the save (``timeout`` signals the process and then its group) cannot
    turn the clean exit (status 128 + signal) into a kill. A library caller keeps the default:
    its handlers come back in every case.

    Raises
    ------
    FileExistsError
        If ``folder`` already holds a run and ``resume`` is false.
    FileNotFoundError
        If ``resume`` is true and ``folder`` has no ``config.yaml``.
    """
    folder = Path(folder)
    received: list[int] = []
    # Set once training has ended (or been interrupted): from then on a signal is remembered,
    # not raised, so one that lands between the end of ``learn`` and the save's own handlers
    # cannot abort the save from inside ``finally``.
    finishing = [False]

    def interrupt(signum: int, frame: object) -> None:
        received.append(signum)
        if len(received) > 1 or finishing[0]:
            # A second signal while the first one's save runs (``timeout`` signals the process
            # and then its group; an impatient Ctrl-C): raising again would abort the save's
            # bookkeeping. SIGKILL still stops it, and the atomic saves keep the folder valid.
            return
        error = KeyboardInterrupt(f"signal {signum}")
        error.signum = signum  # type: ignore[attr-defined]
        raise error

    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    main_thread = threading.current_thread() is threading.main_thread()
    # Ctrl-C and SIGTERM (a scheduler's kill) both end in the save below. A process started in
    # the background by a shell has SIGINT ignored, so the handler is installed explicitly,
    # and before anything is built: a signal during start-up must not kill the process halfway.
    if main_thread:
        signal.signal(signal.SIGINT, interrupt)
        signal.signal(signal.SIGTERM, interrupt)
    envs: list[Any] = []
    model: BaseAlgorithm | None = None
    env: VecNormalize | None = None
    stopped_by: int | None = None
    learned = False  # training ran to its budget (no signal, no error)
    try:
        config, latest = _prepare_folder(config, folder, resume, total_timesteps)
        model, env, callbacks = _build(config, folder, latest, envs)
        if progress_bar and not sys.stdout.isatty():
            # The bar prints nothing into a file or pipe until the end: a line per checkpoint.
            progress_bar = False
            evaluation = next(c for c in callbacks if isinstance(c, EvalCallback))
            callbacks.append(ProgressLog(config.checkpoint_every, config.total_timesteps,
                                         evaluation))
        remaining = config.total_timesteps - model.num_timesteps
        if remaining > 0:
            model.learn(total_timesteps=remaining, callback=callbacks,
                        reset_num_timesteps=latest is None, progress_bar=progress_bar,
                        tb_log_name="run")
        finishing[0] = learned = True
    except Exception:
        # A library that catches the interrupt and raises its own error instead still ends
        # in the save below, as an interrupt.
        if not received:
            raise
        stopped_by = received[0]
        print(f"interrupted at {model.num_timesteps if model else 0} steps: saving {folder}")
    except KeyboardInterrupt as error:
        stopped_by = getattr(error, "signum", signal.SIGINT)
        print(f"interrupted at {model.num_timesteps if model else 0} steps: saving {folder}")
    finally:
        finishing[0] = True
        if main_thread:
            # The save runs to its end: a signal now (a second one, or the first after the
            # last step) is remembered, not raised, and the default action cannot cut it off.
            for sig in previous:
                signal.signal(sig, lambda signum, frame: received.append(signum))
        if model is not None and env is not None:
            _final_save(model, env, folder, config.algo == "sac")
        for vec_env in envs:
            _close(vec_env)
        stopped = bool(received) or stopped_by is not None or model is None
        # Where the selection follows, the recording handler stays until the selection's own
        # replaces it (which then restores ``previous``): no signal meets the default action.
        selects = learned and not stopped and config.select_episodes > 0
        if main_thread and not selects and not (hold_signals and stopped):
            for sig, handler in previous.items():
                signal.signal(sig, handler)
    if stopped_by is None and received:
        stopped_by = received[0]
    if stopped_by is not None or model is None:
        raise TrainingInterrupted(int(stopped_by or signal.SIGINT))
    if config.select_episodes > 0:
        # Five in-training episodes cannot tell 0 % falls from 5 %: best/ is chosen again.
        stoppable_selection(folder, last=config.select_last, episodes=config.select_episodes,
                            verbose=progress_bar or verbose > 0, hold_signals=hold_signals,
                            received=received, restore=previous)
    return model


def stoppable_selection(folder: str | Path, *, last: int, episodes: int,
                        workers: int | None = None, verbose: bool = True,
                        hold_signals: bool = False, received: list[int] | None = None,
                        restore: dict[int, Any] | None = None) -> None:
    """:func:`train.selection.stoppable_select_best` (Ctrl-C and SIGTERM stop it at once,
    its workers terminated), raising :class:`TrainingInterrupted` after a stop, as training
    does; the arguments are that function's."""
    from train.selection import stoppable_select_best

    stopped_by = stoppable_select_best(folder, last=last, episodes=episodes, workers=workers,
                                       verbose=verbose, hold_signals=hold_signals,
                                       received=received, restore=restore)
    if stopped_by is not None:
        print(f"interrupted during the selection of best/ in {folder}: the run itself is "
              "unchanged; --resume (or python -m train select) runs the selection again")
        raise TrainingInterrupted(int(stopped_by))


def _prepare_folder(config: TrainConfig, folder: Path, resume: bool,
                    total_timesteps: int | None,
                    ) -> tuple[TrainConfig, tuple[Path, Path, int] | None]:
    """Write a new run's config and metadata, or read a resumed one's; find the resume point."""
    if resume:
        if not (folder / run_folder.CONFIG).exists():
            raise FileNotFoundError(f"{folder}: nothing to resume (no {run_folder.CONFIG})")
        if manifest.read(folder) is None and any(folder.rglob("*.pkl")):
            raise manifest.ManifestError(
                f"{folder}: a run folder from before policy files went pickle-free (no "
                f"manifest.json): convert it first with `python -m train convert --policy "
                f"{folder} --trust-pickle` if you trust where its files came from")
        config = load_config(folder / run_folder.CONFIG)  # the run's own config, not a new one
        latest = run_folder.resume_point(folder)
        if latest is None:
            _refuse_to_start_over(folder)
        entries = manifest.read(folder)
        if entries is None or run_folder.CONFIG not in entries:
            # Killed between writing config.yaml and its entry: without one, selection and
            # ship (which check it) would refuse the finished run.
            manifest.record(folder, folder / run_folder.CONFIG)
        if total_timesteps is None:
            # A budget extended by an earlier resume lives in meta.json, not in config.yaml:
            # a plain --resume after a kill goes on to it, not back to the first budget.
            recorded = run_folder.read_meta(folder).get("total_timesteps")
            if isinstance(recorded, int) and not isinstance(recorded, bool):
                total_timesteps = recorded
        if total_timesteps is not None:
            config = dataclasses.replace(config, total_timesteps=total_timesteps)
            run_folder.write_meta(folder, total_timesteps=total_timesteps)
        # Each resume records the code it ran: the environment may have changed in between.
        resumes = run_folder.read_meta(folder).get("resumes", [])
        resumes.append({"at_timesteps": latest[2] if latest else 0,
                        "code": run_folder.code_revision()})
        run_folder.write_meta(folder, resumes=resumes)
        if latest is None:
            print(f"{folder}: no complete save yet; starting again from its config")
        return config, latest
    if (folder / run_folder.CONFIG).exists():
        raise FileExistsError(f"{folder} already holds a run: pass --resume (it continues, or "
                              f"starts again from its config if nothing was saved) or another "
                              f"--run-dir")
    folder.mkdir(parents=True, exist_ok=True)
    save_config(config, folder / run_folder.CONFIG)
    manifest.record(folder, folder / run_folder.CONFIG)
    run_folder.write_meta(folder, seed=config.seed, code=run_folder.code_revision(),
                          versions=run_folder.versions(), timesteps=0)
    return config, None


def _refuse_to_start_over(folder: Path) -> None:
    """Raise :class:`train.manifest.ManifestError` when a resume that found no valid save
    would start again on top of checkpoints that once completed.

    A kill before the first checkpoint loses at most that much training, whatever it left
    (no model, a ``model.zip`` or ``best/`` from an evaluation or an interrupt, a model the
    manifest does not list yet): starting again is the documented outcome. But checkpoints
    the manifest lists whose files no longer match it (or checkpoints beside a lost
    ``manifest.json``) are a damaged folder, not an empty one: a fresh start would overwrite
    them, ``best/`` and the evaluation history.
    """
    checkpoints = sorted((folder / "checkpoints").glob("model_*_steps.zip"))
    entries = manifest.read(folder)
    damaged = [p for p in checkpoints
               if entries is None or p.relative_to(folder).as_posix() in entries]
    if damaged:
        names = ", ".join(p.relative_to(folder).as_posix() for p in damaged[:3])
        cause = ("manifest.json is missing" if entries is None
                 else "none is a valid pair in manifest.json")
        raise manifest.ManifestError(
            f"{folder}: {len(damaged)} checkpoints ({names}{', ...' if len(damaged) > 3 else ''})"
            f" but {cause}: not starting over on top of them. Restore the folder, or move it "
            f"away to start again")


def _build(config: TrainConfig, folder: Path, latest: tuple[Path, Path, int] | None,
           envs: list[Any]) -> tuple[BaseAlgorithm, VecNormalize, list[BaseCallback]]:
    """Environments, the model (new or loaded) and the callbacks; ``envs`` collects what to
    close, as it is built."""
    algo_class = ALGORITHM_CLASSES[config.algo]
    if config.torch_threads is not None:
        torch.set_num_threads(config.torch_threads)
    gamma = float(config.algo_kwargs.get("gamma", 0.99))
    # The curriculum's level from the first reset on (the callback moves it before each
    # rollout, but SB3 resets the envs before the first): a fresh run starts at its start level,
    # a resumed one where it stopped.
    train_env = config.env
    if config.curriculum:
        steps = 0 if latest is None else latest[2]
        level = difficulty(steps, config.curriculum["start"], config.curriculum["full_at_steps"])
        train_env = dataclasses.replace(config.env,
                                        kwargs={**config.env.kwargs, "difficulty": level})
    venv = make_vec_env(train_env, config.seed)
    envs.append(venv)
    eval_venv = make_vec_env(config.env, config.seed + 10_000, n_envs=1)
    envs.append(eval_venv)
    if latest is None:
        env = VecNormalize(venv, norm_obs=True, norm_reward=config.normalize_reward, gamma=gamma)
        model = algo_class("MlpPolicy", env, seed=config.seed, verbose=0,
                           tensorboard_log=str(folder / "tb"),
                           policy_kwargs=dict(config.policy_kwargs), **config.algo_kwargs)
    else:
        model_path, stats_path, _ = latest
        env = normalization.wrap(venv, normalization.load(stats_path), training=True)
        model = safe_load.load_model(model_path, algo_class, config.algo_kwargs,
                                     tensorboard_log=str(folder / "tb"))
        check_spaces(model, env)  # our message, before SB3's own in set_env
        model.set_env(env)
    envs[0] = env
    eval_env = VecNormalize(eval_venv, training=False, norm_obs=True, norm_reward=False)
    envs[1] = eval_env

    n = config.env.n_envs
    evaluation = MetricsEval(eval_env, n_eval_episodes=config.eval_episodes,
                              eval_freq=max(1, config.eval_every // n),
                              log_path=str(folder / _SB3_EVAL_SCRATCH), deterministic=True,
                              callback_on_new_best=_SaveBest(folder, env),
                              callback_after_eval=_SaveEvaluations(folder))
    if latest is not None:
        _restore_evaluations(evaluation, folder, latest[2])
        # SB3 evaluates when its call count is a multiple of eval_freq, and a new process
        # counts from zero: a run resumed at 342,960 steps would evaluate at 442,960, ...,
        # off the grid of its sibling seeds (the study's mean curves need one grid). Counting
        # on from the resumed step keeps a resumed run's evaluations at the steps of a fresh
        # one: multiples of (eval_every // n_envs) * n_envs.
        evaluation.n_calls = latest[2] // n
    sac = config.algo == "sac"
    if sac and latest is not None:
        buffer = (folder / REPLAY_BUFFER if latest[0].name == run_folder.MODEL
                  else run_folder.checkpoint_files(folder, latest[2])[2])
        if manifest.matches(folder, buffer):
            replay_buffer.load(model.replay_buffer, buffer)
    callbacks: list[BaseCallback] = [
        _Checkpoint(folder, config.checkpoint_every, env, sac),
        evaluation,
    ]
    if config.curriculum:
        callbacks.insert(0, Curriculum(**config.curriculum))
    if config.adaptive_lr:
        callbacks.insert(0, AdaptiveLearningRate(**config.adaptive_lr))
    return model, env, callbacks


def _final_save(model: BaseAlgorithm, env: VecNormalize, folder: Path, sac: bool) -> None:
    """``model.zip`` with its statistics (and SAC's buffer), then the step count in meta."""
    steps = int(model.num_timesteps)
    save_statistics(env, folder / run_folder.VECNORMALIZE, folder, steps)
    if sac:
        replay_buffer.save(model.replay_buffer, folder / REPLAY_BUFFER)
        manifest.record(folder, folder / REPLAY_BUFFER)
    save_model(model, folder / run_folder.MODEL, folder)
    run_folder.write_meta(folder, timesteps=steps, saved_timesteps=steps)


def _close(vec_env: Any) -> None:
    """Close a vectorised env, also after an interrupt in the middle of a step.

    An interrupt can land between the results of two workers; SubprocVecEnv.close would then
    wait for a result that was already read. Not waiting, then stopping any worker that did not
    exit, avoids the hang.
    """
    inner = vec_env
    while hasattr(inner, "venv"):
        inner = inner.venv
    if isinstance(inner, (SubprocVecEnv, BatchedSubprocVecEnv)):
        inner.waiting = False
    try:
        vec_env.close()
    except (OSError, EOFError):  # workers already gone: nothing to free
        pass
    for process in getattr(inner, "processes", []):
        if process.is_alive():
            process.terminate()


def _restore_evaluations(callback: MetricsEval, folder: Path, steps: int) -> None:
    """Give a resumed run's EvalCallback its history and best score.

    Without this the first evaluation after a resume would count as a new best (and replace
    ``best/``) however poor, and ``evaluations.npz`` would lose the earlier evaluations. Only
    the evaluations up to ``steps`` (the resume point) are kept. A history the manifest does
    not vouch for is still read (plain arrays only) and then recorded; one that cannot be read
    is moved aside, with a message.
    """
    path = folder / run_folder.EVALUATIONS
    if not path.exists():
        return
    vouched = manifest.matches(folder, path)
    try:
        # Plain arrays only, so a file the manifest does not vouch for is still safe to read.
        # Evaluations after the resume point belong to training that is lost (a kill past
        # the last checkpoint): they would be evaluated again, twice in the curve, and a lost
        # model's score would stand as the best to beat.
        arrays = run_folder.evaluations_up_to(path, steps)
        branched = run_folder.read_meta(folder).get("branched_from")
        callback.restore(arrays, best_after=branched.get("timesteps")
                         if isinstance(branched, dict) else None)
    except (OSError, ValueError, KeyError, TypeError) as error:
        # Not readable: kept beside (the next evaluation would overwrite it), not lost.
        aside = path.with_name(f"evaluations.unreadable-{int(time.time())}.npz")
        path.replace(aside)
        print(f"{path}: not a readable evaluation history ({type(error).__name__}: {error}); "
              f"moved to {aside.name}, the history starts again", file=sys.stderr)
        return
    if not vouched:
        # Written atomically, so complete: a kill between the write and its manifest entry
        # leaves exactly this. Dropping it would lose the curve and let the first poor
        # evaluation replace best/.
        print(f"{path}: not in the manifest (a kill after its last write?); its "
              f"{len(arrays.get('timesteps', []))} evaluations are kept", file=sys.stderr)
        manifest.record(folder, path)


def ship(folder: str | Path, destination: str | Path, use_best: bool = True) -> Path:
    """Copy a run's policy (best or final) with its config and metadata to ``destination``,
    export it there as ``policy.onnx`` (what the deployment loop and the demo run), and write
    the destination's manifest. Only files that match the run's manifest are copied."""
    folder, destination = Path(folder), Path(destination)
    best = (folder / run_folder.BEST_MODEL, folder / "best" / run_folder.VECNORMALIZE)
    if use_best and best[0].exists() and run_folder.valid_pair(folder, *best):
        model, stats = best
    else:
        model, stats = run_folder.policy_files(folder)
    manifest.check(folder, model, stats, folder / run_folder.CONFIG, folder / run_folder.META)
    from train.policy import load_policy

    load_policy(model)  # refuses a file it cannot load safely before anything is copied
    destination.mkdir(parents=True, exist_ok=True)
    for source, name in ((model, run_folder.MODEL), (stats, run_folder.VECNORMALIZE),
                         (folder / run_folder.CONFIG, run_folder.CONFIG),
                         (folder / run_folder.META, run_folder.META)):
        atomic.write_bytes(destination / name, source.read_bytes())
        manifest.record(destination, destination / name)
    history = folder / run_folder.EVALUATIONS
    chosen = run_folder.read_meta(folder).get("best_selection")
    if isinstance(chosen, dict) and chosen.get("timesteps") != run_folder.model_timesteps(model):
        # A selection from before best/ changed (a resumed run's new best): not this model's.
        chosen = None
        run_folder.write_meta(destination, drop=("best_selection",))
    if model.parent.name == "best" and isinstance(chosen, dict):
        run_folder.write_meta(destination, policy=f"selection over {chosen['episodes']} "
                              f"episodes", policy_timesteps=int(chosen["timesteps"]),
                              best_selection=chosen)
    elif model.parent.name == "best" and manifest.matches(folder, history):
        with np.load(history, allow_pickle=False) as evaluations:
            best_index = int(np.argmax(evaluations["results"].mean(axis=1)))
            steps = int(evaluations["timesteps"][best_index])
        run_folder.write_meta(destination, policy="best evaluation", policy_timesteps=steps)
    from train.export import export_onnx

    onnx = destination / "policy.onnx"
    export_onnx(destination, onnx)
    manifest.record(destination, onnx)
    return destination


__all__ = ["TrainingInterrupted", "ship", "stoppable_selection", "train"]
