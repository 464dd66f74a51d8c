"""Step-response and control-effort metrics from sampled ``(t, y, u)`` arrays.

The step definitions are python-control's ``step_info`` (0.10), so that on a linear
response the two agree exactly:

- rise time: first time ``y`` reaches 90 % of the final value minus first time it reaches
  10 % (``rise_limits``), with the response taken to start from 0;
- settling time: the first sample after which ``|y/y_final − 1|`` stays below the threshold
  (2 % and 5 % both reported);
- overshoot / undershoot: in percent of ``|y_final|``; peak ``max |y|`` and its time.

For responses that do not start at 0 (a regulator recovering from an initial tilt), use
:func:`recovery_metrics`, which maps ``y`` to the unit step ``1 − y/y[0]`` first.

Control effort from ``u``: peak ``|u|``, RMS, and energy ``∫ u² dt``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.errors import DegenerateInputError, InputShapeError, NonFiniteInputError

__all__ = ["StepMetrics", "step_metrics", "recovery_metrics", "control_effort"]


@dataclass(frozen=True)
class StepMetrics:
    """Metrics of one step response (times in s, percentages in %, others in y's/u's unit).

    Attributes
    ----------
    rise_time, settling_time_2pct, settling_time_5pct, peak_time : float
        NaN where undefined (e.g. never settled within the record).
    overshoot, undershoot : float
        Percent of ``|final_value|``.
    peak : float
        ``max |y|``.
    final_value : float
        Value the response settles to (``y[-1]`` unless given).
    steady_state_error : float
        ``setpoint − final_value``.
    settling_min, settling_max : float
        Extremes of ``y`` after the rise (python-control's ``SettlingMin/Max``).
    u_peak, u_rms, u_energy : float
        ``max |u|``, ``√(∫u²dt / T)``, ``∫u²dt``; NaN when no ``u`` was given.
    """

    rise_time: float
    settling_time_2pct: float
    settling_time_5pct: float
    overshoot: float
    undershoot: float
    peak: float
    peak_time: float
    final_value: float
    steady_state_error: float
    settling_min: float
    settling_max: float
    u_peak: float = math.nan
    u_rms: float = math.nan
    u_energy: float = math.nan

    def as_dict(self) -> dict[str, float]:
        """The metrics as a plain dict (JSON-ready)."""
        return asdict(self)


def _vectors(t: ArrayLike, y: ArrayLike, name: str = "y") -> tuple[NDArray, NDArray]:
    tv = np.asarray(t, dtype=np.float64)
    yv = np.asarray(y, dtype=np.float64)
    if tv.ndim != 1 or yv.shape != tv.shape or tv.size < 2:
        raise InputShapeError(
            f"t and {name} must be 1-D of equal length >= 2; got {tv.shape}, {yv.shape}"
        )
    if not (np.all(np.isfinite(tv)) and np.all(np.isfinite(yv))):
        raise NonFiniteInputError(f"t and {name} must be finite")
    if np.any(np.diff(tv) <= 0):
        raise InputShapeError("t must be strictly increasing")
    return tv, yv


def control_effort(
    t: ArrayLike, u: ArrayLike, *, zero_order_hold: bool = False
) -> tuple[float, float, float]:
    """``(peak |u|, RMS u, ∫ u² dt)`` over the record.

    Parameters
    ----------
    t, u : array_like, shape (N,)
    zero_order_hold : bool, default False
        True for a sampled controller output held over each period (left rectangles: exact
        for a ZOH signal); False for trapezoids.
    """
    tv, uv = _vectors(t, u, "u")
    if zero_order_hold:
        energy = float(np.sum(uv[:-1] ** 2 * np.diff(tv)))
    else:
        energy = float(np.trapezoid(uv**2, tv))
    duration = float(tv[-1] - tv[0])
    return float(np.max(np.abs(uv))), math.sqrt(energy / duration), energy


def _settling(t: NDArray, y: NDArray, final: float, threshold: float) -> float:
    outside = np.nonzero(np.abs(y / final - 1.0) >= threshold)[0]
    idx = 0 if outside.size == 0 else outside[-1] + 1
    return float(t[idx]) if idx < t.size else math.nan


def step_metrics(
    t: ArrayLike,
    y: ArrayLike,
    u: ArrayLike | None = None,
    *,
    setpoint: float = 1.0,
    final_value: float | None = None,
    rise_limits: tuple[float, float] = (0.1, 0.9),
    zero_order_hold: bool = False,
) -> StepMetrics:
    """Metrics of a step response ``y(t)`` starting from 0 (definitions of ``step_info``).

    Parameters
    ----------
    t : array_like, shape (N,)
        Times in s, increasing.
    y : array_like, shape (N,)
        Response.
    u : array_like, shape (N,), optional
        Control signal, for the effort metrics.
    setpoint : float, default 1
        Reference, for the steady-state error.
    final_value : float, optional
        Steady-state value (default ``y[-1]``; pass the DC gain to match
        ``step_info(sys)``).
    rise_limits : (float, float), default (0.1, 0.9)
    zero_order_hold : bool, default False
        See :func:`control_effort`.

    Raises
    ------
    DegenerateInputError
        If the final value is 0 (the relative definitions do not exist).
    """
    tv, yv = _vectors(t, y)
    final = float(yv[-1] if final_value is None else final_value)
    if final == 0.0 or not math.isfinite(final):
        raise DegenerateInputError(f"the final value must be finite and non-zero; got {final}")
    lo, hi = rise_limits
    if not 0.0 <= lo < hi <= 1.0:
        raise InputShapeError(f"rise_limits must satisfy 0 <= lo < hi <= 1; got {rise_limits}")
    sgn = math.copysign(1.0, final)
    reach_lo = np.nonzero(sgn * (yv - lo * final) >= 0)[0]
    reach_hi = np.nonzero(sgn * (yv - hi * final) >= 0)[0]
    if reach_lo.size and reach_hi.size:
        rise = float(tv[reach_hi[0]] - tv[reach_lo[0]])
        after = yv[reach_hi[0] :]
        s_min, s_max = min(float(after.min()), final), max(float(after.max()), final)
    else:
        rise = s_min = s_max = math.nan
    y_os = float((sgn * yv).max())
    overshoot = abs(100.0 * (abs(y_os) - abs(final)) / final) if abs(y_os) > abs(final) else 0.0
    y_us = float(yv[(sgn * yv).argmin()])
    undershoot = -100.0 * y_us / final if sgn * y_us < 0 else 0.0
    ipk = int(np.abs(yv).argmax())
    effort = (math.nan, math.nan, math.nan)
    if u is not None:
        tv_u, _ = _vectors(tv, u, "u")
        effort = control_effort(tv_u, u, zero_order_hold=zero_order_hold)
    return StepMetrics(
        rise_time=rise,
        settling_time_2pct=_settling(tv, yv, final, 0.02),
        settling_time_5pct=_settling(tv, yv, final, 0.05),
        overshoot=overshoot,
        undershoot=undershoot,
        peak=float(abs(yv[ipk])),
        peak_time=float(tv[ipk]),
        final_value=final,
        steady_state_error=float(setpoint - final),
        settling_min=s_min,
        settling_max=s_max,
        u_peak=effort[0],
        u_rms=effort[1],
        u_energy=effort[2],
    )


def recovery_metrics(
    t: ArrayLike, y: ArrayLike, u: ArrayLike | None = None, *, zero_order_hold: bool = False
) -> StepMetrics:
    """Metrics of a regulator's recovery ``y(t) → 0`` from ``y[0] ≠ 0``.

    The response is mapped to the unit step ``s = 1 − y/y[0]`` (0 at the start, 1 when
    recovered) and measured with :func:`step_metrics` against a final value of 1 — so
    overshoot is the percentage by which ``y`` crosses zero, relative to ``|y[0]|``, and the
    steady-state error is the residual ``y[-1]/y[0]``.

    Parameters
    ----------
    t : array_like, shape (N,)
        Times in s, increasing.
    y : array_like, shape (N,)
        Regulated output (e.g. the tilt in rad), ``y[0] ≠ 0``.
    u : array_like, shape (N,), optional
        Control signal, for the effort metrics (in its own unit, e.g. A or V).
    zero_order_hold : bool, default False
        See :func:`control_effort`.

    Returns
    -------
    StepMetrics
        Times in s; overshoot and undershoot in % of ``|y[0]|``; peak and final value of the
        mapped response ``s``.

    Raises
    ------
    DegenerateInputError
        ``y[0]`` is 0.
    """
    tv, yv = _vectors(t, y)
    if yv[0] == 0.0:
        raise DegenerateInputError("recovery_metrics needs a non-zero initial value y[0]")
    s = 1.0 - yv / yv[0]
    m = step_metrics(tv, s, u, setpoint=1.0, final_value=1.0, zero_order_hold=zero_order_hold)
    return StepMetrics(**{**m.as_dict(), "steady_state_error": float(yv[-1] / yv[0])})
