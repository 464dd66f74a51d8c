"""Numba kernels behind :mod:`poise.rotation.euler` (private; the checked API lives there).

Scalar kernels return tuples (no allocation) and the batch kernels index flat C-contiguous
buffers so that the main quaternion → Euler loop vectorises (with the branch-free ``_atan2``).
The two public scalar kernels, :func:`euler_zyx_from_quat` and :func:`quat_from_euler_zyx`,
are re-exported by :mod:`poise.rotation.euler` for use inside other numba code.
"""

from __future__ import annotations

import math

import numpy as np

from poise._jit import njit
from poise.rotation.kernels import qmatrix_into, qmul

__all__ = ["GIMBAL_TOL", "euler_zyx_from_quat", "quat_from_euler_zyx"]

#: Default gimbal-lock tolerance (rad) on the middle angle's distance to its singular value.
GIMBAL_TOL = 1e-7

_PI = math.pi
_PIO2 = 0.5 * math.pi
_PIO4 = 0.25 * math.pi
_MOREBITS = 6.123233995736765886130e-17  # π/2 − fl(π/2)


# --------------------------------------------------------------------------------------------
# scalar kernels
# --------------------------------------------------------------------------------------------
@njit(cache=True, inline="always", error_model="numpy")
def _atan2(y, x):  # noqa: ANN001, ANN201
    """``atan2(y, x)`` in ``(-π, π]``, abs. error ≤ 5e-16 (tested), branch-free: loops vectorise.

    Reduces to ``u ∈ (-0.205, 0.66]`` with one division, then the Cephes rational
    approximation of ``atan`` (same coefficients as Cephes/Go ``math.Atan``).
    """
    ax = abs(x)
    ay = abs(y)
    mx = max(ax, ay)
    mn = min(ax, ay)
    big = mn > 0.66 * mx
    num = mn - mx if big else mn
    den = mn + mx if big else mx
    den = den if den > 0.0 else 1.0
    u = num / den
    z = u * u
    p = (
        (((-8.750608600031904122785e-01 * z - 1.615753718733365076637e01) * z
          - 7.500855792314704667340e01) * z - 1.228866684490136173410e02) * z
        - 6.485021904942025371773e01
    )  # fmt: skip
    q = (
        ((((z + 2.485846490142306297962e01) * z + 1.650270098316988542046e02) * z
          + 4.328810604912902668951e02) * z + 4.853903996359136964868e02) * z
        + 1.945506571482613964425e02
    )  # fmt: skip
    r = u + u * (z * p / q)
    r = (_PIO4 + 0.5 * _MOREBITS) + r if big else r
    r = (_PIO2 + _MOREBITS) - r if ay > ax else r
    r = _PI - r if x < 0.0 else r
    r = -r if y < 0.0 else r
    return _PI if r <= -_PI else r


@njit(cache=True, inline="always", error_model="numpy")
def _angles_from_abcd(a, b, c, d, eps, off, rev):  # noqa: ANN001, ANN201
    """Regular-case angles (output order) from the permuted quaternion ``(a, b, c, d)``.

    In the extrinsic form ``q = q_k(θ3) q_j(θ2) q_i(θ1)`` of a proper sequence,
    ``a + ib = cos(θ2/2) e^{i(θ1+θ3)/2}`` and ``c + id = sin(θ2/2) e^{i(θ3-θ1)/2}``, so
    ``θ1 = arg((a+ib)(c-id))`` and ``θ3 = arg((a+ib)(c+id))``; Tait–Bryan sequences reach
    this form by a 90° change of the last axis (``off = π/2``, ``eps`` = permutation sign).
    """
    mid = 2.0 * _atan2(math.sqrt(c * c + d * d), math.sqrt(a * a + b * b)) - off
    t1 = _atan2(b * c - a * d, a * c + b * d)
    t3 = _atan2(eps * (a * d + b * c), a * c - b * d)
    return (t3 if rev else t1), mid, (t1 if rev else t3)


