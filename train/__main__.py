"""Command line: ``python -m train {train,eval,export,deploy,ship} ...``.

Every verb writes into ``runs/`` (ignored by git) unless told otherwise, except ``ship``, whose
job is to publish a policy into the tracked ``models/policies/``. Examples::

    python -m train train --config walk_ppo                 # -> runs/walk_ppo
    python -m train train --run-dir runs/walk_ppo --resume  # continue after Ctrl-C or a kill
    python -m train train --config walk_v9_ppo --branch-from RUN/checkpoints/model_N_steps.zip
    python -m train eval --policy models/policies/walk --episodes 100
    python -m train eval --scripted walk --episodes 100     # the baseline, same table
    python -m train export --policy runs/walk_ppo           # -> runs/export/walk_ppo.onnx
    python -m train deploy --onnx models/policies/walk/policy.onnx
    python -m train ship --run-dir runs/walk_ppo --out models/policies/walk
    python -m train select --run runs/walk_ppo --episodes 100   # re-pick best/ (training does)
    python -m train study --config wbc_vs_joint              # configs x seeds in turn; resumes
    python -m train tune --config grid.yaml [--address ray://head:10001]   # needs .[tune]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from train.protocol import PROTOCOLS
from wbc.deploy.realtime import add_priority_argument

#: The docstring's examples, for ``--help``.
EXAMPLES = "examples (outputs go to runs/, which git ignores; ship writes models/policies/):\n" + \
    "\n".join("  " + line.strip()
              for line in (__doc__ or "::").split("::", 1)[1].strip().splitlines())
EXPORT_FOLDER = Path("runs") / "export"


def default_onnx_path(policy: str | Path) -> Path:
    """Where ``export`` writes without ``--out``: ``runs/export/<name>.onnx``.

    ``<name>`` is the policy folder's name (``walk_ppo`` for ``runs/walk_ppo``), or the model
    file's stem. Never inside the policy's own folder, which may be a tracked one
    (``models/policies/walk``, ``examples/runs/walk_ppo``).
    """
    policy = Path(policy).resolve()
    name = policy.stem if policy.suffix == ".zip" else policy.name
    return EXPORT_FOLDER / f"{name or 'policy'}.onnx"


_TRUST = ("also load old folders' pickled files (a crafted pickle runs code: only for files "
          "you trust)")


def _exit(status: int) -> None:
    """Exit with ``status``. After a stop by a signal, SIGINT and SIGTERM are ignored first:
    CPython gives signals with a Python handler their default action back while the
    interpreter shuts down, and a second one then (``timeout`` signals the process and then
    its group) would turn the clean exit into a kill. Ignored, not blocked: a mask is per
    thread, and a process-directed signal goes to any thread that does not block it (torch's
    and OpenMP's own threads); ``SIG_IGN`` is process-wide and the shutdown keeps it. (Here,
    not in :func:`main`: a caller of ``main`` keeps its signals.)"""
    import signal

    if status > 128:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
    sys.exit(status)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m train", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Train, evaluate, export, deploy and ship Bonnie's walking policies.",
        epilog=EXAMPLES)
    verbs = parser.add_subparsers(dest="verb", required=True)

    p = verbs.add_parser("train", help="train a policy (or resume a run)")
    p.add_argument("--config", help="YAML path or name in train/configs (e.g. walk_ppo)")
    p.add_argument("--run-dir", help="run folder (default runs/<config name>)")
    p.add_argument("--resume", action="store_true", help="continue the run in --run-dir")
    p.add_argument("--total-timesteps", type=int, help="override the config's budget")
    p.add_argument("--branch-from", metavar="CHECKPOINT",
                   help="start a new run of --config from another run's checkpoint "
                        "(RUN/checkpoints/model_<steps>_steps.zip; train/branch.py)")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar (on a terminal) or progress lines (into a file or pipe)")

    p = verbs.add_parser("eval", help="evaluate a policy over seeded episodes")
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--policy", help="run folder, shipped policy folder or model .zip")
    source.add_argument("--onnx", help="an exported policy.onnx")
    source.add_argument("--scripted", choices=["stand", "step", "walk"], help="the baseline")
    p.add_argument("--env", help="Gymnasium id (default: the one in the policy's config.yaml, "
                                 "else BonnieWalk-v1)")
    p.add_argument("--episodes", type=int, default=10, help="seeded episodes (default 10)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first episode (default 0)")
    p.add_argument("--seconds", type=float, default=20.0, help="episode length (s, default 20)")
    p.add_argument("--video", help="save the first episode as an mp4 (e.g. runs/eval.mp4)")
    p.add_argument("--plots", help="save plots of the first episode to this folder")
    p.add_argument("--trust-pickle", action="store_true", help=_TRUST)
    p.add_argument("--protocol", choices=sorted(PROTOCOLS),
                   help="run every group of an evaluation protocol (train/protocol.py) and "
                        "print one table; --episodes is per group")
    p.add_argument("--workers", type=int, default=2,
                   help="processes for --protocol (default %(default)s)")
    p.add_argument("--out", help="with --protocol: also write the table as JSON here")
    p.add_argument("--no-ramp", action="store_true",
                   help="with --protocol: switch each held command on at the first step "
                        "instead of approaching it at the rate limit, as the robot's runner "
                        "and training do")

    p = verbs.add_parser("export", help="write a policy to ONNX with normalisation folded in")
    p.add_argument("--policy", required=True, help="run folder, shipped policy folder or .zip")
    p.add_argument("--out", help=f"ONNX file (default {EXPORT_FOLDER}/<policy name>.onnx)")
    p.add_argument("--trust-pickle", action="store_true", help=_TRUST)

    p = verbs.add_parser("convert", help="rewrite an old (pickled) folder pickle-free")
    p.add_argument("--policy", required=True, help="run folder or shipped policy folder")
    p.add_argument("--trust-pickle", action="store_true", required=True, help=_TRUST)

    p = verbs.add_parser("deploy", help="run an ONNX policy against the simulator's process, "
                                        "in real time (the controller: onnxruntime + wbc)")
    p.add_argument("--onnx", required=True, help="an exported policy.onnx")
    p.add_argument("--episodes", type=int, default=1, help="episodes (default 1)")
    p.add_argument("--seconds", type=float, default=20.0, help="episode length (s, default 20)")
    p.add_argument("--command", type=float, nargs=3, default=(0.5, 0.0, 0.0),
                   metavar=("VX", "VY", "WZ"),
                   help="velocity command (m/s, m/s, rad/s; default 0.5 0 0)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first episode (default 0)")
    p.add_argument("--no-randomize", action="store_true",
                   help="no friction, mass or motor randomization")
    p.add_argument("--action-layer", choices=["auto", "v1", "v2", "v3", "v4", "v5"], default="auto",
                   help="the action layer the policy was trained with (wbc.locomotion.layers: "
                        "v1, ground features off; v2; v3, wider actions; v4, v3's with the "
                        "yaw damping at 80; v5, v4's with the swing clearance 0.15); auto reads "
                        "the "
                        "policy folder's config.yaml (default)")
    p.add_argument("--timeout-ms", type=float, default=None,
                   help="the controller damps after this long without a sample (default 20; "
                        "2000 with --lockstep)")
    p.add_argument("--json", help="also write the figures (both processes') to this file")
    p.add_argument("--lockstep", action="store_true",
                   help="the simulator waits for every sample's torques instead of keeping "
                        "real time: figures that do not depend on the machine's load")
    add_priority_argument(p, "both processes' loops")

    p = verbs.add_parser(
        "ship", help="publish a run's best policy: copy it into --out, export policy.onnx there",
        description="Copy a run's best model (else its final one) with its VecNormalize "
                    "statistics, config.yaml and meta.json into --out, and export policy.onnx "
                    "there: what make demo and deploy run. --out is usually a tracked folder "
                    "(models/policies/walk), so the result is meant to be committed.")
    p.add_argument("--run-dir", required=True, help="the run folder (e.g. runs/walk_ppo)")
    p.add_argument("--out", required=True, help="destination (e.g. models/policies/walk)")

    p = verbs.add_parser(
        "select", help="pick best/ among a run's last checkpoints over many seeded episodes",
        description="Evaluate the last --last checkpoints, the final model and best/ on the "
                    "same --episodes seeded episodes (in parallel processes), copy the one "
                    "with the fewest falls (then the highest return) into best/, and write "
                    "the table with each fall rate's Wilson 95 %% interval to "
                    "select/selection.json and .csv. Training runs this at its end.")
    p.add_argument("--run", required=True, help="the run folder (e.g. runs/walk_ppo)")
    p.add_argument("--last", type=int, default=5, help="newest checkpoints (default 5)")
    p.add_argument("--episodes", type=int, default=100, help="episodes each (default 100)")
    p.add_argument("--workers", type=int, help="processes (default one per core; this "
                   "process alone for a selection of fewer than train.selection."
                   "POOL_MIN_STEPS policy steps in all)")

    p = verbs.add_parser(
        "study", help="train every config x seed of a study file in turn (resumes after a kill)",
        description="Train each trial of a study file (train/study.py: configs x seeds x an "
                    "optional grid) into its own run folder, one after another; a finished "
                    "trial is skipped and an unfinished one resumed, so running the command "
                    "again after a kill continues the study.")
    p.add_argument("--config", required=True,
                   help="study YAML path or name in train/studies (e.g. wbc_vs_joint)")
    p.add_argument("--only", help="run only the trials of this config (e.g. joint_ppo)")

    p = verbs.add_parser(
        "tune", help="train a grid of configs x seeds on Ray Tune (pip install -e '.[tune]')",
        description="Each trial trains an ordinary run folder under the grid's runs_dir; a "
                    "trial whose folder holds a run resumes it, so running the command again "
                    "after a kill continues where it stopped. See train/tune.py for the grid "
                    "file.")
    p.add_argument("--config", required=True,
                   help="the grid YAML file, or a study's (path, or name in train/studies: "
                        "wbc_vs_joint runs the study's trials and folders on Ray)")
    p.add_argument("--address", help="a Ray cluster (ray://head:10001); default: this machine")

    args = parser.parse_args(argv)
    if args.verb == "train":
        import dataclasses

        from train.config import load_config
        from train.train import TrainingInterrupted, train

        if args.resume and args.branch_from:
            parser.error("--branch-from starts a new run; --resume continues one")
        if args.resume:
            if not args.run_dir:
                parser.error("--resume needs --run-dir")
            config = load_config(Path(args.run_dir) / "config.yaml")
        else:
            if not args.config:
                parser.error("train needs --config (or --run-dir with --resume)")
            config = load_config(args.config)
            if args.total_timesteps:
                config = dataclasses.replace(config, total_timesteps=args.total_timesteps)
        folder = Path(args.run_dir or Path("runs") / config.name)
        if args.branch_from:
            from train.branch import branch_run
            from train.manifest import ManifestError

            try:
                steps = branch_run(config, folder, args.branch_from)
            except (FileExistsError, FileNotFoundError, ManifestError, ValueError) as error:
                parser.error(f"--branch-from: {error}")
            print(f"{folder}: branched from {args.branch_from} at {steps} steps")
        try:
            train(config, folder, resume=args.resume or bool(args.branch_from),
                  progress_bar=not args.no_progress,
                  total_timesteps=args.total_timesteps if args.resume else None,
                  hold_signals=True)
        except TrainingInterrupted as stopped:
            print(f"run folder: {folder} (stopped by signal {stopped.signum}; --resume continues)")
            return 128 + stopped.signum
        print(f"run folder: {folder}")
        return 0
    if args.verb == "eval":
        from train.evaluate import evaluate_command

        if args.video:
            Path(args.video).parent.mkdir(parents=True, exist_ok=True)
        return evaluate_command(args)
    if args.verb == "convert":
        from train.convert import convert

        print(f"converted {convert(args.policy)}")
        return 0
    if args.verb == "export":
        from train.export import export_onnx
        from train.run_folder import chosen_model

        out = Path(args.out) if args.out else default_onnx_path(args.policy)
        out.parent.mkdir(parents=True, exist_ok=True)
        model = chosen_model(args.policy, args.trust_pickle)
        worst = export_onnx(model, out, trust_pickle=args.trust_pickle)
        print(f"wrote {out} from {model}; largest difference to SB3 predict: {worst:.2e}")
        return 0
    if args.verb == "deploy":
        from train.deploy import deploy
        out = deploy(args.onnx, args.episodes, args.seconds, tuple(args.command), args.seed,
                     not args.no_randomize, args.timeout_ms, args.action_layer,
                     lockstep=args.lockstep, rt_priority=args.rt_priority)
        if args.json:
            Path(args.json).write_text(json.dumps(out, indent=1))
        return 0 if all(not e["damped"] for e in out["episodes"]) else 1
    if args.verb == "select":
        from train.train import TrainingInterrupted, stoppable_selection

        try:
            stoppable_selection(args.run, last=args.last, episodes=args.episodes,
                                workers=args.workers, hold_signals=True)
        except TrainingInterrupted as stopped:
            return 128 + stopped.signum
        return 0
    if args.verb == "study":
        from train.study import run_study
        from train.train import TrainingInterrupted

        try:
            run_study(args.config, only=args.only, hold_signals=True)
        except TrainingInterrupted as stopped:
            print(f"study {args.config}: stopped by signal {stopped.signum}; running the same "
                  f"command again resumes it")
            return 128 + stopped.signum
        return 0
    if args.verb == "tune":
        from train.tune import tune

        for result in tune(args.config, args.address):
            print(result)
        return 0
    if args.verb == "ship":
        from train.train import ship

        print(f"shipped to {ship(args.run_dir, args.out)}")
        return 0
    return 1


if __name__ == "__main__":
    _exit(main())
