"""``scripts/envelope_failures.py``: a protocol table's falls traced to their episodes."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import pytest

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "envelope_failures.py"


@pytest.fixture(scope="module")
def failures(load_script: Callable[[str], ModuleType]) -> ModuleType:
    return load_script("scripts/envelope_failures.py")


def episode(fell: bool, length_s: float = 20.0, command=(0.5, 0.0, 0.0), angle=None) -> dict:
    return {"fell": fell, "length_s": length_s if not fell else min(length_s, 19.0),
            "seed": 0, "command": list(command) if command is not None else None,
            "push_angle_rad": angle}


def test_push_directions_fall_in_their_sectors(failures) -> None:
    """Eight evenly spaced pushes (train.protocol's angles 2 pi k / 8): 0 pushes forward (from
    behind), pi/2 to the left (from the right); a sector's lower edge belongs to it."""
    names = [failures.sector(2 * math.pi * k / 8) for k in range(8)]
    assert names == ["from behind", "from the right", "from the right", "from the front",
                     "from the front", "from the left", "from the left", "from behind"]
    assert failures.sector(-0.1) == failures.sector(2 * math.pi - 0.1) == "from behind"
    for n in (8, 16, 20, 40, 100, 200, 400):  # evenly spaced pushes: evenly shared sectors
        names = [failures.sector(2 * math.pi * k / n) for k in range(n)]
        assert {names.count(name) for name, _ in failures.SECTORS} == {n // 4}, n


def test_push_rows_leave_out_the_falls_before_the_push(failures) -> None:
    """Also at the push time a file's group gives."""
    late = [episode(True, 6.0, angle=0.0), episode(False, angle=0.0)]
    assert dict(failures.group_rows(late, {"push_at_s": 7.0}))["fell before the push"] == \
        "1 of 2"
    assert dict(failures.group_rows(late))["fell before the push"] == "0 of 2"
    # Episodes shorter than the push time (a smoke run's) never met it: no sector holds them.
    short = dict(failures.group_rows([episode(False, 0.5, angle=0.0)]))
    assert short["ended before the push (shorter episodes)"] == "1 of 1"
    assert "from behind" not in short
    episodes = [episode(True, 3.0, angle=0.0),           # fell before the push at 5 s
                episode(True, 6.0, angle=math.pi / 2),   # from the right, fell
                episode(False, angle=math.pi / 2),
                episode(False, angle=math.pi),
                episode(True, 5.5, angle=3 * math.pi / 2)]
    rows = dict(failures.group_rows(episodes))
    assert rows["all"] == "3 of 5"
    assert rows["fell before the push"] == "1 of 5"
    assert rows["from the right"] == "1 of 2"
    assert rows["from the front"] == "0 of 1"
    assert rows["from the left"] == "1 of 1"
    assert "from behind" not in rows  # its only episode fell before the push
    assert rows["falls in the first 2 s / later"] == "0 / 3"


def test_command_rows_bin_forward_lateral_yaw_and_the_corner(failures) -> None:
    episodes = [episode(True, 1.0, (1.0, 0.3, 0.0)),    # corner (lateral), early fall
                episode(True, 8.0, (0.9, 0.0, 1.0)),    # corner (yaw)
                episode(False, command=(0.9, 0.0, 0.0)),
                episode(False, command=(-0.5, -0.4, 0.2)),
                episode(False, command=(0.1, 0.1, -1.2))]
    rows = dict(failures.group_rows(episodes))
    assert rows["all"] == "2 of 5"
    assert rows["forward +0.8..+1.2"] == "2 of 3"
    assert rows["forward -0.8..-0.4"] == "0 of 1"
    assert rows["forward +0.0..+0.4"] == "0 of 1"
    assert rows["lateral within +-0.20"] == "1 of 3" and rows["lateral beyond +-0.20"] == "1 of 2"
    assert rows["yaw within +-0.60"] == "1 of 3" and rows["yaw beyond +-0.60"] == "1 of 2"
    assert rows["forward > 0.8 with lateral or yaw beyond half"] == "2 of 2"
    assert rows["falls in the first 2 s / later"] == "1 / 1"
    # The group's ranges, where the file has them, set the halves (not the episodes' largest).
    ranged = dict(failures.group_rows(episodes, {"commands": [[-0.5, 1.2], [-1.0, 1.0],
                                                              [-2.0, 2.0]]}))
    assert ranged["lateral within +-0.50"] == "2 of 5" and ranged["yaw within +-1.00"] == "1 of 3"
    assert "lateral beyond +-0.50" not in ranged
    assert ranged["forward > 0.8 with lateral or yaw beyond half"] == "1 of 1"


def test_the_command_line_reads_files_and_refuses_a_table_without_episodes(tmp_path) -> None:
    table = tmp_path / "envelope.json"
    table.write_text(json.dumps({"title": "t", "rows": [], "episodes": {
        "commands": [episode(False), episode(True, 4.0)],
        "task": [episode(True, 1.0, command=None)]}}))
    done = subprocess.run([sys.executable, str(SCRIPT), str(table)], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "| commands | falls |" in done.stdout and "| all | 1 of 2 |" in done.stdout
    assert "| task | falls |" in done.stdout and "| all | 1 of 1 |" in done.stdout
    old = tmp_path / "old.json"
    old.write_text(json.dumps({"title": "t", "rows": []}))
    done = subprocess.run([sys.executable, str(SCRIPT), str(old)], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 1 and "no episode records" in done.stderr
