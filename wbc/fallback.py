"""The safe wrench sent when the QP backend fails.

It must be finite, satisfy every constraint of the current contact state, and not throw the robot:
each stance foot pushes straight up with its share of the weight, by the lever rule along the
line between the feet; no tangential force, no yaw moment; swing feet zero. For one tick this
holds the robot as a static structure would, and the next tick's QP takes over again.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wbc.jit import njit


def static_support_wrench(
    contact: tuple[bool, bool],
    p_com_world_m: NDArray[np.float64],
    p_foot_world_m: NDArray[np.float64],
    weight_n: float,
    fz_min_n: float,
    fz_max_n: float,
) -> NDArray[np.float64]:
    """``u`` (8,) carrying ``weight_n`` on the stance feet, clipped to ``[fz_min_n, fz_max_n]``.

    In double support the share of the left foot is the CoM's position along the right-to-left
    foot segment in the horizontal plane, clamped to [0, 1].
    """
    u = np.zeros(8)
    _static_support(bool(contact[0]), bool(contact[1]), np.asarray(p_com_world_m, dtype=float),
                    np.asarray(p_foot_world_m, dtype=float), float(weight_n), float(fz_min_n),
                    float(fz_max_n), u)
    return u


@njit
def _static_support(right: bool, left: bool, p_com: NDArray[np.float64],
                    feet: NDArray[np.float64], weight: float, fz_min: float, fz_max: float,
                    u: NDArray[np.float64]) -> None:
    """:func:`static_support_wrench` into ``u``; compiled, so ``wbc.kernels`` calls it too."""
    u[:] = 0.0
    if right and left:
        dx, dy = feet[1, 0] - feet[0, 0], feet[1, 1] - feet[0, 1]
        length_sq = dx * dx + dy * dy
        share_left = 0.5
        if length_sq > 1e-12:
            share_left = ((p_com[0] - feet[0, 0]) * dx + (p_com[1] - feet[0, 1]) * dy) / length_sq
            share_left = min(1.0, max(0.0, share_left))
        u[2] = (1.0 - share_left) * weight
        u[6] = share_left * weight
    elif right:
        u[2] = weight
    elif left:
        u[6] = weight
    if right:
        u[2] = min(fz_max, max(fz_min, u[2]))
    if left:
        u[6] = min(fz_max, max(fz_min, u[6]))
