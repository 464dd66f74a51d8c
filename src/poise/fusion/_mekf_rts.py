r"""numba backward pass of the MEKF's Rauch–Tung–Striebel smoother (private).

Used by :class:`poise.fusion.mekf.MekfSmoother` on what the forward kernel
(:func:`poise.fusion._mekf_kernels.mekf_batch_impl`) stores per sample: the propagation step
``h`` (the integrated step :math:`\min(\Delta t_k, \text{max\_gap})`, 0 when the attitude
was not propagated, or -1 when the forward filter restarted on that sample: no transition
from the sample before), the prior orientation :math:`\hat q^-_k` and the prior and posterior
error covariances :math:`P_{k|k-1}, P_{k|k}` of :math:`\delta x = [\delta\theta_E, \delta b]`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from poise._jit import njit
from poise.fusion._mekf_kernels import _rot
from poise.rotation.kernels import qexp_rotvec, qlog_rotvec, qmul, qnormalize

Array = NDArray[np.float64]


@njit(cache=True)
def _cholesky_solve(a, bm, lmat, out):  # noqa: ANN001, ANN201
    """Solve ``a X = bm`` for SPD 6×6 ``a`` by Cholesky into ``out``; False if not PD."""
    for i in range(6):
        for j in range(i + 1):
            s = a[i, j]
            for m in range(j):
                s -= lmat[i, m] * lmat[j, m]
            if i == j:
                if s <= 0.0:
                    return False
                lmat[i, i] = math.sqrt(s)
            else:
                lmat[i, j] = s / lmat[j, j]
    for c in range(6):
        for i in range(6):  # forward: L y = b
            s = bm[i, c]
            for m in range(i):
                s -= lmat[i, m] * out[m, c]
            out[i, c] = s / lmat[i, i]
        for i in range(5, -1, -1):  # backward: Lᵀ x = y
            s = out[i, c]
            for m in range(i + 1, 6):
                s -= lmat[m, i] * out[m, c]
            out[i, c] = s / lmat[i, i]
    return True


@njit(cache=True)
def _unpack(tri, out):  # noqa: ANN001, ANN202
    """A symmetric 6×6 matrix from its upper triangle (21 numbers, row by row)."""
    c = 0
    for i in range(6):
        for j in range(i, 6):
            out[i, j] = tri[c]
            out[j, i] = tri[c]
            c += 1


@njit(cache=True)
def rts_backward_impl(  # noqa: ANN201
    h_steps,  # noqa: ANN001
    q_post,  # noqa: ANN001
    b_post,  # noqa: ANN001
    q_prior,  # noqa: ANN001
    p_prior,  # noqa: ANN001
    p_post,  # noqa: ANN001
    q_s,  # noqa: ANN001
    b_s,  # noqa: ANN001
    pdiag_s,  # noqa: ANN001
    poff_s,  # noqa: ANN001
    work,  # noqa: ANN001
    dlt,  # noqa: ANN001
):
    r"""Rauch–Tung–Striebel backward pass over the error state (Earth-frame attitude error).

    With :math:`F_{k+1} = \begin{bmatrix} I & -R(\hat q^-_{k+1}) h_{k+1} \\ 0 & I\end{bmatrix}`
    the forward transition from sample k to k+1:
    :math:`C_k = P_{k|k} F_{k+1}^T P_{k+1|k}^{-1}`, :math:`\delta x_k = C_k \Delta_{k+1}` with
    :math:`\Delta_{k+1} = [\log(q^s_{k+1} \otimes \hat q^{-*}_{k+1}),\ b^s_{k+1} - \hat b_{k|k}]`
    (the bias is propagated unchanged), then :math:`q^s_k = \exp(\delta\theta_k) \otimes
    \hat q_{k|k}`, :math:`b^s_k = \hat b_{k|k} + \delta b_k` and
    :math:`P^s_k = P_{k|k} + C_k (P^s_{k+1} - P_{k+1|k}) C_k^T`. A step whose prior covariance is
    not positive definite, which follows a forward restart (``h < 0``) or whose correction is
    not finite keeps the forward estimate: the smoother never writes NaN, and a restart
    separates two independently smoothed stretches.

    ``work`` (8, 6, 6) and ``dlt`` (6,) are scratch from the caller, so that the pass
    allocates nothing (:mod:`poise._native` can then run it without numba).
    """
    n = q_post.shape[0]
    if n == 0:
        return
    fp = work[0]
    ct = work[1]
    lmat = work[2]
    lmat[:] = 0.0
    ps = work[3]
    ps_new = work[4]
    tmp = work[5]
    pk = work[6]  # P_{k|k}
    pp = work[7]  # P_{k+1|k}
    for i in range(4):
        q_s[n - 1, i] = q_post[n - 1, i]
    for i in range(3):
        b_s[n - 1, i] = b_post[n - 1, i]
    _unpack(p_post[n - 1], ps)
    for i in range(6):
        pdiag_s[n - 1, i] = ps[i, i]
    poff_s[n - 1, 0], poff_s[n - 1, 1], poff_s[n - 1, 2] = ps[0, 1], ps[0, 2], ps[1, 2]
    for k in range(n - 2, -1, -1):
        h = h_steps[k + 1]
        qp = q_prior[k + 1]
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rot(qp)
        _unpack(p_post[k], pk)
        _unpack(p_prior[k + 1], pp)
        # F P_post with F = [[I, −A], [0, I]], A = R(q⁻_{k+1}) h;  (F P_post)ᵀ = P_post Fᵀ
        for i in range(6):
            for j in range(6):
                fp[i, j] = pk[i, j]
        for j in range(6):
            p3, p4, p5 = pk[3, j], pk[4, j], pk[5, j]
            fp[0, j] -= h * (r00 * p3 + r01 * p4 + r02 * p5)
            fp[1, j] -= h * (r10 * p3 + r11 * p4 + r12 * p5)
            fp[2, j] -= h * (r20 * p3 + r21 * p4 + r22 * p5)
        ok = h >= 0.0 and _cholesky_solve(pp, fp, lmat, ct)  # Cᵀ = P⁻¹ F P_post
        sw, sx, sy, sz = q_s[k + 1, 0], q_s[k + 1, 1], q_s[k + 1, 2], q_s[k + 1, 3]
        ew, ex, ey, ez = qmul(sw, sx, sy, sz, qp[0], -qp[1], -qp[2], -qp[3])
        dlt[0], dlt[1], dlt[2] = qlog_rotvec(ew, ex, ey, ez)
        for i in range(3):
            dlt[3 + i] = b_s[k + 1, i] - b_post[k, i]
        dth0 = dth1 = dth2 = 0.0
        db0 = db1 = db2 = 0.0
        if ok:
            for m in range(6):
                dth0 += ct[m, 0] * dlt[m]
                dth1 += ct[m, 1] * dlt[m]
                dth2 += ct[m, 2] * dlt[m]
                db0 += ct[m, 3] * dlt[m]
                db1 += ct[m, 4] * dlt[m]
                db2 += ct[m, 5] * dlt[m]
            if not math.isfinite(dth0 + dth1 + dth2 + db0 + db1 + db2):
                ok = False
                dth0 = dth1 = dth2 = 0.0
                db0 = db1 = db2 = 0.0
        ew, ex, ey, ez = qexp_rotvec(dth0, dth1, dth2)
        w, x, y, z = qmul(ew, ex, ey, ez, q_post[k, 0], q_post[k, 1], q_post[k, 2], q_post[k, 3])
        w, x, y, z = qnormalize(w, x, y, z)
        q_s[k, 0], q_s[k, 1], q_s[k, 2], q_s[k, 3] = w, x, y, z
        b_s[k, 0] = b_post[k, 0] + db0
        b_s[k, 1] = b_post[k, 1] + db1
        b_s[k, 2] = b_post[k, 2] + db2
        # P^s_k = P_post + C (P^s_{k+1} − P⁻_{k+1}) Cᵀ
        for i in range(6):
            for j in range(6):
                s = 0.0
                if ok:
                    for m in range(6):
                        s += ct[m, i] * (ps[m, j] - pp[m, j])
                tmp[i, j] = s
        for i in range(6):
            for j in range(i, 6):
                s = 0.0
                if ok:
                    for m in range(6):
                        s += tmp[i, m] * ct[m, j]
                v = pk[i, j] + s
                ps_new[i, j] = v
                ps_new[j, i] = v
        for i in range(6):
            for j in range(6):
                ps[i, j] = ps_new[i, j]
            pdiag_s[k, i] = ps[i, i]
        poff_s[k, 0], poff_s[k, 1], poff_s[k, 2] = ps[0, 1], ps[0, 2], ps[1, 2]


def rts_smooth(
    h: Array,
    q: Array,
    b: Array,
    q_prior: Array,
    p_prior: Array,
    p_post: Array,
    out: Sequence[Array] | None = None,
) -> tuple[Array, Array, Array, Array]:
    """The RTS pass (:func:`rts_backward_impl`) on what the forward
    kernel stored: smoothed orientation (N, 4), bias (N, 3), P diagonal (N, 6) and attitude
    off-diagonals (N, 3), written into ``out`` (four C-contiguous float64 arrays of those
    shapes) when given, else into new arrays."""
    n = len(q)
    if out is None:
        out = (np.empty((n, 4)), np.empty((n, 3)), np.empty((n, 6)), np.empty((n, 3)))
    q_s, b_s, pd_s, po_s = out
    work, dlt = np.empty((8, 6, 6)), np.empty(6)
    rts_backward_impl(h, q, b, q_prior, p_prior, p_post, q_s, b_s, pd_s, po_s, work, dlt)
    return q_s, b_s, pd_s, po_s
