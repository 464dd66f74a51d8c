"""numba kernels of :mod:`poise.rotation.kinematics` (gyro integration); pure functions on arrays.

The checked public functions, their docstrings and the method descriptions are in
``kinematics``; the closed forms are explained next to each kernel.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from poise._jit import njit
from poise.rotation.kernels import qexp_rotvec, qmul

Array = NDArray[np.float64]

_TWO_PI = 2.0 * math.pi


# --------------------------------------------------------------------------------------------
# scalar kernels: Z-Y-X Euler angles [yaw, pitch, roll] <-> quaternion
# --------------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def _zyx_to_quat(yaw, pitch, roll):  # noqa: ANN001, ANN201
    """``qz(yaw) ⊗ qy(pitch) ⊗ qx(roll)``, i.e. ``R = Rz Ry Rx``, as a 4-tuple."""
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


@njit(cache=True, inline="always")
def _quat_to_zyx(w, x, y, z, roll_hint):  # noqa: ANN001, ANN201
    """Z-Y-X angles ``(yaw, pitch, roll)`` of unit ``q``; at gimbal lock roll = ``roll_hint``."""
    r20 = 2.0 * (x * z - w * y)
    r21 = 2.0 * (y * z + w * x)
    r22 = 1.0 - 2.0 * (x * x + y * y)
    c2 = r21 * r21 + r22 * r22  # cos²(pitch)
    pitch = math.atan2(-r20, math.sqrt(c2))
    if c2 > 1e-18:
        return (
            math.atan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z)),
            pitch,
            math.atan2(r21, r22),
        )
    # only yaw ∓ roll is defined: keep roll, solve for yaw from R01, R02
    r01 = 2.0 * (x * y - w * z)
    r02 = 2.0 * (x * z + w * y)
    if r20 < 0.0:  # pitch = +π/2: R01 = sin(roll − yaw), R02 = cos(roll − yaw)
        return roll_hint - math.atan2(r01, r02), pitch, roll_hint
    return math.atan2(-r01, -r02) - roll_hint, pitch, roll_hint  # pitch = −π/2


@njit(cache=True, inline="always")
def _unwrap_near(a, ref):  # noqa: ANN001, ANN201
    """``a + 2πm`` with the integer ``m`` that brings it closest to ``ref``."""
    return a + _TWO_PI * math.floor((ref - a) / _TWO_PI + 0.5)


# --------------------------------------------------------------------------------------------
# integration kernels (unchecked). dt has length N or 1 (then it is used for every sample).
# --------------------------------------------------------------------------------------------
@njit(cache=True)
def _quat_exact_impl(gyr: Array, dt: Array, q0: Array) -> Array:
    n = gyr.shape[0]
    out = np.empty((n, 4))
    sd = 0 if dt.shape[0] == 1 else 1
    w, x, y, z = q0[0], q0[1], q0[2], q0[3]
    for i in range(n):
        h = dt[i * sd]
        dw, dx, dy, dz = qexp_rotvec(gyr[i, 0] * h, gyr[i, 1] * h, gyr[i, 2] * h)
        w, x, y, z = qmul(w, x, y, z, dw, dx, dy, dz)
        # cheap renormalisation (first order in the rounding drift, no sqrt / division)
        k = 1.5 - 0.5 * (w * w + x * x + y * y + z * z)
        w, x, y, z = k * w, k * x, k * y, k * z
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = w, x, y, z
    return out


@njit(cache=True)
def _quat_first_order_impl(gyr: Array, dt: Array, q0: Array) -> Array:
    n = gyr.shape[0]
    out = np.empty((n, 4))
    sd = 0 if dt.shape[0] == 1 else 1
    w, x, y, z = q0[0], q0[1], q0[2], q0[3]
    for i in range(n):
        hh = 0.5 * dt[i * sd]
        # q + ½ dt q ⊗ (0, ω) = q ⊗ (1, ½ dt ω)
        w, x, y, z = qmul(w, x, y, z, 1.0, gyr[i, 0] * hh, gyr[i, 1] * hh, gyr[i, 2] * hh)
        k = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
        w, x, y, z = k * w, k * x, k * y, k * z
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = w, x, y, z
    return out


@njit(cache=True, inline="always")
def _polar_newton(r00, r01, r02, r10, r11, r12, r20, r21, r22):  # noqa: ANN001, ANN201, PLR0913
    """Orthogonal polar factor by Newton's iteration ``R ← ½ (R + R⁻ᵀ)`` (quadratic)."""
    for _ in range(12):
        c00 = r11 * r22 - r12 * r21
        c01 = r12 * r20 - r10 * r22
        c02 = r10 * r21 - r11 * r20
        c10 = r02 * r21 - r01 * r22
        c11 = r00 * r22 - r02 * r20
        c12 = r01 * r20 - r00 * r21
        c20 = r01 * r12 - r02 * r11
        c21 = r02 * r10 - r00 * r12
        c22 = r00 * r11 - r01 * r10
        g = 0.5 / (r00 * c00 + r01 * c01 + r02 * c02)  # R⁻ᵀ = cofactor matrix / det
        n00, n01, n02 = 0.5 * r00 + g * c00, 0.5 * r01 + g * c01, 0.5 * r02 + g * c02
        n10, n11, n12 = 0.5 * r10 + g * c10, 0.5 * r11 + g * c11, 0.5 * r12 + g * c12
        n20, n21, n22 = 0.5 * r20 + g * c20, 0.5 * r21 + g * c21, 0.5 * r22 + g * c22
        step = max(abs(n00 - r00), abs(n01 - r01), abs(n02 - r02), abs(n10 - r10), abs(n11 - r11))
        step = max(step, abs(n12 - r12), abs(n20 - r20), abs(n21 - r21), abs(n22 - r22))
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = n00, n01, n02, n10, n11, n12, n20, n21, n22
        if step < 1e-8:  # the remaining error is ~ step² / 2 < 1e-16
            break
    return r00, r01, r02, r10, r11, r12, r20, r21, r22


