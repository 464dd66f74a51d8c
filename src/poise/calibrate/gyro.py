"""Gyroscope calibration: bias and noise from rest, scale from known rotations (thesis 5.1)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._validate import as_batch
from poise.errors import DegenerateInputError, InputShapeError

__all__ = [
    "GyroBias",
    "GyroScale",
    "gyro_bias_from_rest",
    "integrate_rate",
    "gyro_scale_from_rotation",
    "gyro_scale_from_rotations",
]

Array = NDArray[np.float64]

#: Smallest rotation (rad) that can calibrate a scale factor: 10°.
MIN_ROTATION = np.deg2rad(10.0)


@dataclass(frozen=True)
class GyroBias:
    """Gyro bias and white-noise statistics at rest.

    Attributes
    ----------
    bias : ndarray, shape (3,)
        Mean rate at rest in rad/s (the thesis's Δsteady·Δscal; −1.764 °/s on y there).
    variance : ndarray, shape (3,)
        Sample variance per axis in (rad/s)² (thesis σ²_gyro = 0.1166 (°/s)²).
    std : ndarray, shape (3,)
        Its square root in rad/s.
    bias_std_error : ndarray, shape (3,)
        Standard error of ``bias`` (σ/√n, rad/s; valid for white noise).
    n : int
        Number of samples used.
    """

    bias: Array
    variance: Array
    std: Array
    bias_std_error: Array
    n: int


def gyro_bias_from_rest(gyr: ArrayLike, mask: ArrayLike | None = None) -> GyroBias:
    """Gyro bias and noise from samples taken at rest.

    Parameters
    ----------
    gyr : array_like, shape (N, 3)
        Gyro samples in rad/s.
    mask : array_like of bool, shape (N,), optional
        Which samples are at rest (e.g. :func:`poise.calibrate.detect_static`); default all.

    Returns
    -------
    GyroBias

    Raises
    ------
    DegenerateInputError
        Fewer than 10 samples at rest.
    """
    g, _ = as_batch(gyr, "gyr", (3,))
    if mask is not None:
        m = np.asarray(mask, dtype=bool)
        if m.shape != (len(g),):
            raise InputShapeError(f"mask must have shape ({len(g)},); got {m.shape}")
        g = g[m]
    if len(g) < 10:
        raise DegenerateInputError(
            f"too few samples at rest: got {len(g)}, need at least 10 (record the gyro still "
            "for a few seconds)"
        )
    var = g.var(axis=0, ddof=1)
    return GyroBias(g.mean(axis=0), var, np.sqrt(var), np.sqrt(var / len(g)), len(g))


def integrate_rate(gyr: ArrayLike, dt: float, bias: ArrayLike | None = None) -> Array:
    """Per-axis integral of the rate (trapezoid), starting at 0: shape (N, 3), rad.

    For a rotation about one fixed axis this is the rotation angle on that axis; it is *not*
    the attitude of a general 3-D motion (see :mod:`poise.rotation.kinematics`).

    Parameters
    ----------
    gyr : array_like, shape (N, 3)
        Gyro rates in rad/s.
    dt : float
        Sample period in s (> 0).
    bias : array_like, shape (3,), optional
        Gyro bias to subtract first, rad/s (default: none).

    Returns
    -------
    ndarray, shape (N, 3)
        Angle per axis in rad, 0 at the first sample.

    Raises
    ------
    InputShapeError
        ``gyr`` is not of shape (N, 3).
    ValueError
        ``dt`` is not positive.
    """
    g, _ = as_batch(gyr, "gyr", (3,))
    if not dt > 0:
        raise ValueError(f"dt must be positive; got {dt}")
    if bias is not None:
        g = g - np.asarray(bias, dtype=np.float64).reshape(3)
    out = np.zeros_like(g)
    out[1:] = np.cumsum(0.5 * (g[1:] + g[:-1]) * dt, axis=0)
    return out


@dataclass(frozen=True)
class GyroScale:
    """Gyro scale factors from known rotations.

    Attributes
    ----------
    scale : ndarray, shape (3,)
        Scale per axis (measured / true); ``nan`` for an axis no rotation excited when only
        some axes were calibrated (see ``calibrated``).
    calibrated : ndarray of bool, shape (3,)
        Which axes had a rotation of at least 10°.
    measured : ndarray, shape (M, 3)
        Integrated (bias-corrected) rotation per segment, rad.
    true : ndarray, shape (M, 3)
        The known rotation per segment (rotation vector), rad.
    matrix : ndarray, shape (3, 3) or None
        Full gain ``T`` with ``measured ≈ true @ Tᵀ`` when ≥ 3 segments span all three axes.
    residual : float
        RMS misfit of the per-axis model over the segments, rad.
    """

    scale: Array
    calibrated: NDArray[np.bool_]
    measured: Array
    true: Array
    matrix: Array | None
    residual: float


def gyro_scale_from_rotations(
    segments: Sequence[ArrayLike],
    true_rotations: ArrayLike,
    dt: float,
    bias: ArrayLike | None = None,
) -> GyroScale:
    """Gyro scale per axis (and the full gain when determined) from several known turns.

    Each segment is a turn about one fixed axis through a known rotation vector
    (axis × angle); the integrated rate then equals ``T · rotation``. Per axis ``i`` the
    least-squares scale is ``Σ m_ki t_ki / Σ t_ki²``.

    Parameters
    ----------
    segments : sequence of array_like, each shape (N_k, 3)
        Gyro samples (rad/s) of each turn, from rest to rest.
    true_rotations : array_like, shape (M, 3)
        True rotation vector of each turn in rad, in the gyro's axes (e.g. ``[0, π/2, 0]``
        for the thesis's 90° turn about y).
    dt : float
        Sample period in s.
    bias : array_like, shape (3,), optional
        Gyro bias (rad/s) to remove first (from :func:`gyro_bias_from_rest`).

    Returns
    -------
    GyroScale

    Raises
    ------
    DegenerateInputError
        No segment, or no axis turned by at least 10°.
    """
    tr = np.asarray(true_rotations, dtype=np.float64).reshape(-1, 3)
    if len(segments) == 0 or len(segments) != len(tr):
        raise DegenerateInputError(
            f"need one true rotation per segment and at least one segment; got "
            f"{len(segments)} segments and {len(tr)} rotations"
        )
    meas = np.array([integrate_rate(s, dt, bias)[-1] for s in segments])
    denom = np.sum(tr * tr, axis=0)
    ok = denom >= MIN_ROTATION**2
    if not ok.any():
        raise DegenerateInputError(
            "no axis turned by at least 10°: a scale factor needs a known rotation (the "
            "thesis uses 90°); the true rotations given are too small"
        )
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(ok, np.sum(meas * tr, axis=0) / denom, np.nan)
    matrix = None
    if len(tr) >= 3 and np.linalg.matrix_rank(tr, tol=MIN_ROTATION) == 3:
        matrix = np.linalg.lstsq(tr, meas, rcond=None)[0].T
    pred = tr * np.where(ok, scale, 1.0)
    resid = float(np.sqrt(np.mean((meas - pred)[:, ok] ** 2)))
    return GyroScale(scale, ok, meas, tr, matrix, resid)


def gyro_scale_from_rotation(
    gyr: ArrayLike,
    dt: float,
    true_angle: float,
    *,
    axis: int | None = None,
    bias: ArrayLike | None = None,
) -> GyroScale:
    """Gyro scale from one known turn about one axis (the thesis's 90° turn, 5.1).

    The thesis integrates the rate of a 90° turn, reads 91.5° and takes
    Δscal = 91.5 / 90 = 1.0167.

    Parameters
    ----------
    gyr : array_like, shape (N, 3)
        Gyro samples (rad/s) from rest, through the turn, to rest.
    dt : float
        Sample period in s.
    true_angle : float
        The turn's true angle in rad (signed, about ``axis``).
    axis : {0, 1, 2}, optional
        The turn's axis; default: the axis with the largest integrated rotation.
    bias : array_like, shape (3,), optional
        Gyro bias (rad/s) to remove first.

    Returns
    -------
    GyroScale
        Only the turned axis is ``calibrated``.
    """
    ang = integrate_rate(gyr, dt, bias)[-1]
    if axis is None:
        axis = int(np.argmax(np.abs(ang)))
    if axis not in (0, 1, 2):
        raise ValueError(f"axis must be 0, 1 or 2; got {axis}")
    if abs(true_angle) < MIN_ROTATION:
        raise DegenerateInputError(
            f"true_angle {np.rad2deg(true_angle):.3g}° is too small to calibrate a scale "
            "(need ≥ 10°; the thesis uses 90°)"
        )
    if ang[axis] * np.sign(true_angle) < 0.5 * abs(true_angle):
        raise DegenerateInputError(
            f"the recording turns only {np.rad2deg(ang[axis]):.3g}° about axis {'xyz'[axis]}, "
            f"far from the stated {np.rad2deg(true_angle):.3g}°: wrong axis, sign or recording"
        )
    rot = np.zeros(3)
    rot[axis] = true_angle
    return gyro_scale_from_rotations([gyr], rot[None, :], dt, bias)
