"""Small numba helpers of the MEKF kernels (private): the accelerometer low-pass coefficients,
the scalar Joseph-form update, the quaternion exponential and rotation-matrix entries, the
injection of the error state.
"""

from __future__ import annotations

import math

import numpy as np

from poise._jit import njit
from poise.fusion._mekf_layout import A_IM, A_IT
from poise.rotation.kernels import qexp_rotvec, qmul, qnormalize


@njit(cache=True)
def butter2_coefficients(tau, dt):  # noqa: ANN001, ANN201
    """Second-order Butterworth low-pass (bilinear transform, prewarped) for time constant
    ``tau`` s: cut-off :math:`f_c = \\sqrt 2 / (2\\pi\\tau)`; returns ``(b0, b1, a1, a2)``
    (``b2 = b0``) of ``y = b0 x + b1 x' + b0 x'' − a1 y' − a2 y''``."""
    fc = math.sqrt(2.0) / (2.0 * math.pi * tau)
    kk = math.tan(math.pi * fc * dt)
    nrm = 1.0 / (1.0 + math.sqrt(2.0) * kk + kk * kk)
    b0 = kk * kk * nrm
    return (
        b0,
        2.0 * b0,
        2.0 * (kk * kk - 1.0) * nrm,
        (1.0 - math.sqrt(2.0) * kk + kk * kk) * nrm,
    )


@njit(cache=True, inline="always")
def _scalar_update(p, dx, i, innov, r, first_row):  # noqa: ANN001, ANN201
    """Scalar measurement ``z = δx[i] + v`` (var ``r``) with gain rows < ``first_row`` zeroed;
    updates ``p`` (the 6×6 P as a flat row-major view, shape (36,)) in place and returns the
    new ``δx`` (a 6-tuple, as ``dx``).

    Joseph form for a selector ``H = e_iᵀ`` and any gain ``K``:
    ``P' = P − K pᵀ − p Kᵀ + (P_ii + r) K Kᵀ`` with ``p = P e_i``. With ``K = p / (P_ii + r)``
    on the rows ≥ ``first_row`` and zero on the others it is exactly ``P'_jm = P_jm − p_j K_m``
    for ``m ≥ first_row`` (and its mirror), which is computed (one product per entry, the upper
    triangle mirrored: symmetric). The block of rows and columns < ``first_row`` is unchanged
    (``K`` is zero there) and skipped; ``p``, ``K`` and ``δx`` are tuples (registers: no reloads
    after each store into ``P``).
    """
    pc = (p[i], p[6 + i], p[12 + i], p[18 + i], p[24 + i], p[30 + i])
    s = pc[i] + r
    g = 1.0 / s
    kc = (
        pc[0] * g if first_row <= 0 else 0.0,
        pc[1] * g if first_row <= 1 else 0.0,
        pc[2] * g if first_row <= 2 else 0.0,
        pc[3] * g,
        pc[4] * g,
        pc[5] * g,
    )
    for j in range(6):
        pj = pc[j]
        for m in range(max(j, first_row), 6):
            v = p[6 * j + m] - pj * kc[m]
            p[6 * j + m] = v
            p[6 * m + j] = v
    return (
        dx[0] + kc[0] * innov if first_row <= 0 else dx[0],
        dx[1] + kc[1] * innov if first_row <= 1 else dx[1],
        dx[2] + kc[2] * innov if first_row <= 2 else dx[2],
        dx[3] + kc[3] * innov,
        dx[4] + kc[4] * innov,
        dx[5] + kc[5] * innov,
    )


@njit(cache=True, inline="always")
def _m_row(p, i, a):  # noqa: ANN001, ANN201
    """Row ``i`` of the prediction's new P_θb, ``M = P_θb − A P_bb``, from row ``a`` of A
    (``p``: P as a flat row-major view, shape (36,))."""
    a0, a1, a2 = a
    return (
        p[6 * i + 3] - (a0 * p[21] + a1 * p[27] + a2 * p[33]),
        p[6 * i + 4] - (a0 * p[22] + a1 * p[28] + a2 * p[34]),
        p[6 * i + 5] - (a0 * p[23] + a1 * p[29] + a2 * p[35]),
    )


@njit(cache=True, inline="always")
def _qnormalize_near(w, x, y, z):  # noqa: ANN001, ANN201
    """``(w, x, y, z)`` normalised: for ``|q|²`` within 1e-10 of 1 (a product of unit
    quaternions) by one Newton step for ``1/|q|`` (error below 1e-20, no sqrt or division),
    else exactly (:func:`~poise.rotation.kernels.qnormalize`)."""
    n2 = w * w + x * x + y * y + z * z
    d = n2 - 1.0
    if abs(d) < 1e-10:
        f = 1.0 - 0.5 * d
        return w * f, x * f, y * f, z * f
    return qnormalize(w, x, y, z)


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


