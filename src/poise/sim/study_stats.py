r"""Statistics of the Monte Carlo studies (:mod:`poise.sim.studies`): rates, spreads, tests.

- :func:`wilson_interval` — the Wilson score interval of a binomial proportion (Wilson 1927),

  .. math::

      \frac{\hat p + \frac{z^2}{2n} \pm z \sqrt{\frac{\hat p (1-\hat p)}{n} + \frac{z^2}{4n^2}}}
           {1 + \frac{z^2}{n}},

  which, unlike the normal (Wald) interval, stays inside [0, 1] and keeps its coverage near 0 and
  1 (a controller that recovers 10 000 times out of 10 000 gets [0.99962, 1], not [1, 1]);
- :func:`two_proportion_test` — the pooled two-proportion z-test (two-sided), for rates measured
  on independent samples;
- :func:`mcnemar_test` — the exact McNemar test on paired successes (the same parameter draws and
  noise seeds run with both arms): only the discordant pairs carry information, and under the
  null each is equally likely to go either way (a binomial test with p = ½);
- :func:`paired_difference` — mean of paired differences with a normal 95 % interval and the
  Wilcoxon signed-rank p-value (scipy), for settling times and voltages on the same draws;
- :func:`describe` — mean, standard deviation and percentiles of a sample (NaN-free part).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.plants.base import ParameterError

__all__ = [
    "Z95",
    "PERCENTILES",
    "wilson_interval",
    "two_proportion_test",
    "mcnemar_test",
    "paired_difference",
    "describe",
]

#: Two-sided 95 % standard-normal quantile.
Z95 = 1.959963984540054

#: Percentiles reported by :func:`describe`.
PERCENTILES = (5.0, 50.0, 95.0)


def _check_counts(k: int, n: int, what: str = "") -> None:
    if isinstance(k, bool) or isinstance(n, bool) or int(k) != k or int(n) != n:
        raise ParameterError(f"counts must be integers{what}; got k={k!r}, n={n!r}")
    if n < 0 or not 0 <= k <= n:
        raise ParameterError(f"need 0 <= k <= n{what}; got k={k}, n={n}")


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of the proportion ``k/n``.

    Parameters
    ----------
    k : int
        Successes, ``0 <= k <= n``.
    n : int
        Trials (>= 0; ``n = 0`` gives ``(0, 1)``).
    z : float, default :data:`Z95`
        Standard-normal quantile of the confidence level (> 0).

    Returns
    -------
    lo, hi : float
        Bounds of the interval, within [0, 1].

    Raises
    ------
    ParameterError
        For counts that are not integers with ``0 <= k <= n``, or ``z <= 0``.
    """
    _check_counts(k, n)
    if not (math.isfinite(z) and z > 0):
        raise ParameterError(f"z must be > 0; got {z!r}")
    if n == 0:
        return 0.0, 1.0
    p = k / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    lo, hi = max(0.0, centre - half), min(1.0, centre + half)
    if k == 0:
        lo = 0.0
    if k == n:
        hi = 1.0
    return lo, hi


def two_proportion_test(k1: int, n1: int, k2: int, n2: int) -> tuple[float, float]:
    """Pooled two-proportion z-test of ``k1/n1 = k2/n2`` (two-sided).

    Parameters
    ----------
    k1, n1 : int
        Successes and trials of the first sample (``n1 >= 1``).
    k2, n2 : int
        Of the second (``n2 >= 1``).

    Returns
    -------
    z : float
        ``(p1 − p2) / sqrt(p̄ (1 − p̄) (1/n1 + 1/n2))`` (0 when both rates are 0 or 1).
    p_value : float
        Two-sided, from the standard normal.

    Raises
    ------
    ParameterError
        For bad counts or an empty sample.
    """
    _check_counts(k1, n1, " (sample 1)")
    _check_counts(k2, n2, " (sample 2)")
    if n1 == 0 or n2 == 0:
        raise ParameterError("two_proportion_test needs at least one trial in each sample")
    pooled = (k1 + k2) / (n1 + n2)
    se = math.sqrt(pooled * (1 - pooled) * (1 / n1 + 1 / n2))
    if se == 0.0:
        return 0.0, 1.0
    z = (k1 / n1 - k2 / n2) / se
    return z, math.erfc(abs(z) / math.sqrt(2.0))


