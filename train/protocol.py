"""The walking-envelope evaluation protocol: groups of seeded episodes, one table.

``python -m train eval --protocol envelope (--onnx F | --policy P | --scripted walk)`` runs
every group of :data:`PROTOCOLS` ``["envelope"]`` and prints one row per group. A group fixes
what an episode meets (terrain, friction, a push) and how its command is drawn; the command is
held for the whole episode (no resampling), as a user holding a joystick would, and approached
from standstill at the env's ``command_rate_limit`` (1 m/s^2, 1 m/s^2, 2 rad/s^2 by default):
the joystick filter :class:`wbc.deploy.PolicyRunner` puts between the operator and the policy on
the robot (:mod:`wbc.locomotion.command_filter`), and the one training's drawn commands go
through. ``ramp=False`` (``--no-ramp``) switches the command on at the first step instead, a
step from standing to, say, 1.2 m/s that neither the robot nor training ever sees.

- ``commands``: flat ground, forward -0.5..1.2 m/s, lateral +-0.4 m/s, yaw +-1.2 rad/s.
- ``push 8 N s`` / ``push 12 N s``: walking at 0.5 m/s on flat ground, one push of that impulse
  over 0.1 s at 5 s, from evenly spaced directions around the robot (episode ``k`` of ``n``
  from ``360 k / n`` degrees in the heading frame).
- ``friction``: foot friction drawn from 0.4..1.2, commands from the ``commands`` group's
  ranges.
- ``rough``, ``slope``, ``steps``: that terrain (:mod:`bonnie_env.terrain`), commands up to
  0.6 m/s forward (-0.3..0.6), +-0.2 m/s lateral, +-0.6 rad/s yaw.

Foot friction is drawn from 0.7..1.2 (v1's range) in every group but ``friction``, and the
id's own random pushes are off; mass and motor randomization are the id's.

``python -m train eval --protocol task`` has one group, ``task``: the id's own episodes at full
difficulty, as training draws them at the end of its curriculum and the end-of-training
selection evaluates them (its commands drawn and resampled, its pushes, friction range and
terrain mixture), on seeds ``seed, seed + 1, ...`` where the selection's start at 1,000,000: an
independent measurement of the model the selection chose on its own episodes.

``--protocol deploy`` has one group, ``walk 0.5 m/s``: the episodes of ``python -m train
deploy`` (0.5 m/s held, flat ground, no pushes, friction 0.7..1.2) in one process, the
in-process column beside the process-boundary runs.

Episode ``k`` of a group uses seed ``seed + k`` and draws its command from a generator seeded
with ``(seed + k, group index)``, so every policy meets the same episodes. The fall rate comes
with its Wilson 95 % interval: with 100 episodes 0 falls is [0, 3.7 %] and 5 falls [2.2, 11 %].
Episodes run in ``workers`` processes.
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

#: (low, high) of vx (m/s), vy (m/s), wz (rad/s) commands.
CommandRanges = tuple[tuple[float, float], tuple[float, float], tuple[float, float]]

_FULL: CommandRanges = ((-0.5, 1.2), (-0.4, 0.4), (-1.2, 1.2))
_TERRAIN: CommandRanges = ((-0.3, 0.6), (-0.2, 0.2), (-0.6, 0.6))
_WALK_05: CommandRanges = ((0.5, 0.5), (0.0, 0.0), (0.0, 0.0))


@dataclasses.dataclass(frozen=True)
class Group:
    """One row of the protocol.

    Attributes
    ----------
    name
        Row label.
    commands
        Uniform ranges the held command is drawn from; None: the id's own commands (drawn and
        resampled as in training).
    env_kwargs
        Keyword arguments of the environment for this group (on top of the id's).
    push_ns
        Impulse of the one push (N s), 0 for none.
    push_at_s
        When it comes (s).
    """

    name: str
    commands: CommandRanges | None
    env_kwargs: dict[str, Any]
    push_ns: float = 0.0
    push_at_s: float = 5.0


#: Pushes, terrain and friction are the group's alone: the id's random pushes are off in every
#: group, and foot friction is v1's range (0.7..1.2) but in the friction group. Mass and motor
#: randomization are the id's.
_QUIET = {"push_interval_s": None, "friction_range": (0.7, 1.2)}

#: The protocols by name.
PROTOCOLS: dict[str, tuple[Group, ...]] = {
    "envelope": (
        Group("commands", _FULL, {**_QUIET, "terrain": "flat"}),
        Group("push 8 N s", _WALK_05, {**_QUIET, "terrain": "flat", "push_duration_s": 0.1},
              push_ns=8.0),
        Group("push 12 N s", _WALK_05, {**_QUIET, "terrain": "flat", "push_duration_s": 0.1},
              push_ns=12.0),
        Group("friction", _FULL, {**_QUIET, "terrain": "flat", "friction_range": (0.4, 1.2)}),
        Group("rough", _TERRAIN, {**_QUIET, "terrain": "rough"}),
        Group("slope", _TERRAIN, {**_QUIET, "terrain": "slope"}),
        Group("steps", _TERRAIN, {**_QUIET, "terrain": "steps"}),
    ),
    "task": (Group("task", None, {}),),
    # The process-boundary runs' episodes (python -m train deploy: 0.5 m/s held, flat, no
    # pushes, the simulator's friction range) in one process, the column beside them.
    "deploy": (Group("walk 0.5 m/s", _WALK_05, {**_QUIET, "terrain": "flat"}),),
}


@dataclasses.dataclass(frozen=True)
class PolicySpec:
    """What to evaluate, as a worker process can load it: ``kind`` is ``"onnx"``,
    ``"policy"`` (a run or shipped-policy folder) or ``"scripted"``; ``path`` the file, the
    folder or the scripted behaviour."""

    kind: str
    path: str
    trust_pickle: bool = False


@dataclasses.dataclass
class EpisodeResult:
    """One episode of a group: whether it fell, its tracking errors after the first second
    (NaN when it fell in it) and its length (s).

    ``*_error_*`` are the mean absolute errors of the instantaneous velocity (the gait's
    sway and yaw wobble within each step count); ``*_mean_error_*`` the absolute error of
    the mean velocity, ``|mean(command - measured)|``: whether the robot goes, on average,
    where and as fast as it is told.
    """

    fell: bool
    vx_error_mps: float
    vy_error_mps: float
    wz_error_radps: float
    length_s: float
    vx_mean_error_mps: float = math.nan
    wz_mean_error_radps: float = math.nan
    #: What the episode met, so a table's falls can be traced to their conditions: its seed,
    #: the held command (forward m/s, lateral m/s, yaw rad/s; None for the id's own episodes)
    #: and the push's direction (rad from the heading, counter-clockwise: 0 from behind,
    #: pushing forward, pi/2 pushing to the left; None without a push).
    seed: int = -1
    command: tuple[float, float, float] | None = None
    push_angle_rad: float | None = None


def wilson_interval(successes: int, trials: int,
                    z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default)."""
    if trials <= 0:
        raise ValueError(f"trials: expected a positive count, got {trials}")
    if not 0 <= successes <= trials:
        raise ValueError(f"successes: expected 0..{trials}, got {successes}")
    p = successes / trials
    denominator = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denominator
    # At k = 0 (k = n) the bound is 0 (1) exactly; the formula leaves round-off there.
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == trials else min(1.0, centre + half)
    return low, high


def episode_command(group_index: int, seed: int, ranges: CommandRanges) -> np.ndarray:
    """The held command of the episode seeded ``seed`` in group ``group_index``."""
    # The salt keeps every group's stream apart from the env's own default_rng(seed) (its
    # randomization): SeedSequence drops trailing zeros, so [seed, 0] alone would be that very
    # stream, and group 0's commands would rise and fall with its friction and masses.
    rng = np.random.default_rng([seed, group_index, _COMMAND_SALT])
    return np.array([rng.uniform(low, high) for low, high in ranges])


#: Mixed into the command generators' seeds (see :func:`episode_command`).
_COMMAND_SALT = 0xC0DE

_WORKER: dict[str, Any] = {}


def _load(spec: PolicySpec, env_id: str) -> Any:
    import bonnie_env  # noqa: F401  (registers the environments)

    if spec.kind == "scripted":
        from bonnie_env import registered_action_layer
        from bonnie_env.scripted import ScriptedController

        return ScriptedController(spec.path,  # type: ignore[arg-type]
                                  registered_action_layer(env_id))
    if spec.kind == "onnx":
        from train.deploy import load_onnx

        return load_onnx(spec.path)
    if spec.kind == "policy":
        from bonnie_env.versions import make_quietly
        from train.policy import load_policy

        probe = make_quietly(env_id)
        policy = load_policy(spec.path, probe, trust_pickle=spec.trust_pickle)
        probe.close()
        return policy
    raise ValueError(f"policy kind: expected onnx, policy or scripted, got {spec.kind!r}")


def run_group_episode(policy: Any, env_id: str, group: Group, group_index: int, episode: int,
                      episodes: int, seed: int, seconds: float,
                      envs: dict[str, Any] | None = None, ramp: bool = True,
                      observer: Callable[[Any, dict[str, Any]], None] | None = None,
                      ) -> EpisodeResult:
    """One episode of ``group`` (see the module docstring for the seeds, the push and
    ``ramp``); ``observer(env, info)``, when given, sees the environment after every step (a
    diagnostic replaying an episode: ``scripts/terrain_falls.py``)."""
    key = f"{env_id}/{group.name}"
    env = None if envs is None else envs.get(key)
    if env is None:
        from bonnie_env.versions import make_quietly

        # The id is named by the caller (or is the policy's own): gymnasium's "out of date"
        # warning would only tell a newcomer evaluating the shipped policy on its own env to
        # upgrade it, once per worker process.
        env = make_quietly(env_id, max_episode_steps=round(seconds * 50), **group.env_kwargs)
        if envs is not None:
            envs[key] = env
    episode_seed = seed + episode
    if group.commands is None:  # the id's own episode, commands and all
        observation, _ = env.reset(seed=episode_seed)
    else:
        command = episode_command(group_index, episode_seed, group.commands)
        if ramp:
            # Held from the reset, approached at the rate limit from zero (the first
            # observation already reads the zero command the ramp starts from).
            observation, _ = env.reset(seed=episode_seed)
            env.unwrapped.set_command(command, ramp=True)
        else:
            observation, _ = env.reset(seed=episode_seed, options={"command": command})
    raw = env.unwrapped
    angle = 2.0 * math.pi * episode / episodes
    pushed = group.push_ns <= 0.0
    errors: list[np.ndarray] = []
    info: dict[str, Any] = {"fall": False, "unstable": False, "time_s": 0.0}
    while True:
        if not pushed and info["time_s"] >= group.push_at_s:
            heading = raw.heading_rad
            direction = np.array([math.cos(heading + angle), math.sin(heading + angle), 0.0])
            raw.apply_impulse(group.push_ns * direction)
            pushed = True
        action, _ = policy.predict(observation)
        observation, _, terminated, truncated, info = env.step(action)
        if observer is not None:
            observer(env, info)
        if info["time_s"] >= 1.0 and not info["unstable"]:  # past the start's transient
            errors.append(info["command"] - info["velocity_heading"])
        if terminated or truncated:
            break
    mean, of_mean = tracking_errors(errors)
    return EpisodeResult(bool(info["fall"] or info["unstable"]), float(mean[0]),
                         float(mean[1]), float(mean[2]), float(info["time_s"]),
                         float(of_mean[0]), float(of_mean[2]), episode_seed,
                         None if group.commands is None else
                         tuple(float(c) for c in command),  # type: ignore[arg-type]
                         angle if group.push_ns > 0.0 else None)


def tracking_errors(errors: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The mean absolute error and the absolute mean error (each (3,): vx, vy, wz) of the
    per-step ``command - measured`` rows in ``errors``; NaN for no rows."""
    if len(errors) == 0:
        return np.full(3, np.nan), np.full(3, np.nan)
    rows = np.asarray(errors, dtype=float)
    return np.mean(np.abs(rows), axis=0), np.abs(np.mean(rows, axis=0))


def _worker_init(spec: PolicySpec, env_id: str) -> None:
    _WORKER["policy"] = _load(spec, env_id)
    _WORKER["envs"] = {}


def _worker_run(task: tuple) -> tuple[int, int, EpisodeResult]:
    env_id, group, position, stream, episode, episodes, seed, seconds, ramp = task
    result = run_group_episode(_WORKER["policy"], env_id, group, stream, episode,
                               episodes, seed, seconds, _WORKER["envs"], ramp)
    return position, episode, result


def run_protocol(spec: PolicySpec, env_id: str, groups: Sequence[Group], episodes: int = 100,
                 seed: int = 0, seconds: float = 20.0, workers: int = 2, ramp: bool = True,
                 streams: Sequence[int] | None = None) -> dict[str, list[EpisodeResult]]:
    """Every group's ``episodes`` episodes, in ``workers`` processes (1: in this one);
    ``ramp`` as in :func:`run_group_episode`. ``streams`` gives each group's command stream
    (:func:`episode_command`'s ``group_index``), default its position in ``groups``: a run of
    some of a protocol's groups passes their positions in the whole protocol, so that its
    episodes meet the commands of the full table's."""
    streams = list(range(len(groups))) if streams is None else list(streams)
    if len(streams) != len(groups):
        raise ValueError(f"streams: expected one per group ({len(groups)}), got {len(streams)}")
    tasks = [(env_id, group, g, streams[g], k, episodes, seed, seconds, ramp)
             for g, group in enumerate(groups) for k in range(episodes)]
    results: dict[str, list[EpisodeResult | None]] = {g.name: [None] * episodes for g in groups}
    if workers <= 1:
        _worker_init(spec, env_id)
        done = map(_worker_run, tasks)
        for g, k, result in done:
            results[groups[g].name][k] = result
    else:
        context = multiprocessing.get_context("spawn")  # no forked MuJoCo or numba state
        with context.Pool(workers, _worker_init, (spec, env_id)) as pool:
            for g, k, result in pool.imap_unordered(_worker_run, tasks, chunksize=4):
                results[groups[g].name][k] = result
    return {name: [r for r in rows if r is not None] for name, rows in results.items()}


def summary(results: dict[str, list[EpisodeResult]]) -> list[dict[str, Any]]:
    """One row per group: episodes, falls, the fall rate and its Wilson 95 % interval, and
    the mean tracking errors of the episodes that did not fall."""
    rows = []
    for name, episodes in results.items():
        falls = sum(e.fell for e in episodes)
        low, high = wilson_interval(falls, len(episodes))
        standing = [e for e in episodes if not e.fell] or episodes
        rows.append({
            "group": name, "episodes": len(episodes), "falls": falls,
            "fall_rate": falls / len(episodes), "fall_rate_ci95": [low, high],
            "vx_error_mps": _finite_mean([e.vx_error_mps for e in standing]),
            "vy_error_mps": _finite_mean([e.vy_error_mps for e in standing]),
            "wz_error_radps": _finite_mean([e.wz_error_radps for e in standing]),
            "vx_mean_error_mps": _finite_mean([e.vx_mean_error_mps for e in standing]),
            "wz_mean_error_radps": _finite_mean([e.wz_mean_error_radps for e in standing]),
            "length_s": float(np.mean([e.length_s for e in episodes])),
        })
    return rows


def group_records(groups: Sequence[Group]) -> dict[str, dict[str, Any]]:
    """Every group's definition as plain data (JSON's): its command ranges (None: the id's
    own), its push (N s, at s) and its environment's keyword arguments."""
    return {g.name: {k: v for k, v in dataclasses.asdict(g).items() if k != "name"}
            for g in groups}


def episode_records(results: dict[str, list[EpisodeResult]]) -> dict[str, list[dict[str, Any]]]:
    """Every episode of every group as plain data (JSON's; an error of an episode that fell
    in its first second is NaN, as in :func:`summary`'s rows)."""
    return {name: [dataclasses.asdict(e) for e in episodes] for name, episodes in results.items()}


def _finite_mean(values: list[float]) -> float:
    """Mean of the finite values; NaN when there are none (every episode fell at once)."""
    finite = [v for v in values if math.isfinite(v)]
    return float(np.mean(finite)) if finite else math.nan


def format_summary(title: str, rows: list[dict[str, Any]]) -> str:
    """The protocol's table as text (a Markdown table)."""
    lines = [title, "",
             "| group | episodes | fall rate | 95 % CI | forward err (m/s) | lateral err (m/s) | "
             "yaw-rate err (rad/s) | forward err of mean (m/s) | yaw-rate err of mean (rad/s) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        low, high = r["fall_rate_ci95"]
        lines.append(f"| {r['group']} | {r['episodes']} | {r['fall_rate']:.0%} | "
                     f"{low:.1%}-{high:.1%} | {r['vx_error_mps']:.3f} | "
                     f"{r['vy_error_mps']:.3f} | {r['wz_error_radps']:.3f} | "
                     f"{r.get('vx_mean_error_mps', math.nan):.3f} | "
                     f"{r.get('wz_mean_error_radps', math.nan):.3f} |")
    return "\n".join(lines)
