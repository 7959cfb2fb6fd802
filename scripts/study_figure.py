"""The study's figure and table: learning curves of each config's seeds, and what they reach.

``python scripts/study_figure.py --study runs/study/wbc_vs_joint [--out docs/study.png]``

Reads every run folder under ``--study`` (one per trial, ``<config>_seed=<seed>``, as
``python -m train study`` writes them):

- ``eval/evaluations.npz`` (:mod:`train.eval_metrics`): per in-training evaluation the
  episodes' falls, forward-speed errors and returns, the step count and the training
  wall-clock;
- ``select/selection.json`` (:mod:`train.selection`): the final ``best/`` model's figures
  over 100 seeded episodes, with the fall rate's Wilson 95 % interval.

It draws fall rate, forward error and return against steps and against wall-clock (the mean
over a config's seeds, each seed thin) into ``--out`` and prints a Markdown table (also
written beside the figure as ``.md``): the steps at which a config's seed-mean curves first
reach <= 5 % falls, <= 0.1 m/s forward error, and both (or "not within budget"), and the
final figures, per seed and pooled. Missing or malformed data raises: a study figure must not
quietly drop a seed.

The selection's figures are optimistic: the same 100 episodes chose the model among several.
Where every trial also holds ``finish/task_100.json``, an independent evaluation of its
selected model on other seeds (``python -m train eval --protocol task --episodes 100 --policy
<trial>/best/best_model.zip --out <trial>/finish/task_100.json``), a second table gives those
figures, with the yaw-rate error beside the forward error; ``finish/protocol_20.json``
(``--protocol envelope --episodes 20``) gives a third, per envelope group.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(REPO))

from train.protocol import wilson_interval  # noqa: E402

#: The thresholds of the table: fall rate and forward-speed error (m/s).
FALL_TARGET = 0.05
FORWARD_TARGET_MPS = 0.1
_TRIAL = re.compile(r"(?P<config>.+)_seed=(?P<seed>-?\d+)$")
_REQUIRED = ("timesteps", "results", "falls", "forward_error_mps", "elapsed_s")


#: Each trial's protocol tables that become tables of their own where every trial has one
#: (module docstring): the title, and the file in the trial folder.
PROTOCOL_TABLES = (
    ("The selected models on 100 other seeded episodes of the training task "
     "(`train eval --protocol task`)", Path("finish") / "task_100.json"),
    ("The selected models on the walking envelope, 20 episodes a group "
     "(`train eval --protocol envelope`)", Path("finish") / "protocol_20.json"),
)


class StudyDataError(ValueError):
    """A run folder of the study lacks data the figure needs, or holds malformed data."""


@dataclass(frozen=True)
class Curve:
    """One seed's in-training evaluations."""

    config: str
    seed: int
    steps: np.ndarray  # (n,) training steps
    elapsed_s: np.ndarray  # (n,) training wall-clock (s)
    fall_rate: np.ndarray  # (n,) fraction of evaluation episodes that fell
    forward_error_mps: np.ndarray  # (n,) mean over episodes of the mean |vx_cmd - vx| (m/s)
    mean_return: np.ndarray  # (n,)
    #: (n,) the same over the episodes that did not fall, NaN where all fell: a falling
    #: policy's short episodes (mostly the command's ramp from standstill) track "well".
    standing_forward_error_mps: np.ndarray


@dataclass(frozen=True)
class Final:
    """One seed's final ``best/`` model over the selection episodes."""

    episodes: int
    falls: int
    forward_error_mps: float
    mean_return: float
    timesteps: int


def read_curve(folder: Path) -> Curve:
    """The evaluations of the run in ``folder``.

    Raises
    ------
    StudyDataError
        If the folder's name is not ``<config>_seed=<seed>``, or ``eval/evaluations.npz`` is
        missing, lacks an array, or its arrays disagree in length or hold no evaluation.
    """
    match = _TRIAL.match(folder.name)
    if match is None:
        raise StudyDataError(f"{folder}: not a study trial folder (<config>_seed=<seed>)")
    path = folder / "eval" / "evaluations.npz"
    if not path.is_file():
        raise StudyDataError(f"{path}: missing (has the run reached its first evaluation?)")
    with np.load(path, allow_pickle=False) as data:
        missing = [name for name in _REQUIRED if name not in data.files]
        if missing:
            raise StudyDataError(f"{path}: no {missing} (written by train.eval_metrics; a run "
                                 f"from before it cannot be drawn)")
        arrays = {name: np.asarray(data[name], dtype=float) for name in _REQUIRED}
    n = len(arrays["timesteps"])
    if n == 0:
        raise StudyDataError(f"{path}: no evaluation recorded")
    for name in _REQUIRED:
        if len(arrays[name]) != n:
            raise StudyDataError(f"{path}: {name} has {len(arrays[name])} rows, timesteps {n}")
    for name in ("results", "falls", "forward_error_mps"):
        if arrays[name].ndim != 2 or not np.isfinite(arrays[name]).any(axis=1).all():
            raise StudyDataError(f"{path}: {name}: expected (evaluations, episodes) with a "
                                 f"finite value in every evaluation")
    up = np.where(arrays["falls"] > 0.5, np.nan, arrays["forward_error_mps"])
    counts = np.sum(np.isfinite(up), axis=1)
    standing = np.full(n, np.nan)
    standing[counts > 0] = np.nansum(up[counts > 0], axis=1) / counts[counts > 0]
    return Curve(match["config"], int(match["seed"]), arrays["timesteps"], arrays["elapsed_s"],
                 np.nanmean(arrays["falls"], axis=1),
                 np.nanmean(arrays["forward_error_mps"], axis=1),
                 np.nanmean(arrays["results"], axis=1), standing)


