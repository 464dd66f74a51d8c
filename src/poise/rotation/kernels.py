"""Scalar numba kernels for rotations, for use inside other numba kernels.

These work on unpacked scalars and return tuples, so they compile to straight-line code with
no allocation; the vectorised, checked public functions in :mod:`poise.rotation` loop over
them. They do no input checking. Quaternions are ``(w, x, y, z)``, Hamilton product, and map
body vectors to the Earth frame (see :mod:`poise.conventions`).

Use from your own kernel::

    from numba import njit
    from poise.rotation.kernels import qmul, qrot

    @njit
    def my_kernel(q, v):
        w, x, y, z = qmul(q[0], q[1], q[2], q[3], 1.0, 0.0, 0.0, 0.0)
        return qrot(w, x, y, z, v[0], v[1], v[2])
"""

from __future__ import annotations

import math

from poise._jit import njit

__all__ = [
    "qmul",
    "qconj",
    "qnormalize",
    "qrot",
    "qrot_inv",
    "qexp_rotvec",
    "qlog_rotvec",
    "qmatrix_into",
    "quat_from_matrix_rows",
]

_SMALL = 1e-8


@njit(cache=True, inline="always")
def qmul(aw, ax, ay, az, bw, bx, by, bz):  # noqa: ANN001, ANN201
    """Hamilton product ``a ⊗ b`` (thesis eq. 2.13) as a 4-tuple.

    Parameters
    ----------
    aw, ax, ay, az : float
        The left factor ``a``.
    bw, bx, by, bz : float
        The right factor ``b``.

    Returns
    -------
    tuple of 4 float
    """
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


@njit(cache=True, inline="always")
def qconj(w, x, y, z):  # noqa: ANN001, ANN201
    """Conjugate ``q*`` (thesis eq. 2.11).

    Parameters
    ----------
    w, x, y, z : float
        The quaternion, scalar first.

    Returns
    -------
    tuple of 4 float
    """
    return w, -x, -y, -z


@njit(cache=True, inline="always")
def qnormalize(w, x, y, z):  # noqa: ANN001, ANN201
    """Unit quaternion in the direction of ``(w, x, y, z)``; identity for a zero input.

    Parameters
    ----------
    w, x, y, z : float
        The quaternion, scalar first (any norm).

    Returns
    -------
    tuple of 4 float
    """
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if n == 0.0:
        return 1.0, 0.0, 0.0, 0.0
    return w / n, x / n, y / n, z / n


@njit(cache=True, inline="always")
def qrot(w, x, y, z, vx, vy, vz):  # noqa: ANN001, ANN201
    """Rotate ``v`` by unit ``q``: ``q ⊗ v ⊗ q*`` (body → Earth), as a 3-tuple.

    Parameters
    ----------
    w, x, y, z : float
        Unit quaternion, scalar first.
    vx, vy, vz : float
        Vector in the body frame (any unit).

    Returns
    -------
    tuple of 3 float
        The vector in the Earth frame (same unit).
    """
    # t = 2 (q_v × v); v' = v + w t + q_v × t
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    )


@njit(cache=True, inline="always")
def qrot_inv(w, x, y, z, vx, vy, vz):  # noqa: ANN001, ANN201
    """Rotate ``v`` by ``q*``: ``q* ⊗ v ⊗ q`` (Earth → body), as a 3-tuple.

    Parameters
    ----------
    w, x, y, z : float
        Unit quaternion, scalar first.
    vx, vy, vz : float
        Vector in the Earth frame (any unit).

    Returns
    -------
    tuple of 3 float
        The vector in the body frame (same unit).
    """
    return qrot(w, -x, -y, -z, vx, vy, vz)


@njit(cache=True, inline="always")
def qexp_rotvec(rx, ry, rz):  # noqa: ANN001, ANN201
    """Unit quaternion of the rotation vector ``r`` (rad): ``(cos(|r|/2), r̂ sin(|r|/2))``.

    Uses the Taylor series of ``sin(θ/2)/θ`` below 1e-8 rad so it is exact to rounding at zero.

    Parameters
    ----------
    rx, ry, rz : float
        Rotation vector, rad.

    Returns
    -------
    tuple of 4 float
    """
    th2 = rx * rx + ry * ry + rz * rz
    th = math.sqrt(th2)
    if th < _SMALL:
        c = 1.0 - th2 / 8.0
        s = 0.5 - th2 / 48.0
    else:
        c = math.cos(0.5 * th)
        s = math.sin(0.5 * th) / th
    return c, s * rx, s * ry, s * rz


