r"""Accelerometer noise against motion sharpness (thesis 5.2–5.3).

The thesis measures, for several recordings of oscillations at different frequencies, the
variance of the accelerometer angle's error (accelerometer angle minus a filtered reference)
and the *sharpness* of the motion from the gyro's rate of change,

.. math::
    \bar α^2 = \frac{1}{n} \sum_{k=1}^{n} \left(\frac{ω_{k+1} - ω_k}{Δt}\right)^2, \qquad (5.2)

then fits :math:`σ^2_{acc} ≈ a\,\bar α^2 + c` (5.3; thesis: a = 0.078, c = 0.1442).

Thesis slip: (5.2) is printed with :math:`1/n^2`, which makes :math:`\bar α^2` shrink as the
recording grows and so cannot be a property of the motion; poise uses the mean square
(:math:`1/n`) and offers ``normalization="thesis"`` for the printed formula. For a 3-axis gyro
:math:`ω` is the vector and the square its squared norm (for the pendulum, one axis).

The gyro's own white noise (variance :math:`σ_ω^2` per axis and sample) adds
:math:`2σ_ω^2/Δt^2` per axis to every squared difference, a constant offset of ᾱ² that
leaves the slope alone but biases the intercept by :math:`-a · 2σ_ω^2/Δt^2` — for the thesis's
gyro (0.1166 (°/s)²) at 100 Hz that is 0.71 (rad/s²)², i.e. −0.055 deg² on an intercept of
0.1442. Pass ``gyro_noise_var`` (e.g. from :func:`poise.calibrate.gyro_bias_from_rest`) to
remove it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.errors import DegenerateInputError

__all__ = ["SharpnessModel", "motion_sharpness", "fit_sharpness_model", "sharpness_regression"]

Array = NDArray[np.float64]


def motion_sharpness(
    gyr: ArrayLike,
    dt: float,
    *,
    normalization: str = "mean",
    gyro_noise_var: ArrayLike | None = None,
) -> float:
    """Motion sharpness ᾱ² (5.2) of one recording.

    Parameters
    ----------
    gyr : array_like, shape (N,) or (N, 3)
        Gyro rate(s) in rad/s.
    dt : float
        Sample period in s.
    normalization : {"mean", "thesis"}
        ``"mean"``: 1/n (mean square, default); ``"thesis"``: 1/n² as printed.
    gyro_noise_var : float or array_like, shape (C,), optional
        White-noise variance of the gyro per axis and sample, (rad/s)²: its contribution
        ``2 Σ σ²/Δt²`` is subtracted (module docstring).

    Returns
    -------
    float
        ᾱ² in (rad/s²)².
    """
    w = np.asarray(gyr, dtype=np.float64)
    w = w.reshape(len(w), -1)
    if len(w) < 3:
        raise DegenerateInputError(f"too few samples for a sharpness: {len(w)} < 3")
    if not dt > 0:
        raise ValueError(f"dt must be positive; got {dt}")
    d2 = np.sum((np.diff(w, axis=0) / dt) ** 2, axis=1)
    if gyro_noise_var is not None:
        nv = np.broadcast_to(np.asarray(gyro_noise_var, dtype=np.float64), (w.shape[1],))
        d2 = d2 - 2.0 * float(nv.sum()) / dt**2
    if normalization == "mean":
        return float(d2.mean())
    if normalization == "thesis":
        return float(d2.sum() / len(d2) ** 2)
    raise ValueError(f"normalization must be 'mean' or 'thesis'; got {normalization!r}")


@dataclass(frozen=True)
class SharpnessModel:
    """``σ² = slope · ᾱ² + intercept`` (5.3).

    Attributes
    ----------
    slope : float
        Unit²/(rad/s²)² (thesis: 0.078 deg²/(rad/s²)²; see :mod:`poise.sensors.presets`).
    intercept : float
        Variance at rest, unit² (thesis: 0.1442 deg²).
    alpha2 : ndarray, shape (M,)
        Sharpness of each recording (empty when the model was given, not fitted).
    variance : ndarray, shape (M,)
        Error variance of each recording.
    r2 : float
        Coefficient of determination of the fit (nan when not fitted).
    """

    slope: float
    intercept: float
    alpha2: Array = field(default_factory=lambda: np.zeros(0))
    variance: Array = field(default_factory=lambda: np.zeros(0))
    r2: float = float("nan")

    def predict(self, alpha2: ArrayLike) -> Array:
        """Noise variance at sharpness ``alpha2``.

        Parameters
        ----------
        alpha2 : array_like
            Sharpness ᾱ² in (rad/s²)², any shape.

        Returns
        -------
        ndarray
            Predicted variance (unit²), same shape as ``alpha2``.
        """
        return self.slope * np.asarray(alpha2, dtype=np.float64) + self.intercept


def fit_sharpness_model(
    alpha2: ArrayLike, variance: ArrayLike, n_samples: ArrayLike | None = None
) -> SharpnessModel:
    """Line ``variance = slope · alpha2 + intercept`` over recordings (5.3).

    A sample variance of ``n`` Gaussian values has relative standard error √(2/(n−1)), so
    the variances of sharp recordings are far less precise in absolute terms than those of
    gentle ones; with ``n_samples`` the line is fitted by weighted least squares with weights
    ``(n − 1) / (2·predicted²)`` (iterated three times from the ordinary fit). Without it, by
    ordinary least squares (as the thesis).

    Parameters
    ----------
    alpha2 : array_like, shape (M,)
        Sharpness ᾱ² of each recording, (rad/s²)².
    variance : array_like, shape (M,)
        Error variance of each recording (unit²).
    n_samples : array_like, shape (M,), optional
        Number of values behind each variance.

    Raises
    ------
    DegenerateInputError
        Fewer than 2 recordings, or all at (nearly) the same sharpness.
    """
    x = np.asarray(alpha2, dtype=np.float64).ravel()
    y = np.asarray(variance, dtype=np.float64).ravel()
    if x.shape != y.shape:
        raise DegenerateInputError("alpha2 and variance must have one value per recording")
    if len(x) < 2:
        raise DegenerateInputError(
            f"too few recordings: got {len(x)}, the regression needs ≥ 2 (better 5+) at "
            "different motion sharpness"
        )
    if np.ptp(x) <= 1e-9 * max(1.0, float(np.abs(x).max())):
        raise DegenerateInputError(
            "all recordings have the same motion sharpness: record oscillations at several "
            "different frequencies"
        )
    slope, intercept = np.polyfit(x, y, 1)
    if n_samples is not None:
        n = np.asarray(n_samples, dtype=np.float64).ravel()
        if n.shape != x.shape or np.any(n < 2):
            raise DegenerateInputError("n_samples must give ≥ 2 samples for every recording")
        for _ in range(3):
            pred = np.maximum(slope * x + intercept, 1e-12 * max(float(np.abs(y).max()), 1e-300))
            w = np.sqrt((n - 1) / 2.0) / pred  # polyfit weights multiply the residuals
            slope, intercept = np.polyfit(x, y, 1, w=w)
    pred = slope * x + intercept
    ss = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - float(np.sum((y - pred) ** 2)) / ss if ss > 0 else float("nan")
    return SharpnessModel(float(slope), float(intercept), x, y, r2)


def sharpness_regression(
    errors: Sequence[ArrayLike],
    gyrs: Sequence[ArrayLike],
    dt: float,
    *,
    normalization: str = "mean",
    gyro_noise_var: ArrayLike | None = None,
    weighted: bool = True,
) -> SharpnessModel:
    """The thesis's regression (5.2–5.3) from recordings.

    Parameters
    ----------
    errors : sequence of array_like, each shape (N_k,) or (N_k, C)
        Measurement error per recording (e.g. accelerometer angle − reference angle, or each
        accelerometer axis minus its truth); the variance is over samples, per column (each
        column's own mean removed), averaged over the columns.
    gyrs : sequence of array_like, each shape (N_k,) or (N_k, 3)
        Calibrated gyro rates (rad/s) of the same recordings (a scale error s multiplies ᾱ²
        by s² and so divides the slope by it).
    dt : float
        Sample period in s.
    normalization : {"mean", "thesis"}
        See :func:`motion_sharpness`.
    gyro_noise_var : float or array_like, optional
        Gyro white-noise variance, (rad/s)² per axis: see :func:`motion_sharpness`.
    weighted : bool, default True
        Weighted least squares by each variance's precision (:func:`fit_sharpness_model`);
        False: ordinary least squares, as the thesis.
    """
    if len(errors) != len(gyrs):
        raise DegenerateInputError("errors and gyrs must hold the same recordings")
    a2 = [
        motion_sharpness(g, dt, normalization=normalization, gyro_noise_var=gyro_noise_var)
        for g in gyrs
    ]
    var, counts = [], []
    for e in errors:
        x = np.asarray(e, dtype=np.float64)
        x = x.reshape(len(x), -1)
        var.append(float(np.mean(np.var(x, axis=0, ddof=1))))  # per column, then averaged
        counts.append(x.size)
    return fit_sharpness_model(a2, var, counts if weighted else None)
