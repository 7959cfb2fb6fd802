"""scripts/action_bounds.py: the shares of steps at each physical bound, and a real run."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wbc.locomotion import ACTION_TABLE, physical_to_action

from script_loading import LoadScript

REPO = Path(__file__).resolve().parents[2]


def test_the_shares_count_the_steps_at_or_past_each_physical_bound(
        load_script: LoadScript) -> None:
    names = [row[0] for row in ACTION_TABLE]
    duty, height = names.index("duty"), names.index("swing_height_m")
    physical = np.tile([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.6, 0.0, 0.0, 0.04], (4, 1))
    physical[:, duty] = [0.2, 0.5, 0.7, 1.0]  # 0.2 lies past the 0.5 bound, 0.5 on it
    physical[:, height] = [0.02, 0.05, 0.05, 0.05]
    rows = {r["action"]: r for r in load_script("scripts/action_bounds.py").bound_shares(
        physical_to_action(physical).astype(float))}
    assert rows["duty"]["at_low"] == pytest.approx(0.5)
    assert rows["duty"]["at_high"] == pytest.approx(0.25)
    assert rows["duty"]["mean"] == pytest.approx(0.6)  # of the values asked for, unclipped
    assert rows["swing_height_m"]["at_low"] == pytest.approx(0.25)
    assert rows["swing_height_m"]["at_high"] == 0.0
    assert rows["a_com_x_mps2"]["at_low"] == rows["a_com_x_mps2"]["at_high"] == 0.0


def test_the_script_runs_the_shipped_policy_on_a_group(tmp_path: Path) -> None:
    out = tmp_path / "bounds.json"
    done = subprocess.run(
        [sys.executable, "scripts/action_bounds.py", "--episodes", "1", "--groups", "commands",
         "--json", str(out)], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    import json

    table = json.loads(out.read_text())
    assert list(table) == ["commands"] and table["commands"]["episodes"] == 1
    assert [r["action"] for r in table["commands"]["actions"]] == [r[0] for r in ACTION_TABLE]
    assert 0 < table["commands"]["steps"] <= 1000
    refused = subprocess.run([sys.executable, "scripts/action_bounds.py", "--groups", "moon"],
                             cwd=REPO, capture_output=True, text=True, timeout=120)
    assert refused.returncode == 2 and "'moon' is not a group" in refused.stderr
