r"""Pieces shared by the 1-D estimators (complementary, [θ, b] Kalman, adaptive Kalman).

The result type, the input checks (one angle rate ω in rad/s, one accelerometer angle θ_acc
in rad, per-sample periods in s), the per-sample flags, the angle wrap, the units check
(:func:`check_units`: the rate through :func:`poise._gyro_units.angle_rate_unit_evidence`,
the angle against 2π) and the one predict + correct step of the [θ, b] Kalman filter
(5.8, 3.33–3.35, Joseph form) that :mod:`poise.fusion.kalman1d` and
:mod:`poise.fusion.adaptive` both run. Used inside :mod:`poise.fusion` only; the public
names are re-exported by the filter modules.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._gyro_units import GYRO_PEAK_LIMIT, angle_rate_unit_evidence, max_abs_finite
from poise._jit import njit
from poise.errors import InputShapeError, NonFiniteInputError, PoiseError, UnitsWarning

__all__ = [
    "Angle1DResult",
    "FLAG_INVALID_GYR",
    "FLAG_INVALID_ACC",
    "ANGLE_DEGREES_THRESHOLD",
    "flag_dict",
    "check_period",
    "prepare_dt",
    "as_series",
    "check_units",
    "prepare_inputs",
    "scalar_sample",
    "wrap_pi",
    "theta_bias_step",
    "theta_bias_result",
]

Array = NDArray[np.float64]

#: |θ_acc| in rad above which an accelerometer angle is suspected to be in degrees (an angle
#: from atan2 lies in [-π, π]; 2π leaves room for an unwrapped one).
ANGLE_DEGREES_THRESHOLD = 2.0 * math.pi

FLAG_INVALID_GYR = 1  # bit 0: gyro sample NaN/Inf -> propagation held
FLAG_INVALID_ACC = 2  # bit 1: accelerometer angle NaN/Inf -> correction skipped


@dataclass
class Angle1DResult:
    """Output of a 1-D estimator's batch run.

    Attributes
    ----------
    angle : ndarray, shape (N,)
        Estimated angle after each sample, rad.
    bias : ndarray, shape (N,) or None
        Estimated gyroscope bias in rad/s (filters that estimate it).
    angle_var : ndarray, shape (N,) or None
        Posterior variance of the angle, rad² (Kalman filters).
    bias_var : ndarray, shape (N,) or None
        Posterior variance of the bias, (rad/s)² (Kalman filters).
    flags : dict of str to ndarray of bool, shape (N,)
        ``"invalid_gyr"`` (gyro NaN/Inf: propagation held) and ``"invalid_acc"``
        (accelerometer angle NaN/Inf: correction skipped).
    extra : dict of str to ndarray, shape (N,)
        Filter-specific signals, e.g. ``"r"`` (rad²) and ``"sharpness"`` ((rad/s²)²) for the
        adaptive filter.
    """

    angle: Array
    bias: Array | None = None
    angle_var: Array | None = None
    bias_var: Array | None = None
    flags: dict[str, NDArray[np.bool_]] = field(default_factory=dict)
    extra: dict[str, Array] = field(default_factory=dict)


def flag_dict(bits: NDArray[np.uint8]) -> dict[str, NDArray[np.bool_]]:
    """The per-sample flag bits of a 1-D kernel as named boolean arrays.

    Parameters
    ----------
    bits : ndarray of uint8, shape (N,)
        :data:`FLAG_INVALID_GYR` and :data:`FLAG_INVALID_ACC` or-ed per sample.

    Returns
    -------
    dict of str to ndarray of bool, shape (N,)
        ``"invalid_gyr"`` and ``"invalid_acc"``.
    """
    return {
        "invalid_gyr": (bits & FLAG_INVALID_GYR) != 0,
        "invalid_acc": (bits & FLAG_INVALID_ACC) != 0,
    }


def check_period(dt: float, name: str = "dt") -> float:
    """``dt`` as a float after checking it is a finite sample period > 0 s.

    Parameters
    ----------
    dt : float
        Sample period in s.
    name : str, default "dt"
        Argument name used in the error message.

    Returns
    -------
    float

    Raises
    ------
    InputShapeError
        Not a number.
    NonFiniteInputError
        NaN or ±Inf.
    PoiseError
        ``dt <= 0``.
    """
    try:
        dt = float(dt)
    except (TypeError, ValueError) as exc:
        raise InputShapeError(f"{name} must be a sample period in s; got {dt!r}") from exc
    if not math.isfinite(dt):
        raise NonFiniteInputError(f"{name} must be a finite sample period in s; got {dt!r}")
    if dt <= 0.0:
        raise PoiseError(f"{name} must be a positive sample period in s; got {dt!r}")
    return dt


def prepare_dt(dt: ArrayLike | None, default: float, n: int) -> Array:
    """Per-sample periods as a float64 array of length 1 (constant) or ``n``; refuses dt ≤ 0.

    Parameters
    ----------
    dt : float or array_like, shape (n,), or None
        One period or one per sample, in s; None for ``default``.
    default : float
        The filter's nominal period in s (already checked).
    n : int
        Number of samples.

    Returns
    -------
    ndarray, shape (1,) or (n,)
    """
    if dt is None:
        return np.array([default])
    arr = np.asarray(dt, dtype=np.float64)
    if arr.ndim == 0:
        return np.array([check_period(float(arr))])
    if arr.shape != (n,):
        raise InputShapeError(
            f"dt must be a scalar or have shape ({n},) (one period per sample); got {arr.shape}"
        )
    bad = ~np.isfinite(arr)
    if bad.any():
        raise NonFiniteInputError(
            f"dt holds NaN or Inf in {int(bad.sum())} sample(s), first at index "
            f"{int(np.flatnonzero(bad)[0])}"
        )
    nonpos = arr <= 0.0
    if nonpos.any():
        i = int(np.flatnonzero(nonpos)[0])
        raise PoiseError(
            f"dt must be > 0 s for every sample (timestamps strictly increasing); "
            f"{int(nonpos.sum())} sample(s) have dt <= 0, first at index {i} (dt = {arr[i]:g})"
        )
    return np.ascontiguousarray(arr)


def as_series(x: ArrayLike, name: str) -> Array:
    """``x`` as a C-contiguous float64 array of shape (N,), or :class:`InputShapeError`.

    Parameters
    ----------
    x : array_like, shape (N,)
        The series.
    name : str
        Argument name used in the error message.

    Returns
    -------
    ndarray, shape (N,)
    """
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputShapeError(f"{name} must be a numeric array; got {type(x).__name__}") from exc
    if arr.ndim != 1:
        raise InputShapeError(f"{name} must have shape (N,); got {arr.shape}")
    return np.ascontiguousarray(arr)


def check_units(omega: Array, theta_acc: Array | None, dt: Array | None = None) -> bool:
    """Warn (:class:`UnitsWarning`) if ω looks like °/s or θ_acc like degrees; True if warned.

    Parameters
    ----------
    omega : ndarray, shape (N,)
        Rates, expected in rad/s (NaN allowed).
    theta_acc : ndarray, shape (N,) or None
        Accelerometer angles, expected in rad (NaN allowed); beyond 2π they look like degrees.
    dt : ndarray, shape (1,) or (N,), optional
        Sample periods in s, for the comparison of the integrated rate with the change of
        ``theta_acc`` (:func:`poise._gyro_units.angle_rate_unit_evidence`); without them only
        the peak rate is judged.

    Returns
    -------
    bool
        True when it warned.
    """
    angle_in_degrees = False
    if theta_acc is not None and len(theta_acc):
        amax = max_abs_finite(theta_acc)
        if amax > ANGLE_DEGREES_THRESHOLD:
            warnings.warn(
                f"accelerometer angle reaches |theta_acc| = {amax:.4g} rad, beyond 2π: it "
                "looks like degrees where rad is expected; convert with np.deg2rad",
                UnitsWarning,
                stacklevel=3,
            )
            angle_in_degrees = True
    if len(omega) < 3 and max_abs_finite(omega) <= GYRO_PEAK_LIMIT:
        return angle_in_degrees  # one ``update``: only the peak could tell, and it does not
    # an angle in degrees would make the rate look too small: judge the rate by its peak then
    reference = None if angle_in_degrees else theta_acc
    v = angle_rate_unit_evidence(omega, reference, dt, name="omega")
    if v.suspect:
        warnings.warn(v.message, UnitsWarning, stacklevel=3)
    return angle_in_degrees or v.suspect


def prepare_inputs(
    omega: ArrayLike, theta_acc: ArrayLike, dt: ArrayLike | None, default_dt: float
) -> tuple[Array, Array, Array]:
    """Checked rates, angles and periods of a 1-D batch.

    Parameters
    ----------
    omega : array_like, shape (N,)
        Rates in rad/s.
    theta_acc : array_like, shape (N,)
        Accelerometer angles in rad.
    dt : float or array_like, shape (N,), or None
        Period(s) in s; None for ``default_dt``.
    default_dt : float
        The filter's nominal period in s.

    Returns
    -------
    omega, theta_acc : ndarray, shape (N,)
    dt : ndarray, shape (1,) or (N,)

    Raises
    ------
    InputShapeError
        A series is not (N,) or their lengths differ.
    """
    w = as_series(omega, "omega")
    z = as_series(theta_acc, "theta_acc")
    if len(z) != len(w):
        raise InputShapeError(f"omega and theta_acc lengths differ: {len(w)} and {len(z)}")
    return w, z, prepare_dt(dt, default_dt, len(w))


def scalar_sample(x: float, name: str) -> float:
    """``x`` as one float (the argument of ``update``), or :class:`InputShapeError`.

    Parameters
    ----------
    x : float
        One sample.
    name : str
        Argument name used in the error message.

    Returns
    -------
    float
    """
    try:
        return float(x)
    except (TypeError, ValueError) as exc:
        raise InputShapeError(f"{name} must be one number for one sample; got {x!r}") from exc


@njit(cache=True, inline="always")
def wrap_pi(a: float) -> float:
    """``a`` modulo 2π into (-π, π].

    Parameters
    ----------
    a : float
        Angle, rad.

    Returns
    -------
    float
    """
    two_pi = 2.0 * math.pi
    r = a - two_pi * math.floor((a + math.pi) / two_pi)  # [-π, π)
    if r == -math.pi:
        r = math.pi
    return r


@njit(cache=True, inline="always")
def theta_bias_step(
    theta: float,
    bias: float,
    p00: float,
    p01: float,
    p11: float,
    initialized: bool,
    w: float,
    z: float,
    h: float,
    qt: float,
    qb: float,
    r: float,
    wrap: bool,
) -> tuple[float, float, float, float, float, bool, int]:
    """One predict + correct of the [θ, b] filter (5.8, 3.33–3.35, Joseph form).

    Parameters
    ----------
    theta, bias : float
        The state: angle (rad) and gyro bias (rad/s).
    p00, p01, p11 : float
        Its covariance (rad², rad²/s, rad²/s²).
    initialized : bool
        False until the first measurement sets the angle.
    w : float
        The gyro sample, rad/s (NaN: none).
    z : float
        The measured angle, rad (NaN: none).
    h : float
        The step, s.
    qt, qb : float
        Process noise of the angle (rad²) and of the bias (rad²/s²) over the step.
    r : float
        Variance of ``z``, rad².
    wrap : bool
        Wrap the innovation into (-π, π] (a heading).

    Returns
    -------
    tuple
        ``(theta, bias, p00, p01, p11, initialized, flags)``.
    """
    f = 0
    if math.isfinite(w):
        theta += h * (w - bias)
        # P- = A P A^T + Q with A = [[1, -h], [0, 1]]
        p00 = p00 - 2.0 * h * p01 + h * h * p11 + qt
        p01 = p01 - h * p11
        p11 = p11 + qb
    else:  # hold the state; P grows by Q
        f |= FLAG_INVALID_GYR
        p00 += qt
        p11 += qb
    if math.isfinite(z):
        if initialized:
            y = z - theta
            if wrap:
                y = wrap_pi(y)
            s = p00 + r
            k0 = p00 / s
            k1 = p01 / s
            theta += k0 * y
            bias += k1 * y
            # Joseph: (I - K H) P (I - K H)^T + K R K^T, H = [1, 0]
            a = 1.0 - k0
            n00 = a * a * p00 + k0 * k0 * r
            n01 = a * (p01 - k1 * p00) + k0 * k1 * r
            n11 = k1 * k1 * p00 - 2.0 * k1 * p01 + p11 + k1 * k1 * r
            p00 = n00
            p01 = n01
            p11 = n11
        else:
            theta = z
            p00 = r
            p01 = 0.0
            initialized = True
    else:
        f |= FLAG_INVALID_ACC
    if wrap:
        theta = wrap_pi(theta)
    return theta, bias, p00, p01, p11, initialized, f


def theta_bias_result(out: Array, flags: NDArray[np.uint8]) -> Angle1DResult:
    """The result of a [θ, b] Kalman run from its output rows and flag bits.

    Parameters
    ----------
    out : ndarray, shape (4, N)
        θ (rad), b (rad/s), P_θθ (rad²) and P_bb ((rad/s)²) per sample.
    flags : ndarray of uint8, shape (N,)
        Flag bits per sample.

    Returns
    -------
    Angle1DResult
    """
    return Angle1DResult(
        angle=out[0],
        bias=out[1],
        angle_var=out[2],
        bias_var=out[3],
        flags=flag_dict(flags),
    )
