"""Uneven ground (``bonnie_env.terrain``): the generated fields, MuJoCo's view of them, and the
environment on them (resets, copies, falls, rendering)."""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np
import pytest

from bonnie_env import terrain as T  # noqa: N812  (short: T.generate, T.KINDS)
from bonnie_env.env import BonnieEnv
from bonnie_env.robot import scene_xml

P = T.TerrainParameters()


def _axis() -> np.ndarray:
    return np.linspace(-P.half_size_m, P.half_size_m, P.cells)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rough_ground_is_bounded_and_flat_at_the_start(seed: int) -> None:
    heights = T.generate("rough", np.random.default_rng(seed), P)
    assert heights.shape == (P.cells, P.cells)
    assert np.abs(heights).max() <= P.rough_m + 1e-12
    assert np.abs(heights).max() > 0.8 * P.rough_m  # it is rough, not nearly flat
    x = _axis()
    start = np.hypot(x[None, :], x[:, None]) <= P.start_radius_m
    assert np.abs(heights[start]).max() == 0.0


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_slopes_never_exceed_the_largest_angle(seed: int) -> None:
    heights = T.generate("slope", np.random.default_rng(seed), P)
    # Finite differences along both grid axes: the gradient's components are each at most
    # tan(slope) (the ramps run along a random direction).
    limit = math.tan(math.radians(P.slope_deg))
    assert np.abs(np.diff(heights, axis=0)).max() / P.cell_m <= limit + 1e-9
    assert np.abs(np.diff(heights, axis=1)).max() / P.cell_m <= limit + 1e-9
    x = _axis()
    near = np.hypot(x[None, :], x[:, None]) <= 0.4  # inside the plateau at the start
    assert np.abs(heights[near]).max() == 0.0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_steps_rise_or_drop_by_at_most_the_largest_step(seed: int) -> None:
    heights = T.generate("steps", np.random.default_rng(seed), P)
    levels = np.unique(np.round(heights, 12))
    assert len(levels) > 10
    # Neighbouring cells differ by one step at most (never two steps at once) ...
    assert np.abs(np.diff(heights, axis=0)).max() <= P.step_m + 1e-12
    assert np.abs(np.diff(heights, axis=1)).max() <= P.step_m + 1e-12
    assert np.abs(heights).max() <= T.MAX_HEIGHT_M
    # ... and the robot starts on level ground at z = 0.
    centre = P.cells // 2
    window = heights[centre - 5:centre + 6, centre - 5:centre + 6]
    assert np.abs(window).max() == 0.0


def test_height_at_agrees_with_mujocos_ray_cast_on_the_field() -> None:
    """An independent reference: MuJoCo's own collision surface, probed by ``mj_ray``."""
    model = T.terrain_model(str(scene_xml()), {"slope": 1.0}, P)
    data = mujoco.MjData(model)
    field = T.Terrain(model, {"slope": 1.0}, P)
    field.draw(np.random.default_rng(4))
    mujoco.mj_forward(model, data)
    rng = np.random.default_rng(0)
    geom = np.zeros(1, np.int32)
    errors = []
    for x, y in rng.uniform(2.0, 12.0, size=(200, 2)) * rng.choice([-1, 1], size=(200, 2)):
        distance = mujoco.mj_ray(model, data, np.array([x, y, 1.0]), np.array([0.0, 0.0, -1.0]),
                                 None, 1, -1, geom)
        assert geom[0] == field.geom_id
        errors.append(abs((1.0 - distance) - field.height_at(x, y)))
    # On a plane both are exact (float32 storage aside); in a cell across a ramp's kink
    # MuJoCo's two triangles and the bilinear patch part by at most tan(slope) cell / 4.
    assert np.median(errors) < 1e-6
    assert max(errors) <= math.tan(math.radians(P.slope_deg)) * P.cell_m / 4
    assert field.height_at(100.0, 0.0) < -T.MAX_HEIGHT_M  # beyond the edge: the low floor


def test_bad_terrain_arguments_are_refused_by_name() -> None:
    with pytest.raises(ValueError, match="terrain"):
        BonnieEnv(terrain="lava")
    with pytest.raises(ValueError, match="terrain"):
        BonnieEnv(terrain={"rough": -1.0})
    with pytest.raises(ValueError, match="terrain_parameters"):
        BonnieEnv(terrain="rough", terrain_parameters={"cell_m": 0.1})
    assert T.check_terrain({"flat": 1, "rough": 3}) == {"flat": 0.25, "rough": 0.75}


def test_each_reset_draws_the_seeds_terrain_and_a_mixture_draws_every_kind() -> None:
    env = BonnieEnv(terrain={"flat": 1.0, "rough": 1.0, "slope": 1.0, "steps": 1.0},
                    push_interval_s=None)
    kinds, fields = [], {}
    for seed in range(16):
        _, info = env.reset(seed=seed)
        kinds.append(info["terrain"])
        fields[seed] = env.model.hfield_data.copy()
    assert set(kinds) == set(T.KINDS)
    env.reset(seed=3)
    np.testing.assert_array_equal(env.model.hfield_data, fields[3])  # the seed decides
    assert not np.array_equal(fields[0], fields[1])
    env.close()


def test_a_copy_of_an_env_on_rough_ground_continues_on_the_same_ground() -> None:
    env = BonnieEnv(terrain="rough", push_interval_s=None)
    env.reset(seed=5, options={"command": [0.3, 0.0, 0.0]})
    action = np.zeros(env.action_space.shape, np.float32)
    for _ in range(10):
        env.step(action)
    twin = copy.deepcopy(env)
    np.testing.assert_array_equal(twin.model.hfield_data, env.model.hfield_data)
    for _ in range(20):
        a, b = env.step(action), twin.step(action)
        np.testing.assert_array_equal(a[0], b[0])
    env.close()
    twin.close()


def test_the_robot_stands_on_every_terrain_and_a_fall_is_judged_from_the_ground() -> None:
    """Standing for 2 s on each kind (the start area is level) without a fall, and the action
    layer's ground stays the start's."""
    for kind in T.KINDS:
        env = BonnieEnv(terrain=kind, stand_only=True, push_interval_s=None)
        env.reset(seed=1)
        stand = np.zeros(env.action_space.shape, np.float32)
        stand[7] = 1.0  # duty 1
        for _ in range(100):
            _, _, terminated, _, _ = env.step(stand)
            assert not terminated, kind
        assert abs(env.controller.ground_height_m) < 0.02, kind
        env.close()


def test_a_terrain_scene_renders_its_height_field() -> None:
    frames = {}
    for kind in ("flat", "steps"):
        env = BonnieEnv(terrain=kind, render_mode="rgb_array", width=96, height=72)
        env.reset(seed=0)
        frames[kind] = env.render().astype(float)
        env.reset(seed=1)  # a new field is uploaded to the live renderer
        frames[kind + "_again"] = env.render().astype(float)
        env.close()
    assert frames["flat"].shape == (72, 96, 3)
    assert np.abs(frames["flat"] - frames["steps"]).mean() > 1.0  # the steps are visible
    assert np.abs(frames["steps"] - frames["steps_again"]).mean() > 0.1  # and redrawn


@pytest.mark.parametrize(("field", "value"), [("cell_m", 0.0), ("half_size_m", -1.0),
                                              ("step_m", math.nan), ("slope_deg", 30.0),
                                              ("rough_m", 0.5), ("cell_m", 0.001)])
def test_terrain_parameters_are_checked_by_name(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=f"terrain_parameters|{field}"):
        T.TerrainParameters(**{field: value})