def mcnemar_test(a: ArrayLike, b: ArrayLike) -> dict[str, Any]:
    """Exact McNemar test on paired successes ``a[i]``, ``b[i]`` (same draw ``i``).

    Parameters
    ----------
    a, b : array-like of bool, shape (N,)
        Success of each arm on draw ``i``.

    Returns
    -------
    dict
        ``only_a`` (a succeeded, b failed), ``only_b``, ``both``, ``neither`` (counts) and
        ``p_value`` (two-sided exact binomial test of the discordant pairs with p = ½; 1.0
        when there are none).

    Raises
    ------
    ParameterError
        If ``a`` and ``b`` differ in length.
    """
    a = np.asarray(a, dtype=bool).ravel()
    b = np.asarray(b, dtype=bool).ravel()
    if a.shape != b.shape:
        raise ParameterError(f"paired samples must have the same length; got {a.size}, {b.size}")
    only_a, only_b = int(np.sum(a & ~b)), int(np.sum(~a & b))
    n = only_a + only_b
    if n == 0:
        p = 1.0
    else:
        from scipy.stats import binomtest

        p = float(binomtest(min(only_a, only_b), n, 0.5).pvalue)
    return {
        "only_a": only_a, "only_b": only_b, "both": int(np.sum(a & b)),
        "neither": int(np.sum(~a & ~b)), "p_value": p,
    }  # fmt: skip


def paired_difference(a: ArrayLike, b: ArrayLike) -> dict[str, Any]:
    """``a − b`` on the pairs where both are finite: mean, 95 % interval, Wilcoxon p-value.

    Parameters
    ----------
    a, b : array-like, shape (N,)
        The same quantity (e.g. settling time in s) of two arms on the same draws; NaN where
        it is undefined (a run that did not settle).

    Returns
    -------
    dict
        ``n`` (pairs used), ``mean`` (of ``a − b``, same unit), ``ci95`` (normal interval of
        the mean, ``[lo, hi]``), ``median``, ``a_smaller`` (fraction of pairs with ``a < b``)
        and ``p_value`` (two-sided Wilcoxon signed-rank test; NaN with fewer than 2 pairs
        or all differences zero).

    Raises
    ------
    ParameterError
        If ``a`` and ``b`` differ in length.
    """
    a = np.asarray(a, dtype=float).ravel()
    b = np.asarray(b, dtype=float).ravel()
    if a.shape != b.shape:
        raise ParameterError(f"paired samples must have the same length; got {a.size}, {b.size}")
    ok = np.isfinite(a) & np.isfinite(b)
    d = a[ok] - b[ok]
    n = int(d.size)
    nan = math.nan
    if n == 0:
        return {"n": 0, "mean": nan, "ci95": [nan, nan], "median": nan, "a_smaller": nan,
                "p_value": nan}  # fmt: skip
    mean = float(d.mean())
    se = float(d.std(ddof=1) / math.sqrt(n)) if n > 1 else nan
    p = nan
    if n >= 2 and np.any(d != 0):
        from scipy.stats import wilcoxon

        p = float(wilcoxon(d).pvalue)
    return {
        "n": n, "mean": mean, "ci95": [mean - Z95 * se, mean + Z95 * se],
        "median": float(np.median(d)), "a_smaller": float(np.mean(d < 0)), "p_value": p,
    }  # fmt: skip


def describe(x: ArrayLike) -> dict[str, float]:
    """Mean, standard deviation (ddof = 0), percentiles and extremes of the finite values.

    Parameters
    ----------
    x : array-like, shape (N,)

    Returns
    -------
    dict
        ``n`` (finite values), ``mean``, ``std``, ``p5``, ``p50``, ``p95``, ``min``, ``max``
        (NaN when there are no finite values).
    """
    v = np.asarray(x, dtype=float).ravel()
    v = v[np.isfinite(v)]
    out: dict[str, float] = {"n": float(v.size)}
    if v.size == 0:
        out.update({k: math.nan for k in ("mean", "std", "p5", "p50", "p95", "min", "max")})
        return out
    pct: NDArray[np.float64] = np.percentile(v, PERCENTILES)
    out.update(mean=float(v.mean()), std=float(v.std()), p5=float(pct[0]), p50=float(pct[1]),
               p95=float(pct[2]), min=float(v.min()), max=float(v.max()))  # fmt: skip
    return out