@njit(cache=True, inline="always", error_model="numpy")
def _first_at_lock(a, b, c, d, eps, rev, at_zero):  # noqa: ANN001, ANN201
    """First angle (output order) at gimbal lock when the third one is set to 0."""
    if at_zero:  # only θ1 + θ3 = 2 arg(a + ib) is defined
        return _atan2(eps * 2.0 * a * b if rev else 2.0 * a * b, a * a - b * b)
    # only θ3 − θ1 = 2 arg(c + id) is defined
    return _atan2(eps * 2.0 * c * d if rev else -2.0 * c * d, c * c - d * d)


@njit(cache=True, error_model="numpy")
def euler_zyx_from_quat(w, x, y, z):  # noqa: ANN001, ANN201
    """Intrinsic Z-Y-X angles ``(yaw, pitch, roll)`` (rad) of unit ``q``; scalar numba kernel.

    ``R(q) = Rz(yaw) Ry(pitch) Rx(roll)`` (thesis 2.14, corrected: ``roll = atan2(2(wx + yz),
    w² − x² − y² + z²)``, ``yaw = atan2(2(wz + xy), w² + x² − y² − z²)``; pitch by the
    Bernardes–Viollet form, accurate near ±π/2). Within :data:`GIMBAL_TOL` of ``|pitch| = π/2``
    roll is set to 0 and yaw carries the rotation, silently. No input checks.

    Parameters
    ----------
    w, x, y, z : float
        Unit quaternion, scalar first.

    Returns
    -------
    tuple of 3 float
        ``(yaw, pitch, roll)``, rad.
    """
    a = w - y
    b = x + z
    c = y + w
    d = z - x
    yaw, pitch, roll = _angles_from_abcd(a, b, c, d, 1.0, _PIO2, True)
    mid = pitch + _PIO2  # same test as the batch kernel
    if mid <= GIMBAL_TOL or mid >= _PI - GIMBAL_TOL:
        yaw = _first_at_lock(a, b, c, d, 1.0, True, mid <= GIMBAL_TOL)
        roll = 0.0
    return yaw, pitch, roll


@njit(cache=True, error_model="numpy")
def quat_from_euler_zyx(yaw, pitch, roll):  # noqa: ANN001, ANN201
    """Unit quaternion ``(w, x, y, z)``, ``w ≥ 0``, of ``Rz(yaw) Ry(pitch) Rx(roll)``; scalar.

    ``q = q_z(yaw) ⊗ q_y(pitch) ⊗ q_x(roll)``, angles in rad. No input checks.

    Parameters
    ----------
    yaw, pitch, roll : float
        Angles, rad.

    Returns
    -------
    tuple of 4 float
    """
    cy = math.cos(0.5 * yaw)
    sy = math.sin(0.5 * yaw)
    cp = math.cos(0.5 * pitch)
    sp = math.sin(0.5 * pitch)
    cr = math.cos(0.5 * roll)
    sr = math.sin(0.5 * roll)
    w = cy * cp * cr + sy * sp * sr
    x = cy * cp * sr - sy * sp * cr
    y = cy * sp * cr + sy * cp * sr
    z = sy * cp * cr - cy * sp * sr
    if w < 0.0:
        return -w, -x, -y, -z
    return w, x, y, z


@njit(cache=True, inline="always", error_model="numpy")
def _quat_from_three(h0, h1, h2, ax0, ax1, ax2):  # noqa: ANN001, ANN201
    """``q_ax0(2 h0) ⊗ q_ax1(2 h1) ⊗ q_ax2(2 h2)`` (half angles), canonical ``w ≥ 0``."""
    c = math.cos(h0)
    s = math.sin(h0)
    pw, px, py, pz = c, (s if ax0 == 0 else 0.0), (s if ax0 == 1 else 0.0), (s if ax0 == 2 else 0.0)
    c = math.cos(h1)
    s = math.sin(h1)
    pw, px, py, pz = qmul(
        pw,
        px,
        py,
        pz,
        c,
        (s if ax1 == 0 else 0.0),
        (s if ax1 == 1 else 0.0),
        (s if ax1 == 2 else 0.0),
    )
    c = math.cos(h2)
    s = math.sin(h2)
    pw, px, py, pz = qmul(
        pw,
        px,
        py,
        pz,
        c,
        (s if ax2 == 0 else 0.0),
        (s if ax2 == 1 else 0.0),
        (s if ax2 == 2 else 0.0),
    )
    if pw < 0.0:
        return -pw, -px, -py, -pz
    return pw, px, py, pz


