"""The swing path's clearance (``LocomotionGains.swing_clearance``) against a policy's falls.

Runs groups of the walking-envelope protocol (:mod:`train.protocol`) with the policy unchanged
and its action layer's swing path set to each clearance given (0: ``h sin(pi x)``, the path of
v1-v4; see :func:`wbc.locomotion.swing.swing_path`), and prints per group the falls with
their 95 % interval and the forward and yaw-rate errors. The same seeds for every value. A
policy meets a path it was not trained with: a clearance that helps it here is a candidate for
a layer to retrain on, not a measure of what a policy trained on it would do.

Run: ``python benchmarks/swing_clearance.py [--episodes 100] [--clearance 0 0.15 0.25]
[--groups steps rough commands]``.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import bonnie_env  # noqa: F401  (registers the environments)
from bonnie_env.versions import make_quietly, trained_on
from train.protocol import PROTOCOLS, PolicySpec, run_protocol, summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--onnx", default="models/policies/walk/policy.onnx")
    parser.add_argument("--env", help="default: the env in the policy folder's config.yaml")
    parser.add_argument("--episodes", type=int, default=100, help="per group")
    parser.add_argument("--clearance", type=float, nargs="+", default=[0.0, 0.15, 0.25])
    parser.add_argument("--groups", nargs="+", default=["steps", "rough", "commands"])
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    args.env = args.env or trained_on(Path(args.onnx).parent)
    envelope = PROTOCOLS["envelope"]
    known = {g.name: g for g in envelope}
    unknown = sorted(set(args.groups) - set(known))
    if unknown:
        parser.error(f"--groups: no such group {unknown}; the envelope's: {sorted(known)}")
    env = make_quietly(args.env)  # the policy's own env, however old
    gains = env.unwrapped.controller.gains  # its action layer's
    env.close()
    # Each group's commands are the full table's (its position in the envelope).
    streams = [[g.name for g in envelope].index(name) for name in args.groups]
    for clearance in args.clearance:
        variant = gains._replace(swing_clearance=clearance)
        groups = [dataclasses.replace(known[name], env_kwargs={**known[name].env_kwargs,
                                                               "gains": variant})
                  for name in args.groups]
        results = run_protocol(PolicySpec("onnx", args.onnx), args.env, groups,
                               episodes=args.episodes, workers=args.workers, streams=streams)
        for row in summary(results):
            low, high = row["fall_rate_ci95"]
            print(f"clearance {clearance:4.2f}  {row['group']:12s} falls {row['falls']:3d} of "
                  f"{row['episodes']} [{100 * low:.0f}, {100 * high:.0f} %]  forward error "
                  f"{row['vx_error_mps']:.3f} m/s  yaw-rate error "
                  f"{row['wz_error_radps']:.3f} rad/s", flush=True)


if __name__ == "__main__":
    main()
