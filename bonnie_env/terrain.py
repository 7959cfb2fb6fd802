"""The ground Bonnie walks on: flat, rough, sloped or stepped, drawn anew for every episode.

Uneven ground is one MuJoCo height field (``<hfield>``, :data:`HFIELD`) added to the scene
with ``mujoco.MjSpec``. Its heights are rewritten at each reset from the episode's random
generator (MuJoCo collides with ``hfield_data`` as it stands; a renderer uploads it again, see
:meth:`bonnie_env.rendering.SceneRenderer.terrain_changed`). The floor plane stays under the
field, :data:`MAX_HEIGHT_M` below the start: beyond the field's edge a robot falls.

Kinds (:data:`KINDS`), each with a flat start area around the origin where the robot is placed:

- ``"flat"``: the plane; no height field in the scene at all (the v1 scene, bit for bit).
- ``"rough"``: random bumps of up to +-``rough_m`` (2 cm), interpolated from a grid of
  ``rough_cell_m`` (10 cm, about half a foot), so a sole stands on a slant, not on a spike.
- ``"slope"``: ramps of a uniform angle up to ``slope_deg`` (10 degrees) across a random
  direction, up, across a plateau and down again (a trapezoid wave of ramp ``ramp_m``).
- ``"steps"``: stripes across a random direction, ``step_width_m`` deep, each a uniform
  ``+-step_m`` (5 cm) above or below the last one.

A mixture (``{"flat": 1, "rough": 1, ...}``) draws the kind per episode with those weights.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

#: Terrain kinds.
KINDS = ("flat", "rough", "slope", "steps")
#: Name of the height field asset and of its geom.
HFIELD = "terrain"
#: Largest height (m) of the field above or below the start; the floor plane is this far down.
MAX_HEIGHT_M = 0.3


@dataclass(frozen=True)
class TerrainParameters:
    """Sizes of the generated terrain (m, degrees).

    Attributes
    ----------
    half_size_m
        Half the side of the square field (m): 16 m, 20 s at 0.8 m/s in a straight line.
    cell_m
        Grid spacing of the field (m): a 5 cm step edge rises over one cell (45 degrees).
        MuJoCo's foot-field collisions cost about as much as the rest of a step; 4 cm cells
        were 10 % slower.
    start_radius_m
        Radius of the flat start area around the origin (m), blended into the terrain over
        another radius.
    rough_m, rough_cell_m
        Largest bump height (m) and the spacing of the random bump grid (m).
    slope_deg, ramp_m, plateau_m
        Largest slope angle (degrees), the length of a ramp and of a plateau (m).
    step_m, step_width_m
        Largest rise or drop of one step (m) and the depth of a step (m).
    """

    half_size_m: float = 16.0
    cell_m: float = 0.05
    start_radius_m: float = 0.5
    rough_m: float = 0.02
    rough_cell_m: float = 0.1
    slope_deg: float = 10.0
    ramp_m: float = 1.5
    plateau_m: float = 1.0
    step_m: float = 0.05
    step_width_m: float = 0.5

    def __post_init__(self) -> None:
        for name in ("half_size_m", "cell_m", "start_radius_m", "rough_cell_m", "ramp_m",
                     "plateau_m", "step_width_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"terrain_parameters.{name}: expected a positive number, got "
                                 f"{value!r}")
        if self.half_size_m / self.cell_m > 2000:
            raise ValueError(f"terrain_parameters: {self.half_size_m} m at {self.cell_m} m "
                             f"cells is over 4001 x 4001 samples")
        limits = {"rough_m": self.rough_m, "step_m": self.step_m,
                  "slope_deg": math.tan(math.radians(min(self.slope_deg, 89.0))) * self.ramp_m}
        for name, height in limits.items():
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"terrain_parameters.{name}: expected a non-negative number, "
                                 f"got {value!r}")
            if height > MAX_HEIGHT_M:
                raise ValueError(f"terrain_parameters.{name}: {value} reaches {height:.3f} m, "
                                 f"beyond the field's +-{MAX_HEIGHT_M} m")

    @property
    def cells(self) -> int:
        """Samples along each side of the field."""
        return round(2.0 * self.half_size_m / self.cell_m) + 1


def check_terrain(terrain: str | Mapping[str, float]) -> dict[str, float]:
    """The terrain argument as normalised weights ``{kind: probability}``; ``ValueError``
    names an unknown kind or a bad weight."""
    weights = {terrain: 1.0} if isinstance(terrain, str) else dict(terrain)
    unknown = set(weights) - set(KINDS)
    if unknown:
        raise ValueError(f"terrain: unknown kinds {sorted(unknown)}; expected some of {KINDS}")
    values = np.array(list(weights.values()), dtype=float)
    if values.size == 0 or not np.isfinite(values).all() or (values < 0).any() \
            or values.sum() <= 0:
        raise ValueError(f"terrain: weights must be finite, non-negative and not all zero, got "
                         f"{weights}")
    return {kind: float(w) / float(values.sum()) for kind, w in weights.items() if w > 0}


def add_height_field(spec: mujoco.MjSpec, parameters: TerrainParameters) -> None:
    """Add the height field and its geom to a scene's spec, and lower the floor plane under it.

    The geom sits :data:`MAX_HEIGHT_M` below the origin and spans ``2 MAX_HEIGHT_M``, so a
    normalised height of 0.5 is the start's level, z = 0.
    """
    n = parameters.cells
    spec.add_hfield(name=HFIELD, nrow=n, ncol=n,
                    size=[parameters.half_size_m, parameters.half_size_m, 2.0 * MAX_HEIGHT_M,
                          0.1], userdata=np.full(n * n, 0.5).tolist())
    # The floor's checker material: its 0.5 m squares show slopes, steps and speed.
    spec.worldbody.add_geom(name=HFIELD, type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname=HFIELD,
                            pos=[0.0, 0.0, -MAX_HEIGHT_M], material="floor")
    floor = spec.geom("floor")
    floor.pos = [0.0, 0.0, -MAX_HEIGHT_M - 0.01]


def _start_blend(x: NDArray[np.float64], y: NDArray[np.float64],
                 radius_m: float) -> NDArray[np.float64]:
    """0 inside ``radius_m`` of the origin, rising smoothly to 1 at twice that radius."""
    r = np.sqrt(x * x + y[:, None] ** 2)
    s = np.clip(r / radius_m - 1.0, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def generate(kind: str, rng: np.random.Generator, parameters: TerrainParameters,
             ) -> NDArray[np.float64]:
    """Heights (m, z above the start's level) of a new field of ``kind``, (cells, cells),
    row ``i`` at ``y = -half + i cell``, column ``j`` at ``x = -half + j cell``."""
    p = parameters
    n = p.cells
    axis = np.linspace(-p.half_size_m, p.half_size_m, n)
    if kind == "flat":
        return np.zeros((n, n))
    if kind == "rough":
        coarse_n = math.ceil(2.0 * p.half_size_m / p.rough_cell_m) + 2
        coarse = rng.uniform(-p.rough_m, p.rough_m, size=(coarse_n, coarse_n))
        # Bilinear interpolation of the bump grid at the field's samples (vectorised).
        g = (axis + p.half_size_m) / p.rough_cell_m
        i0 = np.minimum(g.astype(int), coarse_n - 2)
        f = g - i0
        rows = coarse[i0] * (1.0 - f)[:, None] + coarse[i0 + 1] * f[:, None]
        heights = rows[:, i0] * (1.0 - f)[None, :] + rows[:, i0 + 1] * f[None, :]
        return heights * _start_blend(axis, axis, p.start_radius_m)
    angle = rng.uniform(0.0, 2.0 * math.pi)
    s = math.cos(angle) * axis[None, :] + math.sin(angle) * axis[:, None]  # along the direction
    if kind == "slope":
        rise = math.tan(math.radians(rng.uniform(0.0, p.slope_deg))) * p.ramp_m
        period = 2.0 * (p.ramp_m + p.plateau_m)
        # Trapezoid wave: plateau at 0 (centred on the start), ramp up, plateau, ramp down.
        u = np.mod(s + 0.5 * p.plateau_m, period)
        up = np.clip((u - p.plateau_m) / p.ramp_m, 0.0, 1.0)
        down = np.clip((u - 2.0 * p.plateau_m - p.ramp_m) / p.ramp_m, 0.0, 1.0)
        return rise * (up - down)
    if kind == "steps":
        count = math.ceil(2.0 * math.sqrt(2.0) * p.half_size_m / p.step_width_m) + 2
        centre = count // 2
        rises = rng.uniform(-p.step_m, p.step_m, size=count)
        levels = np.cumsum(rises)
        levels -= levels[centre]  # the start's stripe is at z = 0
        levels = np.clip(levels, -MAX_HEIGHT_M + 0.02, MAX_HEIGHT_M - 0.02)
        # The start's stripe is |s| < start_radius (wide enough to stand and turn on); the
        # others are step_width deep on either side.
        beyond = np.maximum(np.abs(s) - p.start_radius_m, 0.0)
        index = (np.sign(s) * np.ceil(beyond / p.step_width_m)).astype(int) + centre
        return levels[np.clip(index, 0, count - 1)]
    raise ValueError(f"terrain: unknown kind {kind!r}")


class Terrain:
    """The height field of one scene and the episode's terrain in it.

    Parameters
    ----------
    model
        A scene built with :func:`add_height_field` (or a flat scene, for ``"flat"`` only).
    weights
        :func:`check_terrain`'s ``{kind: probability}``.
    parameters
        Sizes of the generated terrain.
    """

    def __init__(self, model: mujoco.MjModel, weights: dict[str, float],
                 parameters: TerrainParameters) -> None:
        self.model, self.weights, self.parameters = model, weights, parameters
        #: Factor (0..1) on the bumps' height, the slopes' angle and the steps' height (a
        #: curriculum's difficulty); the next :meth:`draw` uses it.
        self.scale = 1.0
        self.kind = "flat"
        self.heights = np.zeros((1, 1))
        hfield = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_HFIELD, HFIELD)
        self.hfield_id = None if hfield < 0 else hfield
        self.geom_id = (None if hfield < 0
                        else mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, HFIELD))
        if self.hfield_id is None and set(weights) != {"flat"}:
            raise ValueError("terrain: the scene has no height field for uneven kinds")
        if self.hfield_id is not None:
            n = parameters.cells
            if (model.hfield_nrow[hfield], model.hfield_ncol[hfield]) != (n, n):
                raise ValueError("terrain: the scene's height field does not match the "
                                 "parameters")
            self.heights = np.zeros((n, n))
            self._write()

    def draw(self, rng: np.random.Generator) -> str:
        """Draw this episode's kind and field from ``rng`` and write it into the model;
        returns the kind. A scene of one kind draws nothing for the choice."""
        kinds = list(self.weights)
        kind = kinds[0] if len(kinds) == 1 else str(
            rng.choice(kinds, p=list(self.weights.values())))
        self.kind = kind
        if self.hfield_id is not None:
            p = self.parameters
            if self.scale != 1.0:
                p = dataclasses.replace(p, rough_m=p.rough_m * self.scale,
                                        slope_deg=p.slope_deg * self.scale,
                                        step_m=p.step_m * self.scale)
            self.heights = generate(kind, rng, p)
            self._write()
        return kind

    def _write(self) -> None:
        m, h = self.model, self.hfield_id
        start, n = int(m.hfield_adr[h]), self.heights.size
        m.hfield_data[start:start + n] = (0.5 + self.heights.ravel() / (2.0 * MAX_HEIGHT_M))

    def height_at(self, x_m: float, y_m: float) -> float:
        """Ground height (m, world z) at ``(x, y)``: the field's bilinear surface (MuJoCo's
        triangles agree to the curvature of a cell); 0 on flat ground, the floor's level
        beyond the field."""
        if self.hfield_id is None:
            return 0.0
        p = self.parameters
        u = (x_m + p.half_size_m) / p.cell_m
        v = (y_m + p.half_size_m) / p.cell_m
        n = p.cells
        if not (0.0 <= u <= n - 1 and 0.0 <= v <= n - 1):
            return -MAX_HEIGHT_M - 0.01
        j, i = min(int(u), n - 2), min(int(v), n - 2)
        fu, fv = u - j, v - i
        h = self.heights
        return float((1 - fv) * ((1 - fu) * h[i, j] + fu * h[i, j + 1])
                     + fv * ((1 - fu) * h[i + 1, j] + fu * h[i + 1, j + 1]))


def terrain_model(scene_path: str, weights: dict[str, float],
                  parameters: TerrainParameters) -> mujoco.MjModel:
    """The compiled scene at ``scene_path``, with the height field when ``weights`` has a
    kind other than ``"flat"`` (a flat-only scene is the file as it is)."""
    if set(weights) == {"flat"}:
        return mujoco.MjModel.from_xml_path(scene_path)
    spec = mujoco.MjSpec.from_file(scene_path)
    add_height_field(spec, parameters)
    return spec.compile()