# --------------------------------------------------------------------------------------------
# batch kernels (unchecked; C-contiguous input, flat indexing so the main loop vectorises)
# --------------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy")
def _euler_from_quat_impl(qf, m, eps, off, rev, tol, unit_atol, of, lock):  # noqa: ANN001, ANN201, PLR0913
    """Angles into ``of`` (3N,: the (N, 3) result flat), the lock mask into ``lock`` (N,);
    returns the number locked and the number with ``| |q| − 1 | > unit_atol`` (``qf``: the
    (N, 4) quaternions flat). Allocates nothing (:mod:`poise._native` can run it)."""
    n = lock.shape[0]
    lo = max(1.0 - unit_atol, 0.0) ** 2  # unit_atol = inf: no check
    hi = (1.0 + unit_atol) ** 2
    m00, m01, m02, m03 = m[0, 0], m[0, 1], m[0, 2], m[0, 3]
    m10, m11, m12, m13 = m[1, 0], m[1, 1], m[1, 2], m[1, 3]
    m20, m21, m22, m23 = m[2, 0], m[2, 1], m[2, 2], m[2, 3]
    m30, m31, m32, m33 = m[3, 0], m[3, 1], m[3, 2], m[3, 3]
    n_lock = 0
    n_bad = 0
    for i in range(n):  # branch-free: vectorises
        w = qf[4 * i]
        x = qf[4 * i + 1]
        y = qf[4 * i + 2]
        z = qf[4 * i + 3]
        n2 = w * w + x * x + y * y + z * z
        n_bad += (n2 < lo) | (n2 > hi)
        a = m00 * w + m01 * x + m02 * y + m03 * z
        b = m10 * w + m11 * x + m12 * y + m13 * z
        c = m20 * w + m21 * x + m22 * y + m23 * z
        d = m30 * w + m31 * x + m32 * y + m33 * z
        e0, e1, e2 = _angles_from_abcd(a, b, c, d, eps, off, rev)
        mid = e1 + off  # in [0, π]
        locked = (mid <= tol) | (mid >= _PI - tol)
        lock[i] = locked
        n_lock += locked
        of[3 * i] = e0
        of[3 * i + 1] = e1
        of[3 * i + 2] = e2
    if n_lock > 0:
        for i in range(n):
            if lock[i]:
                w, x, y, z = qf[4 * i], qf[4 * i + 1], qf[4 * i + 2], qf[4 * i + 3]
                a = m00 * w + m01 * x + m02 * y + m03 * z
                b = m10 * w + m11 * x + m12 * y + m13 * z
                c = m20 * w + m21 * x + m22 * y + m23 * z
                d = m30 * w + m31 * x + m32 * y + m33 * z
                of[3 * i] = _first_at_lock(a, b, c, d, eps, rev, of[3 * i + 1] + off <= tol)
                of[3 * i + 2] = 0.0
    return n_lock, n_bad


@njit(cache=True, error_model="numpy")
def _quat_from_euler_impl(ang, ax0, ax1, ax2, c0, c1, c2):  # noqa: ANN001, ANN201
    n = ang.shape[0]
    af = ang.reshape(-1)
    out = np.empty((n, 4))
    of = out.reshape(-1)
    for i in range(n):
        w, x, y, z = _quat_from_three(
            0.5 * af[3 * i + c0], 0.5 * af[3 * i + c1], 0.5 * af[3 * i + c2], ax0, ax1, ax2
        )
        of[4 * i] = w
        of[4 * i + 1] = x
        of[4 * i + 2] = y
        of[4 * i + 3] = z
    return out


@njit(cache=True, error_model="numpy")
def _matrix_from_euler_impl(ang, ax0, ax1, ax2, c0, c1, c2):  # noqa: ANN001, ANN201
    n = ang.shape[0]
    out = np.empty((n, 3, 3))
    for i in range(n):
        w, x, y, z = _quat_from_three(
            0.5 * ang[i, c0], 0.5 * ang[i, c1], 0.5 * ang[i, c2], ax0, ax1, ax2
        )
        qmatrix_into(w, x, y, z, out[i])
    return out
