"""Real SIGKILLs, during each kind of file write and at random moments: the run folder stays
readable, and ``--resume`` finishes the run from the newest complete save.

The killed trainer is a subprocess running ``python -m train train``; for the write-kills it
writes half of the chosen file's temporary copy and then SIGKILLs itself, as a process killed
in the middle of ``write`` would leave it.
"""

from __future__ import annotations

import json
import os
import random
import selectors
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from train import manifest, run_folder, selection
from train.config import load_config
from train.policy import load_policy
from train.train import train

REPO = Path(__file__).resolve().parents[2]
EVERY = 64
TOTAL = 192
CONFIG = {
    "name": "kill", "algo": "ppo", "total_timesteps": TOTAL, "seed": 0,
    "env": {"id": "BonnieStand-v1", "n_envs": 1, "vec_env": "dummy",
            "kwargs": {"max_episode_steps": 20}},
    "algo_kwargs": {"n_steps": 32, "batch_size": 32, "n_epochs": 1},
    "policy_kwargs": {"net_arch": [16, 16]},
    "checkpoint_every": EVERY, "eval_every": EVERY, "eval_episodes": 1, "select_episodes": 2,
}
#: The child: ``python -c RUNNER PATTERN NTH ARGV...``; kills itself in the NTH write of a file
#: whose path matches PATTERN (none: runs normally), or sends itself SIGTERM when the
#: environments are being built (PATTERN ``startup``), or (PATTERN ``term:REGEX``) sends itself
#: SIGTERM before every write matching REGEX and once more at exit, or (PATTERN
#: ``select:starting`` / ``select:running``) sends itself SIGTERM in the end-of-training
#: selection as its worker pool starts (inside ``map``, which submits every chunk) or as it
#: first waits for a chunk the workers are running, and once more at exit. At those points, not
#: after a delay: a selection faster than the delay would end before the signal (flaky in CI).
RUNNER = """
import atexit, os, re, signal, sys
from pathlib import Path
from train import atomic
import train.train as trainer
from train.__main__ import main
pattern, nth = sys.argv[1], int(sys.argv[2])
original_write, original_envs = atomic.write_bytes, trainer.make_vec_env
seen = 0
if pattern.startswith(("term:", "select:")):
    atexit.register(os.kill, os.getpid(), signal.SIGTERM)
if pattern.startswith("select:"):
    import concurrent.futures
    from train import selection
    original_select, original_pool = selection.select_best, concurrent.futures.ProcessPoolExecutor
    def select_best(*args, **kwargs):
        kwargs["workers"] = 2  # a selection this small would otherwise run in process
        return original_select(*args, **kwargs)
    class Pool(original_pool):
        def map(self, *args, **kwargs):
            results = super().map(*args, **kwargs)
            if pattern == "select:starting":
                os.kill(os.getpid(), signal.SIGTERM)
                return results
            def waiting():
                os.kill(os.getpid(), signal.SIGTERM)
                yield from results
            return waiting()
    selection.select_best, concurrent.futures.ProcessPoolExecutor = select_best, Pool
def write_bytes(path, data):
    global seen
    path = Path(path)
    if pattern.startswith("term:"):
        if re.search(pattern[5:], path.as_posix()):
            os.kill(os.getpid(), signal.SIGTERM)
    elif pattern not in ("", "startup") and not pattern.startswith("select:") \
            and re.search(pattern, path.as_posix()):
        seen += 1
        if seen == nth:
            temporary = path.with_name(f".{path.name}{atomic.TEMPORARY_MARK}{os.getpid()}")
            with open(temporary, "wb") as handle:
                handle.write(data[: len(data) // 2])
            os.kill(os.getpid(), signal.SIGKILL)
    original_write(path, data)
def make_vec_env(*args, **kwargs):
    if pattern == "startup":
        os.kill(os.getpid(), signal.SIGTERM)
    return original_envs(*args, **kwargs)
atomic.write_bytes = write_bytes
trainer.make_vec_env = make_vec_env
from train.__main__ import _exit
_exit(main(sys.argv[3:]))
"""


