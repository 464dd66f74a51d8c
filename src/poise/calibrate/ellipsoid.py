r"""Ellipsoid fits: full accelerometer calibration and magnetometer hard/soft iron.

Readings :math:`y = T x + b` of a vector of constant magnitude :math:`r` (gravity at rest, or
the Earth's field) lie on an ellipsoid; the correction :math:`K = T^{-1}` and the centre
:math:`b` map them back onto the sphere: :math:`|K(y - b)| = r`.

A rotation of :math:`x` leaves the readings' ellipsoid unchanged, so :math:`K` is fixed only
up to a left rotation. poise fixes it as

* accelerometer: :math:`T` lower-triangular (x axis defines the frame, y lies in the x–y
  plane) — scale per axis and three non-orthogonality angles, the model of
  :func:`poise.sensors.misalignment_matrix`, with :math:`r = g`;
* magnetometer: :math:`K` symmetric (soft iron without rotation) and :math:`\det K = 1`
  unless the field strength is given, so the fitted radius *is* the field strength.

The fit is algebraic (a quadric by linear least squares) followed by a geometric refinement
of :math:`|K(y - b)| - r` with :func:`scipy.optimize.least_squares`.

Samples must cover enough of the sphere, and "enough" is not "spread out": the quadric
through two great circles is not unique (add any multiple of the product of their planes'
equations), so a tumble about two axes, or six poses with one axis up or down each, leave
parameters undetermined although their directions span all of space. :func:`sphere_coverage`
measures what the fit can determine: linearised about the sphere, a sample in direction
:math:`d` constrains the nine identifiable parameters (5 deviatoric shape terms, 3 centre
terms, the radius) through the row :math:`j(d)`; the smallest eigenvalue of
:math:`\frac1N \sum j j^\top`, divided by its value 2/15 for the uniformly covered sphere, is
the coverage: 1 for the whole sphere, ≈ 0.02 for a hemisphere, 0 for two great circles or
six ± axis poses. Below ``min_coverage`` (default 0.01) the fit is refused.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from poise._validate import as_batch
from poise.conventions import GRAVITY
from poise.errors import DegenerateInputError

__all__ = [
    "EllipsoidFit",
    "fit_ellipsoid",
    "AccelEllipsoidCalibration",
    "calibrate_accel_ellipsoid",
    "MagCalibration",
    "calibrate_mag_ellipsoid",
    "sphere_coverage",
]

Array = NDArray[np.float64]
_TRIL = np.tril_indices(3)
_TRIU = np.triu_indices(3)


@dataclass(frozen=True)
class EllipsoidFit:
    """Result of :func:`fit_ellipsoid`: corrected ``x = correction @ (y − center)``, ``|x| = r``.

    Attributes
    ----------
    center : ndarray, shape (3,)
        Ellipsoid centre ``b`` (bias / hard iron), unit of the readings.
    correction : ndarray, shape (3, 3)
        ``K = T⁻¹`` (lower-triangular or symmetric).
    radius : float
        ``r`` (given, or fitted for ``det K = 1``).
    residuals : ndarray, shape (N,)
        ``|K(y − b)| − r`` per sample, unit of the readings.
    rms : float
        RMS of ``residuals``.
    coverage : float
        :func:`sphere_coverage` of the corrected directions (1 = the whole sphere).
    center_std : ndarray, shape (3,)
        Standard error of ``center`` from the fit's Jacobian and residuals (unit of the
        readings).
    """

    center: Array
    correction: Array
    radius: float
    residuals: Array
    rms: float
    coverage: float
    center_std: Array

    def apply(self, y: ArrayLike) -> Array:
        """Corrected vectors ``(y − center) @ correctionᵀ``.

        Parameters
        ----------
        y : array_like, shape (3,) or (N, 3)
            Raw readings, in the unit of the fitted samples.

        Returns
        -------
        ndarray, shape like ``y``
            Corrected vectors, on the sphere of radius ``radius`` if the model holds.
        """
        return (np.asarray(y, dtype=np.float64) - self.center) @ self.correction.T


_COVERAGE_SPHERE = 2.0 / 15.0  # λ_min of the information matrix for the uniform sphere
_COVERAGE_TERMS = (
    "shape x²−y²",
    "shape 2z²−x²−y²",
    "cross-coupling xy",
    "cross-coupling xz",
    "cross-coupling yz",
    "offset x",
    "offset y",
    "offset z",
    "radius",
)


def _coverage_rows(u: ArrayLike) -> Array:
    a = np.asarray(u, dtype=np.float64)
    d = a / np.linalg.norm(a, axis=1, keepdims=True)
    x, y, z = d.T
    r2, r6 = np.sqrt(2.0), np.sqrt(6.0)
    return np.column_stack(
        [
            (x * x - y * y) / r2,
            (2 * z * z - x * x - y * y) / r6,
            r2 * x * y,
            r2 * x * z,
            r2 * y * z,
            x,
            y,
            z,
            np.ones_like(x),
        ]
    )


def sphere_coverage(u: ArrayLike) -> float:
    """How well directions ``u`` (N, 3) determine an ellipsoid fit, 0 … ≈1 (module docstring).

    The smallest eigenvalue of the normalised information matrix of the nine identifiable
    parameters, relative to the uniformly covered sphere (1). Two great circles, a single
    plane or six ± axis poses give 0; a hemisphere ≈ 0.02; 24 random poses ≈ 0.3–0.4.

    Parameters
    ----------
    u : array_like, shape (N, 3)
        Vectors in any unit (only their directions count); none may be zero.

    Returns
    -------
    float
        Coverage, dimensionless: 0 (parameters undetermined) … ≈1 (uniform sphere).
    """
    j = _coverage_rows(u)
    return float(np.linalg.eigvalsh(j.T @ j / len(j))[0] / _COVERAGE_SPHERE)


def _weakest_term(u: Array) -> str:
    j = _coverage_rows(u)
    _, v = np.linalg.eigh(j.T @ j / len(j))
    return _COVERAGE_TERMS[int(np.argmax(np.abs(v[:, 0])))]


def _algebraic(y: Array) -> tuple[Array, Array]:
    """Centre and shape matrix A ((y−b)ᵀA(y−b) = 1) of the least-squares quadric."""
    mu = y.mean(axis=0)
    sc = float(np.sqrt(np.mean(np.sum((y - mu) ** 2, axis=1))))
    if not sc > 0:
        raise DegenerateInputError("all samples are identical: no ellipsoid to fit")
    p = (y - mu) / sc
    x, yy, z = p.T
    d = np.column_stack(
        [x * x, yy * yy, z * z, 2 * x * yy, 2 * x * z, 2 * yy * z, 2 * x, 2 * yy, 2 * z]
    )
    sol, _, rank, sv = np.linalg.lstsq(d, np.ones(len(p)), rcond=None)
    if rank < 9 or sv[-1] < 1e-9 * sv[0]:
        raise DegenerateInputError(
            "samples cover too little of the sphere: the ellipsoid is not determined (rotate "
            "the sensor through many orientations, ideally all faces up and down)"
        )
    a, b_, c, dd, e, f, g, h, i = sol
    m = np.array([[a, dd, e], [dd, b_, f], [e, f, c]])
    v = np.array([g, h, i])
    try:
        center = -np.linalg.solve(m, v)
    except np.linalg.LinAlgError as exc:
        raise DegenerateInputError("samples cover too little of the sphere (singular fit)") from exc
    k = 1.0 + center @ m @ center
    shape = m / k
    if np.any(np.linalg.eigvalsh(shape) <= 0):
        raise DegenerateInputError(
            "samples cover too little of the sphere: the quadric fitted is not an ellipsoid "
            "(rotate the sensor through more orientations)"
        )
    return mu + sc * center, shape / sc**2


def _lower_from_gram(a: Array) -> Array:
    """Lower-triangular K with KᵀK = A (Cholesky of the index-reversed matrix)."""
    p = np.eye(3)[::-1]
    lo = np.linalg.cholesky(p @ a @ p)
    return p @ lo.T @ p


def _sym_sqrt(a: Array) -> Array:
    w, v = np.linalg.eigh(a)
    return (v * np.sqrt(w)) @ v.T


def fit_ellipsoid(
    y: ArrayLike,
    *,
    radius: float | None = None,
    form: str = "lower",
    min_coverage: float = 0.01,
) -> EllipsoidFit:
    """Fit ``|K(y − b)| = r`` to readings of a constant-magnitude vector.

    Parameters
    ----------
    y : array_like, shape (N, 3)
        Readings (any unit), N ≥ 9, in many orientations.
    radius : float, optional
        Known magnitude ``r`` (e.g. g). Default: fitted with ``det K = 1``.
    form : {"lower", "symmetric"}
        Gauge of ``K``: lower-triangular (accelerometer, gyro-like axes) or symmetric (soft
        iron).
    min_coverage : float, default 0.01
        Smallest accepted :func:`sphere_coverage` of the corrected directions.

    Returns
    -------
    EllipsoidFit

    Raises
    ------
    DegenerateInputError
        Too few samples, or "samples cover too little of the sphere" (with the coverage).
    """
    a, _ = as_batch(y, "y", (3,))
    if form not in ("lower", "symmetric"):
        raise ValueError(f"form must be 'lower' or 'symmetric'; got {form!r}")
    if len(a) < 9:
        raise DegenerateInputError(f"too few samples: got {len(a)}, an ellipsoid needs ≥ 9")
    center0, shape0 = _algebraic(a)
    r = 1.0 if radius is None else float(radius)
    k0 = _lower_from_gram(shape0 * r * r) if form == "lower" else _sym_sqrt(shape0 * r * r)
    idx = _TRIL if form == "lower" else _TRIU

    def unpack(p: Array) -> tuple[Array, Array]:
        k = np.zeros((3, 3))
        k[idx] = p[3:]
        if form == "symmetric":
            k = k + np.triu(k, 1).T
        return p[:3], k

    def resid(p: Array) -> Array:
        b, k = unpack(p)
        return np.linalg.norm((a - b) @ k.T, axis=1) - r

    sol = least_squares(resid, np.r_[center0, k0[idx]], method="lm", x_scale="jac")
    b, k = unpack(sol.x)
    if radius is None:
        det = np.linalg.det(k)
        if not det > 0:
            raise DegenerateInputError("fit failed: correction matrix is not positive definite")
        r = det ** (-1.0 / 3.0)
        k = k * r
    if form == "lower" and np.any(np.diag(k) < 0):  # fix the sign gauge: positive diagonal
        k = np.diag(np.sign(np.diag(k))) @ k
    x = (a - b) @ k.T
    res = np.linalg.norm(x, axis=1) - r
    cov = sphere_coverage(x)
    if cov < min_coverage:
        raise DegenerateInputError(
            f"samples cover too little of the sphere: coverage {cov:.3g} < {min_coverage:g} "
            f"(1 = the whole sphere; the {_weakest_term(x)} term is undetermined). Two "
            "tumbles about fixed axes or six axis-up/down poses are not enough for an "
            "ellipsoid: add orientations in between (tilted about several axes), or use "
            "the min/max method for bias and scale only"
        )
    jac = sol.jac
    dof = max(len(a) - jac.shape[1], 1)
    s2 = float(sol.fun @ sol.fun) / dof
    try:
        pcov = np.linalg.inv(jac.T @ jac) * s2
        center_std = np.sqrt(np.maximum(np.diag(pcov)[:3], 0.0))
    except np.linalg.LinAlgError:
        center_std = np.full(3, np.inf)
    return EllipsoidFit(b, k, float(r), res, float(np.sqrt(np.mean(res**2))), cov, center_std)


@dataclass(frozen=True)
class AccelEllipsoidCalibration:
    """Accelerometer bias, scale and misalignment from an ellipsoid fit (``y = T x + b``).

    Attributes
    ----------
    bias : ndarray, shape (3,)
        ``b`` in m/s².
    scale : ndarray, shape (3,)
        Diagonal of ``T``.
    misalignment : ndarray, shape (3, 3)
        ``M = diag(1/scale) T`` (lower-triangular, unit diagonal).
    misalignment_angles : ndarray, shape (3,)
        ``[α_yx, α_zx, α_zy]`` in rad (first order; see
        :func:`poise.sensors.misalignment_matrix`).
    correction : ndarray, shape (3, 3)
        ``T⁻¹``: calibrated = correction @ (raw − bias).
    fit : EllipsoidFit
    """

    bias: Array
    scale: Array
    misalignment: Array
    misalignment_angles: Array
    correction: Array
    fit: EllipsoidFit


def calibrate_accel_ellipsoid(
    acc: ArrayLike, *, g: float = GRAVITY, min_coverage: float = 0.01
) -> AccelEllipsoidCalibration:
    """Full accelerometer calibration (bias, scale, misalignment) from static orientations.

    Parameters
    ----------
    acc : array_like, shape (N, 3)
        Accelerometer readings at rest (or static-segment means) in many orientations, m/s².
    g : float, default 9.80665
        Local gravity, m/s².
    min_coverage : float, default 0.01
        See :func:`fit_ellipsoid`.
    """
    fit = fit_ellipsoid(acc, radius=g, form="lower", min_coverage=min_coverage)
    t = np.linalg.inv(fit.correction)
    s = np.diag(t).copy()
    m = t / s[:, None]
    return AccelEllipsoidCalibration(
        fit.center, s, m, np.array([m[1, 0], m[2, 0], m[2, 1]]), fit.correction, fit
    )


@dataclass(frozen=True)
class MagCalibration:
    """Magnetometer hard and soft iron from an ellipsoid fit.

    Attributes
    ----------
    hard_iron : ndarray, shape (3,)
        Offset ``b`` (µT or the readings' unit).
    soft_iron : ndarray, shape (3, 3)
        Symmetric correction ``K`` (det 1 unless the field strength was given).
    field_strength : float
        Magnitude of the corrected field (fitted, or the given one).
    residuals : ndarray, shape (N,)
        ``|K(y − b)| − B`` per sample.
    rms : float
        RMS residual (unit of the readings); ``rms / field_strength`` is the relative misfit.
    fit : EllipsoidFit
    """

    hard_iron: Array
    soft_iron: Array
    field_strength: float
    residuals: Array
    rms: float
    fit: EllipsoidFit


def calibrate_mag_ellipsoid(
    mag: ArrayLike, *, field_strength: float | None = None, min_coverage: float = 0.01
) -> MagCalibration:
    """Hard- and soft-iron calibration of a magnetometer.

    Parameters
    ----------
    mag : array_like, shape (N, 3)
        Magnetometer readings (µT) in many orientations, away from disturbances.
    field_strength : float, optional
        Known local field (µT, e.g. from :func:`poise.measure.geomag`); default: fitted with a
        volume-preserving soft iron (``det K = 1``).
    min_coverage : float, default 0.01
        See :func:`fit_ellipsoid`.
    """
    fit = fit_ellipsoid(mag, radius=field_strength, form="symmetric", min_coverage=min_coverage)
    return MagCalibration(fit.center, fit.correction, fit.radius, fit.residuals, fit.rms, fit)
