"""wbc.locomotion.layers and ActionSpace: each environment version's action layer by name."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from wbc.locomotion import (
    ACTION_LAYERS,
    ACTION_TABLE,
    ACTION_TABLE_V3,
    ActionSpace,
    LocomotionGains,
    RobotDescription,
    action_layer,
    action_to_physical,
    command_from_action,
    default_wbc_config,
    physical_to_action,
)
from wbc.locomotion.action import standing_action
from wbc.locomotion.ground import FLAT_GROUND_GAINS

_DESCRIPTION = Path(__file__).resolve().parents[2] / "models" / "bonnie_description.json"


@pytest.fixture(scope="module")
def robot() -> RobotDescription:
    with open(_DESCRIPTION) as file:
        return RobotDescription.from_dict(json.load(file))


def _same_config(a, b) -> bool:
    return all(np.array_equal(getattr(a, f.name), getattr(b, f.name))
               if isinstance(getattr(a, f.name), np.ndarray) else getattr(a, f.name) ==
               getattr(b, f.name) for f in dataclasses.fields(a))


def test_v1_and_v2_are_the_layers_their_environments_always_ran(robot) -> None:
    assert ACTION_LAYERS["v1"].gains == FLAT_GROUND_GAINS
    assert ACTION_LAYERS["v2"].gains == LocomotionGains()
    for name in ("v1", "v2"):
        layer = action_layer(name)
        assert layer.actions.table == ACTION_TABLE
        assert _same_config(layer.wbc_config(robot), default_wbc_config(robot))
        assert _same_config(layer.wbc_config(robot, "daqp"), default_wbc_config(robot, "daqp"))


def test_v3_changes_v2s_action_ranges_and_the_swing_yaw_alone(robot) -> None:
    v3 = action_layer("v3")
    assert _same_config(v3.wbc_config(robot), default_wbc_config(robot))
    assert v3.gains == LocomotionGains(swing_yaw_world=1.0)
    changed = {new[0] for old, new in zip(ACTION_TABLE, ACTION_TABLE_V3, strict=True)
               if old != new}
    assert changed == {"a_com_z_mps2", "roll_rad", "pitch_rad", "period_s", "foothold_y_m",
                       "swing_height_m"}
    for old, new in zip(ACTION_TABLE, ACTION_TABLE_V3, strict=True):
        assert new[1] == old[1]  # the same nominal gait values
        assert new[3] <= old[3] and new[4] >= old[4]  # widened, never narrowed
    zero = np.zeros(11)
    assert np.array_equal(v3.actions.to_physical(zero), action_layer("v2").actions.to_physical(
        zero))


def test_v4_is_v3_with_the_yaw_damping_raised_to_80(robot) -> None:
    v3, v4 = action_layer("v3"), action_layer("v4")
    assert v4.actions == v3.actions and v4.gains == v3.gains
    assert v3.yaw_damping is None and v4.yaw_damping == 80.0
    config, default = v4.wbc_config(robot), default_wbc_config(robot)
    assert config.k_wd[2, 2] == 80.0 and default.k_wd[2, 2] == 30.0
    k_wd = np.array(default.k_wd)
    k_wd[2, 2] = 80.0
    assert _same_config(config, dataclasses.replace(default, k_wd=k_wd))
    assert _same_config(v4.wbc_config(robot, "daqp"),
                        dataclasses.replace(default_wbc_config(robot, "daqp"), k_wd=k_wd))


def test_v5_is_v4_with_the_swing_clearance_and_nothing_else(robot) -> None:
    v4, v5 = action_layer("v4"), action_layer("v5")
    assert v5.actions == v4.actions and v5.yaw_damping == v4.yaw_damping == 80.0
    assert v4.gains.swing_clearance == 0.0 and v5.gains.swing_clearance == 0.15
    assert v5.gains._replace(swing_clearance=0.0) == v4.gains
    assert _same_config(v5.wbc_config(robot), v4.wbc_config(robot))


def test_a_layers_yaw_damping_replaces_the_defaults_and_nothing_else(robot) -> None:
    from wbc.locomotion import ActionLayer

    stiff = ActionLayer("stiff", ActionSpace(ACTION_TABLE), LocomotionGains(), 80.0)
    default = default_wbc_config(robot)
    k_wd = np.array(default.k_wd)
    k_wd[2, 2] = 80.0
    assert _same_config(stiff.wbc_config(robot), dataclasses.replace(default, k_wd=k_wd))
    assert default.k_wd[2, 2] == 30.0  # the default's own array untouched


def test_an_action_space_maps_both_ways_and_clips_to_its_table() -> None:
    space = ActionSpace(ACTION_TABLE_V3)
    rng = np.random.default_rng(0)
    low = np.array([r[3] for r in ACTION_TABLE_V3])
    high = np.array([r[4] for r in ACTION_TABLE_V3])
    for _ in range(50):
        physical = rng.uniform(low, high)
        back = space.to_physical(space.to_action(physical).astype(float))
        np.testing.assert_allclose(back, physical, rtol=0, atol=1e-6)  # float32 actions
    ends = space.to_physical(np.full(11, -1.0))
    assert ends[6] == 0.25 and ends[7] == 0.5 and ends[10] == 0.01  # clipped at low
    assert space.to_physical(np.ones(11))[6] == 0.7
    command = space.command(space.standing(), np.array([0.1, 0.0, 0.0]))
    assert command.duty == 1.0 and command.period_s == 0.5
    assert command.swing_height_m == pytest.approx(0.04)


def test_the_module_functions_map_the_v2_table_as_its_rows_say() -> None:
    """Against the table's own formula, ``clip(nominal + scale * a, low, high)`` row by row
    (an oracle apart from ``ActionSpace``'s vectorised code)."""
    action = np.linspace(-1.2, 1.2, 11)
    want = [min(max(nominal + scale * a, low), high)
            for (_, nominal, scale, low, high), a in zip(ACTION_TABLE, action, strict=True)]
    np.testing.assert_allclose(action_to_physical(action), want, rtol=0, atol=1e-15)
    physical = np.array([0.5, 0, -1, 0.1, 0, 0, 0.4, 0.7, 0.02, 0.01, 0.05])
    want_action = [max(-1.0, min(1.0, (v - nominal) / scale))
                   for (_, nominal, scale, _, _), v in zip(ACTION_TABLE, physical, strict=True)]
    np.testing.assert_allclose(physical_to_action(physical), want_action, rtol=0, atol=1e-7)
    stand = action_to_physical(standing_action())
    assert stand[7] == pytest.approx(1.0) and stand[6] == pytest.approx(0.5)
    command = command_from_action(action, np.array([0.3, 0.0, 0.1]))
    assert command.roll_rad == want[3] and command.period_s == want[6]
    np.testing.assert_array_equal(command.foothold_offset_m, want[8:10])


def test_a_scripted_gait_is_written_in_its_layers_action_space() -> None:
    """The same physical gait through another table is another action."""
    from wbc.locomotion import ActionLayer

    shifted = tuple((n, 0.55, s, lo, hi) if n == "period_s" else (n, nom, s, lo, hi)
                    for n, nom, s, lo, hi in ACTION_TABLE)
    layer = ActionLayer("shifted", ActionSpace(shifted), LocomotionGains())
    import importlib.util

    if importlib.util.find_spec("mujoco") is None:
        pytest.skip("the scripted controller is bonnie_env's")
    from bonnie_env.scripted import ScriptedController

    mine, theirs = ScriptedController("walk", layer), ScriptedController("walk")
    assert mine.action[6] != theirs.action[6]
    assert layer.actions.to_physical(mine.action.astype(float))[6] == pytest.approx(0.5)
    assert mine.layer is layer and theirs.layer is ACTION_LAYERS["v2"]


@pytest.mark.parametrize(("table", "message"), [
    (ACTION_TABLE[:-1], "expected the entries"),
    ((ACTION_TABLE[1], ACTION_TABLE[0], *ACTION_TABLE[2:]), "expected the entries"),
    ((*ACTION_TABLE[:-1], ("swing_height_m", 0.04, 0.0, 0.02, 0.08)), "swing_height_m"),
    ((*ACTION_TABLE[:-1], ("swing_height_m", 0.10, 0.04, 0.02, 0.08)), "swing_height_m"),
])
def test_a_malformed_table_is_refused(table, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        ActionSpace(table)


def test_an_unknown_layer_is_refused_naming_the_known_ones() -> None:
    for bad in ("v9", None, 3):
        with pytest.raises(ValueError, match=r"\['v1', 'v2', 'v3', 'v4', 'v5'\]"):
            action_layer(bad)
    layer = ACTION_LAYERS["v3"]
    assert action_layer(layer) is layer
