"""The rotation group SO(3): hat, vee, exponential and logarithm maps, quaternions.

Conventions
-----------
- A rotation vector ``w = theta * axis`` has ``theta`` in radians, ``theta in [0, pi]``.
- ``hat(w) @ v == cross(w, v)`` and ``vee(hat(w)) == w``.
- Quaternions are scalar first, ``(w, x, y, z)``, as in MuJoCo.

The public functions check their inputs; the underscore kernels behind them assume a finite
input of the right shape and are what the controller calls on its hot path after it has checked
the state once.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc._checks import as_array, as_rotation
from wbc.exceptions import InvalidInput
from wbc.jit import njit

#: Below this angle (rad) the series expansions replace ``sin(theta) / theta`` and friends, whose
#: direct evaluation loses digits to cancellation.
_SMALL_ANGLE_RAD = 1e-6
#: Above this angle (rad) the axis is read from the symmetric part of ``R``: the skew part
#: ``R - R^T`` that the seed's formula uses shrinks as ``2 sin(theta)`` and vanishes at ``pi``.
#: From ``pi / 2`` on, the symmetric part's column is at least ``1/sqrt(3)`` long, so the axis is
#: as accurate as the input there (a switch at ``pi - 1e-2`` amplified noise in ``R`` 400 times).
_SYMMETRIC_AXIS_ABOVE_RAD = 0.5 * math.pi


def hat(w: ArrayLike) -> NDArray[np.float64]:
    """Return the skew-symmetric (cross-product) matrix ``[w]x`` of a 3-vector.

    ``hat(w) @ v`` equals ``np.cross(w, v)``; the seed writes this matrix as ``(w) x``.
    """
    x, y, z = as_array("w", w, (3,)).tolist()
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def vee(matrix: ArrayLike) -> NDArray[np.float64]:
    """Return the 3-vector of a skew-symmetric matrix, the inverse of :func:`hat`.

    The skew-symmetric part ``(S - S^T) / 2`` is used, so a matrix that is skew only to float
    precision maps to the nearest vector rather than to whichever triangle was read.
    """
    s = as_array("matrix", matrix, (3, 3))
    return 0.5 * np.array([s[2, 1] - s[1, 2], s[0, 2] - s[2, 0], s[1, 0] - s[0, 1]])


def exp(w: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix ``exp([w]x)`` of a rotation vector ``w`` (rad), by Rodrigues' formula."""
    return _exp(as_array("w", w, (3,)))


def log(rotation: ArrayLike) -> NDArray[np.float64]:
    """Rotation vector ``(ln R)^vee = theta * axis`` of a rotation matrix, ``theta in [0, pi]``.

    Implements the seed's log map, extended so that it is finite and correct for every rotation:

    - ``theta = atan2(|l|, r11 + r22 + r33 - 1)`` with ``l = [r32 - r23, r13 - r31, r21 - r12]``,
      which is ``2 sin(theta) * axis``, and the result ``theta * l / |l|``; near ``theta = 0`` the
      ratio ``theta / |l|`` is replaced by its series, so the identity gives exactly zero;
    - for ``theta > pi/2``, and so near ``theta = pi`` (every axis, not only the coordinate axes
      that the seed's diagonal case covers) where ``l`` vanishes, the axis comes from the
      symmetric part
      ``(R + R^T) / 2 - cos(theta) I = (1 - cos(theta)) axis axis^T`` and its sign from ``l``.

    At exactly ``pi`` both ``+pi axis`` and ``-pi axis`` are correct; the one returned has a
    non-negative component along the dominant axis, which reproduces the seed's diagonal case
    ``pi/2 [r11 + 1, r22 + 1, r33 + 1]``.

    Raises
    ------
    InvalidInput
        If ``rotation`` is not a 3x3 rotation matrix (to ``1e-5``).
    """
    return _log(as_rotation("rotation", rotation))


