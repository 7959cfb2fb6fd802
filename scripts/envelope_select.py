"""Compare a run's checkpoints on groups of the walking envelope, on a block of seeds of its own.

``train select`` (``train/selection.py``) ranks a run's newest checkpoints by their falls on the
training distribution (the terrain mixture with random pushes up to 12 N s). That ranking is
blind to a single envelope group: a checkpoint can fall least there and still fall on 5 cm steps
or to side pushes more than one a million steps earlier. This runs chosen groups of
``train.protocol.PROTOCOLS["envelope"]`` for checkpoints spread over the run, on seeds that
neither reporting block uses (2000 on by default; the README's tables are seeds 0-99 and
1000-1099), so a checkpoint picked here is measured on the reporting blocks afresh, not on
the episodes it was picked on.

    python scripts/envelope_select.py runs/walk_v5_ppo --every 400000 --from 6000000 \\
        --groups "commands" "push 8 N s" "steps" --episodes 100 --out select_envelope.json

Each row: the checkpoint, and per group its falls (of ``--episodes``) and the instantaneous
yaw-rate error (rad/s) of the episodes that stayed up. With ``--choose`` the candidate with the
fewest falls over the groups (then the lowest mean yaw-rate error) goes into ``best/``
(``train.selection.install_best``: atomic, in the manifest) and the choice into ``meta.json``
(``best_selection``), which ``train ship`` then copies with it; without it nothing is changed.
Choose after training has ended: ``best/`` then no longer holds ``select/selection.json``'s
winner, so a ``--resume`` of the run (or a study counting its trials) runs ``train select``
again (``train.selection.covers``), and that puts its own winner back into ``best/``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from train import atomic, protocol, run_folder, selection  # noqa: E402


def candidates(folder: Path, every: int, first: int,
               also: tuple[int, ...] = ()) -> list[tuple[str, Path, int]]:
    """Valid checkpoints at multiples of ``every`` from step ``first`` on, those at the steps
    ``also``, and the final save (unless a checkpoint already holds its step count).

    Raises
    ------
    ValueError
        If a step of ``also`` has no valid checkpoint.
    """
    found, steps = [], set()
    for step in sorted(run_folder.checkpoint_steps(folder)):
        model, stats, _ = run_folder.checkpoint_files(folder, step)
        wanted = step in also or (step >= first and step % every == 0)
        if wanted and run_folder.valid_pair(folder, model, stats, step):
            found.append((f"checkpoint {step}", model, step))
            steps.add(step)
    missing = sorted(set(also) - steps)
    if missing:
        raise ValueError(f"{folder}: no valid checkpoint at steps {missing}")
    final, stats = folder / run_folder.MODEL, folder / run_folder.VECNORMALIZE
    if final.exists() and run_folder.valid_pair(folder, final, stats):
        final_steps = run_folder.model_timesteps(final) or 0
        if final_steps not in steps:  # the same weights as that checkpoint: one evaluation
            found.append(("final", final, final_steps))
    return found


def _mean_yaw_error(row: dict, groups: list[str]) -> float:
    """The mean over ``groups`` of the yaw-rate error; inf where a group has none (every
    episode fell, or a table written with it as null), so such a row loses a tie."""
    values = [row[g]["yaw_rate_error_radps"] for g in groups]
    if any(v is None or not math.isfinite(v) for v in values):
        return math.inf
    return sum(values) / len(values)


def choose(folder: Path, rows: list[dict], groups: list[str], episodes: int, seed: int) -> dict:
    """The row with the fewest falls (then the lowest mean yaw-rate error over ``groups``),
    installed as ``folder``'s ``best/`` and recorded in its ``meta.json``.

    Raises
    ------
    SystemExit
        If the chosen row's model is no longer a valid pair at the step count it was
        evaluated at (the run went on since, or a file changed).
    """
    chosen = min(rows, key=lambda row: (row["falls"], _mean_yaw_error(row, groups)))
    steps = int(chosen["timesteps"])
    try:  # the statistics beside the model, as every loader pairs them
        model, stats = run_folder.policy_files(Path(chosen["model"]))
    except (OSError, ValueError) as error:  # missing, or refused by the manifest
        raise SystemExit(f"{chosen['model']}: {error}") from None
    if not run_folder.valid_pair(folder, model, stats, steps):
        raise SystemExit(f"{model}: not a valid model and statistics pair of {folder} at "
                         f"{steps} steps, the step count the table evaluated")
    selection.install_best(folder, model, stats)
    run_folder.write_meta(folder, best_selection={
        "source": chosen["candidate"], "timesteps": steps,
        # All the groups' episodes together, as "falls" counts them: falls / episodes is
        # the fall rate over the groups (train.tune reads it so).
        "episodes": episodes * len(groups), "episodes_per_group": episodes,
        "falls": chosen["falls"], "first_seed": seed,
        "protocol": f"envelope groups {', '.join(groups)} (scripts/envelope_select.py)",
        "criterion": "fewest falls over the groups, then the lowest mean yaw-rate error"})
    return chosen


def _read_table(path: Path, run: Path, env_id: str) -> dict:
    """An earlier ``--out`` of this run, checked: readable, of this run's env and folder."""
    try:
        table = json.loads(path.read_text())
        rows, groups = table["rows"], table["groups"]
        episodes, seed = int(table["episodes"]), int(table["seed"])
        models = [Path(row["model"]) for row in rows]
        [int(row["falls"]) for row in rows]  # every row counted its falls
    except (OSError, ValueError, KeyError, TypeError, IndexError) as error:
        raise SystemExit(f"{path}: not a table of scripts/envelope_select.py "
                         f"({type(error).__name__}: {error})") from None
    if table.get("env") != env_id:
        raise SystemExit(f"{path}: measured on {table.get('env')}, the run trains on {env_id}")
    if any(model.resolve().parent not in (run.resolve(), (run / "checkpoints").resolve())
           for model in models):
        raise SystemExit(f"{path}: its models are not {run}'s")
    return {"rows": rows, "groups": groups, "episodes": episodes, "seed": seed}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("run", type=Path, help="run folder")
    parser.add_argument("--every", type=int, default=400_000, help="checkpoint spacing (steps)")
    parser.add_argument("--from", dest="first", type=int, default=0, help="first step")
    parser.add_argument("--also", type=int, nargs="*", default=[], help="more checkpoints' steps")
    parser.add_argument("--groups", nargs="+", default=["commands", "push 8 N s", "steps"])
    parser.add_argument("--streams", nargs="+", type=int, default=None,
                        help="each group's command stream (default: its position in the "
                             "envelope table; 0 1 2 repeats the selections made before 70c11e7)")
    parser.add_argument("--episodes", type=int, default=100, help="per group")
    parser.add_argument("--seed", type=int, default=2000, help="first episode's seed")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--env", default=None, help="default: the run's config")
    parser.add_argument("--out", type=Path, default=None, help="JSON of the table")
    parser.add_argument("--choose", action="store_true",
                        help="install the candidate with the fewest falls as best/")
    parser.add_argument("--table", type=Path, default=None,
                        help="with --choose: an earlier run's --out, not evaluated again")
    args = parser.parse_args(argv)
    if args.every < 1 or args.episodes < 1 or args.workers < 1:
        parser.error("--every, --episodes and --workers: expected integers >= 1")
    if args.table is not None and not args.choose:
        parser.error("--table is for --choose")

    from bonnie_env.versions import trained_on

    env_id = args.env or trained_on(args.run)
    if args.table is not None:
        table = _read_table(args.table, args.run, env_id)
        chosen = choose(args.run, table["rows"], table["groups"], table["episodes"],
                        table["seed"])
        print(f"chosen: {chosen['candidate']} ({chosen['falls']} falls), now {args.run}/best")
        return 0
    by_name = {group.name: group for group in protocol.PROTOCOLS["envelope"]}
    unknown = [name for name in args.groups if name not in by_name]
    if unknown:
        parser.error(f"unknown groups {unknown}; the envelope's are {list(by_name)}")
    groups = [by_name[name] for name in args.groups]
    # Each group on its own command stream in the full table (its position there), as
    # benchmarks/swing_clearance.py does: a subset's episodes meet the commands that the same
    # group's episodes meet in `train eval --protocol envelope`. The selections made before
    # 70c11e7 (v4's to v9's; v9's started before it) ran the groups' positions in --groups,
    # streams 0, 1, 2 for commands, push 8 N s, steps: the steps group on push 12 N s's
    # stream. `--streams 0 1 2` repeats them.
    streams = [list(by_name).index(name) for name in args.groups]
    if args.streams is not None:
        if len(args.streams) != len(groups) or min(args.streams) < 0:
            parser.error(f"--streams: expected {len(groups)} stream numbers >= 0, one per group")
        streams = list(args.streams)
    try:
        found = candidates(args.run, args.every, args.first, tuple(args.also))
    except ValueError as error:
        parser.error(str(error))
    if not found:
        parser.error(f"{args.run}: no valid checkpoint at multiples of {args.every} "
                     f"from {args.first}")
    rows = []
    print(f"{env_id}, {args.episodes} episodes a group from seed {args.seed}: falls, "
          "yaw-rate error (rad/s)")
    print("| candidate | steps | " + " | ".join(args.groups) + " | falls in all |")
    print("|---|---|" + "---|" * (len(groups) + 1))
    for name, model, steps in found:
        spec = protocol.PolicySpec("policy", str(model))
        results = protocol.run_protocol(spec, env_id, groups, episodes=args.episodes,
                                        seed=args.seed, workers=args.workers, streams=streams)
        cells, row = [], {"candidate": name, "model": str(model), "timesteps": steps}
        for record in protocol.summary(results):
            falls = int(record["falls"])
            yaw = record["wz_error_radps"]
            # null, not NaN, in the JSON where every episode fell: strict JSON has no NaN.
            row[record["group"]] = {"falls": falls, "episodes": record["episodes"],
                                    "yaw_rate_error_radps": yaw if math.isfinite(yaw)
                                    else None}
            cells.append(f"{falls} / {yaw:.3f}")
        row["falls"] = sum(row[g]["falls"] for g in args.groups)
        rows.append(row)
        print(f"| {name} | {steps:,} | " + " | ".join(cells) + f" | {row['falls']} |",
              flush=True)
    if args.out:
        atomic.write_text(args.out, json.dumps({
            "env": env_id, "seed": args.seed, "episodes": args.episodes,
            "groups": args.groups, "streams": streams, "rows": rows}, indent=1) + "\n")
    if args.choose:
        chosen = choose(args.run, rows, args.groups, args.episodes, args.seed)
        print(f"chosen: {chosen['candidate']} ({chosen['falls']} falls), now {args.run}/best; "
              "a --resume of this run would run train select again and replace it")
    return 0


if __name__ == "__main__":
    sys.exit(main())
