r"""Accelerometer min/max calibration while rotating slowly (six-position; thesis 5.1).

Rotating the sensor slowly so that each axis in turn points straight up and straight down,
the axis reads :math:`s(\pm g + Δ)` at its extremes (model 5.1), so

.. math::
    \text{zero-state error} = \frac{a_+ + a_-}{2} = sΔ, \qquad
    \text{scale} = \frac{a_+ - a_-}{2g}

— the formulas behind the thesis's Tables 1 and 2 (verified row by row against their
printed columns in :mod:`poise.sensors.presets`). Six static poses (each axis up and down)
give the same numbers from their means.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._validate import as_batch
from poise.conventions import GRAVITY
from poise.errors import DegenerateInputError

__all__ = ["MinMaxCalibration", "accel_minmax", "moving_average"]

Array = NDArray[np.float64]


def moving_average(x: ArrayLike, window: int) -> Array:
    """Centred moving average over ``window`` samples of each column ('valid' part).

    Parameters
    ----------
    x : array_like, shape (N, C)
        Samples, any unit.
    window : int
        Averaging length in samples; ≤ 1 returns a copy of ``x`` unchanged.

    Returns
    -------
    ndarray, shape (N − window + 1, C)
        The averages, unit of ``x``.

    Raises
    ------
    DegenerateInputError
        Fewer than ``window`` samples.
    """
    a = np.asarray(x, dtype=np.float64)
    if window <= 1:
        return a.copy()
    if len(a) < window:
        raise DegenerateInputError(f"too few samples ({len(a)}) for a {window}-sample average")
    c = np.cumsum(np.vstack([np.zeros((1, a.shape[1])), a]), axis=0)
    return (c[window:] - c[:-window]) / window


@dataclass(frozen=True)
class MinMaxCalibration:
    """Per-axis extremes, zero-state error and scale of an accelerometer (Tables 1–2).

    Attributes
    ----------
    positive, negative : ndarray, shape (3,)
        Largest and smallest reading per axis (noise-free estimate, see
        :func:`accel_minmax`), m/s².
    zero_state_error : ndarray, shape (3,)
        ``(positive + negative)/2`` in m/s² — the bias in measured units (``sΔ`` of 5.1).
    scale : ndarray, shape (3,)
        ``(positive − negative)/(2g)``.
    off_axis : ndarray, shape (3, 2)
        Norm of the other two axes at each extreme (m/s²): how far from vertical the axis was.
    g : float
        Gravity used, m/s².
    positive_std, negative_std : ndarray, shape (3,)
        Standard error of each extreme from the parabola fits (m/s²; ``nan`` where an extreme
        is a single smoothed sample).
    passes : ndarray of int, shape (3, 2)
        How many passes through vertical were averaged for each extreme.
    """

    positive: Array
    negative: Array
    zero_state_error: Array
    scale: Array
    off_axis: Array
    g: float
    positive_std: Array = field(default_factory=lambda: np.full(3, np.nan))
    negative_std: Array = field(default_factory=lambda: np.full(3, np.nan))
    passes: NDArray[np.int64] = field(default_factory=lambda: np.ones((3, 2), dtype=np.int64))

    @property
    def zero_state_error_std(self) -> Array:
        """Standard error of ``zero_state_error``, m/s², shape (3,)."""
        return 0.5 * np.hypot(self.positive_std, self.negative_std)

    @property
    def scale_std(self) -> Array:
        """Standard error of ``scale``, shape (3,)."""
        return np.hypot(self.positive_std, self.negative_std) / (2.0 * self.g)

    @property
    def steady(self) -> Array:
        """The thesis's Δsteady = zero-state error / scale (5.1), m/s², shape (3,)."""
        return self.zero_state_error / self.scale

    @property
    def bias(self) -> Array:
        """Bias in measured units (= ``zero_state_error``) for a :class:`TriadCalibration`."""
        return self.zero_state_error

    @property
    def correction(self) -> Array:
        """Correction matrix ``diag(1/scale)``: calibrated = correction @ (raw − bias)."""
        return np.diag(1.0 / self.scale)

    def format_table(self, title: str = "Acc") -> str:
        """The result laid out like the thesis's Tables 1 and 2.

        Parameters
        ----------
        title : str, default "Acc"
            Heading of the first column.

        Returns
        -------
        str
            Four lines: header, X, Y, Z (m/s², two decimals).
        """
        head = (
            f"{title:<8}{'Positive (m/s^2)':>18}{'Negative (m/s^2)':>18}"
            f"{'Zero state error (m/s^2)':>26}{'Scaling error':>15}"
        )
        lines = [head]
        for i, ax in enumerate("XYZ"):
            lines.append(
                f"{ax + ' axis':<8}{self.positive[i]:>18.2f}{self.negative[i]:>18.2f}"
                f"{self.zero_state_error[i]:>26.2f}{self.scale[i]:>15.2f}"
            )
        return "\n".join(lines)