def _start(tmp_path: Path, pattern: str = "", nth: int = 1,
           data: dict | None = None) -> tuple[subprocess.Popen, Path]:
    config = tmp_path / "kill.yaml"
    config.write_text(yaml.safe_dump(data or CONFIG))
    folder = tmp_path / "run"
    process = subprocess.Popen(
        [sys.executable, "-c", RUNNER, pattern, str(nth), "train", "--config", str(config),
         "--run-dir", str(folder), "--no-progress"],
        cwd=REPO, env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")},
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    return process, folder


def _assert_readable(folder: Path) -> None:
    """Every JSON and YAML file parses; every file the manifest vouches for loads."""
    for name in (run_folder.META, manifest.MANIFEST):
        if (folder / name).exists():
            assert isinstance(json.loads((folder / name).read_text()), dict), name
    if (folder / run_folder.CONFIG).exists():
        assert yaml.safe_load((folder / run_folder.CONFIG).read_text())["name"] == "kill"
    history = folder / run_folder.EVALUATIONS
    if manifest.matches(folder, history):
        with np.load(history, allow_pickle=False) as data:
            assert len(data["timesteps"]) == len(data["results"])


def _read_to_eof(stream: Any, seconds: float) -> str:
    """Everything ``stream`` (a pipe) delivers until its end of file, which must come within
    ``seconds``."""
    chunks, deadline = [], time.monotonic() + seconds
    with selectors.DefaultSelector() as selector:
        selector.register(stream, selectors.EVENT_READ)
        while True:
            left = deadline - time.monotonic()
            assert left > 0, "the pipe stayed open: a process that holds it outlived the command"
            if selector.select(left):
                chunk = os.read(stream.fileno(), 65536)
                if not chunk:
                    return b"".join(chunks).decode(errors="replace")
                chunks.append(chunk)


def _resume_and_finish(folder: Path) -> None:
    model = train(None, folder, resume=True, progress_bar=False)  # type: ignore[arg-type]
    assert model.num_timesteps >= TOTAL
    assert run_folder.resume_point(folder)[2] == model.num_timesteps
    assert load_policy(folder).model.num_timesteps == model.num_timesteps


@pytest.mark.parametrize(("pattern", "nth", "kept"), [
    (r"checkpoints/model_\d+_steps\.zip$", 2, EVERY),  # the second checkpoint's model
    (r"model_vecnormalize_\d+_steps\.npz$", 2, EVERY),  # ... its statistics
    (r"/meta\.json$", 3, 0),
    (r"/manifest\.json$", 6, 0),
    (r"eval/evaluations\.npz$", 2, EVERY),
    (r"best/best_model\.zip$", 1, 0),
    (r"run/model\.zip$", 1, TOTAL - EVERY),  # the final save
])
def test_a_kill_during_a_write_loses_at_most_one_interval(tmp_path: Path, pattern: str,
                                                          nth: int, kept: int) -> None:
    process, folder = _start(tmp_path, pattern, nth)
    assert process.wait(timeout=240) == -signal.SIGKILL, process.stderr.read().decode()[-2000:]
    assert list(folder.rglob(".*.tmp-*")), "the kill left no half-written file"
    _assert_readable(folder)
    point = run_folder.resume_point(folder)
    assert (point[2] if point else 0) >= kept
    _resume_and_finish(folder)


def test_a_kill_while_the_config_is_written_leaves_a_fresh_start(tmp_path: Path) -> None:
    process, folder = _start(tmp_path, r"/config\.yaml$", 1)
    assert process.wait(timeout=240) == -signal.SIGKILL
    assert not (folder / run_folder.CONFIG).exists()
    process, folder = _start(tmp_path)  # no FileExistsError: there is no run yet
    assert process.wait(timeout=240) == 0, process.stderr.read().decode()[-2000:]
    assert run_folder.resume_point(folder)[2] == TOTAL


def test_sigterm_during_start_up_leaves_a_resumable_folder(tmp_path: Path) -> None:
    process, folder = _start(tmp_path, "startup")
    assert process.wait(timeout=240) == 128 + signal.SIGTERM, process.stderr.read().decode()
    assert (folder / run_folder.CONFIG).exists() and run_folder.resume_point(folder) is None
    _resume_and_finish(folder)  # starts again from the config


def test_signals_during_and_after_the_save_change_nothing(tmp_path: Path) -> None:
    """SIGTERM at the first checkpoint stops the run; a second one as the final save writes
    its model and a third at exit (``timeout`` signals the process and then its group; a
    scheduler repeats itself) are held: the process still exits with 128 + SIGTERM, not as
    killed, and the save it was making is complete."""
    process, folder = _start(tmp_path, r"term:(checkpoints/model_\d+_steps|run/model)\.zip$")
    assert process.wait(timeout=240) == 128 + signal.SIGTERM, process.stderr.read().decode()
    _assert_readable(folder)
    steps = run_folder.read_meta(folder)["timesteps"]
    assert steps >= EVERY and run_folder.resume_point(folder)[2] == steps
    assert load_policy(folder).model.num_timesteps == steps
    _resume_and_finish(folder)


@pytest.mark.parametrize("moment", ["starting", "running"])
def test_sigterm_during_the_selection_stops_it_and_resume_selects(tmp_path: Path,
                                                                  moment: str) -> None:
    """SIGTERM as the end-of-training selection's workers start or while they evaluate: the
    selection stops (no wait for its chunks), the command exits 128 + SIGTERM with a message
    and no traceback (a second signal at exit held), the trained run is intact without a
    selection, and ``--resume`` runs the selection."""
    process, folder = _start(tmp_path, f"select:{moment}")
    status = process.wait(timeout=240)
    # Every worker of the selection's pool holds the command's stderr: its end of file says
    # that none outlived the command (the old code's orphans held it open for minutes).
    stderr = _read_to_eof(process.stderr, 60.0)
    assert status == 128 + signal.SIGTERM, stderr[-2000:]
    assert "Traceback" not in stderr
    _assert_readable(folder)
    assert run_folder.resume_point(folder)[2] == TOTAL
    config = load_config(folder / run_folder.CONFIG)
    assert not selection.is_complete(folder, config)
    _resume_and_finish(folder)
    assert selection.is_complete(folder, config)


def test_a_signal_stops_a_study_with_128_plus_the_signal(tmp_path: Path) -> None:
    """``python -m train study`` stopped by SIGTERM at a trial's first checkpoint: the trial
    saves, the study exits 128 + SIGTERM with a message (no traceback), and the same command
    then finishes the trial from where it stopped."""
    config = tmp_path / "kill.yaml"
    config.write_text(yaml.safe_dump(CONFIG))
    study = tmp_path / "tiny.yaml"
    study.write_text(yaml.safe_dump({"name": "tiny", "configs": [str(config)], "seeds": [0],
                                     "runs_dir": str(tmp_path / "runs")}))
    argv = [sys.executable, "-c", RUNNER, r"term:checkpoints/model_\d+_steps\.zip$", "1",
            "study", "--config", str(study)]
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    stopped = subprocess.run(argv, cwd=REPO, env=env, capture_output=True, text=True,
                             timeout=240)
    assert stopped.returncode == 128 + signal.SIGTERM, stopped.stderr[-2000:]
    assert "stopped by signal 15" in stopped.stdout and "Traceback" not in stopped.stderr
    folder = tmp_path / "runs" / "tiny" / "kill_seed=0"
    steps = run_folder.read_meta(folder)["timesteps"]
    assert 0 < steps < TOTAL and run_folder.resume_point(folder)[2] == steps
    argv[3] = ""  # no more signals
    finished = subprocess.run(argv, cwd=REPO, env=env, capture_output=True, text=True,
                              timeout=240)
    assert finished.returncode == 0, finished.stderr[-2000:]
    assert run_folder.resume_point(folder)[2] == TOTAL


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sigkill_at_a_random_moment(tmp_path: Path, seed: int) -> None:
    process, folder = _start(tmp_path)
    # Here the child trained from about 6 s after its start and finished at about 9 s.
    deadline = time.monotonic() + random.Random(seed).uniform(5.0, 9.0)
    while time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.05)
    before = run_folder.latest_checkpoint(folder) if folder.exists() else None
    process.kill()
    process.wait(timeout=60)
    _assert_readable(folder)
    point = run_folder.resume_point(folder) if folder.exists() else None
    if before is not None:  # nothing that was complete before the kill is lost
        assert point is not None and point[2] >= before[2]
    if (folder / run_folder.CONFIG).exists():
        _resume_and_finish(folder)


