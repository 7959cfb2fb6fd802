"""A vectorised environment whose worker processes each step several environments per message.

SB3's ``SubprocVecEnv`` runs one environment per process and exchanges one pickled message
per environment per step. On a machine with few cores that is the wrong trade: with more
environments than cores the processes time-share, and each step pays a pipe round trip per
environment. :class:`BatchedSubprocVecEnv` starts ``n_workers`` processes (one per core by
default) and gives each a contiguous block of the environments; one ``step`` sends each worker
its block's actions as one array and receives the block's observations, rewards, dones and
infos as one message, so the per-step traffic is ``n_workers`` round trips whatever the
number of environments.

Each environment is built by its own function, seeded and reset exactly as in
``SubprocVecEnv`` and ``DummyVecEnv`` (automatic reset on ``done``, the final observation in
``info["terminal_observation"]``, ``info["TimeLimit.truncated"]``), so for the same seeds the
three return the same transitions; only where the environments run differs.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from multiprocessing.connection import Connection
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import (
    CloudpickleWrapper,
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

#: Seconds ``close`` waits for a worker to exit before terminating it.
CLOSE_TIMEOUT_S = 5.0


class WorkerError(RuntimeError):
    """An environment raised inside a worker process; the message carries its traceback."""


def _trainer_alive(pid: int) -> bool:
    """Whether process ``pid`` is still running (a zombie, dead but not yet reaped, is not)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return True  # no /proc: the signal check above is all there is


def _watch_trainer(pid: int, period_s: float = 1.0) -> None:
    """End this worker once the trainer is gone. A trainer killed while its workers start
    up (SIGKILL, nothing to clean up) left them blocked before their first ``recv``, where the
    closed pipe is never seen (found by ``tests/train/test_kills.py``: orphaned workers and
    their forkserver lingered after the test)."""
    while _trainer_alive(pid):
        time.sleep(period_s)
    os._exit(0)


def exit_with(pid: int) -> None:
    """End this process once process ``pid`` is gone (:func:`_watch_trainer`, in a daemon
    thread): for worker processes of a trainer that may be SIGKILLed (this module's, the
    end-of-training selection's)."""
    threading.Thread(target=_watch_trainer, args=(pid,), daemon=True).start()


def _worker(remote: Connection, parent_remote: Connection,
            env_fns: CloudpickleWrapper, trainer_pid: int) -> None:
    """Build a block of environments and serve the parent's commands until ``close``.

    Every reply is ``(ok, payload)``: an exception in an environment is sent back as its
    traceback, so the trainer raises it with the environment's own message instead of a
    broken pipe. A daemon thread ends the worker if the trainer dies (:func:`_watch_trainer`).
    """
    exit_with(trainer_pid)
    from stable_baselines3.common.env_util import is_wrapped

    parent_remote.close()
    envs: list[gym.Env] = []
    try:
        envs = [build() for build in env_fns.var]
        reset_infos: list[dict[str, Any]] = [{} for _ in envs]
        remote.send((True, (envs[0].observation_space, envs[0].action_space)))
        while True:
            command, data = remote.recv()
            try:
                if command == "step":
                    remote.send((True, _step_block(envs, data, reset_infos)))
                elif command == "reset":
                    observations = []
                    for k, (seed, options) in enumerate(data):
                        extra = {"options": options} if options else {}
                        observation, reset_infos[k] = envs[k].reset(seed=seed, **extra)
                        observations.append(observation)
                    remote.send((True, (np.stack(observations), list(reset_infos))))
                elif command == "close":
                    break
                else:
                    remote.send((True, _query(envs, command, data, is_wrapped)))
            except Exception:  # noqa: BLE001  (any environment error goes back to the parent)
                remote.send((False, traceback.format_exc()))
    except (EOFError, KeyboardInterrupt, BrokenPipeError):
        pass  # the parent went away (killed, or closed its end): nothing left to serve
    except Exception:  # noqa: BLE001  (a failure while building: report it if we still can)
        try:
            remote.send((False, traceback.format_exc()))
        except (OSError, BrokenPipeError):
            pass
    finally:
        for env in envs:
            env.close()
        remote.close()


