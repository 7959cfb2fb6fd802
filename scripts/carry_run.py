"""Stage what a stopped training run needs to go on in a later session, for a commit.

A session's machine does not outlive it: only what is committed reaches the next one, and
``runs/`` is ignored by git. This stages (``git add -f``) the files of a run folder that
``python -m train train --resume`` and ``python -m train select`` need, and nothing that can be
rebuilt: the config, metadata and manifest, the resume point (the final save, or the newest
valid checkpoint, with an off-policy run's replay buffer), ``best/``, the evaluations (the
learning curve), the end-of-training selection (``select/``), the TensorBoard logs, and the
newest ``--checkpoints`` valid checkpoints (what ``select`` compares; the newest one's
replay buffer too, for an off-policy run). Every staged model is checked against the run's
manifest first (``train.run_folder.valid_pair``); the others stay on disk, unstaged. No
file of a run folder is a pickle (``train/run_folder.py``).

    python scripts/carry_run.py runs/walk_v2_ppo [--checkpoints 4] [--dry-run]

Stop the run first (SIGTERM or Ctrl-C: it saves where it stands), then commit.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from train import manifest, run_folder  # noqa: E402


def carried_files(folder: Path, checkpoints: int) -> list[Path]:
    """The files of run ``folder`` to commit (see the module docstring)."""
    resume = run_folder.resume_point(folder)
    if resume is None:
        raise SystemExit(f"{folder}: no valid save to resume from (is a run still writing?)")
    files = [folder / run_folder.CONFIG, folder / run_folder.META, folder / manifest.MANIFEST,
             resume[0], resume[1]]
    best = folder / run_folder.BEST_MODEL
    best_stats = best.with_name(run_folder.VECNORMALIZE)
    if best.exists() and run_folder.valid_pair(folder, best, best_stats):
        files += [best, best_stats]
    kept = 0
    for step in run_folder.checkpoint_steps(folder):
        if kept == checkpoints:
            break
        model, stats, replay = run_folder.checkpoint_files(folder, step)
        if run_folder.valid_pair(folder, model, stats, step):
            files += [model, stats]
            if kept == 0 and replay.exists() and manifest.matches(folder, replay):
                files.append(replay)  # an off-policy run resumes with its buffer
            kept += 1
    # The resume point's own replay buffer (an off-policy run resumes with it, and with an
    # empty one without it), also when no checkpoint is carried.
    replay = (folder / "replay_buffer.npz" if resume[0].name == run_folder.MODEL
              else run_folder.checkpoint_files(folder, resume[2])[2])
    if replay.exists() and manifest.matches(folder, replay):
        files.append(replay)
    # select/: the end-of-training selection's table (a study counts a trial as done only
    # with it, train.selection.is_complete), and the learning curve and logs.
    for sub in ("eval", "tb", "select"):
        files += sorted(path for path in (folder / sub).rglob("*") if path.is_file())
    return sorted(set(path for path in files if path.exists()))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="the run folder, e.g. runs/walk_v2_ppo")
    parser.add_argument("--checkpoints", type=int, default=4,
                        help="newest valid checkpoints to carry (default 4)")
    parser.add_argument("--dry-run", action="store_true", help="list, do not stage")
    args = parser.parse_args()
    if args.checkpoints < 0:
        parser.error("--checkpoints: expected 0 or more")
    files = carried_files(args.run, args.checkpoints)
    size = sum(path.stat().st_size for path in files)
    for path in files:
        print(path)
    print(f"{len(files)} files, {size / 1e6:.1f} MB; resume point at "
          f"{run_folder.resume_point(args.run)[2]:,} steps")
    if not args.dry_run:
        subprocess.run(["git", "add", "-f", "--", *map(str, files)], cwd=ROOT, check=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
