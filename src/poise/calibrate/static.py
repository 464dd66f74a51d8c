"""Detection of static segments (the body at rest) in an IMU recording.

A sample is static when, over a centred window, the standard deviation *and* the fitted
change across the window (:func:`moving_drift`) of every gyro axis and of every accelerometer
axis stay below thresholds. A slow, constant-rate rotation keeps the gyro steady but turns
gravity through the accelerometer axes; at 5 °/s that is a ramp of 0.43 m/s² per 0.5 s
window, whose standard deviation (0.12 m/s²) would pass a 0.15 m/s² threshold but whose
change does not. At the record's ends the window shrinks to the
part inside the record (the record's start and end are not motion). Segments are then eroded
by half a window at each end that borders motion, so that the slow start of a motion does not
leak into the rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._validate import as_batch
from poise.errors import DegenerateInputError, InputShapeError

__all__ = ["StaticSegments", "moving_std", "moving_drift", "detect_static"]

Array = NDArray[np.float64]


def _windows(n: int, window: int) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.bool_]]:
    """Bounds ``[lo, hi)`` of the centred window at every sample, clipped, and where it fits."""
    lo = np.arange(n) - (window - 1) // 2
    hi = lo + window
    full = (lo >= 0) & (hi <= n)
    return np.clip(lo, 0, n), np.clip(hi, 0, n), full


def _check(window: int, edges: str) -> None:
    if window < 2:
        raise ValueError(f"window must be ≥ 2 samples; got {window}")
    if edges not in ("inf", "shrink"):
        raise ValueError(f"edges must be 'inf' or 'shrink'; got {edges!r}")


def _prefix(x: Array) -> Array:
    return np.vstack([np.zeros((1, x.shape[1])), np.cumsum(x, axis=0)])


def moving_std(x: ArrayLike, window: int, *, edges: str = "inf") -> Array:
    """Standard deviation over a centred window of ``window`` samples, per column.

    Parameters
    ----------
    x : array_like, shape (N,) or (N, C)
    window : int
        Window length in samples (≥ 2); the window at sample k covers
        ``k − (window − 1)//2 … k + window//2``.
    edges : {"inf", "shrink"}, default "inf"
        Where the centred window sticks out of the record (the first ``(window − 1) // 2`` and
        last ``window // 2`` samples): ``"inf"`` marks them ``inf`` (unknown); ``"shrink"``
        uses the part of the window inside the record (at least ``window // 2 + 1`` samples).

    Returns
    -------
    ndarray, shape like ``x``
    """
    _check(window, edges)
    a = np.asarray(x, dtype=np.float64)
    one_d = a.ndim == 1
    a = a.reshape(len(a), -1)
    lo, hi, full = _windows(len(a), window)
    cnt = (hi - lo).astype(np.float64)[:, None]
    c = a - a.mean(axis=0) if len(a) else a  # centre for numerical safety
    s1, s2 = _prefix(c), _prefix(c * c)
    with np.errstate(invalid="ignore", divide="ignore"):
        m1 = (s1[hi] - s1[lo]) / cnt
        m2 = (s2[hi] - s2[lo]) / cnt
        out = np.sqrt(np.maximum(m2 - m1 * m1, 0.0) * cnt / (cnt - 1))
    out[~full if edges == "inf" else cnt[:, 0] < 2] = np.inf
    return out[:, 0] if one_d else out


def moving_drift(x: ArrayLike, window: int, *, edges: str = "inf") -> Array:
    """Change across a centred window: ``|slope| × (samples − 1)`` of a least-squares line.

    A slow steady change (gravity turning through an axis during a slow rotation) hides in a
    window's standard deviation (a ramp of total change Δ has σ = Δ/√12) but not in its
    fitted change; white noise σ gives a drift of only ≈ σ√(12/window).

    Parameters
    ----------
    x : array_like, shape (N,) or (N, C)
    window : int
        Window length in samples (≥ 2), as :func:`moving_std`.
    edges : {"inf", "shrink"}, default "inf"
        As :func:`moving_std`.

    Returns
    -------
    ndarray, shape like ``x``
        Unit of ``x``.
    """
    _check(window, edges)
    a = np.asarray(x, dtype=np.float64)
    one_d = a.ndim == 1
    a = a.reshape(len(a), -1)
    n = len(a)
    lo, hi, full = _windows(n, window)
    cnt = (hi - lo).astype(np.float64)
    k = np.arange(n, dtype=np.float64)[:, None]
    c = a - a.mean(axis=0) if n else a
    sx, skx = _prefix(c), _prefix(k * c)
    kc = 0.5 * (lo + hi - 1).astype(np.float64)[:, None]
    num = (skx[hi] - skx[lo]) - kc * (sx[hi] - sx[lo])
    den = (cnt * (cnt * cnt - 1.0) / 12.0)[:, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.abs(num / den) * (cnt[:, None] - 1.0)
    out[~full if edges == "inf" else cnt < 2] = np.inf
    return out[:, 0] if one_d else out


@dataclass(frozen=True)
class StaticSegments:
    """Result of :func:`detect_static`.

    Attributes
    ----------
    mask : ndarray of bool, shape (N,)
        True for samples inside a static segment (of at least the minimum duration).
    segments : list of tuple of int
        ``(start, stop)`` sample indices (stop exclusive), in time order.
    """

    mask: NDArray[np.bool_]
    segments: list[tuple[int, int]]

    def means(self, x: ArrayLike) -> Array:
        """Mean of ``x`` over each segment.

        Parameters
        ----------
        x : array_like, shape (N, C)
            Samples aligned with ``mask`` (e.g. accelerometer (N, 3) in m/s²).

        Returns
        -------
        ndarray, shape (M, C)
            One mean per segment, in time order, unit of ``x``.
        """
        a = np.asarray(x, dtype=np.float64)
        return np.array([a[s:e].mean(axis=0) for s, e in self.segments]).reshape(-1, a.shape[1])


def detect_static(
    gyr: ArrayLike | None,
    acc: ArrayLike | None,
    rate_hz: float,
    *,
    window_s: float = 0.5,
    gyr_std: float = 0.02,
    acc_std: float = 0.15,
    min_duration_s: float = 1.0,
    require: bool = True,
) -> StaticSegments:
    """Find the segments of a recording where the sensor is at rest.

    Parameters
    ----------
    gyr : array_like, shape (N, 3), optional
        Gyro samples in rad/s (None: use the accelerometer alone).
    acc : array_like, shape (N, 3), optional
        Accelerometer samples in m/s² (None: use the gyro alone).
    rate_hz : float
        Sample rate in Hz.
    window_s : float, default 0.5
        Length of the centred test window in s.
    gyr_std : float, default 0.02
        Largest per-axis gyro standard deviation (and change across the window) at rest in
        rad/s (≈ 1.1 °/s).
    acc_std : float, default 0.15
        Largest per-axis accelerometer standard deviation (and change across the window) at
        rest in m/s² (rotations slower than ≈ 1.7 °/s pass for rest with a 0.5 s window).
    min_duration_s : float, default 1.0
        Shortest segment kept, in s.
    require : bool, default True
        Raise when no segment is found (otherwise return an empty result).

    Returns
    -------
    StaticSegments

    Notes
    -----
    The tests are on standard deviations only (the gyro bias is unknown, up to tens of °/s
    for consumer parts), so the gyro alone cannot tell rest from a constant-rate rotation;
    pass the accelerometer too, which sees gravity turn.

    Raises
    ------
    DegenerateInputError
        "no static segment found" (with the smallest standard deviations seen, so the user
        can tell whether to hold the sensor still longer or raise a threshold).
    """
    if gyr is None and acc is None:
        raise InputShapeError("detect_static needs gyr or acc (or both)")
    if not rate_hz > 0:
        raise ValueError(f"rate_hz must be positive; got {rate_hz}")
    w = max(2, int(round(window_s * rate_hz)))
    tests = []
    n = None
    worst = []
    for name, x, thr in (("gyr", gyr, gyr_std), ("acc", acc, acc_std)):
        if x is None:
            continue
        a, _ = as_batch(x, name, (3,))
        if n is not None and len(a) != n:
            raise InputShapeError("gyr and acc must have the same number of samples")
        n = len(a)
        sd = np.maximum(moving_std(a, w, edges="shrink"), moving_drift(a, w, edges="shrink")).max(
            axis=1
        )
        tests.append(sd < thr)
        finite = sd[np.isfinite(sd)]
        worst.append(f"{name} {finite.min():.3g} (threshold {thr:g})" if finite.size else name)
    calm = np.logical_and.reduce(tests)
    # erode by half a window: a centred window passes up to w/2 samples into a motion
    h = w // 2
    bad = np.cumsum(np.r_[0, ~calm].astype(np.int64))
    lo = np.clip(np.arange(len(calm)) - h, 0, len(calm))
    hi = np.clip(np.arange(len(calm)) + h + 1, 0, len(calm))
    mask = (bad[hi] - bad[lo]) == 0
    min_len = max(1, int(round(min_duration_s * rate_hz)))
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    segments = [
        (int(s), int(e)) for s, e in zip(edges[::2], edges[1::2], strict=True) if e - s >= min_len
    ]
    keep = np.zeros(len(mask), dtype=bool)
    for s, e in segments:
        keep[s:e] = True
    if require and not segments:
        raise DegenerateInputError(
            f"no static segment found: no stretch of ≥ {min_duration_s:g} s where the "
            f"{window_s:g} s moving standard deviation stays below the thresholds; smallest "
            f"seen: {', '.join(worst)}. Hold the sensor still longer, or raise the thresholds"
        )
    return StaticSegments(keep, segments)