def read_final(folder: Path) -> Final:
    """The final ``best/`` model's figures from ``select/selection.json``.

    Raises
    ------
    StudyDataError
        If the selection is missing or names no chosen model among its rows.
    """
    path = folder / "select" / "selection.json"
    if not path.is_file():
        raise StudyDataError(f"{path}: missing (the run has not finished its selection)")
    data = json.loads(path.read_text())
    try:
        chosen = data["chosen"]
        row = next(r for r in data["candidates"] if r["name"] == chosen)
        return Final(int(row["episodes"]), int(row["falls"]), float(row["forward_error_mps"]),
                     float(row["mean_return"]), int(row["timesteps"]))
    except (KeyError, StopIteration, TypeError, ValueError) as error:
        raise StudyDataError(f"{path}: no figures of the chosen model ({error!r})") from None


@dataclass(frozen=True)
class ProtocolRow:
    """One group of a trial's ``train eval --protocol ... --out`` table: falls and tracking
    errors, the mean absolute error over the episodes and the absolute error of each
    episode's mean, averaged over the episodes (m/s, rad/s)."""

    group: str
    episodes: int
    falls: int
    forward_error_mps: float
    yaw_rate_error_radps: float
    forward_mean_error_mps: float
    yaw_rate_mean_error_radps: float


def read_protocol(path: Path) -> list[ProtocolRow] | None:
    """The rows of the protocol table at ``path``, None where there is no such file.

    Raises
    ------
    StudyDataError
        If the file is not a ``train eval --protocol ... --out`` table.
    """
    if not path.is_file():
        return None
    try:
        rows = [ProtocolRow(str(r["group"]), int(r["episodes"]), int(r["falls"]),
                            float(r["vx_error_mps"]), float(r["wz_error_radps"]),
                            float(r["vx_mean_error_mps"]), float(r["wz_mean_error_radps"]))
                for r in json.loads(path.read_text())["rows"]]
        if not rows:
            raise ValueError("no rows")
        return rows
    except (KeyError, TypeError, ValueError) as error:
        raise StudyDataError(f"{path}: not a protocol table ({error!r})") from None


def protocol_settings(path: Path) -> str:
    """What the protocol run at ``path`` held fixed, from its title without the policy: the
    env id, the protocol, episodes per group, their length and how commands came."""
    title = str(json.loads(path.read_text()).get("title", ""))
    return title.split(" on ", 1)[-1]


def pooled(falls: int, episodes: int) -> str:
    """``falls/episodes = rate % [Wilson 95 % interval]``, the seeds' episodes pooled."""
    low, high = wilson_interval(falls, episodes)
    return (f"{falls}/{episodes} = {100 * falls / episodes:.1f} % "
            f"[{100 * low:.1f}, {100 * high:.1f}]")


def spread(values: Sequence[float], digits: int = 3) -> str:
    """The seeds' mean +- standard deviation."""
    return f"{np.mean(values):.{digits}f} +- {np.std(values):.{digits}f}"


def protocol_table(study: Path, by_config: dict[str, list[tuple[Curve, Final]]],
                   name: Path) -> str | None:
    """A table of every trial's protocol results in ``<trial>/<name>`` (module docstring):
    per config and group, each seed's falls, the falls pooled with their Wilson interval,
    and the tracking errors (mean +- spread over seeds) of the episodes that stayed up, whose
    number is beside them (:func:`train.protocol.summary`); None where no trial has the file.

    Raises
    ------
    StudyDataError
        If some trials hold it and others do not (the table must not drop a seed), or their
        groups differ.
    """
    found = {(config, c.seed): read_protocol(study / f"{config}_seed={c.seed}" / name)
             for config, runs in by_config.items() for c, _ in runs}
    missing = sorted(f"{config}_seed={seed}" for (config, seed), v in found.items() if v is None)
    if len(missing) == len(found):
        return None
    if missing:
        raise StudyDataError(f"{study}: {name} missing in {missing}, present in others")
    tables = {key: rows for key, rows in found.items() if rows is not None}
    groups = {tuple(r.group for r in rows) for rows in tables.values()}
    if len(groups) != 1:
        raise StudyDataError(f"{study}: the trials' {name} hold different groups: {groups}")
    for config, runs in by_config.items():  # one config's seeds pool only like with like
        settings = {protocol_settings(study / f"{config}_seed={c.seed}" / name) for c, _ in runs}
        if len(settings) != 1:
            raise StudyDataError(f"{study}: {config}'s {name} ran with different settings: "
                                 f"{sorted(settings)}")

    lines = ["| config | group | falls, per seed | pooled (95 % CI) | errors over (episodes up) "
             "| forward error (m/s) | yaw-rate error (rad/s) "
             "| of the episode mean: forward / yaw rate |",
             "|---|---|---|---|---|---|---|---|"]
    for config, runs in by_config.items():
        for index, group in enumerate(next(iter(groups))):
            rows = [tables[(config, c.seed)][index] for c, _ in runs]
            falls = sum(r.falls for r in rows)
            episodes = sum(r.episodes for r in rows)
            lines.append(
                f"| {config} | {group} | {', '.join(f'{r.falls}/{r.episodes}' for r in rows)} "
                f"| {pooled(falls, episodes)} | {episodes - falls} "
                f"| {spread([r.forward_error_mps for r in rows])} "
                f"| {spread([r.yaw_rate_error_radps for r in rows])} "
                f"| {np.mean([r.forward_mean_error_mps for r in rows]):.3f} / "
                f"{np.mean([r.yaw_rate_mean_error_radps for r in rows]):.3f} |")
    return "\n".join(lines) + "\n"


def read_study(study: Path) -> dict[str, list[tuple[Curve, Final]]]:
    """Every trial folder under ``study``, by config, seeds in order."""
    folders = sorted(p for p in study.iterdir() if p.is_dir() and _TRIAL.match(p.name)) \
        if study.is_dir() else []
    if not folders:
        raise StudyDataError(f"{study}: no trial folders (<config>_seed=<seed>)")
    by_config: dict[str, list[tuple[Curve, Final]]] = {}
    for folder in folders:
        curve = read_curve(folder)
        by_config.setdefault(curve.config, []).append((curve, read_final(folder)))
    for runs in by_config.values():
        runs.sort(key=lambda run: run[0].seed)
    return by_config


def mean_curve(curves: Sequence[Curve], field: str) -> tuple[np.ndarray, np.ndarray]:
    """The seeds' mean of ``field`` at the evaluation steps they all reached.

    Seeds may have run for different lengths (the mean stops at the shortest) and one may
    miss an evaluation (a kill during it; the mean skips that step, with a message), but all
    must be evaluated on one grid: a seed off it (a run resumed off its evaluation grid)
    would drop most of its evaluations from the mean, so it is refused.

    Raises
    ------
    StudyDataError
        If the seeds share no step, or one was evaluated off the others' grid.
    """
    steps = [np.asarray(c.steps, dtype=np.int64) for c in curves]
    gaps = np.concatenate([np.diff(s) for s in steps if len(s) > 1] or [np.array([], int)])
    stride = int(np.bincount(gaps).argmax()) if len(gaps) and gaps.min() > 0 else 0
    if stride > 0:
        off = {f"{c.config}_seed={c.seed}": [int(v) for v in s if v % stride][:2]
               for c, s in zip(curves, steps, strict=True)}
        off = {name: values for name, values in off.items() if values}
        if off:
            raise StudyDataError(f"{curves[0].config}: evaluated off its grid of {stride:,} "
                                 f"steps ({off}): the seeds' curves cannot be averaged step "
                                 f"by step")
    common = sorted(set.intersection(*(set(s.tolist()) for s in steps)))
    if not common:
        raise StudyDataError(f"{curves[0].config}: its seeds share no evaluation step")
    last = min(int(s[-1]) for s in steps)
    holes = sorted(set(v for s in steps for v in s.tolist() if v <= last) - set(common))
    if holes:
        print(f"{curves[0].config}: evaluation steps {holes[:5]} missing in some seed; the "
              f"mean skips them", file=sys.stderr)
    values = [np.array([getattr(c, field)[c.steps.tolist().index(s)] for s in common])
              for c in curves]
    return np.array(common), np.mean(values, axis=0)


