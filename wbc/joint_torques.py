"""From a foot wrench to the joint torques that produce it: ``tau = -J^T w``.

Sign convention: ``w = [f_x, f_y, f_z, tau_z]`` is the wrench the ground exerts ON the foot (world
frame, force at the foot point, moment about world z), which is what the controller's ``u`` holds.
For the ground to push on the foot with ``w``, the leg must push on the ground with ``-w``; a
(quasi-static) leg produces the foot wrench ``F`` on its surroundings with joint torques
``tau = J^T F``, hence ``tau = -J^T w``. Equivalently, in static equilibrium the joint torques and
the ground's generalised force ``J^T w`` cancel: ``tau + J^T w = 0``.

``J`` is the foot point's geometric Jacobian with respect to the leg joints, world frame, linear
rows on top of angular rows (MuJoCo's ``mj_jacSite`` layout); only the rows the wrench acts on,
``[v_x, v_y, v_z, omega_z]``, are used.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc._checks import as_array
from wbc.exceptions import InvalidInput
from wbc.jit import njit

#: Rows of a 6-row geometric Jacobian ``[J_v; J_omega]`` that a 4-component foot wrench acts on.
WRENCH_ROWS = (0, 1, 2, 5)


def foot_wrench_to_joint_torques(
    foot_jacobian_world: ArrayLike, wrench_on_foot: ArrayLike
) -> NDArray[np.float64]:
    """Joint torques (N m) ``tau = -J_w^T w`` that make the ground exert ``wrench_on_foot``.

    Parameters
    ----------
    foot_jacobian_world
        Geometric Jacobian of the foot point, shape (6, n): linear velocity (m/s) rows on top of
        angular velocity (rad/s) rows, world frame, one column per leg joint.
    wrench_on_foot
        ``[f_x, f_y, f_z, tau_z]`` (N, N m, world) that the ground exerts on the foot.

    Returns
    -------
    tau
        Joint torques, shape (n,).
    """
    try:
        jacobian = np.asarray(foot_jacobian_world, dtype=float)
    except (TypeError, ValueError) as error:
        raise InvalidInput(f"foot_jacobian_world: cannot convert ({error})") from None
    if jacobian.ndim != 2 or jacobian.shape[0] != 6:
        raise InvalidInput(f"foot_jacobian_world: expected shape (6, n), got {jacobian.shape}")
    jacobian = as_array("foot_jacobian_world", jacobian, jacobian.shape)
    wrench = as_array("wrench_on_foot", wrench_on_foot, (4,))
    tau = np.empty(jacobian.shape[1])
    wrench_joint_torques(jacobian, wrench, tau)
    return tau


@njit
def wrench_joint_torques(jacobian: NDArray[np.float64], wrench: NDArray[np.float64],
                         out: NDArray[np.float64]) -> None:
    """``out = -J_w^T w`` over the columns of ``jacobian`` (6, n), rows ``WRENCH_ROWS``: the
    kernel of :func:`foot_wrench_to_joint_torques`, and what a stance leg runs every tick."""
    for j in range(out.shape[0]):
        out[j] = -(jacobian[0, j] * wrench[0] + jacobian[1, j] * wrench[1]
                   + jacobian[2, j] * wrench[2] + jacobian[5, j] * wrench[3])
