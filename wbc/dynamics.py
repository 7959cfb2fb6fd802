"""The seed's single-rigid-body model: the 6x8 matrix ``A`` and the target ``b_d`` of ``A u = b_d``.

The input is ``u = [f_rx, f_ry, f_rz, tau_r, f_lx, f_ly, f_lz, tau_l]`` (right foot first): the
force (N, world frame) and yaw moment (N m, about world z) that the ground exerts on each foot.
Newton-Euler for one rigid body, without the gyroscopic term ``omega x I omega``:

``A u = b_d``, with ::

    A   = [ E3               0_{3x1}   E3               0_{3x1} ]
          [ [p_r - p_CoM]x   e_z       [p_l - p_CoM]x   e_z     ]
    b_d = [ m (xdd_d - g)                ]
          [ R_cur I_b R_cur^T omegadot_d ]
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc._checks import as_array, as_gain, as_rotation, as_scalar
from wbc.jit import njit

#: Index of each foot's block in ``u``: right foot first, as in the seed.
RIGHT, LEFT = 0, 1
#: Components of one foot's wrench in ``u``.
WRENCH_SIZE = 4
INPUT_SIZE = 2 * WRENCH_SIZE


def dynamics_matrix(p_com_world_m: ArrayLike, p_foot_world_m: ArrayLike) -> NDArray[np.float64]:
    """The seed's 6x8 matrix ``A`` mapping the feet's wrenches to the net force and CoM moment.

    Parameters
    ----------
    p_com_world_m
        CoM position (m, world), shape (3,).
    p_foot_world_m
        Foot contact points (m, world), shape (2, 3): row 0 the right foot, row 1 the left.
    """
    out = np.empty((6, INPUT_SIZE))
    fill_dynamics_matrix(as_array("p_com_world_m", p_com_world_m, (3,)),
                         as_array("p_foot_world_m", p_foot_world_m, (2, 3)), out)
    return out


def dynamics_target(
    mass_kg: float,
    inertia_body_kgm2: ArrayLike,
    gravity_mps2: ArrayLike,
    R_body_to_world: ArrayLike,
    a_com_desired_world_mps2: ArrayLike,
    omegadot_desired_world_radps2: ArrayLike,
) -> NDArray[np.float64]:
    """The seed's ``b_d = [m (xdd_d - g); R_cur I_b R_cur^T omegadot_d]`` (N; N m), shape (6,)."""
    out = np.empty(6)
    fill_dynamics_target(
        as_scalar("mass_kg", mass_kg, minimum=0.0, strict=True),
        as_gain("inertia_body_kgm2", inertia_body_kgm2),
        as_array("gravity_mps2", gravity_mps2, (3,)),
        as_rotation("R_body_to_world", R_body_to_world),
        as_array("a_com_desired_world_mps2", a_com_desired_world_mps2, (3,)),
        as_array("omegadot_desired_world_radps2", omegadot_desired_world_radps2, (3,)), out)
    return out


@njit
def fill_dynamics_matrix(p_com: NDArray[np.float64], feet: NDArray[np.float64],
                         a: NDArray[np.float64]) -> None:
    """``a = A`` (6, 8): identity blocks on the forces, ``[p_foot - p_CoM]x`` below them, and
    ``e_z`` on each yaw moment."""
    a[:, :] = 0.0
    for foot in range(2):
        c = WRENCH_SIZE * foot
        a[0, c] = a[1, c + 1] = a[2, c + 2] = 1.0
        a[5, c + 3] = 1.0
        rx, ry, rz = feet[foot, 0] - p_com[0], feet[foot, 1] - p_com[1], feet[foot, 2] - p_com[2]
        a[3, c + 1], a[3, c + 2] = -rz, ry
        a[4, c], a[4, c + 2] = rz, -rx
        a[5, c], a[5, c + 1] = -ry, rx


@njit
def fill_dynamics_target(mass: float, inertia: NDArray[np.float64],
                         gravity: NDArray[np.float64], rotation: NDArray[np.float64],
                         a_desired: NDArray[np.float64], omegadot_desired: NDArray[np.float64],
                         b_d: NDArray[np.float64]) -> None:
    """``b_d`` (6,): ``m (xdd_d - g)`` and ``R I_b R^T omegadot_d``, the latter right to left."""
    for i in range(3):
        b_d[i] = mass * (a_desired[i] - gravity[i])
    body = np.empty(3)
    for i in range(3):
        body[i] = (rotation[0, i] * omegadot_desired[0] + rotation[1, i] * omegadot_desired[1]
                   + rotation[2, i] * omegadot_desired[2])
    scaled = np.empty(3)
    for i in range(3):
        scaled[i] = inertia[i, 0] * body[0] + inertia[i, 1] * body[1] + inertia[i, 2] * body[2]
    for i in range(3):
        b_d[3 + i] = (rotation[i, 0] * scaled[0] + rotation[i, 1] * scaled[1]
                      + rotation[i, 2] * scaled[2])