@njit(cache=True, inline="always")
def _row_step(u0, u1, u2, ax, ay, az):  # noqa: ANN001, ANN201
    """One row ``u`` of ``R`` times ``I + [a×]``: ``u + u [a×] = u + u × a``, as a 3-tuple."""
    return u0 + az * u1 - ay * u2, u1 - az * u0 + ax * u2, u2 + ay * u0 - ax * u1


#: With re-orthonormalisation every step, the closed-form step is used and the polar factor
#: is recomputed only every this many steps, to remove the accumulated rounding (~1e-14).
_DCM_ROUNDING_PERIOD = 256


@njit(cache=True, inline="always")
def _row_times(u0, u1, u2, m00, m01, m02, m10, m11, m12, m20, m21, m22):  # noqa: ANN001, ANN201, PLR0913
    """Row ``u`` times the 3×3 matrix ``m``, as a 3-tuple."""
    return (
        u0 * m00 + u1 * m10 + u2 * m20,
        u0 * m01 + u1 * m11 + u2 * m21,
        u0 * m02 + u1 * m12 + u2 * m22,
    )


@njit(cache=True)
def _dcm_polar_every_step_impl(gyr: Array, dt: Array, m0: Array) -> Array:
    """``_dcm_impl`` with ``every = 1`` in closed form.

    For orthogonal ``R``, the polar factor of ``R (I + [a×])`` is ``R U`` with ``U`` the polar
    factor of ``I + [a×]``: the rotation about ``a`` by ``atan |a|``,
    ``U = I + c [a×] + k [a×]²`` with ``r = √(1 + |a|²)``, ``c = 1/r``, ``k = 1/(r (r + 1))``
    (stable at ``a = 0``). Same result as a Newton polar step every step, to rounding.
    """
    n = gyr.shape[0]
    out = np.empty((n, 3, 3))
    sd = 0 if dt.shape[0] == 1 else 1
    r00, r01, r02 = m0[0, 0], m0[0, 1], m0[0, 2]
    r10, r11, r12 = m0[1, 0], m0[1, 1], m0[1, 2]
    r20, r21, r22 = m0[2, 0], m0[2, 1], m0[2, 2]
    since = 0
    for i in range(n):
        h = dt[i * sd]
        ax, ay, az = gyr[i, 0] * h, gyr[i, 1] * h, gyr[i, 2] * h
        xx, yy, zz = ax * ax, ay * ay, az * az
        r = math.sqrt(1.0 + xx + yy + zz)
        c = 1.0 / r
        k = c / (r + 1.0)
        # U = I + c [a×] + k (a aᵀ − |a|² I)
        u00, u11, u22 = 1.0 - k * (yy + zz), 1.0 - k * (xx + zz), 1.0 - k * (xx + yy)
        kxy, kxz, kyz = k * ax * ay, k * ax * az, k * ay * az
        u01, u10 = kxy - c * az, kxy + c * az
        u02, u20 = kxz + c * ay, kxz - c * ay
        u12, u21 = kyz - c * ax, kyz + c * ax
        r00, r01, r02 = _row_times(r00, r01, r02, u00, u01, u02, u10, u11, u12, u20, u21, u22)
        r10, r11, r12 = _row_times(r10, r11, r12, u00, u01, u02, u10, u11, u12, u20, u21, u22)
        r20, r21, r22 = _row_times(r20, r21, r22, u00, u01, u02, u10, u11, u12, u20, u21, u22)
        since += 1
        if since == _DCM_ROUNDING_PERIOD:
            since = 0
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = _polar_newton(
                r00, r01, r02, r10, r11, r12, r20, r21, r22
            )
        out[i, 0, 0], out[i, 0, 1], out[i, 0, 2] = r00, r01, r02
        out[i, 1, 0], out[i, 1, 1], out[i, 1, 2] = r10, r11, r12
        out[i, 2, 0], out[i, 2, 1], out[i, 2, 2] = r20, r21, r22
    return out


