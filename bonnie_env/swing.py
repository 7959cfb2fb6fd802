"""Swing-foot motion: where the foot lands (Raibert's heuristic) and the path it takes there."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray


def raibert_foothold(
    p_hip_world_m: NDArray[np.float64],
    v_com_world_mps: NDArray[np.float64],
    v_command_world_mps: NDArray[np.float64],
    stance_time_s: float,
    gain: float = 0.08,
    offset_world_m: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """Touch-down point (m, world, on the ground plane z = 0) for a swing foot.

    ``p = p_hip + v T_stance / 2 + k (v - v_cmd) + offset``, in the horizontal plane: the neutral
    point half a stance ahead, plus a correction that steps into the direction of a velocity
    error (Raibert, *Legged Robots That Balance*, 1986). ``gain`` is ``k`` (s).
    """
    target = np.empty(3)
    target[:2] = (p_hip_world_m[:2] + 0.5 * stance_time_s * v_com_world_mps[:2]
                  + gain * (v_com_world_mps[:2] - v_command_world_mps[:2]))
    if offset_world_m is not None:
        target[:2] += offset_world_m[:2]
    target[2] = 0.0
    return target


def swing_trajectory(
    p_liftoff_world_m: NDArray[np.float64],
    p_touchdown_world_m: NDArray[np.float64],
    progress: float,
    height_m: float,
    duration_s: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Position (m) and velocity (m/s) of the foot along its swing, world frame.

    Horizontal: a smoothstep ``s = 3 x^2 - 2 x^3`` from lift-off to touch-down (zero velocity at
    both ends). Vertical: ``height sin(pi x)`` above the straight line between the two points.
    """
    x = min(max(progress, 0.0), 1.0)
    s = x * x * (3.0 - 2.0 * x)
    ds = 6.0 * x * (1.0 - x) / duration_s
    delta = p_touchdown_world_m - p_liftoff_world_m
    position = p_liftoff_world_m + s * delta
    velocity = ds * delta
    position[2] += height_m * math.sin(math.pi * x)
    velocity[2] += height_m * math.pi * math.cos(math.pi * x) / duration_s
    return position, velocity