#: Half-width of the stretch fitted around an extreme, as a fraction of g: 3 % of g is ±14°
#: from vertical, where cos θ differs from its parabola by < 0.02 % of g (the least-squares
#: parabola's vertex is then biased by ≈ 1e-5 g).
BAND = 0.03


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _vertex(k: Array, y: Array) -> tuple[float, float, float] | None:
    """Vertex ``(k_v, value, std)`` of a least-squares parabola of a concave ``y(k)``."""
    kc = k.mean()
    c, cov = np.polyfit(k - kc, y, 2, cov="unscaled")
    c2, c1, c0 = c
    if c2 >= 0:
        return None
    kv = -c1 / (2 * c2)
    span = k[-1] - k[0]
    if not abs(kv) <= span:  # the vertex may lie beyond a pass cut by the record's edge
        return None
    value = c0 - c1 * c1 / (4 * c2)
    res = y - np.polyval(c, k - kc)
    s2 = float(res @ res) / max(len(y) - 3, 1)
    grad = np.array([kv * kv, kv, 1.0])  # ∂value/∂(c2, c1, c0) at the vertex
    return float(kv + kc), float(value), float(np.sqrt(s2 * grad @ cov @ grad))


def _extreme(
    raw: Array | None, smoothed: Array, half: int, axis: int, sign: int, g: float, max_off: float
) -> tuple[float, float, float, int] | None:
    """``(value, std, off_axis, passes)`` of one extreme, or None if never vertical."""
    u = sign * smoothed[:, axis]
    others = [j for j in range(3) if j != axis]
    peak = float(u.max())
    if peak < 0.5 * g:
        return None
    n_s = len(smoothed)
    fitted: list[tuple[float, float, float]] = []
    plain: list[tuple[float, float, float]] = []
    for lo, hi in _runs(u >= peak - BAND * g):
        fit = None
        if raw is not None:
            # smoothed index k is centred on raw index k + half; a run at the record's edge
            # extends to the edge
            rlo = 0 if lo == 0 else lo + half
            rhi = len(raw) if hi == n_s else hi + half
            if rhi - rlo >= 9:
                fit = _vertex(np.arange(rlo, rhi, dtype=np.float64), sign * raw[rlo:rhi, axis])
        if fit is not None:
            kv, value, std = fit
            ks = int(np.clip(round(kv) - half, 0, n_s - 1))
        else:
            ks = lo + int(np.argmax(u[lo:hi]))
            value, std = float(u[ks]), float("nan")
        off = float(np.linalg.norm(smoothed[ks, others]))
        if off <= max_off * g:
            (fitted if fit is not None else plain).append((value, std, off))
    if not fitted:
        # no pass long enough for a parabola (e.g. six static-pose means): plain extreme
        if not plain:
            return None
        best = max(plain, key=lambda f: f[0])
        return sign * best[0], best[1], best[2], 1
    # short fragments (noise chopping a pass's ends) are ignored once a pass was fitted;
    # average every fitted pass consistent with the highest (the noise-free extreme is the
    # same for every pass through vertical; a pass that missed vertical reads lower)
    best = max(fitted, key=lambda f: f[0])
    keep = [f for f in fitted if best[0] - f[0] <= 3 * np.hypot(best[1], f[1])]
    w = np.array([1.0 / f[1] ** 2 for f in keep])
    value = float(np.sum(w * [f[0] for f in keep]) / w.sum())
    off = min(keep, key=lambda f: f[1])[2]
    return sign * value, float(1.0 / np.sqrt(w.sum())), off, len(keep)


