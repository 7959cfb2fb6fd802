"""Why a policy fell on uneven ground: a protocol table's terrain falls replayed, step by step.

``python scripts/terrain_falls.py runs/envelope.json --onnx models/policies/walk/policy.onnx``

Reads the JSON that ``python -m train eval --protocol envelope --out FILE`` writes, replays
each fallen episode of its terrain groups (rough, slope, steps) with the same seed, command and
policy (``train.protocol.run_group_episode``: a replay that does not fall where the table says
is reported, not hidden), and, in the ``WINDOW_S`` before each fall (the fall's own last
``TOPPLE_S`` left out: a toppling robot's feet leave the ground whatever felled it), says

- the ground under the trunk: whether it rose or dropped by more than ``LEVEL_M`` over the
  window, or stayed level (the simulator's terrain, which the policy and
  the controller never see);
- late touch-downs: a foot the gait schedules in stance that is not on the ground (the
  contact the action layer senses from the soles' touch sensors, ``State.foot_contact``) with
  its sole more than ``CLEARANCE_M`` above the terrain
  under it, for ``MIN_STEPS`` policy steps or more: a foot that stepped down and has not
  landed, pressed by the WBC as if it had.

The first ``--stayed`` episodes that stayed up are replayed beside them, the same ground where
nothing fell: their late touch-downs per 20 s, and how often windows of the same length saw
the ground rise, drop or stay level (what a fall's window would show by chance).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: Seconds before a fall looked at, and the fall's own last seconds left out of them.
WINDOW_S, TOPPLE_S = 2.0, 0.4
#: A change of the ground under the trunk within this (m) is level ground.
LEVEL_M = 0.01
#: A scheduled-stance sole this far (m) above the terrain, not touching, for this many policy
#: steps (20 ms each) or more, is a late touch-down.
CLEARANCE_M, MIN_STEPS = 0.015, 2


@dataclass
class Trace:
    """One replayed episode, a row per policy step: time (s), per foot whether the gait
    schedules it in stance, whether it touches, its sole's height above the terrain under it
    (m), and the terrain's height under the trunk (m, world z)."""

    time_s: list[float] = field(default_factory=list)
    stance: list[tuple[bool, bool]] = field(default_factory=list)
    touch: list[tuple[bool, bool]] = field(default_factory=list)
    clearance_m: list[tuple[float, float]] = field(default_factory=list)
    ground_under_trunk_m: list[float] = field(default_factory=list)
    _sites: tuple[int, ...] = ()

    def observe(self, env: Any, info: dict[str, Any]) -> None:
        """``run_group_episode``'s observer: one row after each step."""
        raw = env.unwrapped
        terrain, data = raw.terrain, raw.data
        if not self._sites:
            import mujoco

            self._sites = tuple(mujoco.mj_name2id(raw.model, mujoco.mjtObj.mjOBJ_SITE, name)
                                for name in ("right_foot", "left_foot"))
        clearance = []
        for site in self._sites:
            x, y, z = data.site_xpos[site]
            clearance.append(float(z - terrain.height_at(x, y)))
        self.time_s.append(float(info["time_s"]))
        self.stance.append(raw.controller.contact)
        contact = raw.state.foot_contact  # sensed, what the estimator and the layer read
        self.touch.append((bool(contact[0] > 0.5), bool(contact[1] > 0.5)))
        self.clearance_m.append((clearance[0], clearance[1]))
        self.ground_under_trunk_m.append(terrain.height_at(float(data.qpos[0]),
                                                           float(data.qpos[1])))

    def late_touchdowns(self) -> list[tuple[float, int, float]]:
        """(start time s, foot 0 right 1 left, largest clearance m) of each late touch-down."""
        found = []
        for foot in (0, 1):
            run: list[tuple[float, float]] = []
            # a row that is not one ends the run; the sentinel row ends the last
            rows = zip(self.time_s, self.stance, self.touch, self.clearance_m, strict=True)
            for t, stance, touch, clear in [*rows, (0.0, (False, False), (True, True), (0, 0))]:
                if stance[foot] and not touch[foot] and clear[foot] > CLEARANCE_M:
                    run.append((t, clear[foot]))
                    continue
                if len(run) >= MIN_STEPS:
                    found.append((run[0][0], foot, max(c for _, c in run)))
                run = []
        return sorted(found)


def before_fall(trace: Trace) -> dict[str, Any]:
    """What the window before the fall held: the ground's change under the trunk (m) and its
    kind (``"rose"``, ``"dropped"``, ``"level"``), and the late touch-downs in it."""
    end = trace.time_s[-1]
    start = max(end - WINDOW_S, 0.0)
    first = next(i for i, t in enumerate(trace.time_s) if t >= start)
    # to the toppling's start: a falling trunk sweeps over the ground beyond its feet
    last = max(i for i, t in enumerate(trace.time_s) if t <= max(end - TOPPLE_S, start))
    change = trace.ground_under_trunk_m[last] - trace.ground_under_trunk_m[first]
    kind = "rose" if change > LEVEL_M else "dropped" if change < -LEVEL_M else "level"
    late = [(t, foot, c) for t, foot, c in trace.late_touchdowns()
            if start <= t <= end - TOPPLE_S]
    return {"time_s": end, "ground_change_m": change, "ground": kind, "late": late}


