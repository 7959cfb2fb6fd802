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
from wbc._linalg3 import Mat3, Vec3, mat_t_vec, mat_vec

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
    out = empty_dynamics_matrix()
    _fill_dynamics_matrix(
        out,
        as_array("p_com_world_m", p_com_world_m, (3,)).tolist(),
        as_array("p_foot_world_m", p_foot_world_m, (2, 3)).tolist(),
    )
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
    return np.array(_dynamics_target(
        as_scalar("mass_kg", mass_kg, minimum=0.0, strict=True),
        as_gain("inertia_body_kgm2", inertia_body_kgm2).ravel().tolist(),
        as_array("gravity_mps2", gravity_mps2, (3,)).tolist(),
        as_rotation("R_body_to_world", R_body_to_world).ravel().tolist(),
        as_array("a_com_desired_world_mps2", a_com_desired_world_mps2, (3,)).tolist(),
        as_array("omegadot_desired_world_radps2", omegadot_desired_world_radps2, (3,)).tolist(),
    ))


def empty_dynamics_matrix(columns: int = INPUT_SIZE) -> NDArray[np.float64]:
    """``A`` with its constant entries (the identity blocks and ``e_z`` columns) filled in.

    ``columns > 8`` leaves zero columns on the right (the controller keeps ``b_d`` in column 8).
    """
    a = np.zeros((6, columns))
    for foot in (RIGHT, LEFT):
        col = WRENCH_SIZE * foot
        a[0:3, col : col + 3] = np.eye(3)
        a[5, col + 3] = 1.0
    return a


def _fill_dynamics_matrix(
    out: NDArray[np.float64], p_com: Vec3, p_feet: list[Vec3]
) -> None:
    """Write the two lever-arm blocks ``[p_foot - p_CoM]x`` of ``A`` in place."""
    cx, cy, cz = p_com
    (ax, ay, az), (bx, by, bz) = p_feet
    rx, ry, rz = ax - cx, ay - cy, az - cz
    lx, ly, lz = bx - cx, by - cy, bz - cz
    # Rows 3-5 of A: [[r]x, e_z, [l]x, e_z] with [r]x = [[0, -rz, ry], [rz, 0, -rx], [-ry, rx, 0]].
    # Whole-row writes: three numpy calls instead of twelve element writes.
    out[3, :8] = (0.0, -rz, ry, 0.0, 0.0, -lz, ly, 0.0)
    out[4, :8] = (rz, 0.0, -rx, 0.0, lz, 0.0, -lx, 0.0)
    out[5, :8] = (-ry, rx, 0.0, 1.0, -ly, lx, 0.0, 1.0)


def _dynamics_target(
    mass: float, inertia_body: Mat3, gravity: Vec3, rotation: Mat3, a_desired: Vec3,
    omegadot_desired: Vec3,
) -> list[float]:
    """``b_d`` as six Python floats; ``R I_b R^T w`` is evaluated right to left."""
    moment = mat_vec(rotation, mat_vec(inertia_body, mat_t_vec(rotation, omegadot_desired)))
    return [mass * (a_desired[0] - gravity[0]), mass * (a_desired[1] - gravity[1]),
            mass * (a_desired[2] - gravity[2]), moment[0], moment[1], moment[2]]
