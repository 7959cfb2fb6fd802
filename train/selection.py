"""Pick a run's ``best/`` model over many seeded episodes, with a confidence interval.

The in-training evaluation (``eval_episodes``, 5 by default) cannot tell a policy that never
falls from one that falls in 5 % of episodes: with 5 episodes both usually show 0 falls.
:func:`select_best` evaluates the last ``last`` valid checkpoints, the final model and the
current ``best/`` on the same ``episodes`` seeded episodes (100 by default, in parallel
processes), and copies the one with the fewest falls (then the highest mean return) into
``best/``. The episodes are seeded from :data:`SELECTION_SEED` on: disjoint from the training
environments' seeds (``seed + rank``), the in-training evaluation's (``seed + 10000``) and
``python -m train eval``'s default (0, 1, ...), so a table made with ``eval`` afterwards is an
independent measurement, not the selection's own (optimistic) figure.

Each candidate's fall rate comes with its Wilson score 95 % interval; with 100 episodes 0 falls
gives [0, 3.7 %], which excludes a 5 % policy, and 5 falls [2.2 %, 11.2 %], which excludes
a 0 % one (with 5 episodes 0 falls gives [0, 43 %]). The table is written to
``select/selection.json`` and ``select/selection.csv`` in the run folder (atomically, in the
manifest) and the choice into ``meta.json`` (``best_selection``).

``python -m train select --run runs/walk_ppo`` runs it on any run folder; training runs it at
its end.
"""

from __future__ import annotations

import concurrent.futures
import csv
import dataclasses
import io
import json
import math
import multiprocessing as mp
import os
import signal
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from train import atomic, manifest, run_folder

#: Seed of the first selection episode (see the module docstring for why this one).
SELECTION_SEED = 1_000_000
#: z of a two-sided 95 % normal interval.
Z_95 = 1.959963984540054
#: Below this many policy steps in all (episodes x candidates x episode length) a selection
#: runs its episodes in this process: a worker process takes 5-15 s to start here (torch, SB3,
#: the env and its compiled kernels), about what 10,000-20,000 policy steps take in process.
POOL_MIN_STEPS = 20_000
SELECTION_JSON = "select/selection.json"
SELECTION_CSV = "select/selection.csv"