def _step_block(envs: list[gym.Env], actions: np.ndarray,
                reset_infos: list[dict[str, Any]]) -> tuple[Any, ...]:
    """Step each environment of a block once, resetting the ones that finished (SB3's rule)."""
    observations, rewards, dones, infos = [], [], [], []
    for k, env in enumerate(envs):
        observation, reward, terminated, truncated, info = env.step(actions[k])
        done = terminated or truncated
        info["TimeLimit.truncated"] = truncated and not terminated
        if done:
            info["terminal_observation"] = observation
            observation, reset_infos[k] = env.reset()
        observations.append(observation)
        rewards.append(reward)
        dones.append(done)
        infos.append(info)
    return (np.stack(observations), np.asarray(rewards, dtype=np.float32),
            np.asarray(dones, dtype=bool), infos, list(reset_infos))


def _query(envs: list[gym.Env], command: str, data: tuple[Any, ...],
           is_wrapped: Callable[[gym.Env, type], bool]) -> list[Any]:
    """Attribute access, method calls and wrapper checks on some of a block's environments."""
    indices = data[0]
    if command == "get_attr":
        return [envs[k].get_wrapper_attr(data[1]) for k in indices]
    if command == "set_attr":
        for k in indices:
            setattr(envs[k], data[1], data[2])
        return [None for _ in indices]
    if command == "env_method":
        name, args, kwargs = data[1:]
        return [envs[k].get_wrapper_attr(name)(*args, **kwargs) for k in indices]
    if command == "is_wrapped":
        return [is_wrapped(envs[k], data[1]) for k in indices]
    if command == "render":
        return [envs[k].render() for k in indices]
    raise ValueError(f"unknown worker command {command!r}")


