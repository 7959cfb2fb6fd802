"""What the controller reads each tick: the measured state and the reference to track.

Both are frozen dataclasses that convert and check their fields on construction (float64,
shape, finite, rotations that are rotations) and keep read-only copies, so the controller can
trust them without checking again. Every vector is in the world frame; angular velocities are
world-frame too (``omega_world = R_body_to_world @ omega_body`` from a gyro).

They are built on every control tick, so construction is written for speed: each field is
converted once and screened for NaN and inf with one sum.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc._checks import check_rotation, to_float_array
from wbc.exceptions import InvalidInput

_IDENTITY = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
_ZERO3 = (0.0, 0.0, 0.0)


def _constant(value: Any) -> tuple[NDArray[np.float64], list[float]]:
    array = np.array(value, dtype=float)
    array.setflags(write=False)
    return array, array.ravel().tolist()


# Defaults are shared, already-converted constants: a Reference built with defaults pays nothing
# for them.
_DEFAULTS = {id(_IDENTITY): _constant(_IDENTITY), id(_ZERO3): _constant(_ZERO3)}


def _freeze(obj: object, fields: tuple[tuple[str, tuple[int, ...]], ...]) -> None:
    """Replace each named field of ``obj`` by a read-only float64 copy and check it."""
    floats: dict[str, list[float]] = {}
    total = 0.0
    for name, shape in fields:
        value = getattr(obj, name)
        known = _DEFAULTS.get(id(value))
        if known is not None and value in (_IDENTITY, _ZERO3):
            array, flat = known
        else:
            array = to_float_array(f"{type(obj).__name__}.{name}", value)
            if array.shape != shape:
                raise InvalidInput(
                    f"{type(obj).__name__}.{name}: expected shape {shape}, got {array.shape}"
                )
            array.setflags(write=False)
            flat = array.ravel().tolist()
            total += sum(flat)
        object.__setattr__(obj, name, array)
        floats[name] = flat
    # One sum screens for NaN and inf (inf - inf is NaN); the per-field scan only runs when it
    # fails, to name the culprit.
    if not math.isfinite(total):
        for name, flat in floats.items():
            if not all(map(math.isfinite, flat)):
                raise InvalidInput(f"{type(obj).__name__}.{name}: contains NaN or inf: {flat}")
        raise InvalidInput(f"{type(obj).__name__}: values too large to be physical")
    check_rotation(f"{type(obj).__name__}.R_body_to_world", obj.R_body_to_world)  # type: ignore[attr-defined]


@dataclasses.dataclass(frozen=True, eq=False)
class RigidBodyState:
    """Measured state of the single rigid body and where its feet are.

    Attributes
    ----------
    p_com_world_m
        CoM position (m, world), shape (3,).
    v_com_world_mps
        CoM velocity (m/s, world), shape (3,).
    R_body_to_world
        Orientation ``R_cur`` of the body frame (3, 3).
    omega_world_radps
        Angular velocity (rad/s, world), shape (3,).
    p_foot_world_m
        Contact point of each foot (m, world), shape (2, 3): right foot, then left.
    """

    p_com_world_m: ArrayLike
    v_com_world_mps: ArrayLike
    R_body_to_world: ArrayLike
    omega_world_radps: ArrayLike
    p_foot_world_m: ArrayLike

    _FIELDS = (
        ("p_com_world_m", (3,)),
        ("v_com_world_mps", (3,)),
        ("R_body_to_world", (3, 3)),
        ("omega_world_radps", (3,)),
        ("p_foot_world_m", (2, 3)),
    )

    def __post_init__(self) -> None:
        _freeze(self, self._FIELDS)


@dataclasses.dataclass(frozen=True, eq=False)
class Reference:
    """What the controller tracks: desired CoM motion and orientation, plus feed-forwards.

    Attributes
    ----------
    p_com_world_m
        Desired CoM position ``x_d`` (m, world).
    v_com_world_mps
        Desired CoM velocity ``xd_d`` (m/s, world). Default zero.
    R_body_to_world
        Desired orientation ``R_d``. Default identity (level, facing world +x).
    omega_world_radps
        Desired angular velocity ``omega_d`` (rad/s, world). Default zero.
    a_com_feedforward_world_mps2
        Added to the PD law's CoM acceleration (m/s^2, world); how a policy drives the WBC.
    omegadot_feedforward_world_radps2
        Added to the PD law's angular acceleration (rad/s^2, world).
    """

    p_com_world_m: ArrayLike
    v_com_world_mps: ArrayLike = _ZERO3
    R_body_to_world: ArrayLike = _IDENTITY
    omega_world_radps: ArrayLike = _ZERO3
    a_com_feedforward_world_mps2: ArrayLike = _ZERO3
    omegadot_feedforward_world_radps2: ArrayLike = _ZERO3

    _FIELDS = (
        ("p_com_world_m", (3,)),
        ("v_com_world_mps", (3,)),
        ("R_body_to_world", (3, 3)),
        ("omega_world_radps", (3,)),
        ("a_com_feedforward_world_mps2", (3,)),
        ("omegadot_feedforward_world_radps2", (3,)),
    )

    def __post_init__(self) -> None:
        _freeze(self, self._FIELDS)
