"""Small argument checks shared by the actuator modules (private)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.errors import InputShapeError, NonFiniteInputError, ParameterError

Array = NDArray[np.float64]


def vec(value: ArrayLike, shape: tuple[int, ...], name: str, unit: str) -> Array:
    """``value`` as a finite float64 array of ``shape`` (InputShapeError / NonFiniteInputError)."""
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputShapeError(
            f"{name} must be numeric ({unit}); got {type(value).__name__}"
        ) from exc
    if arr.shape != shape:
        raise InputShapeError(f"{name} must have shape {shape} ({unit}); got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise NonFiniteInputError(f"{name} holds NaN or Inf: {arr}")
    return np.ascontiguousarray(arr)


def param_array(value: ArrayLike, name: str, unit: str) -> Array:
    """A finite numeric parameter array, or :class:`ParameterError`."""
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ParameterError(
            f"{name} must be numeric ({unit}); got {type(value).__name__}"
        ) from exc
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} holds NaN or Inf ({unit}): {arr}")
    return arr


def positive_scalar(value: float, name: str, unit: str) -> float:
    """A finite positive real parameter, or :class:`ParameterError`."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ParameterError(f"{name} must be a number in {unit}; got {value!r}")
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ParameterError(f"{name} must be a finite positive number in {unit}; got {value!r}")
    return v
