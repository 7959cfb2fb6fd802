"""Where a policy falls: a protocol table's falls traced to the conditions of their episodes.

``python scripts/envelope_failures.py runs/envelope.json [more.json ...]``

Reads the JSON that ``python -m train eval --protocol envelope --out FILE`` writes (its
``episodes``: each episode's seed, held command, push direction, whether it fell and when;
its ``groups``: each group's command ranges and push) and prints, per group, the falls in
bins of what the episode met:

- groups with a held command: the forward command (m/s) in bins of 0.4 m/s, the lateral
  and yaw commands' magnitudes (m/s, rad/s) within and beyond half their range's largest,
  and the corner of the box (forward above 0.8 m/s with lateral or yaw beyond half);
- push groups: the push's direction in four sectors of the heading, and how many fell before
  the push came (those say nothing about the push);
- every group: when the falls came (in the first 2 s, the ramp's, or later).

Each cell is ``falls of episodes``. A file without episode records (a table written before
they were kept) raises, naming it.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

#: When the pushes come where a file does not say (s; train.protocol.Group.push_at_s).
PUSH_AT_S = 5.0
#: A fall in the first seconds meets the start and the command's ramp, not the walk.
EARLY_S = 2.0
#: The sectors of a push's direction (rad from the heading, counter-clockwise; the push's
#: travel: 0 pushes the robot forward, from behind).
SECTORS = (("from behind", -math.pi / 4), ("from the right", math.pi / 4),
           ("from the front", 3 * math.pi / 4), ("from the left", 5 * math.pi / 4))


Episode = dict[str, Any]


def load(path: Path) -> tuple[str, dict[str, list[Episode]], dict[str, dict[str, Any]]]:
    """The table's title, its episodes per group and the groups' definitions (empty where the
    file has none), or ValueError naming what is missing."""
    data = json.loads(Path(path).read_text())
    episodes = data.get("episodes")
    if not isinstance(episodes, dict) or not episodes:
        raise ValueError(f"{path}: no episode records (written before train eval --out kept "
                         f"them: run the protocol again)")
    return str(data.get("title", path)), episodes, data.get("groups") or {}


def cell(episodes: Sequence[Episode]) -> str:
    """``falls of episodes``."""
    return f"{sum(bool(e['fell']) for e in episodes)} of {len(episodes)}"


def sector(angle_rad: float) -> str:
    """The name of the sector a push's direction lies in."""
    # The protocol's evenly spaced angles land on the edges for some episode counts: a
    # nudge keeps an edge in the sector it opens, whatever the rounding of 2 pi k / n.
    turned = (angle_rad - SECTORS[0][1] + 1e-9) % (2 * math.pi)
    return SECTORS[int(turned // (math.pi / 2)) % 4][0]


def binned(episodes: Sequence[Episode], key: Callable[[Episode], str],
           order: Sequence[str]) -> list[tuple[str, str]]:
    """``(bin, cell)`` for every bin of ``order`` that holds an episode."""
    groups: dict[str, list[Episode]] = {}
    for episode in episodes:
        groups.setdefault(key(episode), []).append(episode)
    return [(name, cell(groups[name])) for name in order if name in groups]


def forward_bin(vx_mps: float) -> str:
    """The 0.4 m/s bin of a forward command, as ``[low, high)``."""
    low = math.floor(vx_mps / 0.4 + 1e-9) * 0.4
    return f"forward {low:+.1f}..{low + 0.4:+.1f}"


def command_rows(episodes: Sequence[Episode],
                 ranges: Sequence[Sequence[float]] | None = None) -> list[tuple[str, str]]:
    """Falls by the held command: forward bins, lateral and yaw halves (of the ``ranges``'
    largest magnitudes, else the episodes'), the box's corner."""
    commands = [e["command"] for e in episodes]
    largest = ([max(abs(low), abs(high)) for low, high in ranges] if ranges else
               [max(abs(c[axis]) for c in commands) for axis in range(3)])
    vy_half, wz_half = largest[1] / 2, largest[2] / 2
    edges = sorted({forward_bin(c[0]) for c in commands},
                   key=lambda name: float(name.split()[1].split("..")[0]))
    rows = binned(episodes, lambda e: forward_bin(e["command"][0]), edges)
    # No "|x|" in a label: a pipe would split the Markdown table's cell.
    for axis, name, half in ((1, "lateral", vy_half), (2, "yaw", wz_half)):
        below, above = f"{name} within +-{half:.2f}", f"{name} beyond +-{half:.2f}"
        rows += binned(episodes, lambda e, axis=axis, half=half, below=below, above=above:
                       below if abs(e["command"][axis]) < half else above, (below, above))
    corner = [e for e in episodes if e["command"][0] > 0.8
              and (abs(e["command"][1]) >= vy_half or abs(e["command"][2]) >= wz_half)]
    if corner:
        rows.append(("forward > 0.8 with lateral or yaw beyond half", cell(corner)))
    return rows


def push_rows(episodes: Sequence[Episode], push_at_s: float = PUSH_AT_S,
              ) -> list[tuple[str, str]]:
    """Falls by the push's direction, among the episodes that lasted past it (the push comes
    at the first step at or after ``push_at_s``, so one that ended by then never met it)."""
    before = [e for e in episodes if e["length_s"] <= push_at_s]
    met = [e for e in episodes if e["length_s"] > push_at_s]
    rows = [("fell before the push", f"{sum(bool(e['fell']) for e in before)} of "
                                     f"{len(episodes)}")]
    if not all(e["fell"] for e in before):
        rows.append(("ended before the push (shorter episodes)",
                     f"{sum(not e['fell'] for e in before)} of {len(episodes)}"))
    rows += binned(met, lambda e: sector(e["push_angle_rad"]), [name for name, _ in SECTORS])
    return rows


def timing_rows(episodes: Sequence[Episode]) -> list[tuple[str, str]]:
    """When the falls came."""
    falls = [e for e in episodes if e["fell"]]
    early = sum(e["length_s"] < EARLY_S for e in falls)
    return [(f"falls in the first {EARLY_S:.0f} s / later", f"{early} / {len(falls) - early}")]


def group_rows(episodes: Sequence[Episode], group: dict[str, Any] | None = None,
               ) -> list[tuple[str, str]]:
    """Every row this script has for one group's episodes (``group``: its definition, as
    :func:`train.protocol.group_records` writes it, where the file has one)."""
    group = group or {}
    rows = [("all", cell(episodes))]
    if any(e.get("push_angle_rad") is not None for e in episodes):
        rows += push_rows(episodes, float(group.get("push_at_s", PUSH_AT_S)))
    elif all(e.get("command") is not None for e in episodes):
        rows += command_rows(episodes, group.get("commands"))
    return rows + timing_rows(episodes)


def report(path: Path) -> str:
    """The Markdown tables of one protocol file."""
    title, groups, definitions = load(path)
    lines = [f"{title} ({path})", ""]
    for name, episodes in groups.items():
        if not episodes:
            continue
        lines += [f"| {name} | falls |", "|---|---|"]
        lines += [f"| {label} | {value} |"
                  for label, value in group_rows(episodes, definitions.get(name))]
        lines.append("")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("files", nargs="+", type=Path, help="protocol JSON (train eval --out)")
    args = parser.parse_args(argv)
    try:
        print("\n".join(report(path) for path in args.files))
    except (OSError, ValueError) as error:
        print(f"envelope_failures: {error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
