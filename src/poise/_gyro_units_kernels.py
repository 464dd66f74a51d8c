"""numba kernels of :mod:`poise._gyro_units` (the °/s check): pure functions on arrays."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from poise._jit import njit

__all__ = ["max_abs_finite"]

Array = NDArray[np.float64]


#: Rates above this (rad/s) are impossible samples that the filters reject as invalid
#: (:data:`poise.fusion.base.MAX_GYR_RATE`, pinned equal by a test); the peak ignores them.
IMPOSSIBLE_RATE = 1e4


def max_abs_finite(x: Array) -> float:
    """Largest possible |x| over all elements (-1.0 if none), one pass without temporaries.

    Parameters
    ----------
    x : array_like, any shape
        Values; NaN, ±Inf and impossible rates beyond :data:`IMPOSSIBLE_RATE` (samples the
        filters reject as invalid) are skipped.

    Returns
    -------
    float
        The largest absolute value up to :data:`IMPOSSIBLE_RATE`, or -1.0 when there is none.
    """
    return _max_abs_finite_impl(np.ascontiguousarray(x, dtype=np.float64).reshape(-1))


@njit(cache=True)
def _max_abs_finite_impl(x: Array) -> float:
    """:func:`max_abs_finite` of a C-contiguous float64 array of one dimension."""
    m = -1.0
    for i in range(x.shape[0]):  # a select the compiler can vectorise; NaN compares False
        a = abs(x[i])
        m = a if a > m else m
    if m <= IMPOSSIBLE_RATE:
        return m
    m = -1.0  # an Inf or an impossible value was met: the slow pass that skips them
    for i in range(x.shape[0]):
        a = abs(x[i])
        if a > m and a <= IMPOSSIBLE_RATE:
            m = a
    return m


@njit(cache=True)
def _angle(ax: float, ay: float, az: float, bx: float, by: float, bz: float) -> float:
    cx = ay * bz - az * by
    cy = az * bx - ax * bz
    cz = ax * by - ay * bx
    return math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), ax * bx + ay * by + az * bz)


@njit(cache=True, inline="always")
def _rotate(
    x: float, y: float, z: float, rx: float, ry: float, rz: float
) -> tuple[float, float, float]:
    """``(x, y, z)`` rotated by the rotation vector ``(rx, ry, rz)`` (Rodrigues, exact)."""
    t2 = rx * rx + ry * ry + rz * rz
    if t2 < 2.5e-3:  # |r| < 0.05 rad: series, error < 1e-13
        c = 1.0 - 0.5 * t2 * (1.0 - t2 / 12.0)
        s = 1.0 - t2 / 6.0 * (1.0 - t2 / 20.0)  # sin(t) / t
        d = 0.5 * (1.0 - t2 / 12.0)  # (1 - cos t) / t²
    else:
        t = math.sqrt(t2)
        c = math.cos(t)
        s = math.sin(t) / t
        d = (1.0 - c) / t2
    p = (rx * x + ry * y + rz * z) * d
    return (
        x * c + (ry * z - rz * y) * s + rx * p,
        y * c + (rz * x - rx * z) * s + ry * p,
        z * c + (rx * y - ry * x) * s + rz * p,
    )


@njit(cache=True)
def _tilt_residuals_impl(
    gyr: Array,
    dt: Array,
    starts: NDArray[np.int64],
    stops: NDArray[np.int64],
    u0: Array,
    u1: Array,
    factors: Array,
    block: int,
    resid: Array,
    turned: Array,
) -> None:
    """Carry ``u0`` over each window with ``factor · gyr``; residual and tilt per hypothesis.

    Three hypotheses (``factors``, shape (3,)). ``resid[w, h]`` is the angle between the carried
    direction and ``u1[w]``, ``turned[w, h]`` the angle it turned from ``u0[w]`` (rad); NaN for
    a window with a non-finite rate. The rate of sample ``k`` acts over ``dt[k]`` (``dt`` of
    length 1: one period for all); rotation vectors are summed over ``block`` samples.
    """
    per_sample = dt.shape[0] > 1
    f0 = -factors[0]  # gravity turns against the body
    f1 = -factors[1]
    f2 = -factors[2]
    for w in range(starts.shape[0]):
        ax, ay, az = u0[w, 0], u0[w, 1], u0[w, 2]
        bx, by, bz = ax, ay, az
        cx, cy, cz = ax, ay, az
        ok = True
        k = starts[w] + 1
        stop = stops[w] + 1
        while k < stop and ok:
            e = min(k + block, stop)
            px = 0.0
            py = 0.0
            pz = 0.0
            for m in range(k, e):
                hh = dt[m] if per_sample else dt[0]
                px += gyr[m, 0] * hh
                py += gyr[m, 1] * hh
                pz += gyr[m, 2] * hh
            k = e
            if not (math.isfinite(px) and math.isfinite(py) and math.isfinite(pz)):
                ok = False
                break
            ax, ay, az = _rotate(ax, ay, az, f0 * px, f0 * py, f0 * pz)
            bx, by, bz = _rotate(bx, by, bz, f1 * px, f1 * py, f1 * pz)
            cx, cy, cz = _rotate(cx, cy, cz, f2 * px, f2 * py, f2 * pz)
        if not ok:
            for h in range(3):
                resid[w, h] = np.nan
                turned[w, h] = np.nan
            continue
        ex, ey, ez = u1[w, 0], u1[w, 1], u1[w, 2]
        sx, sy, sz = u0[w, 0], u0[w, 1], u0[w, 2]
        resid[w, 0] = _angle(ax, ay, az, ex, ey, ez)
        resid[w, 1] = _angle(bx, by, bz, ex, ey, ez)
        resid[w, 2] = _angle(cx, cy, cz, ex, ey, ez)
        turned[w, 0] = _angle(sx, sy, sz, ax, ay, az)
        turned[w, 1] = _angle(sx, sy, sz, bx, by, bz)
        turned[w, 2] = _angle(sx, sy, sz, cx, cy, cz)


@njit(cache=True)
def _window_sums_impl(
    omega: Array, dt: Array, starts: NDArray[np.int64], stops: NDArray[np.int64], out: Array
) -> None:
    """``out[w]`` = Σ ω_k Δt_k over ``starts[w] < k ≤ stops[w]`` (NaN if a rate is not finite)."""
    per_sample = dt.shape[0] > 1
    for w in range(starts.shape[0]):
        acc = 0.0
        for k in range(starts[w] + 1, stops[w] + 1):
            acc += omega[k] * (dt[k] if per_sample else dt[0])
        out[w] = acc if math.isfinite(acc) else np.nan


@njit(cache=True)
def _end_norms_impl(
    acc: Array,
    starts: NDArray[np.int64],
    stops: NDArray[np.int64],
    stride: int,
    norms: Array,
    finite: Array,
) -> int:
    """|a| at both ends of each window into ``norms`` (2W,), and every ``stride``-th finite one
    into ``finite``; returns how many were written there (the caller takes their median)."""
    nf = 0
    for w in range(starts.shape[0]):
        for e in range(2):
            k = starts[w] if e == 0 else stops[w]
            x = acc[k, 0]
            y = acc[k, 1]
            z = acc[k, 2]
            r = math.sqrt(x * x + y * y + z * z)
            norms[2 * w + e] = r
            if (2 * w + e) % stride == 0 and math.isfinite(r):
                finite[nf] = r
                nf += 1
    return nf


@njit(cache=True)
def _end_tilts_impl(
    acc: Array,
    starts: NDArray[np.int64],
    stops: NDArray[np.int64],
    g: float,
    tol: float,
    norms: Array,
    tilt: Array,
) -> None:
    """Tilt change (rad) between the ends of each window whose ends are quasi-static, else NaN.

    An end is quasi-static when its |a| (``norms`` of :func:`_end_norms_impl`) is within
    ``tol`` (relative) of ``g``, the median |a| over the ends.
    """
    for w in range(starts.shape[0]):
        r0 = norms[2 * w]
        r1 = norms[2 * w + 1]
        if not (g > 0.0 and abs(r0 / g - 1.0) < tol and abs(r1 / g - 1.0) < tol):
            tilt[w] = np.nan
            continue
        i = starts[w]
        j = stops[w]
        tilt[w] = _angle(acc[i, 0], acc[i, 1], acc[i, 2], acc[j, 0], acc[j, 1], acc[j, 2])
