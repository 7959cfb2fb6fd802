"""3x3 linear algebra on Python floats, for the controller's hot path.

For 3-vectors and 3x3 matrices a numpy call costs about a microsecond of overhead, twenty times
the arithmetic; the controller's per-tick vector work is written on lists of floats instead. A
matrix is its nine entries in row-major order.
"""

from __future__ import annotations

Vec3 = list[float]
Mat3 = list[float]


def mat_vec(m: Mat3, v: Vec3) -> Vec3:
    """``M v``."""
    x, y, z = v
    return [m[0] * x + m[1] * y + m[2] * z,
            m[3] * x + m[4] * y + m[5] * z,
            m[6] * x + m[7] * y + m[8] * z]


def mat_t_vec(m: Mat3, v: Vec3) -> Vec3:
    """``M^T v``."""
    x, y, z = v
    return [m[0] * x + m[3] * y + m[6] * z,
            m[1] * x + m[4] * y + m[7] * z,
            m[2] * x + m[5] * y + m[8] * z]


def mat_mat_t(a: Mat3, b: Mat3) -> Mat3:
    """``A B^T``, written out (a comprehension over the index pairs is three times slower)."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = a
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = b
    return [a0 * b0 + a1 * b1 + a2 * b2, a0 * b3 + a1 * b4 + a2 * b5, a0 * b6 + a1 * b7 + a2 * b8,
            a3 * b0 + a4 * b1 + a5 * b2, a3 * b3 + a4 * b4 + a5 * b5, a3 * b6 + a4 * b7 + a5 * b8,
            a6 * b0 + a7 * b1 + a8 * b2, a6 * b3 + a7 * b4 + a8 * b5, a6 * b6 + a7 * b7 + a8 * b8]


def sub(a: Vec3, b: Vec3) -> Vec3:
    """``a - b``."""
    return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