def _descendants(pid: int) -> set[int]:
    """Process ids below ``pid`` (children, grandchildren, ...), read from ``/proc``."""
    parents: dict[int, int] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue  # exited while we looked
        parents[int(stat.parent.name)] = int(fields[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {child for child, parent in parents.items() if parent in frontier}
        found |= frontier
    return found


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_a_killed_trainer_leaves_no_batched_workers(tmp_path: Path) -> None:
    data = {**CONFIG, "env": {**CONFIG["env"], "n_envs": 4, "vec_env": "batched",
                              "n_workers": 2},
            "algo_kwargs": {**CONFIG["algo_kwargs"], "n_steps": 16}}
    process, folder = _start(tmp_path, data=data)
    deadline = time.monotonic() + 120
    while run_folder.latest_checkpoint(folder) is None and process.poll() is None:
        assert time.monotonic() < deadline, "no checkpoint within 120 s"
        time.sleep(0.05)
    workers = _descendants(process.pid)
    assert len(workers) >= 2  # the forkserver and its two workers, at least the workers
    process.kill()
    process.wait(timeout=60)
    deadline = time.monotonic() + 20
    while any(Path(f"/proc/{pid}").exists() for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    alive = [pid for pid in workers if Path(f"/proc/{pid}").exists()
             and Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"]
    assert not alive, f"workers outlived the killed trainer: {alive}"
    _resume_and_finish(folder)


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_a_killed_selection_leaves_no_workers(smoke_run: tuple, tmp_path: Path) -> None:
    """``python -m train select`` SIGKILLed while its workers run episodes: they end
    themselves within seconds instead of lingering blocked on their queue."""
    folder = tmp_path / "run"
    shutil.copytree(smoke_run[0], folder)
    process = subprocess.Popen(
        [sys.executable, "-m", "train", "select", "--run", str(folder), "--episodes", "400",
         "--workers", "2"], cwd=REPO,
        env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")},
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    workers: set[int] = set()
    while len(workers) < 3 and process.poll() is None:  # the forkserver and two workers
        assert time.monotonic() < deadline, "the selection's workers did not start"
        time.sleep(0.2)
        workers = {pid for pid in _descendants(process.pid)
                   if "resource_tracker" not in _cmdline(pid)}
    time.sleep(2.0)  # the workers are in their episodes now
    process.kill()
    process.wait(timeout=60)
    deadline = time.monotonic() + 20
    while any(_running(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    alive = [pid for pid in workers if _running(pid)]
    assert not alive, f"workers outlived the killed selection: {alive}"


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace")
    except OSError:
        return ""


def _running(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False