@njit(cache=True)
def _dcm_impl(gyr: Array, dt: Array, m0: Array, every: int) -> Array:
    n = gyr.shape[0]
    out = np.empty((n, 3, 3))
    sd = 0 if dt.shape[0] == 1 else 1
    r00, r01, r02 = m0[0, 0], m0[0, 1], m0[0, 2]
    r10, r11, r12 = m0[1, 0], m0[1, 1], m0[1, 2]
    r20, r21, r22 = m0[2, 0], m0[2, 1], m0[2, 2]
    for i in range(n):
        h = dt[i * sd]
        ax, ay, az = gyr[i, 0] * h, gyr[i, 1] * h, gyr[i, 2] * h
        # R (I + [a×]), row by row
        r00, r01, r02 = _row_step(r00, r01, r02, ax, ay, az)
        r10, r11, r12 = _row_step(r10, r11, r12, ax, ay, az)
        r20, r21, r22 = _row_step(r20, r21, r22, ax, ay, az)
        if every > 0 and (i + 1) % every == 0:
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = _polar_newton(
                r00, r01, r02, r10, r11, r12, r20, r21, r22
            )
        out[i, 0, 0], out[i, 0, 1], out[i, 0, 2] = r00, r01, r02
        out[i, 1, 0], out[i, 1, 1], out[i, 1, 2] = r10, r11, r12
        out[i, 2, 0], out[i, 2, 1], out[i, 2, 2] = r20, r21, r22
    return out


@njit(cache=True)
def _euler_rates_impl(gyr: Array, dt: Array, a0: Array, sin_tol: float) -> tuple[Array, Array]:
    n = gyr.shape[0]
    out = np.empty((n, 3))
    flags = np.zeros(n, dtype=np.bool_)
    sd = 0 if dt.shape[0] == 1 else 1
    yaw, pitch, roll = a0[0], a0[1], a0[2]
    sp, cp = math.sin(pitch), math.cos(pitch)
    sr, cr = math.sin(roll), math.cos(roll)
    for i in range(n):
        h = dt[i * sd]
        wx, wy, wz = gyr[i, 0], gyr[i, 1], gyr[i, 2]
        singular = abs(cp) < sin_tol
        if not singular:
            t = sp / cp
            n_roll = roll + h * (wx + sr * t * wy + cr * t * wz)
            n_pitch = pitch + h * (cr * wy - sr * wz)
            n_yaw = yaw + h * (sr * wy + cr * wz) / cp
            n_cp = math.cos(n_pitch)
            singular = n_cp * cp <= 0.0  # the step jumped across the singularity
        if singular:
            # rates are unbounded here: take the exact rotation and re-read the angles
            qw, qx, qy, qz = _zyx_to_quat(yaw, pitch, roll)
            dw, dx, dy, dz = qexp_rotvec(wx * h, wy * h, wz * h)
            qw, qx, qy, qz = qmul(qw, qx, qy, qz, dw, dx, dy, dz)
            n_yaw, n_pitch, n_roll = _quat_to_zyx(qw, qx, qy, qz, roll)
            n_yaw = _unwrap_near(n_yaw, yaw)
            n_roll = _unwrap_near(n_roll, roll)
            n_cp = math.cos(n_pitch)
            flags[i] = True
        yaw, pitch, roll = n_yaw, n_pitch, n_roll
        sp, cp = math.sin(pitch), n_cp
        sr, cr = math.sin(roll), math.cos(roll)
        out[i, 0], out[i, 1], out[i, 2] = yaw, pitch, roll
    return out, flags


@njit(cache=True)
def _quat_from_zyx_impl(a: Array) -> Array:
    out = np.empty((a.shape[0], 4))
    for i in range(a.shape[0]):
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = _zyx_to_quat(a[i, 0], a[i, 1], a[i, 2])
    return out
