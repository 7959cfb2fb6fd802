"""Input conversion and validation at the package boundary.

Every public entry point converts its inputs once (``np.asarray(x, dtype=float)``) and checks
them here, so that the numerical kernels behind it can assume clean data. Each failure raises
:class:`wbc.exceptions.InvalidInput` naming the field.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc.exceptions import InvalidInput

#: Tolerance on ``R R^T = I`` for a matrix to count as a rotation. Loose enough for a rotation
#: computed in float32 on an IMU, tight enough to reject anything that is not one.
ROTATION_TOLERANCE = 1e-5


def to_float_array(name: str, value: Any) -> NDArray[np.float64]:
    """Convert ``value`` to a new float64 array, refusing what ``np.array(value, float)`` would
    quietly accept or turn into another exception.

    Strings (``"0.5"`` would parse), complex numbers (the imaginary part would be dropped) and
    bools are refused; a Python int beyond float range (``OverflowError`` in numpy) and an
    int64 beyond 2**1023 raise :class:`InvalidInput` like any other non-finite value. Shape and
    finiteness are the caller's checks.
    """
    if isinstance(value, np.ndarray):
        raw = value
    else:
        try:
            raw = np.asarray(value)
        except (TypeError, ValueError, OverflowError) as error:
            raise InvalidInput(f"{name}: cannot convert to a float array ({error})") from None
    kind = raw.dtype.kind
    if kind == "O":
        items = raw.ravel().tolist()
        for item in items:  # Python ints beyond int64 and mixed sequences land here
            as_scalar(name, item)
        return np.array(items, dtype=float).reshape(raw.shape)
    if kind not in "fiu":
        raise InvalidInput(f"{name}: cannot convert to a float array: expected real numbers, "
                           f"got {raw.dtype} ({value!r})")
    return np.array(raw, dtype=float)


def as_array(name: str, value: ArrayLike, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """Convert ``value`` to a float64 array of exactly ``shape`` with finite entries.

    Raises
    ------
    InvalidInput
        If the value cannot be converted, has another shape, or holds NaN or inf.
    """
    array = to_float_array(name, value)
    if array.shape != shape:
        raise InvalidInput(f"{name}: expected shape {shape}, got {array.shape}")
    if not np.isfinite(array).all():
        raise InvalidInput(f"{name}: contains NaN or inf: {array.tolist()}")
    return array


def as_scalar(name: str, value: float, *, minimum: float | None = None,
              strict: bool = False) -> float:
    """Convert ``value`` to a finite float, optionally bounded below.

    Parameters
    ----------
    minimum
        Lower bound, or ``None`` for no bound.
    strict
        If true the bound is exclusive (``value > minimum``).
    """
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise InvalidInput(f"{name}: expected a real number, got {value!r}")
    try:
        number = float(value)
    except OverflowError:
        raise InvalidInput(f"{name}: {value!r} is too large for a float") from None
    except (TypeError, ValueError):
        raise InvalidInput(f"{name}: expected a real number, got {value!r}") from None
    if not math.isfinite(number):
        raise InvalidInput(f"{name}: must be finite, got {number}")
    if minimum is not None:
        if strict and not number > minimum:
            raise InvalidInput(f"{name}: must be > {minimum}, got {number}")
        if not strict and not number >= minimum:
            raise InvalidInput(f"{name}: must be >= {minimum}, got {number}")
    return number


def as_gain(name: str, value: ArrayLike, size: int = 3) -> NDArray[np.float64]:
    """Convert a gain or weight to a ``size x size`` matrix.

    A scalar means ``value * I``, a vector of length ``size`` a diagonal matrix, and a
    ``size x size`` array is taken as is. The result must be symmetric positive semi-definite,
    because a gain or weight with a negative direction destabilises the loop or makes the QP
    non-convex.
    """
    array = to_float_array(name, value)
    if array.ndim == 0:
        matrix = float(array) * np.eye(size)
    elif array.shape == (size,):
        matrix = np.diag(array)
    elif array.shape == (size, size):
        matrix = array.copy()
    else:
        raise InvalidInput(
            f"{name}: expected a scalar, shape ({size},) or ({size}, {size}), got {array.shape}"
        )
    if not np.isfinite(matrix).all():
        raise InvalidInput(f"{name}: contains NaN or inf")
    scale = max(1.0, float(np.abs(matrix).max()))
    if not np.allclose(matrix, matrix.T, rtol=0.0, atol=1e-12 * scale):
        raise InvalidInput(f"{name}: must be symmetric")
    if np.linalg.eigvalsh(matrix).min() < -1e-12 * scale:
        raise InvalidInput(f"{name}: must be positive semi-definite")
    return matrix


def as_rotation(name: str, value: ArrayLike) -> NDArray[np.float64]:
    """Convert ``value`` to a 3x3 rotation matrix, or raise.

    A rotation satisfies ``R R^T = I`` (to :data:`ROTATION_TOLERANCE`) and ``det R = +1``; a
    reflection or a scaled matrix is rejected rather than silently re-orthonormalised, since either
    means the caller's state estimate is wrong.
    """
    matrix = as_array(name, value, (3, 3))
    check_rotation(name, matrix)
    return matrix


def check_rotation(name: str, matrix: NDArray[np.float64]) -> None:
    """Raise :class:`InvalidInput` unless the finite 3x3 ``matrix`` is a rotation.

    Written on Python floats: for a 3x3 matrix this is several times faster than
    ``R @ R.T`` plus ``np.linalg.det``, and it runs twice on every controller tick.
    """
    a, b, c, d, e, f, g, h, i = matrix.ravel().tolist()
    error = max(
        abs(a * a + b * b + c * c - 1.0),
        abs(d * d + e * e + f * f - 1.0),
        abs(g * g + h * h + i * i - 1.0),
        abs(a * d + b * e + c * f),
        abs(a * g + b * h + c * i),
        abs(d * g + e * h + f * i),
    )
    if not error <= ROTATION_TOLERANCE:
        raise InvalidInput(
            f"{name}: not a rotation matrix (max |R R^T - I| = {error:.3g}, "
            f"tolerance {ROTATION_TOLERANCE:g})"
        )
    determinant = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if determinant <= 0.0:
        raise InvalidInput(f"{name}: not a rotation matrix (det = {determinant:.3g}, a reflection)")


def check_record_array(name: str, value: object, shape: tuple[int, ...]) -> None:
    """What a compiled kernel assumes of a record's array field (it does not check bounds):
    a C-contiguous float64 array of this shape. Any other dtype or layout would also compile a
    new version of the kernel in the middle of a control loop.

    Raises
    ------
    InvalidInput
        Naming the field, if it is not.
    """
    if not (isinstance(value, np.ndarray) and value.dtype == np.float64
            and value.flags.c_contiguous and value.shape == shape):
        got = (f"{value.dtype} {value.shape}" if isinstance(value, np.ndarray)
               else type(value).__name__)
        raise InvalidInput(f"{name}: expected a C-contiguous float64 array of shape {shape}, "
                           f"got {got}")
