"""The WBC's yaw damping against the shipped policy's yaw-rate error and falls.

Runs the walking-envelope protocol (:mod:`train.protocol`) with the policy unchanged and the
WBC's yaw-rate gain ``K_wd,z`` (``WBCConfig.k_wd[2, 2]``, 30 in
:func:`wbc.locomotion.default_wbc_config`) set to each value given, and prints per group the
falls and the instantaneous and mean yaw-rate errors. The same seeds for every value.

Run: ``python benchmarks/yaw_damping.py [--episodes 20] [--kwd-z 30 80 150]``.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

import bonnie_env  # noqa: F401  (registers the environments)
from bonnie_env.versions import make_quietly, trained_on
from train.protocol import PROTOCOLS, PolicySpec, run_protocol, summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--onnx", default="models/policies/walk/policy.onnx")
    parser.add_argument("--env", help="default: the env in the policy folder's config.yaml")
    parser.add_argument("--episodes", type=int, default=20, help="per group")
    parser.add_argument("--kwd-z", type=float, nargs="+", default=[30.0, 80.0, 150.0])
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    # a policy meets the env (and action layer) it was trained on unless told otherwise
    args.env = args.env or trained_on(Path(args.onnx).parent)
    env = make_quietly(args.env)
    base = env.unwrapped.controller.config
    env.close()
    for kwd_z in args.kwd_z:
        k_wd = np.array(base.k_wd, dtype=float)
        k_wd[2, 2] = kwd_z
        config = dataclasses.replace(base, k_wd=k_wd)
        groups = [dataclasses.replace(g, env_kwargs={**g.env_kwargs, "wbc_config": config})
                  for g in PROTOCOLS["envelope"]]
        results = run_protocol(PolicySpec("onnx", args.onnx), args.env, groups,
                               episodes=args.episodes, workers=args.workers)
        for row in summary(results):
            print(f"K_wd,z {kwd_z:5.0f}  {row['group']:12s} falls {row['falls']:3d} of "
                  f"{row['episodes']}  yaw-rate error {row['wz_error_radps']:.3f} rad/s "
                  f"(of the mean {row['wz_mean_error_radps']:.3f})", flush=True)


if __name__ == "__main__":
    main()
