"""Draw a run's learning curve from its in-training evaluations (``eval/evaluations.npz``).

Three panels against training steps: the mean evaluation return, the fraction of evaluation
episodes that fell, and the forward-speed error; the top axis gives the training clock (h).
Each point is one evaluation (``eval_episodes`` episodes at the curriculum's difficulty of
that moment), so single points are noisy: the line is a running mean over five.
``--compare`` draws another run's running mean beside it (dashed), on the same step axis, and
no clock axis (the runs' clocks differ): a retrain against the run before it. A branched run
(``train --branch-from``) has its source's evaluations up to the branch point, on the
source's task: a dotted line marks where its own begin.

    python scripts/learning_curve.py runs/walk_v2_ppo --out docs/retrain_curve.png
    python scripts/learning_curve.py runs/walk_v4_ppo --compare runs/walk_v3_ppo --out c.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import MaxNLocator


def running_mean(values: np.ndarray, width: int = 5) -> np.ndarray:
    """The mean of the finite ones among each point and the ``width - 1`` before it (fewer at
    the start; NaN where none is finite: a resumed old run's history has NaN rows)."""
    finite = np.isfinite(values)
    sums = np.cumsum(np.insert(np.where(finite, values, 0.0), 0, 0.0))
    counts = np.cumsum(np.insert(finite.astype(float), 0, 0.0))
    ends = np.arange(1, values.size + 1)
    starts = np.maximum(ends - width, 0)
    n = counts[ends] - counts[starts]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, (sums[ends] - sums[starts]) / np.maximum(n, 1), np.nan)


def _evaluations(run: Path) -> dict[str, np.ndarray]:
    """``run``'s ``eval/evaluations.npz``, or ``SystemExit`` naming what it lacks."""
    with np.load(run / "eval" / "evaluations.npz") as data:
        arrays = {key: data[key] for key in data.files}
    missing = sorted({"timesteps", "results", "falls", "forward_error_mps"} - set(arrays))
    if missing:
        raise SystemExit(f"{run}: eval/evaluations.npz has no {missing} (a run from before "
                         "these metrics were recorded)")
    return arrays


def _branch_point(run: Path) -> int | None:
    """The step count ``run`` was branched at (``meta.json``'s ``branched_from``), if any."""
    meta = run / "meta.json"
    if not meta.is_file():
        return None
    branched = json.loads(meta.read_text()).get("branched_from")
    return branched.get("timesteps") if isinstance(branched, dict) else None


def _panels(data: dict[str, np.ndarray]) -> tuple[tuple[str, np.ndarray], ...]:
    """(label, one value per evaluation) of the three panels."""
    return (("evaluation return", data["results"].mean(axis=1)),
            ("episodes fallen", np.nanmean(np.asarray(data["falls"], float), axis=1)),
            ("forward error (m/s)", np.nanmean(data["forward_error_mps"], axis=1)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="a run folder")
    parser.add_argument("--out", type=Path, required=True, help="the PNG to write")
    parser.add_argument("--compare", type=Path, help="another run folder, drawn dashed")
    args = parser.parse_args()
    data = _evaluations(args.run)
    steps_m = data["timesteps"] / 1e6
    panels = _panels(data)
    other = None if args.compare is None else _evaluations(args.compare)
    clock = None  # (steps in M, hours) of the evaluations that recorded the clock
    # Beside another run the step axis reaches past this run's clock, where np.interp would
    # clamp it and the top axis stop being one: the two runs' clocks differ anyway.
    if "elapsed_s" in data and other is None:
        known = np.isfinite(data["elapsed_s"])
        if known.sum() >= 2:
            clock = (steps_m[known], data["elapsed_s"][known] / 3600.0)
    branched_at = _branch_point(args.run)
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    for index, (axis, (label, values)) in enumerate(zip(axes, panels, strict=True)):
        axis.plot(steps_m, values, ".", color="0.6", label="one evaluation")
        axis.plot(steps_m, running_mean(values), "-", color="C0",
                  label="mean of 5" if other is None else f"{args.run.name}, mean of 5")
        if other is not None:
            axis.plot(other["timesteps"] / 1e6, running_mean(_panels(other)[index][1]), "--",
                      color="C1", label=f"{args.compare.name}, mean of 5")
        if branched_at is not None:
            axis.axvline(branched_at / 1e6, color="0.3", linestyle=":", linewidth=1,
                         label="branched from its source here")
        axis.set_xlabel("training steps (M)")
        axis.set_ylabel(label)
        axis.grid(alpha=0.3)
        if clock is not None:
            top = axis.secondary_xaxis(
                "top", functions=(lambda m: np.interp(m, clock[0], clock[1]),
                                  lambda h: np.interp(h, clock[1], clock[0])))
            top.set_xlabel("training clock (h)")
            # np.interp clamps outside the recorded clock, so a tick beyond it would be drawn
            # on the last evaluation, over its neighbour: only ticks inside it
            hours = MaxNLocator(8).tick_values(clock[1][0], clock[1][-1])
            top.set_xticks(hours[(hours >= clock[1][0]) & (hours <= clock[1][-1])])
    axes[0].legend(loc="lower right", fontsize=8)
    title = f"{args.run.name}: in-training evaluations"
    if other is not None:
        title += f" (dashed: {args.compare.name})"
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=90)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
