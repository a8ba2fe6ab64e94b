"""Input validation shared by the control modules.

The control law runs at the physics rate on sensor data; a NaN that slips through turns into a
NaN joint target a few calls later, far from its cause.  Every public function therefore
validates shapes and finiteness at its boundary and raises ``ValueError`` with the argument's
name, as ``paperwrap.kinematics`` does.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["FloatArray", "as_array", "as_finite", "as_positive_scalar", "cross3"]

FloatArray = NDArray[np.float64]


def as_array(x: ArrayLike, shape: tuple[int, ...], name: str) -> FloatArray:
    """``x`` as a float64 array of exactly ``shape`` (NaN/inf allowed).

    Raises:
        ValueError: if ``x`` is not numeric or has another shape.
    """
    try:
        arr = np.array(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric, got {x!r}") from exc
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    return arr


def as_finite(x: ArrayLike, shape: tuple[int, ...], name: str) -> FloatArray:
    """``x`` as a finite float64 array of exactly ``shape``.

    Raises:
        ValueError: on a wrong shape, a non-numeric value, or NaN/inf.
    """
    arr = as_array(x, shape, name)
    if not np.isfinite(arr).all():  # the method: np.all() costs µs of dispatch per call
        raise ValueError(f"{name} contains NaN or inf: {arr!r}")
    return arr


def as_positive_scalar(x: float, name: str) -> float:
    """``x`` as a finite float ``> 0`` (time steps, limits).

    Raises:
        ValueError: if ``x`` is not finite or not positive.
    """
    v = float(as_finite(x, (), name))
    if v <= 0.0:
        raise ValueError(f"{name} must be > 0, got {v}")
    return v


def cross3(a: FloatArray, b: FloatArray) -> FloatArray:
    """Cross product of two 3-vectors (np.cross spends ~20 µs on axis handling per call, and
    the control loop calls it at the physics rate)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )
