r"""Overlapping Allan deviation and the IEEE Std 952 noise terms read off it.

For a rate signal :math:`y_k` at :math:`f_s` with phase :math:`θ_k = \sum_{j<k} y_j / f_s`,
the overlapping Allan variance at :math:`τ = m/f_s` is

.. math::
    σ^2(τ) = \frac{1}{2τ^2 (N - 2m)} \sum_{k=0}^{N-2m-1} (θ_{k+2m} - 2θ_{k+m} + θ_k)^2 .

It is implemented here in a few lines of numpy (so poise needs no extra runtime dependency)
and cross-checked against ``allantools.oadev`` in the tests. The noise terms follow from the
model

.. math::
    σ^2(τ) = \frac{3Q^2}{τ^2} + \frac{N^2}{τ} + \frac{2\ln 2}{π} B^2 + \frac{K^2 τ}{3},

(quantisation Q, angle/velocity random walk N, bias instability B, rate random walk K), fitted
by non-negative least squares on the relative error (iteratively reweighted by the fitted
curve) — equivalent to reading N off the
:math:`τ^{-1/2}` line at τ = 1 s, B off the flat floor (σ_min / 0.664) and K off the
:math:`τ^{+1/2}` line at τ = 3 s, but using every τ at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import nnls

from poise.errors import DegenerateInputError, InputShapeError

__all__ = ["AllanDeviation", "AllanCoefficients", "allan_deviation", "allan_coefficients"]

Array = NDArray[np.float64]
_BI = 2.0 * np.log(2.0) / np.pi  # σ² of a flicker floor per B²: σ_min = 0.664 B


@dataclass(frozen=True)
class AllanDeviation:
    """Overlapping Allan deviation.

    Attributes
    ----------
    tau : ndarray, shape (M,)
        Averaging times in s.
    adev : ndarray, shape (M,) or (M, C)
        Allan deviation (unit of the signal) per τ (and per column).
    n_terms : ndarray, shape (M,)
        Number of overlapping differences at each τ (``N − 2m``).
    """

    tau: Array
    adev: Array
    n_terms: NDArray[np.int64]


@dataclass(frozen=True)
class AllanCoefficients:
    """IEEE 952 noise terms of one signal.

    Attributes
    ----------
    quantization : float
        Q (unit·s).
    random_walk : float
        N, angle (velocity) random walk (unit/√Hz = unit·√s): σ(1 s) of the white part.
    bias_instability : float
        B (unit): the flat floor is 0.664 B.
    rate_random_walk : float
        K (unit/√s): σ(3 s) of the random-walk part.
    bias_instability_floor : float
        ``min σ / 0.664`` — the classic read-off of B (includes the other terms at the floor).
    """

    quantization: float
    random_walk: float
    bias_instability: float
    rate_random_walk: float
    bias_instability_floor: float

    def model(self, tau: ArrayLike) -> Array:
        """Allan deviation of the fitted model at ``tau``.

        Parameters
        ----------
        tau : array_like
            Averaging times in s (> 0), any shape.

        Returns
        -------
        ndarray
            σ(τ) in the signal's unit, same shape as ``tau``.
        """
        t = np.asarray(tau, dtype=np.float64)
        return np.sqrt(
            3 * self.quantization**2 / t**2
            + self.random_walk**2 / t
            + _BI * self.bias_instability**2
            + self.rate_random_walk**2 * t / 3
        )


def _taus(n: int, per_decade: int) -> NDArray[np.int64]:
    mmax = (n - 1) // 2
    m = np.unique(np.round(np.logspace(0, np.log10(mmax), int(np.log10(mmax) * per_decade) + 1)))
    return m.astype(np.int64)


def allan_deviation(
    y: ArrayLike, rate_hz: float, *, m: ArrayLike | None = None, per_decade: int = 10
) -> AllanDeviation:
    """Overlapping Allan deviation of a rate (frequency-type) signal.

    Parameters
    ----------
    y : array_like, shape (N,) or (N, C)
        Samples (e.g. gyro in rad/s at rest), each column separately.
    rate_hz : float
        Sample rate in Hz.
    m : array_like of int, optional
        Cluster sizes in samples (default: ``per_decade`` log-spaced from 1 to (N−1)/2).
    per_decade : int, default 10

    Returns
    -------
    AllanDeviation

    Raises
    ------
    DegenerateInputError
        Fewer than 16 samples.
    """
    a = np.asarray(y, dtype=np.float64)
    one_d = a.ndim == 1
    if a.ndim not in (1, 2):
        raise InputShapeError(f"y must have shape (N,) or (N, C); got {a.shape}")
    a = a.reshape(len(a), -1)
    if len(a) < 16:
        raise DegenerateInputError(f"too few samples for an Allan deviation: {len(a)} < 16")
    if not np.all(np.isfinite(a)):
        raise InputShapeError("y holds NaN or Inf")
    ms = _taus(len(a), per_decade) if m is None else np.asarray(m, dtype=np.int64)
    if np.any(ms < 1) or np.any(2 * ms >= len(a)):
        raise ValueError("cluster sizes m must satisfy 1 ≤ m < N/2")
    tau0 = 1.0 / rate_hz
    phase = np.vstack([np.zeros((1, a.shape[1])), np.cumsum(a - a.mean(axis=0), axis=0) * tau0])
    out = np.empty((len(ms), a.shape[1]))
    for i, mm in enumerate(ms):
        d = phase[2 * mm :] - 2 * phase[mm:-mm] + phase[: -2 * mm]
        out[i] = np.sqrt(np.mean(d * d, axis=0) / 2.0) / (mm * tau0)
    n_terms = len(phase) - 2 * ms
    return AllanDeviation(ms * tau0, out[:, 0] if one_d else out, n_terms)


def allan_coefficients(ad: AllanDeviation, column: int = 0) -> AllanCoefficients:
    """Fit Q, N, B, K (module docstring) to one column of an Allan deviation.

    Parameters
    ----------
    ad : AllanDeviation
    column : int, default 0
        Which signal when ``ad.adev`` has several columns.

    Returns
    -------
    AllanCoefficients
    """
    s = ad.adev if ad.adev.ndim == 1 else ad.adev[:, column]
    t = ad.tau
    ok = s > 0
    if ok.sum() < 4:
        raise DegenerateInputError("too few averaging times with a non-zero Allan deviation")
    t, s, nt = t[ok], s[ok], ad.n_terms[ok]
    avar = s * s
    design = np.column_stack([3.0 / t**2, 1.0 / t, np.full_like(t, _BI), t / 3.0])
    # weight: relative error times the confidence of each point (~√(N/m) independent
    # clusters). Weighting by the *observed* variance favours the points that came out low
    # (at long τ, with few clusters, they scatter by tens of %) and biases the long-τ terms
    # down; so iterate with the *fitted* variance instead.
    conf = np.sqrt(np.maximum(nt * (t[0] / t), 1.0))
    model = avar
    for _ in range(4):
        w = conf / model
        coef, _ = nnls(design * w[:, None], avar * w)
        model = np.maximum(design @ coef, 1e-300)
    q2, n2, b2, k2 = coef
    return AllanCoefficients(
        float(np.sqrt(q2)),
        float(np.sqrt(n2)),
        float(np.sqrt(b2)),
        float(np.sqrt(k2)),
        float(s.min() / np.sqrt(_BI)),
    )
