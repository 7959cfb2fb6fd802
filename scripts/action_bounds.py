"""Which of a policy's actions press against their bounds, group by group of the envelope
protocol.

A PPO policy's Gaussian mean is not bounded: where an action's best value lies at or past its
bound, the mean drifts past it, and the action is clipped, first to the action space's
[-1, 1] (SB3, and the exported ONNX graph), then to the physical range of the env's action
table (its action layer's, ``wbc.locomotion.layers``). The share of steps at or past each
physical bound says which ranges a new env version should widen (the walking-envelope
issue); the physical values asked for (``nominal + scale * a`` of the [-1, 1] action, before
the table's clip: some ranges are narrower than the action space maps) say how far.
Deterministic actions, the protocol's seeds and commands (:mod:`train.protocol`), episodes in
this process.

Run: ``python scripts/action_bounds.py [--onnx models/policies/walk/policy.onnx]
[--episodes 20] [--groups commands steps] [--json out.json]``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bonnie_env import registered_action_layer
from bonnie_env.versions import trained_on
from train.deploy import load_onnx
from train.protocol import PROTOCOLS, run_group_episode
from wbc.locomotion import ACTION_TABLE, action_layer


class _Recorder:
    """A policy that passes ``predict`` through and keeps every action it returned."""

    def __init__(self, policy: Any) -> None:
        self.policy = policy
        self.actions: list[NDArray[np.float64]] = []

    def predict(self, observation: Any, **kwargs: Any) -> tuple[Any, Any]:
        action, state = self.policy.predict(observation, **kwargs)
        self.actions.append(np.asarray(action, dtype=float).copy())
        return action, state


def bound_shares(actions: NDArray[np.float64], table: tuple = ACTION_TABLE,
                 ) -> list[dict[str, float | str]]:
    """Per action dimension of ``actions`` (steps, 11; normalised, in [-1, 1]) in the action
    space ``table``: the physical value's mean, 5th and 95th percentile, and the shares of
    steps at or past each bound."""
    rows: list[dict[str, float | str]] = []
    for i, (name, nominal, scale, low, high) in enumerate(table):
        physical = nominal + scale * actions[:, i]
        rows.append({"action": name, "mean": float(np.mean(physical)),
                     "p5": float(np.percentile(physical, 5)),
                     "p95": float(np.percentile(physical, 95)),
                     "at_low": float(np.mean(physical <= low)),
                     "at_high": float(np.mean(physical >= high)), "low": low, "high": high})
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--onnx", default="models/policies/walk/policy.onnx")
    parser.add_argument("--env", help="default: the env in the policy folder's config.yaml")
    parser.add_argument("--protocol", default="envelope", choices=sorted(PROTOCOLS))
    parser.add_argument("--episodes", type=int, default=20, help="per group")
    parser.add_argument("--groups", nargs="+", help="group names (default: all)")
    parser.add_argument("--json", help="write the tables here")
    args = parser.parse_args()
    # a policy meets the env (and action layer) it was trained on unless told otherwise
    args.env = args.env or trained_on(Path(args.onnx).parent)
    groups = PROTOCOLS[args.protocol]
    names = [g.name for g in groups]
    for name in args.groups or []:
        if name not in names:
            parser.error(f"--groups: {name!r} is not a group of {args.protocol}: {names}")
    # The env's action layer maps the actions (wbc.locomotion.layers).
    table = action_layer(registered_action_layer(args.env)).actions.table
    recorder = _Recorder(load_onnx(args.onnx))
    envs: dict[str, Any] = {}
    tables: dict[str, Any] = {}
    everything = []
    for index, group in enumerate(groups):
        if args.groups and group.name not in args.groups:
            continue
        recorder.actions.clear()
        falls = sum(run_group_episode(recorder, args.env, group, index, k, args.episodes, 0,
                                      20.0, envs).fell for k in range(args.episodes))
        actions = np.array(recorder.actions)
        everything.append(actions)
        tables[group.name] = {"falls": falls, "episodes": args.episodes,
                              "steps": len(actions), "actions": bound_shares(actions, table)}
        _print(f"{group.name}: {falls} of {args.episodes} fell, {len(actions)} steps",
               tables[group.name]["actions"])
    if len(everything) > 1:
        tables["all"] = {"actions": bound_shares(np.concatenate(everything), table)}
        _print("all groups", tables["all"]["actions"])
    for env in envs.values():
        env.close()
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(tables, handle, indent=1)


def _print(title: str, rows: list[dict[str, Any]]) -> None:
    print(f"\n{title}\n{'action':16s} {'bounds':>15s} {'mean':>7s} {'p5':>7s} {'p95':>7s} "
          f"{'at low':>7s} {'at high':>7s}")
    for r in rows:
        print(f"{r['action']:16s} {r['low']:+6.2f}..{r['high']:+6.2f} {r['mean']:+7.3f} "
              f"{r['p5']:+7.3f} {r['p95']:+7.3f} {100 * r['at_low']:6.1f}% "
              f"{100 * r['at_high']:6.1f}%", flush=True)


if __name__ == "__main__":
    main()
