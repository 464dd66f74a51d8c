"""Noise statistics of a static recording: variance, histogram and a Gaussian fit (Fig 21)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats

from poise._validate import as_batch
from poise.errors import DegenerateInputError

__all__ = ["AxisNoise", "NoiseStatistics", "noise_statistics"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class AxisNoise:
    """One axis of :class:`NoiseStatistics`.

    Attributes
    ----------
    mean, variance, std : float
        Sample mean, variance (ddof 1) and standard deviation (unit, unit²).
    gauss_mu, gauss_sigma : float
        Maximum-likelihood normal fit (:func:`scipy.stats.norm.fit`).
    ks_statistic, ks_pvalue : float
        Kolmogorov–Smirnov test of the samples against that normal (small p: not Gaussian;
        optimistic because the parameters were fitted to the same data).
    counts : ndarray, shape (bins,)
        Histogram counts.
    edges : ndarray, shape (bins + 1,)
        Histogram bin edges.
    """

    mean: float
    variance: float
    std: float
    gauss_mu: float
    gauss_sigma: float
    ks_statistic: float
    ks_pvalue: float
    counts: NDArray[np.int64]
    edges: Array

    def density(self, x: ArrayLike) -> Array:
        """The fitted normal density at ``x``.

        Parameters
        ----------
        x : array_like
            Values in the unit of the samples, any shape.

        Returns
        -------
        ndarray
            Probability density (1/unit), same shape as ``x``.
        """
        return stats.norm.pdf(np.asarray(x, dtype=np.float64), self.gauss_mu, self.gauss_sigma)


@dataclass(frozen=True)
class NoiseStatistics:
    """Per-axis noise statistics (thesis Fig 21: gyro σ² = 0.1166 (°/s)²).

    Attributes
    ----------
    axes : tuple of AxisNoise
        x, y, z.
    n : int
        Samples used.
    """

    axes: tuple[AxisNoise, AxisNoise, AxisNoise]
    n: int

    @property
    def mean(self) -> Array:
        """Means per axis, shape (3,)."""
        return np.array([a.mean for a in self.axes])

    @property
    def variance(self) -> Array:
        """Variances per axis, shape (3,)."""
        return np.array([a.variance for a in self.axes])

    @property
    def std(self) -> Array:
        """Standard deviations per axis, shape (3,)."""
        return np.sqrt(self.variance)

    def format_table(self, unit: str, scale: float = 1.0) -> str:
        """A text table of the statistics per axis.

        Parameters
        ----------
        unit : str
            Label of the displayed unit, e.g. "°/s".
        scale : float, default 1.0
            Multiplies the values (variances by ``scale²``), e.g. 180/π for °/s from rad/s.

        Returns
        -------
        str
            Header and one line per axis (mean, variance, std, Gaussian σ, KS p-value).
        """
        lines = [
            f"{'axis':<6}{'mean':>12}{'variance':>14}{'std':>12}{'gauss σ':>12}{'KS p':>8}"
            f"   ({unit}; variance in ({unit})²)"
        ]
        for name, a in zip("xyz", self.axes, strict=True):
            lines.append(
                f"{name:<6}{a.mean * scale:>12.5g}{a.variance * scale**2:>14.5g}"
                f"{a.std * scale:>12.5g}{a.gauss_sigma * scale:>12.5g}{a.ks_pvalue:>8.3f}"
            )
        return "\n".join(lines)


def noise_statistics(x: ArrayLike, *, bins: int = 50) -> NoiseStatistics:
    """Variance, histogram and Gaussian fit per axis of a static recording.

    Parameters
    ----------
    x : array_like, shape (N, 3)
        Samples at rest (any unit; e.g. gyro in rad/s).
    bins : int, default 50
        Histogram bins.

    Returns
    -------
    NoiseStatistics

    Raises
    ------
    DegenerateInputError
        Fewer than 20 samples.
    """
    a, _ = as_batch(x, "x", (3,))
    if len(a) < 20:
        raise DegenerateInputError(f"too few samples for noise statistics: {len(a)} < 20")
    axes = []
    for i in range(3):
        v = a[:, i]
        mu, sigma = stats.norm.fit(v)
        if sigma > 0:
            ks = stats.kstest(v, "norm", args=(mu, sigma))
            ks_stat, ks_p = float(ks.statistic), float(ks.pvalue)
        else:
            ks_stat, ks_p = float("nan"), float("nan")
        counts, edges = np.histogram(v, bins=bins)
        axes.append(
            AxisNoise(
                float(v.mean()),
                float(v.var(ddof=1)),
                float(v.std(ddof=1)),
                float(mu),
                float(sigma),
                ks_stat,
                ks_p,
                counts,
                edges,
            )
        )
    return NoiseStatistics((axes[0], axes[1], axes[2]), len(a))
