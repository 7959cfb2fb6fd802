"""BatchedSubprocVecEnv: the same transitions as DummyVecEnv, errors carried back, clean exits."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from train.batched_vec_env import BatchedSubprocVecEnv, WorkerError, default_workers
from train.config import EnvConfig
from train.envs import make_env_fn, make_vec_env

#: Short episodes, so that a few dozen steps include automatic resets.
STAND = EnvConfig(id="BonnieStand-v1", n_envs=5, vec_env="batched",
                  kwargs={"max_episode_steps": 7})


def test_same_transitions_as_dummy_vec_env() -> None:
    functions = [make_env_fn(STAND, 3, rank) for rank in range(STAND.n_envs)]
    batched = BatchedSubprocVecEnv(functions, n_workers=2)
    dummy = DummyVecEnv(functions)
    try:
        assert [b.stop - b.start for b in batched.blocks] == [2, 3]  # near-equal blocks
        batched.seed(3)
        dummy.seed(3)
        np.testing.assert_array_equal(batched.reset(), dummy.reset())
        rng = np.random.default_rng(0)
        resets = 0
        for _ in range(16):
            actions = rng.uniform(-0.3, 0.3, (STAND.n_envs, *dummy.action_space.shape))
            got, want = batched.step(actions), dummy.step(actions)
            for a, b in zip(got[:3], want[:3], strict=True):
                np.testing.assert_array_equal(a, b)
            for info_a, info_b in zip(got[3], want[3], strict=True):
                assert info_a.keys() == info_b.keys()
                assert info_a["TimeLimit.truncated"] == info_b["TimeLimit.truncated"]
                if "terminal_observation" in info_b:
                    resets += 1
                    np.testing.assert_array_equal(info_a["terminal_observation"],
                                                  info_b["terminal_observation"])
        assert resets >= STAND.n_envs  # every environment went through an automatic reset
        assert batched.get_attr("spec", [4, 0])[0].max_episode_steps == 7
        assert batched.env_is_wrapped(Monitor) == [True] * STAND.n_envs
        assert batched.env_method("get_episode_rewards", indices=[1, 3]) == \
            dummy.env_method("get_episode_rewards", indices=[1, 3])
    finally:
        batched.close()
        dummy.close()
    assert not any(process.is_alive() for process in batched.processes)


def test_an_environment_error_names_its_cause() -> None:
    venv = make_vec_env(STAND, 0)
    try:
        assert isinstance(venv, BatchedSubprocVecEnv)
        with pytest.raises(WorkerError, match="no_such_method"):
            venv.env_method("no_such_method")
        venv.reset()  # the workers still serve after an error
    finally:
        venv.close()


def test_a_killed_worker_raises_instead_of_hanging() -> None:
    venv = make_vec_env(STAND, 0)
    venv.reset()
    venv.processes[0].kill()
    venv.processes[0].join()
    with pytest.raises(WorkerError, match="exited unexpectedly"):
        venv.step(np.zeros((STAND.n_envs, *venv.action_space.shape)))
    venv.close()
    assert not any(process.is_alive() for process in venv.processes)


@pytest.mark.parametrize("workers", [0, 6, 1.5, True])
def test_worker_counts_are_checked(workers: object) -> None:
    functions = [make_env_fn(STAND, 0, rank) for rank in range(STAND.n_envs)]
    with pytest.raises(ValueError, match="n_workers"):
        BatchedSubprocVecEnv(functions, n_workers=workers)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"env\.n_workers"):
        EnvConfig(n_envs=2, vec_env="batched", n_workers=3)


def test_default_workers_never_exceed_the_environments() -> None:
    assert default_workers(1) == 1
    assert 1 <= default_workers(1000) <= 1000


def test_trainer_alive_tells_running_from_dead_and_zombie_processes() -> None:
    import os
    import subprocess
    import time

    from train.batched_vec_env import _trainer_alive

    assert _trainer_alive(os.getpid())
    child = subprocess.Popen(["sleep", "0"])
    time.sleep(0.5)  # exited, not yet reaped: a zombie
    assert not _trainer_alive(child.pid)
    child.wait()
    assert not _trainer_alive(child.pid)


_STUCK_WORKER = """
import multiprocessing as mp, os, sys, threading, time
from train.batched_vec_env import _watch_trainer

def stuck(trainer):
    threading.Thread(target=_watch_trainer, args=(trainer, 0.05), daemon=True).start()
    threading.Event().wait()  # blocked for good, as a worker caught mid start-up was

if __name__ == "__main__":
    worker = mp.get_context("forkserver").Process(target=stuck, args=(os.getpid(),))
    worker.start()
    print(worker.pid, flush=True)
    time.sleep(60)
"""


def test_a_worker_blocked_at_start_up_ends_when_its_trainer_is_killed(tmp_path) -> None:
    """SIGKILL the trainer: its forkserver worker, blocked before it could see the closed pipe,
    is gone within seconds (it and its forkserver used to linger)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    script = tmp_path / "trainer.py"
    script.write_text(_STUCK_WORKER)
    repo = str(Path(__file__).resolve().parents[2])
    trainer = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True,
                               cwd=repo, env={**os.environ, "PYTHONPATH": repo})
    worker = int(trainer.stdout.readline())
    os.kill(trainer.pid, signal.SIGKILL)
    trainer.wait()
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        try:
            os.kill(worker, 0)
        except ProcessLookupError:
            break
        with open(f"/proc/{worker}/stat") as stat:
            if stat.read().rsplit(")", 1)[1].split()[0] == "Z":
                break  # exited; its forkserver reaps it
        time.sleep(0.05)
    else:
        os.kill(worker, signal.SIGKILL)
        raise AssertionError("the worker outlived its trainer by 10 s")
