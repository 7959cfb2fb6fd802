"""The safe wrench sent when the QP backend fails.

It must be finite, satisfy every constraint of the current contact state, and not throw the robot:
each stance foot pushes straight up with its share of the weight, by the lever rule along the
line between the feet; no tangential force, no yaw moment; swing feet zero. For one tick this
holds the robot as a static structure would, and the next tick's QP takes over again.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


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
    right, left = contact
    if right and left:
        delta = p_foot_world_m[1, :2] - p_foot_world_m[0, :2]
        length_sq = float(delta @ delta)
        share_left = 0.5
        if length_sq > 1e-12:
            share_left = float((p_com_world_m[:2] - p_foot_world_m[0, :2]) @ delta) / length_sq
            share_left = min(1.0, max(0.0, share_left))
        u[2] = (1.0 - share_left) * weight_n
        u[6] = share_left * weight_n
    elif right:
        u[2] = weight_n
    elif left:
        u[6] = weight_n
    for index, in_stance in ((2, right), (6, left)):
        if in_stance:
            u[index] = min(fz_max_n, max(fz_min_n, u[index]))
    return u