def quat_to_matrix(quaternion: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix of a unit quaternion ``(w, x, y, z)``.

    The quaternion is normalised first; one whose norm is off 1 by more than ``1e-6`` (or zero)
    raises, since it is not an orientation but a bug upstream.
    """
    q = as_array("quaternion", quaternion, (4,))
    norm = math.sqrt(float(q @ q))
    if abs(norm - 1.0) > 1e-6:
        raise InvalidInput(f"quaternion: expected unit norm, got norm {norm:.9g}")
    return _quat_to_matrix(q / norm)


def matrix_to_quat(rotation: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternion ``(w, x, y, z)`` with ``w >= 0`` of a rotation matrix.

    Uses the largest of the four squared components as pivot (Shepperd's method), so it is
    accurate for every rotation including half turns.
    """
    r = as_rotation("rotation", rotation)
    trace = r[0, 0] + r[1, 1] + r[2, 2]
    candidates = (trace, r[0, 0], r[1, 1], r[2, 2])
    pivot = int(np.argmax(candidates))
    if pivot == 0:
        s = 2.0 * math.sqrt(max(1.0 + trace, 0.0))
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    elif pivot == 1:
        s = 2.0 * math.sqrt(max(1.0 + r[0, 0] - r[1, 1] - r[2, 2], 0.0))
        q = [(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
    elif pivot == 2:
        s = 2.0 * math.sqrt(max(1.0 - r[0, 0] + r[1, 1] - r[2, 2], 0.0))
        q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(max(1.0 - r[0, 0] - r[1, 1] + r[2, 2], 0.0))
        q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s]
    quaternion = np.array(q)
    quaternion /= np.linalg.norm(quaternion)
    return quaternion if quaternion[0] >= 0.0 else -quaternion


def rotation_error(rotation_desired: ArrayLike, rotation_current: ArrayLike) -> NDArray[np.float64]:
    """World-frame orientation error ``(ln(R_d R_cur^T))^vee`` (rad) of the seed's PD law."""
    out = np.empty(3)
    orientation_error(as_rotation("rotation_desired", rotation_desired),
                      as_rotation("rotation_current", rotation_current), out)
    return out


@njit
def _exp(w: NDArray[np.float64]) -> NDArray[np.float64]:
    """``exp(hat(w))`` (3, 3), compiled: the public :func:`exp` validates, then calls this."""
    x, y, z = w[0], w[1], w[2]
    theta_sq = x * x + y * y + z * z
    if theta_sq < _SMALL_ANGLE_RAD**2:
        a = 1.0 - theta_sq / 6.0
        b = 0.5 - theta_sq / 24.0
    else:
        theta = math.sqrt(theta_sq)
        a = math.sin(theta) / theta
        b = (1.0 - math.cos(theta)) / theta_sq
    # R = I + a [w]x + b [w]x^2, with [w]x^2 = w w^T - |w|^2 I written out.
    return np.array([
        [1.0 + b * (x * x - theta_sq), b * x * y - a * z, b * x * z + a * y],
        [b * x * y + a * z, 1.0 + b * (y * y - theta_sq), b * y * z - a * x],
        [b * x * z - a * y, b * y * z + a * x, 1.0 + b * (z * z - theta_sq)],
    ])


def _log(rotation: NDArray[np.float64]) -> NDArray[np.float64]:
    out = np.empty(3)
    log_so3(np.ascontiguousarray(rotation, dtype=float), out)
    return out


@njit
def log_so3(r: NDArray[np.float64], out: NDArray[np.float64]) -> None:
    """``(ln R)^vee`` (rad) of a rotation ``r`` (3, 3) into ``out`` (3,): :func:`log` without
    the checks, compiled, so that ``wbc.kernels`` calls it inside the tick."""
    lx, ly, lz = r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]
    norm_l = np.sqrt(lx * lx + ly * ly + lz * lz)
    two_cos = r[0, 0] + r[1, 1] + r[2, 2] - 1.0
    theta = np.arctan2(norm_l, two_cos)
    if theta < _SMALL_ANGLE_RAD:
        factor = 0.5 + theta * theta / 12.0
        out[0], out[1], out[2] = factor * lx, factor * ly, factor * lz
        return
    if theta < _SYMMETRIC_AXIS_ABOVE_RAD:
        factor = theta / norm_l
        out[0], out[1], out[2] = factor * lx, factor * ly, factor * lz
        return
    # Near pi the antisymmetric part vanishes: the axis from the symmetric part's largest
    # diagonal column, with the sign of the antisymmetric part.
    cos_theta = max(-1.0, min(1.0, 0.5 * two_cos))
    k = 0
    if r[1, 1] > r[k, k]:
        k = 1
    if r[2, 2] > r[k, k]:
        k = 2
    c0 = 0.5 * (r[0, k] + r[k, 0])
    c1 = 0.5 * (r[1, k] + r[k, 1])
    c2 = 0.5 * (r[2, k] + r[k, 2])
    if k == 0:
        c0 -= cos_theta
    elif k == 1:
        c1 -= cos_theta
    else:
        c2 -= cos_theta
    norm = np.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    sign = 1.0
    if c0 * lx + c1 * ly + c2 * lz < 0.0:
        sign = -1.0
    out[0] = theta * sign * c0 / norm
    out[1] = theta * sign * c1 / norm
    out[2] = theta * sign * c2 / norm


@njit
def _quat_to_matrix(q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation matrix of a unit quaternion ``(w, x, y, z)``, compiled."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return np.array([
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
        [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
        [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
    ])


@njit
def orientation_error(R_desired: NDArray[np.float64], R_current: NDArray[np.float64],
                      out: NDArray[np.float64]) -> None:
    """``out = (ln(R_d R_cur^T))^vee`` (rad, world): the seed's orientation error, the kernel of
    :func:`rotation_error` and of the controller's PD law."""
    product = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            product[i, j] = (R_desired[i, 0] * R_current[j, 0] + R_desired[i, 1] * R_current[j, 1]
                             + R_desired[i, 2] * R_current[j, 2])
    log_so3(product, out)