def steps_to_target(curves: Sequence[Curve], falls: bool = True,
                    forward: bool = True) -> float | None:
    """The first evaluation step at which the seed-mean curves meet the targets asked for:
    the fall rate <= 5 % (``falls``) and the forward error of the episodes that did not fall
    <= 0.1 m/s (``forward``); None if never within the runs' budget."""
    steps, fall_rate = mean_curve(curves, "fall_rate")
    # The forward error of the episodes that stood (NaN, never met, where a seed's all fell):
    # over every episode, a policy that falls within a second meets the target.
    _, error = mean_curve(curves, "standing_forward_error_mps")
    met = np.ones(len(steps), dtype=bool)
    if falls:
        met &= fall_rate <= FALL_TARGET
    if forward:
        met &= np.nan_to_num(error, nan=np.inf) <= FORWARD_TARGET_MPS
    reached = np.flatnonzero(met)
    return float(steps[reached[0]]) if len(reached) else None


def table(by_config: dict[str, list[tuple[Curve, Final]]]) -> str:
    """The Markdown table (module docstring).

    The steps to each target are read off the seed-mean curves of the in-training
    evaluations; each target apart, then both together. The final figures are the selected
    ``best/`` models' over 100 seeded episodes: the falls of each seed, then pooled over the
    seeds with the Wilson 95 % interval (which counts episodes, not seeds: the seeds' spread
    is in the per-seed column beside it).
    """
    lines = ["| config | seeds | steps to <= 5 % falls | to <= 0.1 m/s forward error | to both "
             "| final falls of 100, per seed | pooled (95 % CI) | final forward error (m/s) "
             "| final return |",
             "|---|---|---|---|---|---|---|---|---|"]
    for config, runs in by_config.items():
        curves = [c for c, _ in runs]
        budget = min(c.steps[-1] for c in curves)  # where the seed mean ends
        reach = []
        for falls, forward in ((True, False), (False, True), (True, True)):
            reached = steps_to_target(curves, falls=falls, forward=forward)
            reach.append(f"not within budget ({budget / 1e6:.2f} M)" if reached is None
                         else f"{reached / 1e6:.2f} M")
        episodes = sum(f.episodes for _, f in runs)
        falls = sum(f.falls for _, f in runs)
        per_seed = ", ".join(str(f.falls) if f.episodes == 100 else f"{f.falls}/{f.episodes}"
                             for _, f in runs)
        errors = [f.forward_error_mps for _, f in runs]
        returns = [f.mean_return for _, f in runs]
        lines.append(
            f"| {config} | {len(runs)} | {' | '.join(reach)} | {per_seed} "
            f"| {pooled(falls, episodes)} | {spread(errors)} | {spread(returns, 0)} |")
    return "\n".join(lines) + "\n"


def figure(by_config: dict[str, list[tuple[Curve, Final]]], out: Path) -> None:
    """Fall rate, forward error and return against steps (top) and wall-clock (bottom)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fields = (("fall_rate", "fall rate", FALL_TARGET), ("forward_error_mps",
              "forward error (m/s)", FORWARD_TARGET_MPS), ("mean_return", "return", None))
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5), constrained_layout=True)
    for colour, (config, runs) in zip(plt.rcParams["axes.prop_cycle"].by_key()["color"],
                                      by_config.items(), strict=False):
        curves = [c for c, _ in runs]
        for column, (field, label, target) in enumerate(fields):
            for row in range(2):
                ax = axes[row, column]
                for c in curves:
                    x = c.steps / 1e6 if row == 0 else c.elapsed_s / 3600.0
                    ax.plot(x, getattr(c, field), color=colour, alpha=0.3, linewidth=0.8)
                # The seeds' mean at the steps they share, placed at their mean wall-clock.
                steps, mean = mean_curve(curves, field)
                x = steps / 1e6 if row == 0 else mean_curve(curves, "elapsed_s")[1] / 3600.0
                ax.plot(x, mean, color=colour, linewidth=2.0,
                        label=f"{config} (mean of {len(curves)})")
                if target is not None:
                    ax.axhline(target, color="grey", linestyle=":", linewidth=0.8)
                ax.set_xlabel("training steps (M)" if row == 0 else "wall-clock (h)")
                ax.set_ylabel(label)
    axes[0, 0].legend(fontsize=8)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--study", required=True, help="the study's folder of run folders")
    parser.add_argument("--out", default="docs/study.png", help="figure (default %(default)s)")
    args = parser.parse_args(argv)
    by_config = read_study(Path(args.study))
    # Checked before anything is drawn.
    extra = [(title, protocol_table(Path(args.study), by_config, name))
             for title, name in PROTOCOL_TABLES]
    out = Path(args.out)
    figure(by_config, out)
    text = table(by_config)
    for title, found in extra:
        if found is not None:
            text += f"\n{title}:\n\n{found}"
    out.with_suffix(".md").write_text(text)
    print(text, end="")
    print(f"wrote {out} and {out.with_suffix('.md')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
