r"""Regressors and the least-squares solve behind :mod:`poise.calibrate.mass_properties`.

Unknowns ``θ = [J_xx, J_yy, J_zz, J_xy, J_xz, J_yz, (Mr)_x, (Mr)_y, (Mr)_z, c_b]`` (kg·m²,
kg·m, N·m·s/rad). ``J ω = Φ(ω) j`` with

.. math::

    Φ(ω) = \begin{pmatrix} ω_x & 0 & 0 & ω_y & ω_z & 0 \\ 0 & ω_y & 0 & ω_x & 0 & ω_z \\
    0 & 0 & ω_z & 0 & ω_x & ω_y \end{pmatrix}.

Momentum method (:func:`momentum_rows`): the Earth-frame momentum ``H_E = R(q)(Jω + h)``,
``h = A I_w Ω``, obeys ``Ḣ_E = (R Mr) × g_E − c_b R ω``. Multiplied by a window
``φ(t) = sin²(π (t − t_a)/T)`` (zero with its derivative at both ends) and integrated by parts,

.. math::

    -\int φ̇\, R Φ(ω)\, dt\; j + [g_E×] \int φ R\, dt\; (Mr) + c_b \int φ R ω\, dt
    = \int φ̇\, R h\, dt ,

three rows per window, no derivative of a measured signal (the modulating-function method).

Differential method (:func:`differential_rows`): in the body frame,
``Φ(ω̇) j + [ω×] Φ(ω) j + [g_B×] (Mr) + c_b ω = −ḣ − ω × h``, with ``ω̇`` and ``ḣ`` from a
Savitzky–Golay differentiator; three rows per kept sample.

:func:`solve` is ordinary least squares on column-scaled regressors with a
heteroscedasticity-and-autocorrelation-consistent covariance (Newey–West, Bartlett weights,
on the per-window scores ``s_k = X_kᵀ e_k``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

PARAM_NAMES = ("Jxx", "Jyy", "Jzz", "Jxy", "Jxz", "Jyz", "Mrx", "Mry", "Mrz", "drag")


def phi(w: Array) -> Array:
    """``Φ(ω)`` for a batch, shape (N, 3, 6): ``J ω = Φ(ω) j``."""
    n = len(w)
    out = np.zeros((n, 3, 6))
    x, y, z = w[:, 0], w[:, 1], w[:, 2]
    out[:, 0, 0], out[:, 0, 3], out[:, 0, 4] = x, y, z
    out[:, 1, 1], out[:, 1, 3], out[:, 1, 5] = y, x, z
    out[:, 2, 2], out[:, 2, 4], out[:, 2, 5] = z, x, y
    return out


def skew_batch(v: Array) -> Array:
    """``[v×]`` for a batch, shape (N, 3, 3)."""
    out = np.zeros((len(v), 3, 3))
    out[:, 0, 1], out[:, 0, 2] = -v[:, 2], v[:, 1]
    out[:, 1, 0], out[:, 1, 2] = v[:, 2], -v[:, 0]
    out[:, 2, 0], out[:, 2, 1] = -v[:, 1], v[:, 0]
    return out


def window_weights(t: Array, length: int, hop: int) -> tuple[Array, Array, Array]:
    """Quadrature weights of ``φ`` and ``φ̇`` for windows of ``length`` samples every ``hop``.

    Returns
    -------
    w, wd : ndarray, shape (K, N)
        ``Σ_n w[k, n] f(t_n) ≈ ∫ φ_k f dt`` (trapezoid) and the same for ``φ̇_k``.
    starts : ndarray of int, shape (K,)
    """
    n = len(t)
    starts = np.arange(0, n - length + 1, hop)
    w = np.zeros((len(starts), n))
    wd = np.zeros((len(starts), n))
    for k, i0 in enumerate(starts):
        tt = t[i0 : i0 + length]
        span = tt[-1] - tt[0]
        s = (tt - tt[0]) / span
        trap = np.empty(length)
        dtt = np.diff(tt)
        trap[0], trap[-1] = dtt[0] / 2, dtt[-1] / 2
        trap[1:-1] = (dtt[:-1] + dtt[1:]) / 2
        w[k, i0 : i0 + length] = np.sin(np.pi * s) ** 2 * trap
        wd[k, i0 : i0 + length] = (np.pi / span) * np.sin(2 * np.pi * s) * trap
    return w, wd, starts


def momentum_rows(
    t: Array, w: Array, h: Array, rot: Array, gravity: float, length: int, hop: int
) -> tuple[Array, Array]:
    """The momentum-balance regression, ``X (K, 3, 10)`` and ``y (K, 3)``.

    Parameters
    ----------
    t : ndarray, shape (N,)
    w : ndarray, shape (N, 3)
        Body rate, rad/s.
    h : ndarray, shape (N, 3)
        Wheel momentum in the body frame, N·m·s.
    rot : ndarray, shape (N, 3, 3)
        ``R(q)``, body → Earth (ENU).
    gravity : float
        ``g`` in m/s².
    length, hop : int
        Window length and hop in samples.
    """
    wt, wd, _ = window_weights(t, length, hop)
    rphi = np.einsum("nij,njk->nik", rot, phi(w))
    rw = np.einsum("nij,nj->ni", rot, w)
    rh = np.einsum("nij,nj->ni", rot, h)
    g_cross = np.array([[0.0, gravity, 0.0], [-gravity, 0.0, 0.0], [0.0, 0.0, 0.0]])
    k = len(wt)
    x = np.zeros((k, 3, 10))
    x[:, :, 0:6] = -np.einsum("kn,nij->kij", wd, rphi)
    x[:, :, 6:9] = np.einsum("ij,kjl->kil", g_cross, np.einsum("kn,nij->kij", wt, rot))
    x[:, :, 9] = np.einsum("kn,ni->ki", wt, rw)
    y = np.einsum("kn,ni->ki", wd, rh)
    return x, y


def differential_rows(
    t: Array, w: Array, h: Array, g_body: Array, sg_length: int, stride: int
) -> tuple[Array, Array]:
    """The body-frame regression with Savitzky–Golay derivatives, ``X (K, 3, 10)``, ``y (K, 3)``.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Uniformly sampled times, s.
    w, h : ndarray, shape (N, 3)
        Body rate (rad/s) and wheel momentum in the body frame (N·m·s).
    g_body : ndarray, shape (N, 3)
        Gravity in the body frame, m/s² (``Rᵀ (0, 0, −g)``).
    sg_length : int
        Savitzky–Golay window in samples (odd, cubic fit).
    stride : int
        Keep every ``stride``-th sample (the rows of one window are strongly correlated).
    """
    from scipy.signal import savgol_filter

    dt = float(np.median(np.diff(t)))
    ws = savgol_filter(w, sg_length, 3, axis=0)
    wdot = savgol_filter(w, sg_length, 3, deriv=1, delta=dt, axis=0)
    hs = savgol_filter(h, sg_length, 3, axis=0)
    hdot = savgol_filter(h, sg_length, 3, deriv=1, delta=dt, axis=0)
    keep = np.arange(sg_length // 2, len(t) - sg_length // 2, stride)
    ws, wdot, hs, hdot, gb = ws[keep], wdot[keep], hs[keep], hdot[keep], g_body[keep]
    x = np.zeros((len(keep), 3, 10))
    x[:, :, 0:6] = phi(wdot) + np.einsum("nij,njk->nik", skew_batch(ws), phi(ws))
    x[:, :, 6:9] = skew_batch(gb)
    x[:, :, 9] = ws
    y = -hdot - np.cross(ws, hs)
    return x, y


@dataclass(frozen=True)
class Solution:
    """Least-squares estimate with its HAC covariance."""

    theta: Array
    cov: Array
    residual_rms: float
    condition: float
    n_groups: int
    lag: int
    dof: int
    singular_values: Array


def solve(x: Array, y: Array, lag: int, group_overlap: float, fit_drag: bool) -> Solution:
    """OLS on ``X (K, r, p)``, ``y (K, r)`` with a Newey–West covariance over groups ``k``.

    Parameters
    ----------
    lag : int
        Bartlett lag in groups.
    group_overlap : float
        Samples per group over the hop (≥ 1): the number of groups per independent one,
        for the degrees of freedom of the t quantile.
    fit_drag : bool
        Estimate the bearing drag ``c_b``; else it is fixed at 0 (its row and column of the
        covariance are 0).
    """
    k, r, p_all = x.shape
    cols = list(range(p_all if fit_drag else p_all - 1))
    xm = x[:, :, cols].reshape(k * r, len(cols))
    ym = y.reshape(k * r)
    scale = np.linalg.norm(xm, axis=0)
    scale[scale == 0.0] = 1.0
    xs = xm / scale
    u, sv, vt = np.linalg.svd(xs, full_matrices=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    ths = vt.T @ ((u.T @ ym) / np.where(sv > 0, sv, np.inf))
    th = ths / scale
    e = ym - xm @ th
    p = len(cols)
    scores = (xs * e[:, None]).reshape(k, r, p).sum(axis=1)
    s_mat = scores.T @ scores
    for lg in range(1, lag + 1):
        wgt = 1.0 - lg / (lag + 1.0)
        c = scores[lg:].T @ scores[:-lg]
        s_mat += wgt * (c + c.T)
    k_eff = max(int(k / max(group_overlap, 1.0)), p + 1)
    s_mat *= k / max(k - p, 1)
    inv = vt.T @ np.diag(1.0 / np.where(sv > 0, sv, np.inf) ** 2) @ vt
    cov_s = inv @ s_mat @ inv
    cov = np.zeros((p_all, p_all))
    cov[np.ix_(cols, cols)] = cov_s / np.outer(scale, scale)
    theta = np.zeros(p_all)
    theta[cols] = th
    return Solution(
        theta=theta,
        cov=cov,
        residual_rms=float(np.sqrt(np.mean(e**2))),
        condition=cond,
        n_groups=k,
        lag=lag,
        dof=max(k_eff - p, 1),
        singular_values=sv,
    )
