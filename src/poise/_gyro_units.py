r"""Is the gyroscope in rad/s? The one °/s check of poise, with its evidence.

A gyro logged in °/s and read as rad/s is 57.3× too fast; the peak alone gives it away only
above :data:`GYRO_PEAK_LIMIT` (35 rad/s ≈ 2000 °/s, beyond every MEMS range), so a slow
°/s log (17 °/s peak, numbers up to 17) passes for a fast rad/s one. The accelerometer settles
it: wherever the body is quasi-static it gives the direction of gravity, and the rotation the
gyro integrates between two such instants must carry one direction onto the other.

Method. Windows of :data:`WINDOW_DURATIONS` (0.25, 0.5 and 1 s) are laid evenly over the log
(at most :data:`CANDIDATES` per duration); a window is used when the specific force at both
ends is within :data:`STATIC_TOLERANCE` (5 %) of its median norm (quasi-static: the
accelerometer sees gravity) and the accelerometer's tilt changes by
:math:`\theta_a \ge` :data:`MIN_TILT` (5°) between the ends — a turn about gravity leaves the
tilt unchanged and says nothing. At most :data:`MAX_WINDOWS` (48) of these, spread evenly, are
integrated. For each, gravity in the body frame :math:`u_0 = a_0/|a_0|` is carried by the
gyro over the window, :math:`\dot u = -s\,\omega \times u` (rotation vectors summed over
blocks of at most 10 ms and applied exactly), under three hypotheses for the factor
:math:`s` that turns the numbers into rad/s: 1 (rad/s), π/180 (°/s read as rad/s) and 180/π
(rad/s converted as if it were °/s, e.g. a CSV column labelled ``deg_s``). The residual
:math:`r_s = \angle(u_s, u_1)` is compared: under the right hypothesis it is small (bias,
noise, scale error); under one 57× too slow it is :math:`\approx\theta_a`; under one 57× too
fast the carried direction lands anywhere. A window votes for the hypothesis with the
smallest residual when :math:`r \le \theta_a/2` and :math:`r \le r_{second}/2`; the others
(linear acceleration at an end, a gap) abstain. The tilt evidence is decisive when one
hypothesis takes at least :data:`MIN_VOTES` (4) votes and :data:`VOTE_FRACTION` (60 %) of the
usable windows; the gyro is suspect when it is decisive for a wrong one, or when its peak
exceeds :data:`GYRO_PEAK_LIMIT` (for numbers given in rad/s; a column labelled °/s is judged
by the tilt only). ``scale`` is the winner's factor times the least-squares ratio of the
gyro's tilt change to the accelerometer's over the windows that voted for it (≈ 1 for rad/s,
≈ 57.3 for °/s read as rad/s).

Why it does not false-alarm on a genuine rad/s log: the °/s hypothesis moves :math:`u_0` 57×
less than the truth, so its residual is :math:`\approx\theta_a`, twice the voting bound;
the 180/π one lands at random, within :math:`\theta_a/2` of :math:`u_1` with a probability
of about :math:`(\theta_a/4)^2` per window (< 1 % for the tilts that count). Windows spoilt
by linear acceleration abstain instead of voting. On seeded synthetic logs (tests) the right
unit takes 85–100 % of the windows and a wrong one at most a few.

For one angle (the 1-D filters) :func:`angle_rate_unit_evidence` runs the same test on the
change of the accelerometer angle against :math:`s \sum \omega_k \Delta t_k`.

Cost: one pass over the gyro for the peak (≈ 1 ns/sample), then a fixed amount whatever the
length of the log — 3 × 1024 candidate ends read and at most 48 windows integrated, about
0.3–0.5 ms (2 shared cores), i.e. ≈ 3–5 ns/sample for a 100,000-sample batch.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._gyro_units_kernels import (
    _end_norms_impl,
    _end_tilts_impl,
    _tilt_residuals_impl,
    _window_sums_impl,
    max_abs_finite,
)
from poise.errors import UnitsWarning

__all__ = [
    "GyroUnitVerdict",
    "gyro_unit_evidence",
    "angle_rate_unit_evidence",
    "warn_gyro_units",
    "max_abs_finite",
    "GYRO_PEAK_LIMIT",
    "GYRO_MAX_DEG_S",
]

Array = NDArray[np.float64]

#: |ω| in rad/s above which a gyro is suspected to be in °/s (≈ 2000 °/s, the largest MEMS
#: full scale).
GYRO_PEAK_LIMIT = 35.0
#: Largest |ω| in °/s still read as "a gyro in °/s" (a 2000 °/s full scale, 10 % margin).
GYRO_MAX_DEG_S = 2200.0
#: Window lengths in s over which the gyro's and the accelerometer's tilt changes are compared.
WINDOW_DURATIONS = (0.25, 0.5, 1.0)
#: Candidate windows laid evenly over the log per duration (only their end samples are read).
CANDIDATES = 1024
#: Windows integrated at most (evenly spread over the usable candidates).
MAX_WINDOWS = 48
#: Relative deviation of |a| from its median within which an end of a window is quasi-static.
STATIC_TOLERANCE = 0.05
#: Smallest tilt change in rad (5°) of the accelerometer over a window for it to be evidence.
MIN_TILT = math.radians(5.0)
#: Fewest votes for a wrong unit before the tilt evidence counts.
MIN_VOTES = 4
#: Share of the usable windows a wrong unit must win.
VOTE_FRACTION = 0.6
#: Longest block of samples whose rotation vectors are summed before one exact rotation, s.
BLOCK_S = 0.01

_D2R = math.pi / 180.0
#: Factors turning the numbers into rad/s under each hypothesis: rad/s, °/s, rad/s taken as °/s.
_FACTORS = np.array([1.0, _D2R, 1.0 / _D2R])
_RAD, _DEG, _SMALL = 0, 1, 2


@dataclass(frozen=True)
class GyroUnitVerdict:
    """What :func:`gyro_unit_evidence` found.

    Attributes
    ----------
    suspect : bool
        The gyro is probably not in rad/s (by its peak or by the tilt evidence).
    scale : float
        How many times the gyro's numbers exceed the rotation the accelerometer sees: ≈ 1 for
        rad/s, ≈ 57.3 for °/s read as rad/s, ≈ 1/57.3 for rad/s converted as if °/s. NaN
        without decisive tilt evidence.
    peak_rad_s : float
        Largest finite |component| of the gyro, in the unit it was given (read as rad/s);
        NaN if none is finite.
    n_windows : int
        Windows examined: quasi-static ends and a tilt change of at least :data:`MIN_TILT`
        (at most :data:`MAX_WINDOWS`).
    n_agree : int
        Of those, the most that voted for one unit (the votes behind ``scale``; ``scale`` is
        NaN when they are not decisive).
    message : str
        One sentence saying what was found (the warning text when ``suspect``).
    """

    suspect: bool
    scale: float
    peak_rad_s: float
    n_windows: int
    n_agree: int
    message: str


def _periods(dt: ArrayLike | None, n: int) -> Array | None:
    """Periods as a float64 array of length 1 or ``n``; None if unusable (no time base)."""
    if dt is None:
        return None
    d = np.ascontiguousarray(np.asarray(dt, dtype=np.float64).reshape(-1))
    if d.size not in (1, n):
        return None
    typical = _typical(d, n)
    if not (math.isfinite(typical) and typical > 0.0):
        return None
    return d


def _even(n: int, m: int) -> NDArray[np.int64]:
    """``min(m, n)`` distinct integers spread evenly over ``0 … n - 1`` (both ends included)."""
    if n <= m:
        return np.arange(n, dtype=np.int64)
    if m == 1:
        return np.zeros(1, dtype=np.int64)
    return np.arange(m, dtype=np.int64) * (n - 1) // (m - 1)  # steps ≥ 1: distinct


def _starts(n: int, length: int) -> NDArray[np.int64]:
    """Start samples of candidate windows of ``length`` samples in a log of ``n``."""
    return _even(n - length, CANDIDATES)


def _spread(idx: NDArray[np.int64]) -> NDArray[np.int64]:
    """At most :data:`MAX_WINDOWS` entries of ``idx``, evenly spaced."""
    return idx[_even(len(idx), MAX_WINDOWS)]


def _unit_rows(a: Array) -> Array:
    return np.ascontiguousarray(a / np.sqrt(np.einsum("ij,ij->i", a, a))[:, None])


def _tilt_windows(gyr: Array, acc: Array, d: Array) -> tuple[Array, Array, Array]:
    """Accelerometer tilt changes (W,), residuals (W, 3) and gyro tilt changes (W, 3)."""
    n = len(gyr)
    period = _typical(d, n)
    i, j = _candidates(n, period)
    empty = np.empty(0), np.empty((0, 3)), np.empty((0, 3))
    if not i.size:
        return empty
    a = np.ascontiguousarray(acc)
    m = len(i)
    stride = max(1, (2 * m) // 512)  # the median of at most ~512 of the ends' |a|
    norms, finite, tilt = np.empty(2 * m), np.empty(2 * m // stride + 1), np.empty(m)
    nf = _end_norms_impl(a, i, j, stride, norms, finite)
    g = float(np.median(finite[:nf])) if nf else math.nan
    _end_tilts_impl(a, i, j, g, STATIC_TOLERANCE, norms, tilt)
    with np.errstate(invalid="ignore"):
        keep = _spread(np.flatnonzero(tilt >= MIN_TILT))
    if not keep.size:
        return empty
    starts = np.ascontiguousarray(i[keep])
    stops = np.ascontiguousarray(j[keep])
    block = max(1, int(BLOCK_S / period))
    resid = np.empty((len(keep), len(_FACTORS)))
    turned = np.empty_like(resid)
    _tilt_residuals_impl(
        gyr,
        d,
        starts,
        stops,
        _unit_rows(acc[starts]),
        _unit_rows(acc[stops]),
        _FACTORS,
        block,
        resid,
        turned,
    )
    ok = np.isfinite(resid).all(axis=1)
    return tilt[keep][ok], resid[ok], turned[ok]


def _typical(d: Array, n: int) -> float:
    """The typical sample period in s (the median of a subsample of ``d``)."""
    return float(d[0]) if d.size == 1 else float(np.median(d[:: max(1, n // 512)]))


def _candidates(n: int, period: float) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """First and last samples of the candidate windows of every duration."""
    ii: list[NDArray[np.int64]] = []
    jj: list[NDArray[np.int64]] = []
    for dur in WINDOW_DURATIONS:
        length = int(round(dur / period))
        if 2 <= length < n:
            s = _starts(n, length)
            ii.append(s)
            jj.append(s + length)
    if not ii:
        return np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64)
    return np.concatenate(ii), np.concatenate(jj)


def _vote(tilt: Array, resid: Array, turned: Array) -> tuple[int, int, int, float]:
    """(usable windows, winning hypothesis or -1, its votes, scale) from the window residuals.

    ``scale`` is the winner's factor times the least-squares ratio of the gyro's tilt change
    to the accelerometer's over the windows that voted for it.
    """
    n = len(tilt)
    if n == 0:
        return 0, -1, 0, math.nan
    order = np.sort(resid, axis=1)
    best = np.argmin(resid, axis=1)
    clear = (order[:, 0] <= 0.5 * tilt) & (order[:, 0] <= 0.5 * order[:, 1])
    votes = np.bincount(best[clear], minlength=len(_FACTORS))
    win = int(np.argmax(votes))
    if votes[win] == 0:
        return n, -1, 0, math.nan
    sel = clear & (best == win)
    x = tilt[sel]
    ratio = float(np.dot(turned[sel, win], x) / np.dot(x, x))
    return n, win, int(votes[win]), ratio / float(_FACTORS[win])


def _verdict(
    peak: float,
    n: int,
    win: int,
    votes: int,
    scale: float,
    name: str,
    reference: str,
    labelled: str,
) -> GyroUnitVerdict:
    """The verdict and its sentence from the peak and the vote."""
    decisive = votes >= MIN_VOTES and votes >= VOTE_FRACTION * n
    if not decisive:
        win, scale = -1, math.nan
    tilt_suspect = win in (_DEG, _SMALL)
    as_deg = labelled != "rad/s"
    peak_suspect = peak > GYRO_PEAK_LIMIT and not as_deg  # a °/s label: by the tilt only
    p = f"peak {peak:.3g} rad/s" if peak >= 0 else "no finite sample"
    if win >= 0:
        how = f"{scale:.3g}× more" if scale >= 1.0 else f"{1.0 / scale:.3g}× less"
        what = (
            f"over {n} windows of motion the gyro turns the tilt {how} than {reference} sees "
            f"({votes} of {n} agree; {p})"
        )
    else:
        what = f"{n} windows of motion but no consistent tilt evidence ({p})"
    if tilt_suspect and win == _DEG and not as_deg:
        msg = f"{name} looks like °/s, not rad/s: {what}; poise expects rad/s (multiply by π/180)"
    elif tilt_suspect and win == _SMALL and not as_deg:
        msg = (
            f"{name} looks {1.0 / scale:.3g}× too small for rad/s: {what}; rad/s converted as "
            "if it were °/s? poise expects rad/s (multiply by 180/π)"
        )
    elif tilt_suspect and win == _SMALL:
        msg = f"{name} looks like rad/s labelled °/s: {what}; label its columns rad_s"
    elif tilt_suspect:
        msg = f"{name}: {what}, after the °/s → rad/s conversion: check its unit and scale"
    elif peak_suspect:
        if peak <= GYRO_MAX_DEG_S:
            head = (
                f"{name} reaches {peak:.3g} rad/s (≈ {math.degrees(peak):.0f} °/s), beyond "
                "any MEMS gyro's range (35 rad/s ≈ 2000 °/s) but ordinary read as °/s: is it "
                "in °/s? poise expects rad/s (multiply by π/180)"
            )
        else:
            head = (
                f"{name} reaches {peak:.3g} rad/s, beyond 2000 °/s even read as °/s: check "
                "its unit (rad/s expected) and scale"
            )
        msg = f"{head}; {what}" if n else head
    elif win == _RAD:
        msg = f"{name} consistent with {labelled}: {what}"
    elif n:
        msg = f"{name}: {what}"
    else:
        msg = f"{name}: no tilt evidence (no window of motion with quasi-static ends; {p})"
    return GyroUnitVerdict(
        suspect=bool(tilt_suspect or peak_suspect),
        scale=float(scale),
        peak_rad_s=float(peak) if peak >= 0 else math.nan,
        n_windows=int(n),
        n_agree=int(votes),
        message=msg,
    )


def gyro_unit_evidence(
    gyr: ArrayLike,
    acc: ArrayLike | None = None,
    dt: ArrayLike | None = None,
    *,
    name: str = "gyr",
    labelled: str = "rad/s",
) -> GyroUnitVerdict:
    """Weigh the evidence that a 3-D gyro is not in rad/s (module docstring: the method).

    Parameters
    ----------
    gyr : array_like, shape (N, 3)
        Angular rate, expected in rad/s, body frame; NaN/Inf samples are ignored (a window
        containing one is not used).
    acc : array_like, shape (N, 3), optional
        Specific force of the same samples (any unit: only directions and the relative
        deviation of the norm from its median are used); without it only the peak is judged.
    dt : float or array_like, shape (N,), optional
        Sample period(s) in s, ``dt[k]`` the period ending at sample ``k``; without it only
        the peak is judged.
    name : str, default "gyr"
        How the message names the gyro.
    labelled : {"rad/s", "°/s"}, default "rad/s"
        The unit the numbers were given in: "°/s" when they come from a column labelled
        °/s and were converted by π/180 (the message then speaks of the label).

    Returns
    -------
    GyroUnitVerdict

    Raises
    ------
    ValueError
        ``labelled`` is neither "rad/s" nor "°/s".
    """
    if labelled not in ("rad/s", "°/s"):
        raise ValueError(f"labelled must be 'rad/s' or '°/s'; got {labelled!r}")
    g = np.ascontiguousarray(np.asarray(gyr, dtype=np.float64))
    peak = float(max_abs_finite(g)) if g.size else -1.0
    n, win, votes, scale = 0, -1, 0, math.nan
    if acc is not None and g.ndim == 2 and g.shape[1] == 3 and len(g) > 2:
        a = np.asarray(acc, dtype=np.float64)
        d = _periods(dt, len(g))
        if d is not None and a.shape == g.shape:
            n, win, votes, scale = _vote(*_tilt_windows(g, a, d))
    return _verdict(peak, n, win, votes, scale, name, "the accelerometer", labelled)


def angle_rate_unit_evidence(
    omega: ArrayLike,
    theta_acc: ArrayLike | None = None,
    dt: ArrayLike | None = None,
    *,
    name: str = "omega",
) -> GyroUnitVerdict:
    """The same test for one angle: Δθ_acc over windows against s·Σ ω Δt (1-D filters).

    Parameters
    ----------
    omega : array_like, shape (N,)
        Rate about the filtered axis, expected in rad/s; NaN/Inf ignored.
    theta_acc : array_like, shape (N,), optional
        The accelerometer angle of the same samples in rad (NaN allowed); differences are
        taken modulo 2π. Without it only the peak is judged.
    dt : float or array_like, shape (N,), optional
        Sample period(s) in s; without it only the peak is judged.
    name : str, default "omega"
        How the message names the rate.

    Returns
    -------
    GyroUnitVerdict
        ``scale`` compares the integrated rate with the change of ``theta_acc``.
    """
    w = np.ascontiguousarray(np.asarray(omega, dtype=np.float64))
    peak = float(max_abs_finite(w)) if w.size else -1.0
    n, win, votes, scale = 0, -1, 0, math.nan
    if theta_acc is not None and w.ndim == 1 and len(w) > 2:
        z = np.asarray(theta_acc, dtype=np.float64)
        d = _periods(dt, len(w))
        if d is not None and z.shape == w.shape:
            n, win, votes, scale = _vote(*_angle_windows(w, z, d))
    return _verdict(peak, n, win, votes, scale, name, "theta_acc", "rad/s")


def _angle_windows(omega: Array, theta: Array, d: Array) -> tuple[Array, Array, Array]:
    """Angle changes |Δθ_acc| (W,), residuals (W, 3) and |integrated rate| (W, 3)."""
    i, j = _candidates(len(omega), _typical(d, len(omega)))
    with np.errstate(invalid="ignore"):
        change = _wrap(theta[j] - theta[i])
        keep = _spread(np.flatnonzero(np.abs(change) >= MIN_TILT))
    if not keep.size:
        return np.empty(0), np.empty((0, 3)), np.empty((0, 3))
    sums = np.empty(len(keep))
    _window_sums_impl(omega, d, np.ascontiguousarray(i[keep]), np.ascontiguousarray(j[keep]), sums)
    ok = np.isfinite(sums)
    change = change[keep][ok]
    pred = sums[ok, None] * _FACTORS
    resid = np.abs(_wrap(change[:, None] - pred))
    return np.abs(change), resid, np.abs(pred)


def _wrap(a: Array) -> Array:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def warn_gyro_units(
    gyr: ArrayLike,
    acc: ArrayLike | None = None,
    dt: ArrayLike | None = None,
    *,
    name: str = "gyr",
    labelled: str = "rad/s",
    stacklevel: int = 2,
) -> bool:
    """Warn (:class:`~poise.errors.UnitsWarning`) when :func:`gyro_unit_evidence` suspects.

    Parameters
    ----------
    gyr, acc, dt, labelled
        As for :func:`gyro_unit_evidence`.
    name : str, default "gyr"
        How the warning names the gyro.
    stacklevel : int, default 2
        As for :func:`warnings.warn` called where this function is called (2: the warning
        names the line that called the caller).

    Returns
    -------
    bool
        True when it warned.
    """
    v = gyro_unit_evidence(gyr, acc, dt, name=name, labelled=labelled)
    if v.suspect:
        warnings.warn(v.message, UnitsWarning, stacklevel=stacklevel + 1)
    return v.suspect