def wilson_interval(failures: int, trials: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (``z`` = 1.96: 95 %).

    ``(p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)`` with ``p = failures / n``.
    Unlike the normal approximation it stays inside [0, 1] and is not empty at 0 failures:
    its upper end is then ``z^2 / (n + z^2)``.

    Raises
    ------
    ValueError
        If ``trials < 1`` or ``failures`` is not in ``0..trials``.
    """
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ValueError(f"trials: expected an integer >= 1, got {trials!r}")
    if isinstance(failures, bool) or not isinstance(failures, int) or not (
            0 <= failures <= trials):
        raise ValueError(f"failures: expected an integer in 0..{trials}, got {failures!r}")
    n, p = float(trials), failures / trials
    denominator = 1.0 + z * z / n
    centre = (p + z * z / (2.0 * n)) / denominator
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4.0 * n * n)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)


@dataclasses.dataclass(frozen=True)
class Candidate:
    """A saved model of the run and its statistics file; ``name`` says which save it is."""

    name: str
    model: Path
    stats: Path
    timesteps: int


@dataclasses.dataclass(frozen=True)
class Result:
    """One candidate's figures over the selection episodes."""

    name: str
    timesteps: int
    episodes: int
    falls: int
    fall_rate: float
    fall_rate_ci95_low: float
    fall_rate_ci95_high: float
    mean_return: float
    forward_error_mps: float
    model: str

    @classmethod
    def from_episodes(cls, candidate: Candidate, folder: Path,
                      episodes: Sequence[dict[str, Any]]) -> Result:
        falls = sum(bool(e["fell"]) for e in episodes)
        low, high = wilson_interval(falls, len(episodes))
        return cls(candidate.name, candidate.timesteps, len(episodes), falls,
                   falls / len(episodes), low, high,
                   float(np.mean([e["episode_return"] for e in episodes])),
                   float(np.nanmean([e["vx_error_mps"] for e in episodes])),
                   candidate.model.relative_to(folder).as_posix())

    def sort_key(self) -> tuple[int, float]:
        """Fewest falls first, then the highest mean return."""
        return self.falls, -self.mean_return


def candidates(folder: str | Path, last: int) -> list[Candidate]:
    """The last ``last`` valid checkpoints, the final model and ``best/``, one per step count.

    Only pairs that match the manifest count (:func:`train.run_folder.valid_pair`).
    """
    folder = Path(folder)
    found: dict[int, Candidate] = {}
    steps = sorted((s for s in _checkpoint_steps(folder)), reverse=True)
    kept = 0
    for step in steps:
        if kept == last:
            break
        model, stats, _ = run_folder.checkpoint_files(folder, step)
        if run_folder.valid_pair(folder, model, stats, step):
            found[step] = Candidate(f"checkpoint {step}", model, stats, step)
            kept += 1
    for name, model, stats in (
            ("final", folder / run_folder.MODEL, folder / run_folder.VECNORMALIZE),
            ("best", folder / run_folder.BEST_MODEL, folder / "best" / run_folder.VECNORMALIZE)):
        if model.exists() and stats.exists() and run_folder.valid_pair(folder, model, stats):
            step = run_folder.model_timesteps(model)
            if step is not None and step not in found:
                found[step] = Candidate(name, model, stats, step)
    return [found[step] for step in sorted(found)]


def _checkpoint_steps(folder: Path) -> list[int]:
    steps = []
    for path in (folder / "checkpoints").glob("model_*_steps.zip"):
        step = path.name[len("model_"):-len("_steps.zip")]
        if step.isdigit():
            steps.append(int(step))
    return steps


def _episodes(model: str, env_id: str, env_kwargs: dict[str, Any], seed: int, count: int,
              seconds: float) -> list[dict[str, Any]]:
    """``count`` episodes of one saved model from ``seed`` on (run in a worker process)."""
    import torch

    from train.evaluate import evaluate
    from train.policy import load_policy

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # one process per core already
    try:
        policy = load_policy(model)
        stats = evaluate(policy, env_id, count, seed, seconds, env_kwargs=env_kwargs)
    finally:
        torch.set_num_threads(threads)  # a selection in the caller's process leaves it as found
    return [dataclasses.asdict(s) for s in stats]


class _StopState:
    """What :func:`stoppable_select_best`'s signal handler shares with :func:`select_best`
    (process-wide, as signals are): the signals received while it is installed, and whether a
    signal must only be recorded now (the workers are starting)."""

    def __init__(self) -> None:
        self.deferring = False
        self.received: list[int] = []


_STOP = _StopState()


def stoppable_select_best(folder: str | Path, *, last: int, episodes: int,
                          workers: int | None = None, verbose: bool = True,
                          hold_signals: bool = False, received: list[int] | None = None,
                          restore: dict[int, Any] | None = None) -> int | None:
    """:func:`select_best` that Ctrl-C and SIGTERM stop at once, its worker processes
    terminated, not waited for (a chunk of episodes takes minutes). Returns None when the
    selection ran to its end, or the number of the signal that stopped it.

    The selection only reads the run and writes its table last: a stop loses only the
    selection, which runs again on the next ``--resume`` or ``python -m train select``. A
    second signal is recorded, not raised (``timeout`` signals the process and then its group),
    as are signals after the end: with ``hold_signals`` (a command that exits next) they stay
    recorded-and-ignored afterwards, else the handlers of ``restore`` (default: those found
    here) come back. ``received`` is a caller's list of signals already recorded (a training
    run's, stopped by one just before: then nothing is selected); new ones are added to it.
    Outside the main thread (a Ray trial) no handler can be installed: :func:`select_best`.
    """
    if threading.current_thread() is not threading.main_thread():
        select_best(folder, last=last, episodes=episodes, workers=workers, verbose=verbose)
        return None
    got = [] if received is None else received
    finished, completed = [False], [False]  # no more raising; the table written

    def interrupt(signum: int, frame: object) -> None:
        got.append(signum)
        if len(got) == 1 and not _STOP.deferring and not finished[0]:
            raise KeyboardInterrupt(f"signal {signum}")

    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    for sig in previous:
        signal.signal(sig, interrupt)
    _STOP.received = got
    try:
        if not got:
            select_best(folder, last=last, episodes=episodes, workers=workers,
                        verbose=verbose)
            completed[0] = True
    except BaseException:
        # The handler's KeyboardInterrupt, or an error that a signal to the whole group
        # caused first (a worker killed: BrokenProcessPool): a stop. Anything else is raised.
        if not got:
            raise
    finally:
        finished[0] = True
        _STOP.received = []
        for sig, handler in (restore or previous).items():
            signal.signal(sig, (lambda signum, frame: got.append(signum))
                          if hold_signals and got else handler)
    # A signal after the table was written stops nothing: the selection is complete.
    return None if completed[0] or not got else got[0]


def _terminate_workers(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    """Stop ``pool``'s worker processes now (SIGTERM).

    ``ProcessPoolExecutor.terminate_workers`` where Python has it (3.14); before, the
    executor's own table of its processes. An executor, not ``multiprocessing.Pool``, because
    a worker that dies (the OOM killer) breaks the executor with ``BrokenProcessPool``, where a
    pool would wait forever for the lost chunk.
    """
    terminate = getattr(pool, "terminate_workers", None)
    if terminate is not None:
        terminate()
        return
    for process in list(getattr(pool, "_processes", {}).values()):
        if process.is_alive():
            process.terminate()


def select_best(folder: str | Path, last: int = 5, episodes: int = 100,
                workers: int | None = None, seed: int = SELECTION_SEED,
                verbose: bool = True) -> list[Result]:
    """Evaluate :func:`candidates` on ``episodes`` seeded episodes each, copy the best into
    ``best/`` and write the table; returns the results, best first.

    Parameters
    ----------
    folder
        The run folder.
    last
        How many of the newest valid checkpoints to consider (besides final and best).
    episodes
        Seeded episodes per candidate, the same seeds for every candidate.
    workers
        Processes running episodes; 1 runs them in this process. Default: one per core, or
        this process alone for a selection of fewer than :data:`POOL_MIN_STEPS` policy steps.
    seed
        Seed of the first episode.
    verbose
        Print the table.

    Raises
    ------
    FileNotFoundError
        If the folder has no config or no valid saved model.
    ValueError
        If ``last`` or ``episodes`` is below 1.
    """
    from train.batched_vec_env import default_workers
    from train.config import load_config

    folder = Path(folder)
    for name, value in (("last", last), ("episodes", episodes)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{name}: expected an integer >= 1, got {value!r}")
    if not (folder / run_folder.CONFIG).exists():
        raise FileNotFoundError(f"{folder}: not a run folder (no {run_folder.CONFIG})")
    manifest.check(folder, folder / run_folder.CONFIG)
    config = load_config(folder / run_folder.CONFIG)
    found = candidates(folder, last)
    if not found:
        raise FileNotFoundError(f"{folder}: no valid saved model to select from")
    env_kwargs = dict(config.env.kwargs)
    steps = env_kwargs.pop("max_episode_steps", None)
    if steps is None:
        import gymnasium

        steps = gymnasium.spec(config.env.id).max_episode_steps or 1000
    seconds = steps / float(env_kwargs.get("policy_hz", 50.0))
    if workers is None:
        small = episodes * len(found) * steps < POOL_MIN_STEPS
        workers = 1 if small else default_workers(episodes * len(found))
    chunks = [(c, start, count) for c in found
              for start, count in _split(seed, episodes, max(1, workers))]
    jobs = [(str(c.model), config.env.id, env_kwargs, start, count, seconds)
            for c, start, count in chunks]
    if workers == 1:
        outputs = [_episodes(*job) for job in jobs]
    else:
        from train.batched_vec_env import exit_with

        # Each worker ends itself when this process is gone (a SIGKILL cleans nothing up: its
        # orphans lingered, blocked on their queue, for as long as we looked).
        pool = concurrent.futures.ProcessPoolExecutor(
            workers, mp_context=mp.get_context("forkserver"), initializer=exit_with,
            initargs=(os.getpid(),))
        try:
            # map() submits every chunk, starting the workers; a process started but not yet
            # in the executor's table could not be terminated, so a stop waits for map().
            _STOP.deferring = True
            try:
                pending = pool.map(_episodes, *zip(*jobs, strict=True))
            finally:
                _STOP.deferring = False
            if _STOP.received:
                raise KeyboardInterrupt(f"signal {_STOP.received[0]}")
            outputs = list(pending)
        except BaseException:
            # Ctrl-C or SIGTERM (train.train.stoppable_selection), or a failed chunk: the
            # running chunks, minutes of episodes each, are not waited for.
            _terminate_workers(pool)
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
    per_candidate: dict[str, list[dict[str, Any]]] = {c.name: [] for c in found}
    for (candidate, _, _), output in zip(chunks, outputs, strict=True):
        per_candidate[candidate.name].extend(output)
    results = sorted((Result.from_episodes(c, folder, per_candidate[c.name]) for c in found),
                     key=Result.sort_key)
    winner = next(c for c in found if c.name == results[0].name)
    _write(folder, results, winner, seed)
    if verbose:
        print(format_table(results, seed))
    return results


def covers(folder: str | Path, steps: int) -> bool:
    """Whether the folder's selection table (``select/selection.json``, checked against the
    manifest) evaluated a model saved at ``steps`` or later, and ``best/`` holds its winner.

    A run killed after its last save but before (or during) its end-of-training selection has
    a model at its budget and no table, or an older table from before a resume; the caller
    then runs the selection again.
    """
    folder = Path(folder)
    table = folder / SELECTION_JSON
    if not table.exists() or not manifest.matches(folder, table):
        return False
    try:
        data = json.loads(table.read_text())
        rows = data["candidates"]
        newest = max(int(row["timesteps"]) for row in rows)
        chosen = next(int(row["timesteps"]) for row in rows if row["name"] == data["chosen"])
    except (OSError, ValueError, KeyError, TypeError, StopIteration):
        return False
    # best/ must hold the table's winner: a copy that failed after the table was written
    # (an older table, a newer copy) does not count.
    best = (folder / run_folder.BEST_MODEL, folder / "best" / run_folder.VECNORMALIZE)
    return newest >= steps and run_folder.valid_pair(folder, *best, chosen)


def is_complete(folder: str | Path, config: Any) -> bool:
    """Whether a run folder is trained to ``config.total_timesteps`` and, where the config asks
    for it (``select_episodes > 0``), its ``best/`` was selected after the last save.

    What a study or grid trial checks before it leaves a folder alone: a kill between the
    final save and the selection must not leave a trial that counts as done without its
    selection.
    """
    folder = Path(folder)
    if not (folder / run_folder.CONFIG).exists():
        return False
    point = run_folder.resume_point(folder)
    if point is None or point[2] < config.total_timesteps:
        return False
    return config.select_episodes <= 0 or covers(folder, point[2])


def _split(seed: int, episodes: int, parts: int) -> list[tuple[int, int]]:
    """``(first seed, count)`` of ``parts`` near-equal consecutive blocks of the episodes."""
    bounds = [round(k * episodes / parts) for k in range(parts + 1)]
    return [(seed + bounds[k], bounds[k + 1] - bounds[k]) for k in range(parts)
            if bounds[k + 1] > bounds[k]]


def install_best(folder: Path, model: Path, stats: Path) -> None:
    """Copy ``model`` and its ``stats`` (files of run ``folder``) into its ``best/``, each
    atomic and in the manifest; nothing to do when ``model`` is ``best/``'s already."""
    best_model = folder / run_folder.BEST_MODEL
    best_stats = best_model.with_name(run_folder.VECNORMALIZE)
    if Path(model) == best_model:
        return
    # Statistics first, then the model: a kill in between leaves a pair whose step counts
    # differ, which valid_pair refuses, never a model with the wrong statistics.
    atomic.write_bytes(best_stats, Path(stats).read_bytes())
    manifest.record(folder, best_stats)
    atomic.write_bytes(best_model, Path(model).read_bytes())
    manifest.record(folder, best_model)


def _write(folder: Path, results: list[Result], winner: Candidate, seed: int) -> None:
    """The winner into ``best/``, the choice into ``meta.json``, then the table (JSON, CSV);
    each file atomic and in the manifest.

    The table comes last because it is what marks the selection done (:func:`covers`): a
    kill before it leaves a run whose selection runs again, never a table whose winner is not
    in ``best/``.
    """
    install_best(folder, winner.model, winner.stats)
    best = results[0]
    run_folder.write_meta(folder, best_selection={
        "source": best.name, "timesteps": best.timesteps, "episodes": best.episodes,
        "falls": best.falls, "fall_rate_ci95": [best.fall_rate_ci95_low,
                                                best.fall_rate_ci95_high],
        "mean_return": best.mean_return, "first_seed": seed})
    rows = [dataclasses.asdict(r) for r in results]
    summary = {"seed": seed, "episodes": results[0].episodes, "criterion":
               "fewest falls, then highest mean return", "chosen": results[0].name,
               "candidates": rows}
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    atomic.write_text(folder / SELECTION_CSV, text.getvalue())
    atomic.write_text(folder / SELECTION_JSON, json.dumps(summary, indent=2) + "\n")
    manifest.record(folder, folder / SELECTION_JSON, folder / SELECTION_CSV)


def format_table(results: Sequence[Result], seed: int) -> str:
    """One line per candidate, best first."""
    lines = [f"selection over {results[0].episodes} episodes (seeds {seed}..."
             f"{seed + results[0].episodes - 1}); fall rate with its Wilson 95 % interval",
             f"{'candidate':<22} {'steps':>10} {'falls':>7} {'fall rate 95 % CI':>22} "
             f"{'return':>9} {'fwd err':>8}"]
    for k, r in enumerate(results):
        interval = (f"{100 * r.fall_rate:4.1f} % [{100 * r.fall_rate_ci95_low:4.1f}, "
                    f"{100 * r.fall_rate_ci95_high:4.1f}]")
        lines.append(f"{r.name:<22} {r.timesteps:>10,} {r.falls:>3}/{r.episodes:<3} "
                     f"{interval:>22} {r.mean_return:9.1f} {r.forward_error_mps:8.3f}"
                     + ("  <- best/" if k == 0 else ""))
    return "\n".join(lines)
