"""Timestamp rules shared by every reader: increasing time, the nominal rate, gaps, jitter.

One place decides what a recording's time axis is, so a CSV log, a ROS bag and a DataFrame
obey the same rules (``docs/imu-csv.md``, section Time).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from poise.errors import PoiseError

__all__ = ["TimestampGapWarning", "Timing", "resolve_timing", "JITTER_WARN", "GAP_FACTOR"]

Array = NDArray[np.float64]

#: Relative spread (robust std / median) of the sample periods above which a log "jitters".
JITTER_WARN = 0.1
#: A step above this many median periods is a gap (one dropped sample is one).
GAP_FACTOR = 1.5


class TimestampGapWarning(UserWarning):
    """The timestamps of a log have gaps (a period far above the median) or jitter strongly."""


@dataclass(frozen=True)
class Timing:
    """The time axis of a recording (see :func:`resolve_timing`)."""

    t: Array
    rate_hz: float
    gaps: list[int]
    jitter: float
    timestamps: bool
    median_dt: float | None = None  # median of the periods of t (None: not computed)


def _where(k: int, line_of: Callable[[int], str] | None) -> str:
    return line_of(k) if line_of is not None else f"sample {k}"


def resolve_timing(
    t: Array | None,
    n: int,
    *,
    rate_hz: float | None,
    name: str,
    error: type[PoiseError] = PoiseError,
    gap_factor: float = GAP_FACTOR,
    line_of: Callable[[int], str] | None = None,
) -> Timing:
    """Decide a recording's time axis from its timestamps (if any) and a given rate.

    Parameters
    ----------
    t : ndarray, shape (N,), or None
        Timestamps in s as read (None: the source has none).
    n : int
        Number of samples.
    rate_hz : float or None
        A sample rate given by the user. Without timestamps it is required; with
        increasing timestamps it sets the nominal rate (the timestamps are kept); with
        timestamps that do not increase (e.g. printed with too few digits) the samples are
        put at ``t[0] + k / rate_hz`` and a warning says so.
    name : str
        The source's name, for messages.
    error : type, default PoiseError
        The exception class raised (e.g. the reader's own).
    gap_factor : float, default :data:`GAP_FACTOR`
        A step above ``gap_factor`` times the median period is a gap.
    line_of : callable, optional
        ``line_of(k)`` names sample ``k``'s place in the source (e.g. ``"line 12"``).

    Returns
    -------
    Timing

    Raises
    ------
    error
        No timestamps and no rate; a non-finite timestamp; time that does not increase and
        no rate to fall back on (the message names the place and suggests ``--rate``).

    Warns
    -----
    TimestampGapWarning
        Gaps, strong jitter, or timestamps replaced by the rate.
    """
    if rate_hz is not None and not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz must be a positive rate in Hz; got {rate_hz!r}")
    if not gap_factor > 1.0:
        raise ValueError(f"gap_factor must be > 1; got {gap_factor!r}")
    if t is None:
        if rate_hz is None:
            raise error(
                f"{name}: no time column (t_s, t_ms, t_us or t_ns) and no sample rate given "
                "(--rate HZ)"
            )
        return Timing(np.arange(n) / float(rate_hz), float(rate_hz), [], 0.0, False)
    t = np.ascontiguousarray(t, dtype=np.float64)
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise error(f"{name} {_where(int(bad[0]), line_of)}: missing or non-finite timestamp")
    d = np.diff(t)
    back = np.flatnonzero(d <= 0.0)
    if back.size:
        k = int(back[0]) + 1
        if rate_hz is not None:
            warnings.warn(
                f"{name}: the timestamps do not increase ({back.size} step(s), first at "
                f"{_where(k, line_of)}: t = {t[k]:.9g} s after {t[k - 1]:.9g} s); the samples "
                f"are put at the given rate {rate_hz:g} Hz from t = {t[0]:.9g} s instead",
                TimestampGapWarning,
                stacklevel=3,
            )
            return Timing(t[0] + np.arange(n) / float(rate_hz), float(rate_hz), [], 0.0, False)
        near = [_significant_digits(float(x)) for x in t[max(0, k - 64) : k + 1]]
        digits = max((d for d in near if d is not None), default=None)
        hint = (
            f" (they look printed with {digits} significant digits)"
            if digits is not None and digits <= 6
            else ""
        )
        raise error(
            f"{name} {_where(k, line_of)}: time does not increase (t = {t[k]:.9g} s after "
            f"{t[k - 1]:.9g} s on {_where(k - 1, line_of)}); {back.size} such step(s) in all"
            f"{hint}. Give the sample rate (--rate HZ, rate_hz=) to put the samples at a "
            "fixed rate instead"
        )
    if n < 2:
        if rate_hz is None:
            raise error(f"{name}: one sample only; give the sample rate (--rate HZ)")
        return Timing(t, float(rate_hz), [], 0.0, True)
    med = float(np.median(d))
    gaps = [int(k) + 1 for k in np.flatnonzero(d > gap_factor * med)]
    if gaps:
        shown = ", ".join(
            f"{_where(k, line_of)} (t = {t[k]:.6g} s, {t[k] - t[k - 1]:.4g} s)" for k in gaps[:5]
        )
        warnings.warn(
            f"{name}: {len(gaps)} timestamp gap(s) longer than {gap_factor:g}× the median "
            f"period {med * 1e3:.4g} ms, at {shown}" + (" …" if len(gaps) > 5 else ""),
            TimestampGapWarning,
            stacklevel=3,
        )
    sub = d[:: max(1, len(d) // 1_000_000)]  # a statistic for a warning: 1M periods suffice
    jitter = float(1.4826 * np.median(np.abs(sub - med)) / med)  # robust σ / median
    if jitter > JITTER_WARN:
        warnings.warn(
            f"{name}: the sample period jitters by {100 * jitter:.3g} % (robust std / median "
            f"of {med * 1e3:.4g} ms); poise fuse integrates each sample over its own period",
            TimestampGapWarning,
            stacklevel=3,
        )
    nominal = float(rate_hz) if rate_hz is not None else 1.0 / med
    return Timing(t, nominal, gaps, jitter, True, median_dt=med)


def _significant_digits(x: float) -> int | None:
    """Significant digits of ``x`` as printed shortest (``repr``), or None for 0."""
    if x == 0.0 or not math.isfinite(x):
        return None
    mant = repr(abs(x)).lower().split("e")[0].replace(".", "").lstrip("0")
    return len(mant.rstrip("0")) or 1