def ground_windows(trace: Trace) -> dict[str, int]:
    """Where nothing fell: how many windows of the same length (``WINDOW_S - TOPPLE_S``),
    one starting every second from the second second on, saw the ground under the trunk
    rise, drop or stay level (as :func:`before_fall` judges it)."""
    counts = {"rose": 0, "dropped": 0, "level": 0}
    times = np.asarray(trace.time_s)
    ground = np.asarray(trace.ground_under_trunk_m)
    start = 2.0
    while start + WINDOW_S - TOPPLE_S <= times[-1]:
        first = int(np.searchsorted(times, start))
        last = int(np.searchsorted(times, start + WINDOW_S - TOPPLE_S, side="right")) - 1
        change = ground[last] - ground[first]
        counts["rose" if change > LEVEL_M else "dropped" if change < -LEVEL_M else "level"] += 1
        start += 1.0
    return counts


def replay(policy: Any, env_id: str, group_name: str, episode: dict[str, Any],
           episodes: int, envs: dict[str, Any]) -> tuple[Trace, Any]:
    """The episode of ``group_name`` with ``episode``'s seed, replayed; its trace and result
    (``train.protocol.EpisodeResult``)."""
    from train.protocol import PROTOCOLS, run_group_episode

    for groups in PROTOCOLS.values():
        names = [g.name for g in groups]
        if group_name in names:
            index = names.index(group_name)
            group = groups[index]
            break
    else:
        raise ValueError(f"group {group_name!r} is in no protocol of train.protocol")
    trace = Trace()
    seed = int(episode["seed"])
    # run_group_episode draws episode k's seed as seed + k: the table's seed with k = 0.
    result = run_group_episode(policy, env_id, group, index, 0, episodes, seed, 20.0, envs,
                               observer=trace.observe)
    return trace, result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("table", type=Path, help="train eval --out JSON")
    parser.add_argument("--onnx", required=True, help="the policy the table measured")
    parser.add_argument("--env", help="default: the env in the policy folder's config.yaml")
    parser.add_argument("--groups", nargs="+", default=["rough", "slope", "steps"])
    parser.add_argument("--stayed", type=int, default=10,
                        help="episodes that stayed up, replayed per group beside the falls")
    args = parser.parse_args(argv)

    import bonnie_env  # noqa: F401  (registers the environments)
    from bonnie_env.versions import trained_on
    from train.deploy import load_onnx

    env_id = args.env or trained_on(Path(args.onnx).parent)
    data = json.loads(args.table.read_text())
    policy = load_onnx(args.onnx)
    envs: dict[str, Any] = {}
    print(f"{args.onnx} on {env_id}, falls of {args.table} replayed; window: the {WINDOW_S:.1f}"
          f" s before each fall, its last {TOPPLE_S:.1f} s left out")
    for name in args.groups:
        episodes = data["episodes"].get(name)
        if not episodes:
            print(f"{name}: not in the table")
            continue
        fell = [e for e in episodes if e["fell"]]
        counts = {"rose": 0, "dropped": 0, "level": 0}
        with_late, unreproduced = 0, 0
        print(f"\n{name}: {len(fell)} falls of {len(episodes)}")
        for episode in fell:
            trace, result = replay(policy, env_id, name, episode, len(episodes), envs)
            same_command = np.allclose(result.command or (), episode["command"] or ())
            if (not same_command or not result.fell
                    or abs(result.length_s - episode["length_s"]) > 0.05):
                unreproduced += 1
                print(f"  seed {episode['seed']}: not reproduced (fell {result.fell} at "
                      f"{result.length_s:.2f} s; the table: {episode['length_s']:.2f} s)")
                continue
            seen = before_fall(trace)
            counts[seen["ground"]] += 1
            with_late += bool(seen["late"])
            late = ", ".join(f"{'RL'[foot]} {t:.2f} s {100 * c:.1f} cm"
                             for t, foot, c in seen["late"]) or "none"
            print(f"  seed {episode['seed']:4d} fell at {seen['time_s']:5.2f} s: ground "
                  f"{seen['ground']} {100 * seen['ground_change_m']:+.1f} cm; late "
                  f"touch-downs: {late}")
        stayed = [e for e in episodes if not e["fell"]][:args.stayed]
        rates, windows = [], {"rose": 0, "dropped": 0, "level": 0}
        for episode in stayed:
            trace, _ = replay(policy, env_id, name, episode, len(episodes), envs)
            rates.append(len(trace.late_touchdowns()) * 20.0 / max(trace.time_s[-1], 1e-9))
            for kind, n in ground_windows(trace).items():
                windows[kind] += n
        falls = len(fell) - unreproduced
        print(f"  {name}: of {falls} falls replayed, the ground under the trunk rose in "
              f"{counts['rose']}, dropped in {counts['dropped']}, level in {counts['level']}; "
              f"{with_late} with a late touch-down in the window"
              + (f"; {unreproduced} not reproduced" if unreproduced else ""))
        if rates:
            total = max(sum(windows.values()), 1)
            print(f"  {len(rates)} episodes that stayed up: {np.mean(rates):.1f} late "
                  f"touch-downs per 20 s (at most {max(rates):.0f}); their windows of the same "
                  f"length: ground rose in {100 * windows['rose'] / total:.0f} %, dropped in "
                  f"{100 * windows['dropped'] / total:.0f} %, level in "
                  f"{100 * windows['level'] / total:.0f} % (of {total})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
