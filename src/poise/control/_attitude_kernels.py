r"""numba kernels of three-axis attitude control (see :mod:`poise.control.attitude3d`).

Pure functions on arrays, callable from other ``@njit`` code (the platform twin's compiled
loop). No input checks: the classes in :mod:`poise.control.attitude3d`,
:mod:`poise.control.slew` and :mod:`poise.control.momentum` check and call them.

Conventions (:mod:`poise.conventions`): quaternions ``[w, x, y, z]``, Hamilton product, body to
Earth. The attitude error is the body-frame rotation vector ``δθ`` with

.. math::

    q = q_{ref} \otimes \exp(\delta\theta / 2), \qquad
    \delta q = q_{ref}^{*} \otimes q, \qquad \delta\theta = 2 \log \delta q,

the same error state as :meth:`poise.plants.air_bearing.AirBearingPlatform.linearize`, taken
the short way (``|δθ| ≤ π``: ``δq`` and ``−δq`` give the same ``δθ``). The reference rate
``ω_ref`` and acceleration ``ω̇_ref`` are given in the *reference* body frame and are brought
into the actual body frame by ``δq*`` before they are compared with the gyro rate.

Sign of the actuators: a wheel's motor torque ``τ_m,i`` pushes the body with ``−a_i τ_m,i``;
a body torque ``τ_b`` is made by ``τ_m = −A⁺ τ_b`` (:func:`distribute_impl`,
:meth:`poise.plants.wheel_array.WheelArray.distribute`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from poise._jit import njit
from poise.rotation.kernels import qexp_rotvec, qlog_rotvec, qmul, qrot_inv

Array = NDArray[np.float64]


@njit(cache=True)
def quat_error_impl(q: Array, q_ref: Array) -> Array:
    """Body-frame error rotation vector ``δθ`` (rad, shape (3,)) of ``q`` relative to ``q_ref``.

    ``δq = q_ref* ⊗ q``, ``δθ = 2 log δq`` with the angle in ``[0, π]`` (the short way).
    """
    dw, dx, dy, dz = qmul(q_ref[0], -q_ref[1], -q_ref[2], -q_ref[3], q[0], q[1], q[2], q[3])
    rx, ry, rz = qlog_rotvec(dw, dx, dy, dz)
    out = np.empty(3)
    out[0] = rx
    out[1] = ry
    out[2] = rz
    return out


@njit(cache=True)
def pd_torque_impl(
    q: Array,
    w: Array,
    q_ref: Array,
    w_ref: Array,
    wdot_ref: Array,
    h_body: Array,
    jt: Array,
    kp: Array,
    kd: Array,
    out: Array,
) -> None:
    r"""Quaternion-error PD body torque with gyroscopic compensation and feedforward (N·m).

    .. math::

        \tau_b = -K_p\,\delta\theta - K_d\,(\omega - \omega_r)
            + \omega \times (J\omega + h) + J\,\dot\omega_r,
        \qquad \omega_r = \delta q^{*}\,\omega_{ref}\,\delta q,\;
        \dot\omega_r = \delta q^{*}\,\dot\omega_{ref}\,\delta q

    Parameters
    ----------
    q, q_ref : ndarray, shape (4,)
        Attitude and reference attitude (unit, body to Earth).
    w : ndarray, shape (3,)
        Body rate in rad/s, body frame.
    w_ref, wdot_ref : ndarray, shape (3,)
        Reference rate (rad/s) and acceleration (rad/s²), reference body frame.
    h_body : ndarray, shape (3,)
        Wheel momentum ``A I_w Ω`` in N·m·s, body frame (``Ω`` relative to the body).
    jt : ndarray, shape (3, 3)
        Inertia ``J`` in kg·m² (the plant's, wheels held rigid). With it ``Jω + h`` is the total
        momentum ``H`` exactly; the feedforward ``J ω̇_r`` is then ``A I_w Aᵀ ω̇_r`` larger than
        the ``J_s ω̇_r`` the body needs (2e-4 relative on the preset).
    kp, kd : ndarray, shape (3,)
        Per-axis gains in N·m/rad and N·m·s/rad (body axes).
    out : ndarray, shape (3,)
        Written with the body torque command ``τ_b`` in N·m.

    Notes
    -----
    With ``τ_b = −A τ_m`` the plant's body equation is ``J_s ω̇ = τ_b − ω × H + …``, so the
    compensation term cancels the gyroscopic torque and, for small errors, each axis is the
    double integrator ``J_ii δθ̈ = −K_p δθ − K_d δθ̇``.
    """
    dw, dx, dy, dz = qmul(q_ref[0], -q_ref[1], -q_ref[2], -q_ref[3], q[0], q[1], q[2], q[3])
    ex, ey, ez = qlog_rotvec(dw, dx, dy, dz)
    rx, ry, rz = qrot_inv(dw, dx, dy, dz, w_ref[0], w_ref[1], w_ref[2])
    ax, ay, az = qrot_inv(dw, dx, dy, dz, wdot_ref[0], wdot_ref[1], wdot_ref[2])
    wx, wy, wz = w[0], w[1], w[2]
    hx = jt[0, 0] * wx + jt[0, 1] * wy + jt[0, 2] * wz + h_body[0]
    hy = jt[1, 0] * wx + jt[1, 1] * wy + jt[1, 2] * wz + h_body[1]
    hz = jt[2, 0] * wx + jt[2, 1] * wy + jt[2, 2] * wz + h_body[2]
    out[0] = -kp[0] * ex - kd[0] * (wx - rx) + (wy * hz - wz * hy)
    out[1] = -kp[1] * ey - kd[1] * (wy - ry) + (wz * hx - wx * hz)
    out[2] = -kp[2] * ez - kd[2] * (wz - rz) + (wx * hy - wy * hx)
    out[0] += jt[0, 0] * ax + jt[0, 1] * ay + jt[0, 2] * az
    out[1] += jt[1, 0] * ax + jt[1, 1] * ay + jt[1, 2] * az
    out[2] += jt[2, 0] * ax + jt[2, 1] * ay + jt[2, 2] * az


@njit(cache=True)
def distribute_impl(tau_b: Array, alloc: Array, out: Array) -> None:
    """Wheel motor torques ``τ_m = alloc τ_b`` (N·m), with ``alloc = −A⁺`` of shape (n, 3)."""
    for i in range(alloc.shape[0]):
        out[i] = alloc[i, 0] * tau_b[0] + alloc[i, 1] * tau_b[1] + alloc[i, 2] * tau_b[2]


@njit(cache=True)
def slew_profile_impl(
    t: float, angle: float, acc_max: float, rate_max: float
) -> tuple[float, float, float]:
    r"""Rest-to-rest angle profile ``(θ, θ̇, θ̈)`` at time ``t`` (s) for a turn ``angle ≥ 0``.

    Trapezoidal rate: accelerate at ``a = acc_max`` to ``ω_p = min(rate_max, √(a θ_f))``, coast,
    decelerate; with ``t_a = ω_p / a`` and ``t_c = θ_f / ω_p − t_a`` (zero for the triangle),
    the duration is ``T = 2 t_a + t_c``. Before 0: at rest at 0; after ``T``: at rest at
    ``θ_f``.
    """
    if angle <= 0.0 or t <= 0.0:
        return 0.0, 0.0, 0.0
    wp = min(rate_max, math.sqrt(acc_max * angle))
    ta = wp / acc_max
    tc = angle / wp - ta
    if tc < 0.0:
        tc = 0.0
    tf = 2.0 * ta + tc
    if t >= tf:
        return angle, 0.0, 0.0
    if t < ta:
        return 0.5 * acc_max * t * t, acc_max * t, acc_max
    if t < ta + tc:
        return 0.5 * acc_max * ta * ta + wp * (t - ta), wp, 0.0
    s = tf - t
    return angle - 0.5 * acc_max * s * s, acc_max * s, -acc_max


@njit(cache=True)
def slew_reference_impl(
    t: float,
    q0: Array,
    axis: Array,
    angle: float,
    acc_max: float,
    rate_max: float,
    out_q: Array,
    out_w: Array,
    out_wdot: Array,
) -> None:
    r"""Eigen-axis rest-to-rest reference at time ``t`` (s).

    .. math::

        q_{ref}(t) = q_0 \otimes \exp(\hat e\,\theta(t)/2), \qquad
        \omega_{ref} = \hat e\,\dot\theta, \qquad \dot\omega_{ref} = \hat e\,\ddot\theta

    with ``θ(t)`` from :func:`slew_profile_impl`. ``axis`` is the unit eigen-axis ``ê`` in the
    body frame (the same at ``q_0`` and along the whole turn); a negative ``angle`` turns the
    other way about it. Rates in rad/s and rad/s², body (= reference) frame.
    """
    sgn = 1.0
    mag = angle
    if angle < 0.0:
        sgn = -1.0
        mag = -angle
    th, thd, thdd = slew_profile_impl(t, mag, acc_max, rate_max)
    th *= sgn
    thd *= sgn
    thdd *= sgn
    ew, ex, ey, ez = qexp_rotvec(axis[0] * th, axis[1] * th, axis[2] * th)
    rw, rx, ry, rz = qmul(q0[0], q0[1], q0[2], q0[3], ew, ex, ey, ez)
    out_q[0] = rw
    out_q[1] = rx
    out_q[2] = ry
    out_q[3] = rz
    for k in range(3):
        out_w[k] = axis[k] * thd
        out_wdot[k] = axis[k] * thdd


@njit(cache=True)
def lqr_error_state_impl(
    x: Array, q_ref: Array, w_ref: Array, speed_ref: Array, out: Array
) -> None:
    """The LQR error state ``[δθ, ω − ω_r, Ω − Ω_ref]`` (shape (6 + n,)) of a plant state ``x``.

    ``x = [q (4), ω (3), Ω (n)]`` as in :mod:`poise.plants.air_bearing`; ``ω_r`` is ``w_ref``
    (reference body frame) brought into the body frame; ``speed_ref`` (n,) in rad/s.
    """
    dw, dx, dy, dz = qmul(q_ref[0], -q_ref[1], -q_ref[2], -q_ref[3], x[0], x[1], x[2], x[3])
    ex, ey, ez = qlog_rotvec(dw, dx, dy, dz)
    rx, ry, rz = qrot_inv(dw, dx, dy, dz, w_ref[0], w_ref[1], w_ref[2])
    out[0] = ex
    out[1] = ey
    out[2] = ez
    out[3] = x[4] - rx
    out[4] = x[5] - ry
    out[5] = x[6] - rz
    for i in range(speed_ref.shape[0]):
        out[6 + i] = x[7 + i] - speed_ref[i]


@njit(cache=True)
def lqr_apply_impl(gain: Array, x_err: Array, out: Array) -> None:
    """State feedback ``u = −K x_err``: ``gain`` (m, s), ``x_err`` (s,), ``out`` (m,)."""
    for i in range(gain.shape[0]):
        acc = 0.0
        for j in range(gain.shape[1]):
            acc += gain[i, j] * x_err[j]
        out[i] = -acc


@njit(cache=True)
def magnetic_unload_impl(
    b_body: Array, dh: Array, gain: float, max_dipole: Array, out: Array
) -> None:
    r"""Cross-product unloading dipole ``m = k (B × Δh) / |B|²`` (A·m², body frame).

    ``Δh`` (N·m·s, body frame) is the change of momentum wanted (``h_target − h_wheels``) and
    ``k`` (1/s) the gain; the torque ``m × B = k (Δh − B̂ (B̂·Δh))`` is ``k Δh`` less its
    component along ``B``, which a magnetorquer cannot make. The dipole is scaled down as a
    whole (direction kept) until every axis is within ``max_dipole`` (3,). A zero field gives a
    zero dipole.
    """
    b2 = b_body[0] * b_body[0] + b_body[1] * b_body[1] + b_body[2] * b_body[2]
    if b2 <= 0.0:
        out[0] = 0.0
        out[1] = 0.0
        out[2] = 0.0
        return
    c = gain / b2
    out[0] = c * (b_body[1] * dh[2] - b_body[2] * dh[1])
    out[1] = c * (b_body[2] * dh[0] - b_body[0] * dh[2])
    out[2] = c * (b_body[0] * dh[1] - b_body[1] * dh[0])
    scale = 1.0
    for k in range(3):
        a = abs(out[k])
        if a > max_dipole[k] and a > 0.0:
            scale = min(scale, max_dipole[k] / a)
    for k in range(3):
        out[k] *= scale


@njit(cache=True)
def desaturation_torque_impl(dh: Array, gain: float, torque_max: float, out: Array) -> None:
    """External (thruster) torque ``τ = k Δh`` (N·m) that moves the momentum by ``Δh``.

    Limited in magnitude to ``torque_max`` (direction kept). The wheels, holding the attitude,
    take ``−τ`` into their momentum: ``ḣ_wheels ≈ τ`` at rest.
    """
    n = 0.0
    for k in range(3):
        out[k] = gain * dh[k]
        n += out[k] * out[k]
    n = math.sqrt(n)
    if n > torque_max and n > 0.0:
        s = torque_max / n
        for k in range(3):
            out[k] *= s
