r"""Bayesian fusion of Gaussian measurements of one quantity (thesis 3.21–3.27).

Two measurements :math:`\hat x_0 \sim \mathcal N(\mu_0, \sigma_0^2)` and
:math:`\hat x_1 \sim \mathcal N(\mu_1, \sigma_1^2)` of the same :math:`x`: the posterior (3.21)
is the normalised product of the two densities, a Gaussian with

.. math::

    \mu = \frac{\sigma_1^2}{\sigma_0^2 + \sigma_1^2}\,\mu_0
        + \frac{\sigma_0^2}{\sigma_0^2 + \sigma_1^2}\,\mu_1, \qquad
    \sigma^2 = \frac{\sigma_0^2 \sigma_1^2}{\sigma_0^2 + \sigma_1^2} \quad (3.22,\ 3.23)

— each mean is weighted by the *other* measurement's variance, so the more precise one counts
more. Equivalently, the best linear unbiased combination
:math:`x = \alpha \hat x_0 + (1 - \alpha)\hat x_1` (3.24) has variance
:math:`\sigma^2(\alpha) = \alpha^2\sigma_0^2 + (1 - \alpha)^2\sigma_1^2` (3.25), minimal at
:math:`\alpha = \sigma_1^2/(\sigma_0^2 + \sigma_1^2)` (3.26), giving (3.27) = (3.23).

Thesis slip corrected: (3.22) and (3.26) put :math:`\sigma_0^2` on :math:`\mu_0` (each mean
weighted by its own variance, so the *noisier* measurement would dominate). Setting
:math:`d\sigma^2/d\alpha = 2\alpha\sigma_0^2 - 2(1 - \alpha)\sigma_1^2 = 0` gives
:math:`\alpha = \sigma_1^2/(\sigma_0^2 + \sigma_1^2)`. (3.23) and (3.27) are right.

Vectors :math:`\hat x_i \sim \mathcal N(x_i, P_i)` fuse in information form,

.. math::

    P = (P_0^{-1} + P_1^{-1})^{-1}, \qquad x = P\,(P_0^{-1} x_0 + P_1^{-1} x_1),

the same as one Kalman correction of the prior :math:`(x_0, P_0)` with :math:`z = x_1`,
:math:`H = I`, :math:`R = P_1`, i.e. :math:`x = x_0 + P_0 (P_0 + P_1)^{-1}(x_1 - x_0)`.
These functions are stateless; the recursive form is the Kalman filter
(:mod:`poise.fusion.linear_kalman`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.errors import DegenerateInputError, InputShapeError, NonFiniteInputError

__all__ = [
    "fuse_scalar",
    "optimal_weight",
    "combination_variance",
    "fuse_vector",
    "fuse_many",
]

Array = NDArray[np.float64]


def _variances(var: ArrayLike, name: str) -> Array:
    v = np.asarray(var, dtype=np.float64)
    if np.isnan(v).any():
        raise NonFiniteInputError(f"{name} holds NaN")
    if (v <= 0.0).any():
        raise DegenerateInputError(f"{name} must be > 0 (inf allowed: no information); got {v}")
    return v


def _means(mu: ArrayLike, name: str) -> Array:
    m = np.asarray(mu, dtype=np.float64)
    if not np.isfinite(m).all():
        raise NonFiniteInputError(f"{name} holds NaN or Inf")
    return m


def fuse_scalar(
    mu0: ArrayLike, var0: ArrayLike, mu1: ArrayLike, var1: ArrayLike
) -> tuple[Array, Array]:
    """Posterior mean and variance of two Gaussian measurements (3.22–3.23, corrected).

    Parameters
    ----------
    mu0, mu1 : array_like
        Measured values (any unit, the same for both); broadcast together.
    var0, var1 : array_like
        Their variances (unit²), > 0; ``inf`` means "no information".

    Returns
    -------
    mu : ndarray
        :math:`(\\sigma_1^2\\mu_0 + \\sigma_0^2\\mu_1)/(\\sigma_0^2 + \\sigma_1^2)`.
    var : ndarray
        :math:`\\sigma_0^2\\sigma_1^2/(\\sigma_0^2 + \\sigma_1^2)`, at most ``min(var0, var1)``.

    Raises
    ------
    DegenerateInputError
        A variance <= 0, or both infinite.
    """
    m0, m1 = _means(mu0, "mu0"), _means(mu1, "mu1")
    v0, v1 = _variances(var0, "var0"), _variances(var1, "var1")
    if (np.isinf(v0) & np.isinf(v1)).any():
        raise DegenerateInputError("var0 and var1 are both infinite: nothing to fuse")
    w0, w1 = 1.0 / v0, 1.0 / v1  # information
    var = 1.0 / (w0 + w1)
    return var * (w0 * m0 + w1 * m1), np.broadcast_to(var, np.broadcast(m0, m1, var).shape)


def optimal_weight(var0: ArrayLike, var1: ArrayLike) -> Array:
    """Weight α of :math:`\\hat x_0` in the minimum-variance combination (3.26, corrected).

    Parameters
    ----------
    var0, var1 : array_like
        Variances of :math:`\\hat x_0` and :math:`\\hat x_1` (unit²), > 0, finite.

    Returns
    -------
    ndarray
        :math:`\\alpha = \\sigma_1^2/(\\sigma_0^2 + \\sigma_1^2)` (the thesis writes
        :math:`\\sigma_0^2` in the numerator).
    """
    v0, v1 = _variances(var0, "var0"), _variances(var1, "var1")
    if not (np.isfinite(v0).all() and np.isfinite(v1).all()):
        raise NonFiniteInputError("var0 and var1 must be finite here")
    return v1 / (v0 + v1)


def combination_variance(alpha: ArrayLike, var0: ArrayLike, var1: ArrayLike) -> Array:
    """Variance of :math:`\\alpha\\hat x_0 + (1 - \\alpha)\\hat x_1` for independent inputs (3.25).

    Parameters
    ----------
    alpha : array_like
        Weight of :math:`\\hat x_0` (dimensionless).
    var0, var1 : array_like
        Variances (unit²), >= 0.

    Returns
    -------
    ndarray
        :math:`\\alpha^2\\sigma_0^2 + (1 - \\alpha)^2\\sigma_1^2`.
    """
    a = _means(alpha, "alpha")
    v0 = np.asarray(var0, dtype=np.float64)
    v1 = np.asarray(var1, dtype=np.float64)
    return a * a * v0 + (1.0 - a) ** 2 * v1


def _cov_batch(P: ArrayLike, name: str) -> tuple[Array, bool]:
    arr = np.asarray(P, dtype=np.float64)
    if arr.ndim == 2:
        single, arr = True, arr[None]
    elif arr.ndim == 3:
        single = False
    else:
        raise InputShapeError(f"{name} must have shape (n, n) or (N, n, n); got {arr.shape}")
    if arr.shape[1] != arr.shape[2]:
        raise InputShapeError(f"{name} must be square; got {arr.shape}")
    if not np.isfinite(arr).all():
        raise NonFiniteInputError(f"{name} holds NaN or Inf")
    if not np.allclose(arr, np.swapaxes(arr, 1, 2), rtol=1e-9, atol=1e-12):
        raise DegenerateInputError(f"{name} must be symmetric")
    return arr, single


def _information(P: Array, name: str) -> Array:
    """P^-1 for a batch of symmetric positive definite matrices (Cholesky, clear error)."""
    try:
        L = np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        raise DegenerateInputError(f"{name} must be positive definite") from None
    eye = np.broadcast_to(np.eye(P.shape[-1]), P.shape)
    Linv = np.linalg.solve(L, eye)
    return np.swapaxes(Linv, -1, -2) @ Linv


def fuse_vector(x0: ArrayLike, P0: ArrayLike, x1: ArrayLike, P1: ArrayLike) -> tuple[Array, Array]:
    """Fuse two Gaussian measurements of one vector, covariance-weighted (information form).

    Parameters
    ----------
    x0, x1 : array_like, shape (n,) or (N, n)
        Measured vectors (any consistent units).
    P0, P1 : array_like, shape (n, n) or (N, n, n)
        Their covariances, symmetric positive definite.

    Returns
    -------
    x : ndarray, shape (n,) or (N, n)
        :math:`P (P_0^{-1} x_0 + P_1^{-1} x_1)`.
    P : ndarray, shape (n, n) or (N, n, n)
        :math:`(P_0^{-1} + P_1^{-1})^{-1}`.
    """
    a, b = _vec(x0, "x0"), _vec(x1, "x1")
    Pa, Pb = _two_covs(P0, P1)
    single = a.ndim == 1 and b.ndim == 1 and Pa.ndim == 2 and Pb.ndim == 2
    n = a.shape[-1]
    if b.shape[-1] != n or Pa.shape[-1] != n or Pb.shape[-1] != n:
        raise InputShapeError(
            f"x0 {a.shape}, P0 {Pa.shape}, x1 {b.shape}, P1 {Pb.shape} disagree on n"
        )
    lengths = {len(v) for v, d in ((a, 2), (b, 2), (Pa, 3), (Pb, 3)) if v.ndim == d}
    if len(lengths) > 1:
        raise InputShapeError(f"batch lengths differ: {sorted(lengths)}")
    N = lengths.pop() if lengths else 1
    means = np.stack([np.broadcast_to(a, (N, n)), np.broadcast_to(b, (N, n))], axis=1)
    covs = np.stack([np.broadcast_to(Pa, (N, n, n)), np.broadcast_to(Pb, (N, n, n))], axis=1)
    x, P = fuse_many(means, covs)
    return (x[0], P[0]) if single else (x, P)


def _vec(x: ArrayLike, name: str) -> Array:
    arr = _means(x, name)
    if arr.ndim not in (1, 2):
        raise InputShapeError(f"{name} must have shape (n,) or (N, n); got {arr.shape}")
    return arr


def _two_covs(P0: ArrayLike, P1: ArrayLike) -> tuple[Array, Array]:
    a, s0 = _cov_batch(P0, "P0")
    b, s1 = _cov_batch(P1, "P1")
    return (a[0] if s0 else a), (b[0] if s1 else b)


def fuse_many(means: ArrayLike, covs: ArrayLike) -> tuple[Array, Array]:
    """Fuse K independent Gaussian measurements of one vector (information sum).

    Parameters
    ----------
    means : array_like, shape (K, n) or (N, K, n)
        The K measurements (of each of N vectors).
    covs : array_like, shape (K, n, n) or (N, K, n, n)
        Their covariances, symmetric positive definite.

    Returns
    -------
    x : ndarray, shape (n,) or (N, n)
        :math:`P \\sum_i P_i^{-1} x_i`.
    P : ndarray, shape (n, n) or (N, n, n)
        :math:`(\\sum_i P_i^{-1})^{-1}`.
    """
    m = _means(means, "means")
    c = np.asarray(covs, dtype=np.float64)
    single = m.ndim == 2
    if m.ndim == 2:
        m = m[None]
    if c.ndim == 3:
        c = c[None]
    if (
        m.ndim != 3
        or c.ndim != 4
        or c.shape[:2] != m.shape[:2]
        or c.shape[2:]
        != (
            m.shape[2],
            m.shape[2],
        )
    ):
        raise InputShapeError(
            f"means (K, n) and covs (K, n, n) (or with a leading N) do not match: "
            f"{np.shape(means)} and {np.shape(covs)}"
        )
    N, K, n = m.shape
    flat, _ = _cov_batch(c.reshape(N * K, n, n), "covs")
    info = _information(flat, "covs").reshape(N, K, n, n)
    total = info.sum(axis=1)
    eta = np.einsum("nkij,nkj->ni", info, m)
    P = _information(total, "the summed information")
    P = 0.5 * (P + np.swapaxes(P, -1, -2))
    x = np.einsum("nij,nj->ni", P, eta)
    return (x[0], P[0]) if single else (x, P)
