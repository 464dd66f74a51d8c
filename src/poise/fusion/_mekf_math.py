"""Small numba helpers of the MEKF kernels (private): the accelerometer low-pass coefficients,
the scalar Joseph-form update, the quaternion exponential and rotation-matrix entries.
"""

from __future__ import annotations

import math

from numba import njit

from poise.rotation.kernels import qexp_rotvec


@njit(cache=True)
def butter2_coefficients(tau, dt):  # noqa: ANN001, ANN201
    """Second-order Butterworth low-pass (bilinear transform, prewarped) for time constant
    ``tau`` s: cut-off :math:`f_c = \\sqrt 2 / (2\\pi\\tau)`; returns ``(b0, b1, a1, a2)``
    (``b2 = b0``) of ``y = b0 x + b1 x' + b0 x'' − a1 y' − a2 y''``."""
    fc = math.sqrt(2.0) / (2.0 * math.pi * tau)
    kk = math.tan(math.pi * fc * dt)
    nrm = 1.0 / (1.0 + math.sqrt(2.0) * kk + kk * kk)
    b0 = kk * kk * nrm
    return b0, 2.0 * b0, 2.0 * (kk * kk - 1.0) * nrm, (1.0 - math.sqrt(2.0) * kk + kk * kk) * nrm


@njit(cache=True, inline="always")
def _scalar_update(p, dx, i, innov, r, first_row, pcol, kcol):  # noqa: ANN001, ANN201
    """Scalar measurement ``z = δx[i] + v`` (var ``r``) with gain rows < ``first_row`` zeroed.

    Joseph form for a selector ``H = e_iᵀ`` and any gain ``K``:
    ``P' = P − K pᵀ − p Kᵀ + (P_ii + r) K Kᵀ`` with ``p = P e_i``; exact and symmetric.
    """
    s = p[i, i] + r
    for j in range(6):
        pcol[j] = p[j, i]
        kcol[j] = pcol[j] / s if j >= first_row else 0.0
    for j in range(6):
        dx[j] += kcol[j] * innov
    for j in range(6):
        kj = kcol[j]
        pj = pcol[j]
        for m in range(j, 6):
            v = p[j, m] - kj * pcol[m] - pj * kcol[m] + s * kj * kcol[m]
            p[j, m] = v
            p[m, j] = v


@njit(cache=True, inline="always")
def _qexp(rx, ry, rz):  # noqa: ANN001, ANN201
    """``exp`` of a rotation vector (rad) as a quaternion; Taylor series (to θ⁴, error below
    1e-17) for θ < 0.01 rad, which covers every per-sample step, else exact."""
    th2 = rx * rx + ry * ry + rz * rz
    if th2 < 1e-4:
        c = 1.0 - th2 * (1.0 / 8.0 - th2 * (1.0 / 384.0))
        s = 0.5 - th2 * (1.0 / 48.0 - th2 * (1.0 / 3840.0))
        return c, s * rx, s * ry, s * rz
    return qexp_rotvec(rx, ry, rz)


@njit(cache=True, inline="always")
def _rot(q):  # noqa: ANN001, ANN201
    """R(q) entries (row major) of a unit quaternion array ``q``."""
    return _rotq(q[0], q[1], q[2], q[3])


@njit(cache=True, inline="always")
def _rotq(w, x, y, z):  # noqa: ANN001, ANN201
    """R(q) entries (row major) of unit ``(w, x, y, z)``."""
    return (
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - w * z),
        2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        1.0 - 2.0 * (x * x + y * y),
    )


@njit(cache=True, inline="always")
def _rotate_aux(aux, i0, r00, r01, r02, r10, r11, r12, r20, r21, r22):  # noqa: ANN001, ANN201
    """aux[i0:i0+3] ← R aux[i0:i0+3]."""
    x, y, z = aux[i0], aux[i0 + 1], aux[i0 + 2]
    aux[i0] = r00 * x + r01 * y + r02 * z
    aux[i0 + 1] = r10 * x + r11 * y + r12 * z
    aux[i0 + 2] = r20 * x + r21 * y + r22 * z
