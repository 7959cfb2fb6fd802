"""scripts/terrain_falls.py: its judgements on made-up traces with known answers, and a real
replay of a protocol episode (the shipped policy on the steps group)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def script(load_script: Callable[[str], ModuleType]) -> ModuleType:
    return load_script("scripts/terrain_falls.py")


def _trace(script, seconds: float, ground, clearance=lambda t: (0.0, 0.0),
           stance=lambda t: (True, True), touch=lambda t: (True, True)):
    trace = script.Trace()
    for t in np.arange(0.02, seconds + 1e-9, 0.02):
        trace.time_s.append(float(t))
        trace.ground_under_trunk_m.append(float(ground(t)))
        trace.clearance_m.append(clearance(t))
        trace.stance.append(stance(t))
        trace.touch.append(touch(t))
    return trace


def test_a_late_touch_down_is_a_scheduled_stance_foot_in_the_air(script) -> None:
    # The left foot scheduled in stance from 3.0 s, 4 cm up and not touching until 3.1 s.
    in_air = lambda t: 3.0 - 1e-9 <= t < 3.1 - 1e-9  # noqa: E731
    trace = _trace(script, 5.0, ground=lambda t: 0.0,
                   clearance=lambda t: (0.0, 0.04 if in_air(t) else 0.0),
                   touch=lambda t: (True, not in_air(t)))
    late = trace.late_touchdowns()
    assert len(late) == 1
    t, foot, clear = late[0]
    assert foot == 1 and t == pytest.approx(3.0) and clear == pytest.approx(0.04)
    # A swing foot in the air is a swing, not a late touch-down; a 20 ms blip is not one either.
    swing = _trace(script, 5.0, ground=lambda t: 0.0, clearance=lambda t: (0.0, 0.04),
                   stance=lambda t: (True, False), touch=lambda t: (True, False))
    assert swing.late_touchdowns() == []
    blip = _trace(script, 5.0, ground=lambda t: 0.0,
                  clearance=lambda t: (0.04 if abs(t - 3.0) < 0.005 else 0.0, 0.0),
                  touch=lambda t: (abs(t - 3.0) >= 0.005, True))
    assert blip.late_touchdowns() == []


def test_the_ground_before_a_fall_is_judged_before_the_topple(script) -> None:
    # A 5 cm step up under the trunk at 8.5 s, the fall at 10 s: rose.
    up = _trace(script, 10.0, ground=lambda t: 0.05 if t >= 8.5 else 0.0)
    seen = script.before_fall(up)
    assert seen["ground"] == "rose" and seen["ground_change_m"] == pytest.approx(0.05)
    # The step swept over only while toppling (the last 0.4 s): level.
    topple = _trace(script, 10.0, ground=lambda t: 0.05 if t >= 9.8 else 0.0)
    assert script.before_fall(topple)["ground"] == "level"
    down = _trace(script, 10.0, ground=lambda t: -0.03 if t >= 9.0 else 0.0)
    assert script.before_fall(down)["ground"] == "dropped"
    # Windows where nothing fell: one a second from 2 s, 1.6 s long.
    counts = script.ground_windows(_trace(script, 20.0, ground=lambda t: 0.05 * (t >= 10.5)))
    assert sum(counts.values()) == 17 and counts["rose"] == 2 and counts["dropped"] == 0


def test_a_replay_reproduces_the_table_and_says_when_it_does_not(script, tmp_path,
                                                                 capsys) -> None:
    """The shipped policy's steps-group episode 0 replayed: the protocol's own episode (the
    same command); told it fell when it did not, the script says 'not reproduced'."""
    pytest.importorskip("onnxruntime")
    import bonnie_env  # noqa: F401
    from bonnie_env.versions import trained_on
    from train.deploy import load_onnx
    from train.protocol import PROTOCOLS, episode_command

    onnx = REPO / "models" / "policies" / "walk" / "policy.onnx"
    index = [g.name for g in PROTOCOLS["envelope"]].index("steps")
    command = episode_command(index, 0, PROTOCOLS["envelope"][index].commands)
    trace, result = script.replay(load_onnx(str(onnx)), trained_on(onnx.parent), "steps",
                                  {"seed": 0}, 100, {})
    assert np.allclose(result.command, command)
    assert len(trace.time_s) == round(result.length_s / 0.02)
    assert all(len(rows) == len(trace.time_s) for rows in (trace.stance, trace.touch,
                                                            trace.clearance_m))
    # A made-up table: episode 0 "fell" at 3 s.
    table = tmp_path / "table.json"
    table.write_text(json.dumps({"episodes": {"steps": [
        {"seed": 0, "fell": True, "length_s": 3.0, "command": list(command)}]}}))
    if result.fell and abs(result.length_s - 3.0) <= 0.05:
        pytest.skip("episode 0 really fell at 3 s")
    assert script.main([str(table), "--onnx", str(onnx), "--groups", "steps",
                        "--stayed", "0"]) == 0
    assert "not reproduced" in capsys.readouterr().out