def default_workers(n_envs: int) -> int:
    """One worker per available core, and never more workers than environments."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        cores = os.cpu_count() or 1
    return max(1, min(n_envs, cores))


class BatchedSubprocVecEnv(VecEnv):
    """``len(env_fns)`` environments in ``n_workers`` processes, a block of them per process.

    Parameters
    ----------
    env_fns
        One function per environment, each building it (as for ``SubprocVecEnv``).
    n_workers
        Worker processes; default :func:`default_workers` (one per core). Environment ``i``
        runs in worker ``i * n_workers // n_envs`` (contiguous, near-equal blocks).
    start_method
        ``multiprocessing`` start method; ``forkserver`` (the default) is safe after torch
        has started threads, ``fork`` is not.

    Raises
    ------
    ValueError
        If there are no environments, ``n_workers`` is not in ``1..len(env_fns)``, or the
        observation space is not a ``Box`` (observations are stacked into one array per
        block).
    WorkerError
        If an environment fails to build or raises during a call; the message is its
        traceback from the worker.
    """

    def __init__(self, env_fns: Sequence[Callable[[], gym.Env]], n_workers: int | None = None,
                 start_method: str = "forkserver") -> None:
        n_envs = len(env_fns)
        if n_envs < 1:
            raise ValueError("env_fns: need at least one environment")
        n_workers = default_workers(n_envs) if n_workers is None else n_workers
        if isinstance(n_workers, bool) or not isinstance(n_workers, int) or not (
                1 <= n_workers <= n_envs):
            raise ValueError(f"n_workers: expected an integer in 1..{n_envs} (the number of "
                             f"environments), got {n_workers!r}")
        self.waiting, self.closed = False, False
        bounds = [round(w * n_envs / n_workers) for w in range(n_workers + 1)]
        #: ``blocks[w]`` is the slice of environment indices worker ``w`` runs.
        self.blocks = [slice(bounds[w], bounds[w + 1]) for w in range(n_workers)]
        context = mp.get_context(start_method)
        self.remotes: list[Connection] = []
        self.processes: list[Any] = []
        for block in self.blocks:
            remote, work_remote = context.Pipe()
            process = context.Process(
                target=_worker, daemon=True,
                args=(work_remote, remote, CloudpickleWrapper(list(env_fns[block])),
                      os.getpid()))
            process.start()
            work_remote.close()
            self.remotes.append(remote)
            self.processes.append(process)
        try:
            # Every worker reports its spaces once built, or the error that stopped it.
            ready = self._receive_all(self.remotes)
        except BaseException:
            self.close()
            raise
        observation_space, action_space = ready[0]
        if not isinstance(observation_space, spaces.Box):
            self.close()
            raise ValueError(f"BatchedSubprocVecEnv stacks Box observations only, got "
                             f"{observation_space}; use vec_env: subproc for this environment")
        super().__init__(n_envs, observation_space, action_space)

    # -- stepping -------------------------------------------------------------------------

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        for remote, block in zip(self.remotes, self.blocks, strict=True):
            self._send(remote, ("step", actions[block]))
        self.waiting = True

    def step_wait(self) -> VecEnvStepReturn:
        self.waiting = False
        results = self._receive_all(self.remotes)
        observations, rewards, dones, infos, reset_infos = zip(*results, strict=True)
        self.reset_infos = [info for block in reset_infos for info in block]
        return (np.concatenate(observations), np.concatenate(rewards), np.concatenate(dones),
                [info for block in infos for info in block])

    def reset(self) -> VecEnvObs:
        for remote, block in zip(self.remotes, self.blocks, strict=True):
            indices = range(self.num_envs)[block]
            self._send(remote, ("reset", [(self._seeds[i], self._options[i]) for i in indices]))
        results = self._receive_all(self.remotes)
        self.reset_infos = [info for _, block in results for info in block]
        self._reset_seeds()
        self._reset_options()
        return np.concatenate([observations for observations, _ in results])

    # -- queries --------------------------------------------------------------------------

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return self._ask("get_attr", indices, attr_name)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        self._ask("set_attr", indices, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        return self._ask("env_method", indices, method_name, method_args, method_kwargs)

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper],
                       indices: VecEnvIndices = None) -> list[bool]:
        return self._ask("is_wrapped", indices, wrapper_class)

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            return [None for _ in range(self.num_envs)]
        return self._ask("render", None)

    def close(self) -> None:
        """Stop the workers; one that does not exit within :data:`CLOSE_TIMEOUT_S` is
        terminated (a worker killed or stuck mid-step must not hang the trainer's save)."""
        if self.closed:
            return
        self.closed = True
        for remote in self.remotes:
            try:
                remote.send(("close", None))
            except (OSError, BrokenPipeError):
                pass  # that worker is already gone
        for process in self.processes:
            process.join(CLOSE_TIMEOUT_S)
            if process.is_alive():
                process.terminate()
                process.join(CLOSE_TIMEOUT_S)
        for remote in self.remotes:
            remote.close()

    # -- plumbing -------------------------------------------------------------------------

    def _ask(self, command: str, indices: VecEnvIndices, *data: Any) -> list[Any]:
        """Send ``command`` to the workers holding ``indices``; results in ``indices``' order."""
        wanted = list(self._get_indices(indices))
        asked = []
        for remote, block in zip(self.remotes, self.blocks, strict=True):
            local = [i - block.start for i in wanted if block.start <= i < block.stop]
            if local:
                self._send(remote, (command, (local, *data)))
                asked.append((remote, [block.start + k for k in local]))
        replies = self._receive_all([remote for remote, _ in asked])
        results: dict[int, Any] = {}
        for (_, global_indices), reply in zip(asked, replies, strict=True):
            results.update(zip(global_indices, reply, strict=True))
        return [results[i] for i in wanted]

    @staticmethod
    def _send(remote: Connection, message: tuple[str, Any]) -> None:
        try:
            remote.send(message)
        except (BrokenPipeError, OSError):
            raise WorkerError("a worker process exited unexpectedly (killed, or out of "
                              "memory)") from None

    @staticmethod
    def _receive_all(remotes: Sequence[Connection]) -> list[Any]:
        """Every worker's reply, then the first error: each reply must be read, or the next
        call would read this call's leftovers."""
        replies, error = [], None
        for remote in remotes:
            try:
                ok, payload = remote.recv()
            except (EOFError, OSError):
                ok, payload = False, None
            if not ok and error is None:
                error = (WorkerError("a worker process exited unexpectedly (killed, or out of "
                                     "memory)") if payload is None else
                         WorkerError(f"an environment raised in a worker process:\n{payload}"))
            replies.append(payload)
        if error is not None:
            raise error
        return replies
