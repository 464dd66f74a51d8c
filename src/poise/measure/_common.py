"""Private helpers shared by the :mod:`poise.measure` modules (not public API)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.errors import DegenerateInputError, InputShapeError, NonFiniteInputError
from poise.rotation.frames import Frame

Array = NDArray[np.float64]

TWO_PI = 2.0 * math.pi

#: Relative tolerance below which a magnetometer's component perpendicular to gravity
#: (``|m × û| / |m|``, the sine of the angle between them) counts as zero: heading undefined.
PARALLEL_TOL = 1e-9


def check_frame(frame: Frame) -> Frame:
    """Refuse anything but a :class:`Frame` (strings belong at the CLI edge: ``Frame.parse``)."""
    if not isinstance(frame, Frame):
        raise TypeError(
            f"frame must be a poise.rotation.Frame (Frame.ENU, Frame.NED, Frame.NWU); got "
            f"{frame!r} — use Frame.parse({frame!r}) to convert a name"
        )
    return frame


def up_sign(frame: Frame) -> float:
    """``+1`` when the frame's z axis points up (ENU, NWU), ``-1`` when it points down (NED)."""
    return float(check_frame(frame).up[2])


def row_norms(b: Array) -> Array:
    """Euclidean norm of each row of ``b`` (N, 3)."""
    return np.sqrt(np.einsum("ij,ij->i", b, b))


def check_nonzero(b: Array, name: str, what: str) -> Array:
    """Return the row norms of ``b``; raise :class:`DegenerateInputError` on a zero row."""
    n = row_norms(b)
    bad = np.flatnonzero(n == 0.0)
    if bad.size:
        raise DegenerateInputError(
            f"{name} has zero norm in {bad.size} sample(s), first at index {bad[0]}: "
            f"{what} is undefined"
        )
    return n


def check_not_parallel(mag: Array, up_b: Array, mag_norm: Array, name: str = "mag") -> None:
    """Raise when a magnetometer sample is (anti)parallel to the gravity direction ``up_b``.

    ``up_b`` holds unit vectors (N, 3); ``mag_norm`` the norms of ``mag``.
    """
    sin_angle = row_norms(np.cross(mag, up_b)) / mag_norm
    bad = np.flatnonzero(sin_angle <= PARALLEL_TOL)
    if bad.size:
        raise DegenerateInputError(
            f"{name} is (anti)parallel to gravity in {bad.size} sample(s), first at index "
            f"{bad[0]} (|sin angle| = {sin_angle[bad[0]]:.2g}): the field has no horizontal "
            "component there, so heading is undefined"
        )


def per_sample(x: ArrayLike, n: int, name: str) -> Array:
    """Broadcast a scalar or an (N,) array to a C-contiguous float64 array (n,), finite."""
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputShapeError(f"{name} must be a number or an array of numbers") from exc
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    elif arr.shape != (n,):
        raise InputShapeError(f"{name} must be a scalar or have shape ({n},); got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise NonFiniteInputError(f"{name} holds NaN or Inf")
    return np.ascontiguousarray(arr)


def wrap_pi(angle: Array) -> Array:
    """Angles wrapped to ``(-π, π]``."""
    out = np.mod(angle + math.pi, TWO_PI) - math.pi
    # np.mod maps exact odd multiples of π to -π; move them to +π
    return np.where(out <= -math.pi, out + TWO_PI, out)


def wrap_2pi(angle: Array) -> Array:
    """Angles wrapped to ``[0, 2π)``."""
    out = np.mod(angle, TWO_PI)
    # a tiny negative input rounds to exactly 2π in np.mod
    return np.where(out >= TWO_PI, 0.0, out)
