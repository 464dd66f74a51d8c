"""Alignment of two IMUs' frames: from common gravity at rest (thesis 5.2) and from motion.

Builds on :func:`poise.measure.align_sensor_frames` (Kabsch/Wahba on paired directions):

* :func:`align_from_gravity` averages the accelerometers over each static segment (gravity is
  common to both sensors only at rest — while moving their lever arms differ);
* :func:`align_from_motion` pairs the gyro rates, which are common to every point of a rigid
  body at every instant, so any rotation about ≥ 2 axes determines the alignment.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from poise._validate import as_batch
from poise.calibrate.static import StaticSegments, detect_static
from poise.errors import DegenerateInputError, InputShapeError
from poise.measure.alignment import SensorAlignment, align_sensor_frames

__all__ = ["align_from_gravity", "align_from_motion", "direction_spread"]

#: Default smallest spread of the paired directions about their main axis: 5°.
MIN_SPREAD = np.deg2rad(5.0)


def direction_spread(v: ArrayLike) -> float:
    """RMS angle (rad) of the directions of ``v`` (M, 3) from their principal axis (± sign).

    ``arcsin √(1 − λ_max)`` with ``λ_max`` the largest eigenvalue of the mean of ``d dᵀ`` over
    the unit directions ``d``: 0 when every vector is (anti)parallel to one axis — the
    rotation about that axis is then undetermined, and it is poorly determined when small.

    Parameters
    ----------
    v : array_like, shape (M, 3)
        Vectors in any unit (only their directions count); none may be zero.

    Returns
    -------
    float
        RMS angle from the principal axis in rad, in [0, π/2].
    """
    a = np.asarray(v, dtype=np.float64)
    d = a / np.linalg.norm(a, axis=1, keepdims=True)
    lam = np.linalg.eigvalsh(d.T @ d / len(d))[-1]
    return float(np.arcsin(np.sqrt(np.clip(1.0 - lam, 0.0, 1.0))))


def align_from_gravity(
    acc_a: ArrayLike,
    acc_b: ArrayLike,
    rate_hz: float,
    *,
    segments: StaticSegments | None = None,
    gyr_a: ArrayLike | None = None,
    min_spread: float = MIN_SPREAD,
) -> SensorAlignment:
    """Rotation B → A from gravity in several static poses (thesis 5.2, made full-rank).

    Parameters
    ----------
    acc_a, acc_b : array_like, shape (N, 3)
        Simultaneous accelerometer samples of sensors A and B, m/s².
    rate_hz : float
        Sample rate in Hz.
    segments : StaticSegments, optional
        Static segments (default: :func:`detect_static` on sensor A's gyro and accelerometer).
    gyr_a : array_like, shape (N, 3), optional
        Sensor A's gyro (rad/s) for the static detection.
    min_spread : float, default 5° (in rad)
        Smallest :func:`direction_spread` of the poses' gravity directions.

    Returns
    -------
    SensorAlignment
        ``q_ab`` maps B's vectors into A's frame.

    Raises
    ------
    DegenerateInputError
        No static segment, fewer than 2 poses, or gravity directions (nearly) parallel.
    """
    a, _ = as_batch(acc_a, "acc_a", (3,))
    b, _ = as_batch(acc_b, "acc_b", (3,))
    if a.shape != b.shape:
        raise InputShapeError(f"acc_a and acc_b must have the same shape; got {a.shape}, {b.shape}")
    seg = segments if segments is not None else detect_static(gyr_a, a, rate_hz)
    if len(seg.segments) < 2:
        raise DegenerateInputError(
            f"too few poses: {len(seg.segments)} static segment(s) found, need ≥ 2 with "
            "gravity in different directions (hold the body still in two or more tilts)"
        )
    ma, mb = seg.means(a), seg.means(b)
    spread = direction_spread(mb)
    if spread < min_spread:
        raise DegenerateInputError(
            f"too few distinct poses: gravity stays within {np.rad2deg(spread):.2g}° of one "
            f"direction in all {len(ma)} static segments (need ≥ {np.rad2deg(min_spread):.2g}°), "
            "so the rotation about it is undetermined; tilt the body about two axes"
        )
    return align_sensor_frames(ma, mb)


def align_from_motion(
    gyr_a: ArrayLike,
    gyr_b: ArrayLike,
    *,
    bias_a: ArrayLike | None = None,
    bias_b: ArrayLike | None = None,
    min_rate: float = 0.2,
    min_spread: float = MIN_SPREAD,
) -> SensorAlignment:
    """Rotation B → A from simultaneous gyro rates while the body rotates.

    Parameters
    ----------
    gyr_a, gyr_b : array_like, shape (N, 3)
        Gyro samples (rad/s) of sensors A and B, synchronised.
    bias_a, bias_b : array_like, shape (3,), optional
        Gyro biases to remove first (rad/s).
    min_rate : float, default 0.2
        Only samples where both rates exceed this (rad/s) are used (noise and bias matter
        less there).
    min_spread : float, default 5° (in rad)
        Smallest :func:`direction_spread` of the rate directions.

    Raises
    ------
    DegenerateInputError
        Too few moving samples, or a rotation about one axis only (the thesis's pendulum):
        the rotation about that axis is then undetermined — use :func:`align_from_gravity`.
    """
    a, _ = as_batch(gyr_a, "gyr_a", (3,))
    b, _ = as_batch(gyr_b, "gyr_b", (3,))
    if a.shape != b.shape:
        raise InputShapeError(f"gyr_a and gyr_b must have the same shape; got {a.shape}, {b.shape}")
    if bias_a is not None:
        a = a - np.asarray(bias_a, dtype=np.float64).reshape(3)
    if bias_b is not None:
        b = b - np.asarray(bias_b, dtype=np.float64).reshape(3)
    keep = (np.linalg.norm(a, axis=1) > min_rate) & (np.linalg.norm(b, axis=1) > min_rate)
    if keep.sum() < 2:
        raise DegenerateInputError(
            f"too few moving samples: {int(keep.sum())} with |ω| > {min_rate:g} rad/s; rotate "
            "the body about at least two axes"
        )
    spread = direction_spread(b[keep])
    if spread < min_spread:
        raise DegenerateInputError(
            f"the motion turns about one axis only (rate directions within "
            f"{np.rad2deg(spread):.2g}° of it, need ≥ {np.rad2deg(min_spread):.2g}°), so the "
            "rotation about it is undetermined; rotate about a second axis, or use "
            "align_from_gravity"
        )
    try:
        return align_sensor_frames(a[keep], b[keep])
    except DegenerateInputError as exc:
        raise DegenerateInputError(
            "the motion turns about one axis only, so the rotation about it is undetermined; "
            "rotate about a second axis, or use align_from_gravity"
        ) from exc