def accel_minmax(
    acc: ArrayLike,
    *,
    g: float = GRAVITY,
    smooth: int = 15,
    max_off_axis: float = 0.1,
    refine: bool = True,
) -> MinMaxCalibration:
    """Zero-state error and scale per axis from a slow rotation through all six faces.

    Each extreme is estimated without the upward bias that noise gives a plain maximum: the
    smoothed signal locates every pass of the axis through vertical (the stretches within
    3 % of g of the extreme, ±14°), a parabola is fitted to the *raw* samples of each pass
    and its vertex taken; the vertices of all passes consistent with the highest (within
    3 standard errors) are averaged with inverse-variance weights. A pass cut by the record's
    start or end is fitted as a half parabola.

    Parameters
    ----------
    acc : array_like, shape (N, 3)
        Accelerometer samples (m/s²) of a slow rotation in which each axis points straight up
        and straight down at some moment (or the means of six static poses, with
        ``smooth=1``).
    g : float, default 9.80665
        Local gravity in m/s².
    smooth : int, default 15
        Moving-average length in samples used to locate the extremes (1 = raw samples).
    max_off_axis : float, default 0.1
        At each extreme, the other two axes must read less than ``max_off_axis · g`` (0.1 g
        is 5.7° from vertical, a 0.5 % error in the extreme).
    refine : bool, default True
        Fit the parabolas (needs ≥ 9 samples per pass); False: take the extremes of the
        smoothed signal, as the thesis took those of the raw one (biased by noise).

    Returns
    -------
    MinMaxCalibration

    Raises
    ------
    DegenerateInputError
        Too few samples, or an axis never pointed (close enough to) straight up or down — the
        message names the axis and the direction.
    """
    a, _ = as_batch(acc, "acc", (3,))
    if len(a) < 6:
        raise DegenerateInputError(
            f"too few poses: got {len(a)} samples, need at least 6 (each axis up and down)"
        )
    s = moving_average(a, smooth)
    half = (smooth - 1) // 2 if smooth > 1 else 0
    ext = np.empty((3, 2))
    std = np.full((3, 2), np.nan)
    off = np.empty((3, 2))
    passes = np.ones((3, 2), dtype=np.int64)
    for i in range(3):
        for k, sign in enumerate((1, -1)):
            r = _extreme(a if refine else None, s, half, i, sign, g, max_off_axis)
            if r is None:
                u = sign * s[:, i]
                idx = int(np.argmax(u))
                others = [j for j in range(3) if j != i]
                raise DegenerateInputError(
                    f"axis {'xyz'[i]} never pointed straight {'up' if sign > 0 else 'down'}: "
                    f"its extreme reads {sign * u[idx]:.3g} m/s² with "
                    f"{np.linalg.norm(s[idx, others]):.3g} m/s² on the other axes (need "
                    f"|reading| > {0.5 * g:.3g} and off-axis < {max_off_axis * g:.3g}); "
                    "rotate slowly so that every axis points up and down once"
                )
            ext[i, k], std[i, k], off[i, k], passes[i, k] = r
    pos, neg = ext[:, 0], ext[:, 1]
    return MinMaxCalibration(
        pos, neg, (pos + neg) / 2.0, (pos - neg) / (2.0 * g), off, g, std[:, 0], std[:, 1], passes
    )