@njit(cache=True, inline="always")
def _rot3(rm, v):  # noqa: ANN001, ANN201
    """``R v`` for the row-major entries ``rm`` (a 9-tuple) and a 3-tuple ``v``."""
    x, y, z = v
    return (
        rm[0] * x + rm[1] * y + rm[2] * z,
        rm[3] * x + rm[4] * y + rm[5] * z,
        rm[6] * x + rm[7] * y + rm[8] * z,
    )


#: atan(j/8), j = 0…8: the table points of :func:`_atan2`.
_ATAN_J8 = np.arctan(np.arange(9) / 8.0)


@njit(cache=True, inline="always")
def _atan2(y, x):  # noqa: ANN001, ANN201
    """``atan2(y, x)`` for finite ``y, x`` (absolute error ~3e-16, as ``math.atan2`` within
    rounding), inlined: with ``t = min/max`` of ``|y|, |x|`` in [0, 1] and the table point
    ``c = j/8`` nearest to it, ``atan t = atan c + atan r``, ``r = (t − c)/(1 + t c)``,
    ``|r| ≤ 1/16``, whose Taylor series to ``r¹³`` is exact to 1e-18; then the octant."""
    ay = abs(y)
    ax = abs(x)
    num = min(ay, ax)
    den = max(ay, ax)
    if den == 0.0:
        return math.atan2(y, x)
    j = int(num / den * 8.0 + 0.5)
    c = j * 0.125
    r = (num - c * den) / (den + c * num)
    z = r * r
    s = z * (1 / 5 + z * (-1 / 7 + z * (1 / 9 + z * (-1 / 11 + z * (1 / 13)))))
    a = _ATAN_J8[j] + (r + r * z * (-1 / 3 + s))
    if ay > ax:
        a = 0.5 * math.pi - a
    if x < 0.0:
        a = math.pi - a
    return math.copysign(a, y)


@njit(cache=True, inline="always")
def _scalar_update_schmidt(p, dx, i, innov, r):  # noqa: ANN001, ANN201
    """As :func:`_scalar_update` with ``first_row = 0`` but with the bias rows of the gain
    zeroed (a Schmidt, "consider", update of the bias): the attitude ``δx[:3]`` and every entry
    of ``p`` with a row or column < 3 are updated, the bias ``δx[3:]`` and the bias block
    ``P_bb`` not. The Joseph form for that gain reduces exactly to
    ``P'_jm = P_jm − p_j p_m / (P_ii + r)`` for ``j < 3`` or ``m < 3`` (and the mirror).
    """
    pc = (p[i], p[6 + i], p[12 + i], p[18 + i], p[24 + i], p[30 + i])
    g = 1.0 / (pc[i] + r)
    for j in range(3):
        pj = pc[j] * g
        for m in range(j, 6):
            v = p[6 * j + m] - pj * pc[m]
            p[6 * j + m] = v
            p[6 * m + j] = v
    return (
        dx[0] + pc[0] * g * innov,
        dx[1] + pc[1] * g * innov,
        dx[2] + pc[2] * g * innov,
        dx[3],
        dx[4],
        dx[5],
    )


@njit(cache=True, inline="always")
def _clip(v, c):  # noqa: ANN001, ANN201
    """``v`` clipped to ``[-c, c]``."""
    if v > c:
        return c
    if v < -c:
        return -c
    return v


@njit(cache=True, inline="always")
def _inject(q, b, dx, clip, s1, s2, aux):  # noqa: ANN001, ANN201
    """``(q, b, s1, s2)`` after q ← exp(δθ) ⊗ q (Earth-frame error), b ← b + δb (clipped per
    axis), all 3- and 4-tuples.

    The Earth-frame accelerometer low-pass states ``s1, s2`` are rotated with the attitude, so
    they stay expressed in the (corrected) estimated Earth frame.
    """
    ew, ex, ey, ez = _qexp(dx[0], dx[1], dx[2])
    w, x, y, z = qmul(ew, ex, ey, ez, q[0], q[1], q[2], q[3])
    rm = _rotq(ew, ex, ey, ez)
    if aux[A_IT] >= 0.0:  # the initial averaging phase's mean (unused after it)
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = rm
        _rotate_aux(aux, A_IM, r00, r01, r02, r10, r11, r12, r20, r21, r22)
    bx, by, bz = (
        _clip(b[0] + dx[3], clip),
        _clip(b[1] + dx[4], clip),
        _clip(b[2] + dx[5], clip),
    )
    return _qnormalize_near(w, x, y, z), (bx, by, bz), _rot3(rm, s1), _rot3(rm, s2)