@njit(cache=True, inline="always")
def qlog_rotvec(w, x, y, z):  # noqa: ANN001, ANN201
    """Rotation vector (rad) of unit ``q``, angle in ``[0, π]`` (``q`` and ``-q`` agree).

    Parameters
    ----------
    w, x, y, z : float
        Unit quaternion, scalar first.

    Returns
    -------
    tuple of 3 float
        Rotation vector, rad.
    """
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    vn = math.sqrt(x * x + y * y + z * z)
    if vn < _SMALL:
        # angle = 2 atan2(vn, w) ≈ 2 vn / w; r = angle * v / vn
        k = 2.0 / w if w > 0.0 else 0.0
        return k * x, k * y, k * z
    k = 2.0 * math.atan2(vn, w) / vn
    return k * x, k * y, k * z


@njit(cache=True, inline="always")
def qmatrix_into(w, x, y, z, out):  # noqa: ANN001, ANN201
    """Write ``R(q)`` (3, 3) of unit ``q`` into ``out``; ``v_E = R v_B``.

    Parameters
    ----------
    w, x, y, z : float
        Unit quaternion, scalar first.
    out : ndarray, shape (3, 3)
        Written in place.
    """
    xx = x * x
    yy = y * y
    zz = z * z
    xy = x * y
    xz = x * z
    yz = y * z
    wx = w * x
    wy = w * y
    wz = w * z
    out[0, 0] = 1.0 - 2.0 * (yy + zz)
    out[0, 1] = 2.0 * (xy - wz)
    out[0, 2] = 2.0 * (xz + wy)
    out[1, 0] = 2.0 * (xy + wz)
    out[1, 1] = 1.0 - 2.0 * (xx + zz)
    out[1, 2] = 2.0 * (yz - wx)
    out[2, 0] = 2.0 * (xz - wy)
    out[2, 1] = 2.0 * (yz + wx)
    out[2, 2] = 1.0 - 2.0 * (xx + yy)


@njit(cache=True, inline="always")
def quat_from_matrix_rows(m00, m01, m02, m10, m11, m12, m20, m21, m22):  # noqa: ANN001, ANN201
    """Unit quaternion (w ≥ 0) of a rotation matrix, by Shepperd's method.

    Picks the largest of ``trace, m00, m11, m22`` as the pivot so no division is by a small
    number; robust for every rotation including 180° turns. Normalises the result.

    Parameters
    ----------
    m00, m01, m02, m10, m11, m12, m20, m21, m22 : float
        The rotation matrix by rows (``v_E = M v_B``).

    Returns
    -------
    tuple of 4 float
    """
    tr = m00 + m11 + m22
    if tr >= m00 and tr >= m11 and tr >= m22:
        s = 2.0 * math.sqrt(1.0 + tr)
        w = 0.25 * s
        x = (m21 - m12) / s
        y = (m02 - m20) / s
        z = (m10 - m01) / s
    elif m00 >= m11 and m00 >= m22:
        s = 2.0 * math.sqrt(max(1.0 + m00 - m11 - m22, 0.0) + 1e-300)
        w = (m21 - m12) / s
        x = 0.25 * s
        y = (m01 + m10) / s
        z = (m02 + m20) / s
    elif m11 >= m22:
        s = 2.0 * math.sqrt(max(1.0 + m11 - m00 - m22, 0.0) + 1e-300)
        w = (m02 - m20) / s
        x = (m01 + m10) / s
        y = 0.25 * s
        z = (m12 + m21) / s
    else:
        s = 2.0 * math.sqrt(max(1.0 + m22 - m00 - m11, 0.0) + 1e-300)
        w = (m10 - m01) / s
        x = (m02 + m20) / s
        y = (m12 + m21) / s
        z = 0.25 * s
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    return qnormalize(w, x, y, z)
