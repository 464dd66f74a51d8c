"""numba kernels of :mod:`poise.fusion.linear_kalman`: the filter's forward pass and the RTS pass.

Pure functions on preallocated arrays; the class and the checks live in ``linear_kalman``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from poise._jit import njit

Array = NDArray[np.float64]

#: Flag bits of each step: some measurement components missing; the whole update skipped.
_MISSING = 1
_SKIPPED = 2


@njit(cache=True)
def _mm(a: Array, b: Array, out: Array, bt: bool) -> None:
    """``out = a @ b`` (``bt``: ``a @ b.T``) by loops into ``out`` (no allocation)."""
    r, c = out.shape
    inner = a.shape[1]
    for i in range(r):
        for j in range(c):
            v = 0.0
            for k in range(inner):
                v += a[i, k] * (b[j, k] if bt else b[k, j])
            out[i, j] = v


@njit(cache=True)
def _cholesky_into(S: Array, L: Array) -> bool:
    """Lower Cholesky factor of ``S`` (m, m) into ``L``; False if not positive definite."""
    m = S.shape[0]
    for j in range(m):
        d = S[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:
            return False
        L[j, j] = math.sqrt(d)
        for i in range(j + 1, m):
            v = S[i, j]
            for k in range(j):
                v -= L[i, k] * L[j, k]
            L[i, j] = v / L[j, j]
    return True


@njit(cache=True)
def _chol_solve_rows(L: Array, G: Array, out: Array) -> None:
    """``out[i] = S^{-1} G[i]`` for every row (S = L L^T symmetric), i.e. ``out = G S^{-1}``."""
    m = L.shape[0]
    for i in range(G.shape[0]):
        for j in range(m):  # forward: L y = g
            v = G[i, j]
            for k in range(j):
                v -= L[j, k] * out[i, k]
            out[i, j] = v / L[j, j]
        for j in range(m - 1, -1, -1):  # backward: L^T x = y
            v = out[i, j]
            for k in range(j + 1, m):
                v -= L[k, j] * out[i, k]
            out[i, j] = v / L[j, j]


@njit(cache=True)
def _lkf_impl(
    z: Array,
    u: Array,
    A: Array,
    B: Array,
    H: Array,
    Q: Array,
    R: Array,
    x: Array,
    P: Array,
    xs: Array,
    Ps: Array,
    xp: Array,
    Pp: Array,
    innov: Array,
    flags: NDArray[np.uint8],
) -> int:
    """Filter all samples; ``x`` (n,), ``P`` (n, n) updated in place. Returns -1, or the first
    sample whose innovation covariance is not positive definite (then stops)."""
    N, p = z.shape
    n = x.shape[0]
    xw = np.empty((n, 1))
    Pm = np.empty((n, n))
    T = np.empty((n, n))
    M = np.empty((n, n))
    Hv = np.empty((p, n))
    Rv = np.empty((p, p))
    PHt = np.empty((n, p))
    S = np.empty((p, p))
    L = np.zeros((p, p))
    K = np.empty((n, p))
    y = np.empty((p, 1))
    idx = np.empty(p, dtype=np.int64)
    for k in range(N):
        a = A[k if A.shape[0] > 1 else 0]
        b = B[k if B.shape[0] > 1 else 0]
        h = H[k if H.shape[0] > 1 else 0]
        q = Q[k if Q.shape[0] > 1 else 0]
        r = R[k if R.shape[0] > 1 else 0]
        # predict (3.32, 3.33)
        for i in range(n):
            v = 0.0
            for j in range(n):
                v += a[i, j] * x[j]
            for j in range(u.shape[1]):
                v += b[i, j] * u[k, j]
            xw[i, 0] = v
        _mm(a, P, T, False)
        _mm(T, a, Pm, True)
        for i in range(n):
            for j in range(n):
                Pm[i, j] += q[i, j]
        # the finite components of z, their rows of H and R
        m = 0
        for i in range(p):
            innov[k, i] = math.nan
            if math.isfinite(z[k, i]):
                idx[m] = i
                m += 1
        for ii in range(m):
            Hv[ii] = h[idx[ii]]
            y[ii, 0] = z[k, idx[ii]]
            for jj in range(m):
                Rv[ii, jj] = r[idx[ii], idx[jj]]
        f = 0 if m == p else _MISSING
        P[:, :] = Pm
        for i in range(n):
            x[i] = xw[i, 0]
        if m == 0:
            f |= _SKIPPED
        else:
            hv, rv, kk, pht, ss = Hv[:m], Rv[:m, :m], K[:, :m], PHt[:, :m], S[:m, :m]
            _mm(Pm, hv, pht, True)  # P- H^T
            _mm(hv, pht, ss, False)
            ss += rv  # S = H P- H^T + R
            if not _cholesky_into(ss, L[:m, :m]):
                return k
            _chol_solve_rows(L[:m, :m], pht, kk)  # K = P- H^T S^-1  (3.35)
            for ii in range(m):
                for j in range(n):
                    y[ii, 0] -= hv[ii, j] * xw[j, 0]
                innov[k, idx[ii]] = y[ii, 0]
            for i in range(n):  # (3.34)
                for ii in range(m):
                    x[i] += kk[i, ii] * y[ii, 0]
            # Joseph form: M = I - K H; P = M P- M^T + (K R) K^T
            _mm(kk, hv, M, False)
            for i in range(n):
                for j in range(n):
                    M[i, j] = (1.0 if i == j else 0.0) - M[i, j]
            _mm(M, Pm, T, False)
            _mm(T, M, P, True)
            _mm(kk, rv, pht, False)
            _mm(pht, kk, T, True)
            P += T
        flags[k] = f
        xs[k] = x
        Ps[k] = P
        xp[k] = xw[:, 0]
        Pp[k] = Pm
    return -1


@njit(cache=True)
def _rts_impl(xf: Array, Pf: Array, xp: Array, Pp: Array, A: Array, xs: Array, Ps: Array) -> int:
    """Backward RTS pass into ``xs``, ``Ps``; returns -1 or the first step whose predicted
    covariance is not positive definite."""
    N, n = xf.shape
    G = np.empty((n, n))
    C = np.empty((n, n))
    L = np.zeros((n, n))
    D = np.empty((n, n))
    if N == 0:
        return -1
    xs[N - 1] = xf[N - 1]
    Ps[N - 1] = Pf[N - 1]
    for k in range(N - 2, -1, -1):
        _mm(Pf[k], A[k + 1 if A.shape[0] > 1 else 0], G, True)  # P_k A^T
        if not _cholesky_into(Pp[k + 1], L):
            return k + 1
        _chol_solve_rows(L, G, C)  # C = P_k A^T (P-_{k+1})^-1
        for i in range(n):
            v = xf[k, i]
            for j in range(n):
                v += C[i, j] * (xs[k + 1, j] - xp[k + 1, j])
            xs[k, i] = v
        for i in range(n):
            for j in range(n):
                D[i, j] = Ps[k + 1, i, j] - Pp[k + 1, i, j]
        _mm(C, D, G, False)
        _mm(G, C, Ps[k], True)
        Ps[k] += Pf[k]
    return -1
