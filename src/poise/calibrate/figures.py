"""Calibration figures (matplotlib Agg, PNG): noise histogram (Fig 21), gyro angle (Fig 22),
min/max rotation (Fig 23), ellipsoid projections, Allan deviation, sharpness regression (Fig 26),
alignment residuals."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import ArrayLike  # noqa: E402

from poise.calibrate.allan import AllanCoefficients, AllanDeviation  # noqa: E402
from poise.calibrate.minmax import MinMaxCalibration  # noqa: E402
from poise.calibrate.noise import NoiseStatistics  # noqa: E402
from poise.calibrate.sharpness import SharpnessModel  # noqa: E402

__all__ = [
    "noise_figure",
    "gyro_angle_figure",
    "minmax_figure",
    "ellipsoid_figure",
    "allan_figure",
    "sharpness_figure",
    "alignment_figure",
]


def _save(fig: plt.Figure, path: str | Path) -> Path:
    from poise.io._atomic import atomic_savefig  # replaced only by a complete file

    try:
        return atomic_savefig(fig, path, dpi=100)
    finally:
        plt.close(fig)


def noise_figure(
    t: ArrayLike,
    x: ArrayLike,
    st: NoiseStatistics,
    path: str | Path,
    *,
    unit: str,
    scale: float = 1.0,
) -> Path:
    """Static samples per axis and their histograms with the Gaussian fit (thesis Fig 21).

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times in s; gaps longer than 1.5 median steps break the trace.
    x : array_like, shape (N, 3)
        The static samples, in SI units (rad/s, m/s², µT).
    st : NoiseStatistics
        Their statistics (:func:`~poise.calibrate.noise.noise_statistics` of ``x``).
    path : str or Path
        PNG file to write (parent directories created).
    unit : str
        Axis label for the displayed values, e.g. "°/s".
    scale : float, default 1.0
        Multiplies the values for display (e.g. 180/π to show °/s from rad/s).

    Returns
    -------
    Path
        The written file.
    """
    tt, a = np.asarray(t, dtype=np.float64), np.asarray(x, dtype=np.float64) * scale
    if len(tt) > 2:  # break the trace between separate static segments
        dt = np.diff(tt)
        gaps = np.flatnonzero(dt > 1.5 * np.median(dt)) + 1
        tt = np.insert(tt, gaps, np.nan)
        a = np.insert(a, gaps, np.nan, axis=0)
    fig, ax = plt.subplots(3, 2, figsize=(11, 8), constrained_layout=True)
    for i, name in enumerate("xyz"):
        s = st.axes[i]
        ax[i, 0].plot(tt, a[:, i], f"C{i}", lw=0.5)
        ax[i, 0].axhline(s.mean * scale, color="k", lw=1)
        ax[i, 0].set(ylabel=f"{name} ({unit})")
        e = s.edges * scale
        ax[i, 1].stairs(s.counts / (s.counts.sum() * np.diff(e)), e, fill=True, alpha=0.5)
        xs = np.linspace(e[0], e[-1], 200)
        ax[i, 1].plot(xs, s.density(xs / scale) / scale, "k", lw=1.2)
        ax[i, 1].set(
            title=f"{name}: mean {s.mean * scale:.4g} {unit}, σ² {s.variance * scale**2:.4g} "
            f"({unit})²",
            xlabel=unit,
        )
    ax[2, 0].set(xlabel="t (s)")
    fig.suptitle("Static measurements and value histograms with Gaussian fit")
    return _save(fig, path)


def gyro_angle_figure(
    t: ArrayLike,
    raw_deg: ArrayLike,
    calibrated_deg: ArrayLike,
    reference_deg: float | None,
    path: str | Path,
) -> Path:
    """Integrated angle before and after calibration against the reference (thesis Fig 22).

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times in s.
    raw_deg, calibrated_deg : array_like, shape (N,) or (N, K)
        Angle integrated from the raw and from the calibrated gyro, in degrees.
    reference_deg : float or None
        Known angle of the turn in degrees, drawn as a dashed line (None: not drawn).
    path : str or Path
        PNG file to write (parent directories created).

    Returns
    -------
    Path
        The written file.
    """
    fig, ax = plt.subplots(figsize=(9, 4.5), constrained_layout=True)
    ax.plot(t, raw_deg, "C3", label="before calibration")
    ax.plot(t, calibrated_deg, "C0", label="after calibration")
    if reference_deg is not None:
        ax.axhline(reference_deg, color="k", ls="--", label=f"reference {reference_deg:g}°")
    ax.set(xlabel="t (s)", ylabel="angle (°)", title="Orientation from the gyroscope")
    ax.legend()
    return _save(fig, path)


def minmax_figure(t: ArrayLike, acc: ArrayLike, res: MinMaxCalibration, path: str | Path) -> Path:
    """Accelerometer axes during the slow rotation with their extremes (thesis Fig 23).

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times in s.
    acc : array_like, shape (N, 3)
        Accelerometer samples, m/s².
    res : MinMaxCalibration
        The extremes found in them (:func:`~poise.calibrate.minmax.accel_minmax`).
    path : str or Path
        PNG file to write (parent directories created).

    Returns
    -------
    Path
        The written file.
    """
    a = np.asarray(acc)
    fig, ax = plt.subplots(figsize=(10, 4.5), constrained_layout=True)
    for i, name in enumerate("xyz"):
        ax.plot(t, a[:, i], f"C{i}", lw=0.7, label=name)
        ax.axhline(res.positive[i], color=f"C{i}", ls=":", lw=0.8)
        ax.axhline(res.negative[i], color=f"C{i}", ls=":", lw=0.8)
    ax.set(xlabel="t (s)", ylabel="m/s²", title="Acceleration during rotation and extremes")
    ax.legend()
    return _save(fig, path)


def ellipsoid_figure(
    raw: ArrayLike, calibrated: ArrayLike, radius: float, path: str | Path, *, unit: str
) -> Path:
    """Raw and calibrated samples in the three coordinate planes, with the target circle.

    Parameters
    ----------
    raw, calibrated : array_like, shape (N, 3)
        Samples before and after the ellipsoid correction (m/s² or µT).
    radius : float
        Radius of the target sphere in the same unit (g, or the local field strength).
    path : str or Path
        PNG file to write (parent directories created).
    unit : str
        Axis label, e.g. "m/s²" or "µT".

    Returns
    -------
    Path
        The written file.
    """
    r, c = np.asarray(raw), np.asarray(calibrated)
    fig, ax = plt.subplots(1, 3, figsize=(13, 4.5), constrained_layout=True)
    th = np.linspace(0, 2 * np.pi, 200)
    for k, (i, j) in enumerate(((0, 1), (0, 2), (1, 2))):
        ax[k].plot(r[:, i], r[:, j], "C3.", ms=1.5, label="raw")
        ax[k].plot(c[:, i], c[:, j], "C0.", ms=1.5, label="calibrated")
        ax[k].plot(radius * np.cos(th), radius * np.sin(th), "k", lw=0.8)
        ax[k].set(xlabel=f"{'xyz'[i]} ({unit})", ylabel=f"{'xyz'[j]} ({unit})", aspect="equal")
    ax[0].legend()
    return _save(fig, path)


def allan_figure(
    ad: AllanDeviation,
    coefs: list[AllanCoefficients],
    path: str | Path,
    *,
    unit: str,
    scale: float = 1.0,
) -> Path:
    """Allan deviation per axis with the fitted noise model.

    Parameters
    ----------
    ad : AllanDeviation
        Allan deviation with C columns (:func:`~poise.calibrate.allan.allan_deviation`).
    coefs : list of AllanCoefficients
        Fitted noise terms, one per column of ``ad.adev`` (at least C).
    path : str or Path
        PNG file to write (parent directories created).
    unit : str
        Axis label for the displayed deviation, e.g. "°/s".
    scale : float, default 1.0
        Multiplies the deviation for display (e.g. 180/π to show °/s from rad/s).

    Returns
    -------
    Path
        The written file.
    """
    fig, ax = plt.subplots(figsize=(8, 5.5), constrained_layout=True)
    s = ad.adev.reshape(len(ad.tau), -1)
    for i in range(s.shape[1]):
        ax.loglog(ad.tau, s[:, i] * scale, f"C{i}.-", lw=0.8, label=f"{'xyz'[i]}")
        ax.loglog(ad.tau, coefs[i].model(ad.tau) * scale, f"C{i}--", lw=0.8)
    ax.set(xlabel="τ (s)", ylabel=f"Allan deviation ({unit})", title="Allan deviation")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return _save(fig, path)


def sharpness_figure(model: SharpnessModel, path: str | Path, *, unit: str) -> Path:
    """Noise variance against motion sharpness with the fitted line (thesis Fig 26).

    Parameters
    ----------
    model : SharpnessModel
        A fitted model (its ``alpha2`` and ``variance`` must be non-empty).
    path : str or Path
        PNG file to write (parent directories created).
    unit : str
        Unit of the error whose variance is plotted, e.g. "deg".

    Returns
    -------
    Path
        The written file.
    """
    fig, ax = plt.subplots(figsize=(7, 5), constrained_layout=True)
    ax.plot(model.alpha2, model.variance, "C0o", label="recordings")
    xs = np.linspace(0, model.alpha2.max() * 1.05, 50)
    ax.plot(xs, model.predict(xs), "k", label=f"{model.slope:.4g} ᾱ² + {model.intercept:.4g}")
    ax.set(xlabel="ᾱ² ((rad/s²)²)", ylabel=f"σ² ({unit}²)", title="Noise against sharpness")
    ax.legend()
    return _save(fig, path)


def alignment_figure(residuals: ArrayLike, path: str | Path, *, what: str) -> Path:
    """Angle (°) between each pair of aligned directions: per pose, or per moving sample.

    Parameters
    ----------
    residuals : array_like, shape (M,)
        Residual angle of each pair in rad (plotted in degrees; bars up to 60, else a line).
    path : str or Path
        PNG file to write (parent directories created).
    what : str
        Label of the x axis, e.g. "pose" or "sample".

    Returns
    -------
    Path
        The written file.
    """
    r = np.rad2deg(np.asarray(residuals, dtype=np.float64))
    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    k = np.arange(1, len(r) + 1)
    if len(r) <= 60:
        ax.bar(k, r, color="C0")
    else:
        ax.plot(k, r, "C0", lw=0.6)
    ax.axhline(np.sqrt(np.mean(r**2)), color="k", ls="--", lw=0.8, label="RMS")
    ax.set(xlabel=what, ylabel="residual (°)", title="Alignment residuals IMU 2 → IMU 1")
    ax.legend()
    return _save(fig, path)
