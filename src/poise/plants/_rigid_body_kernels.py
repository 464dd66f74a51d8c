r"""numba kernels of the air-bearing platform (see :mod:`poise.plants.air_bearing`).

State ``x = [q_w, q_x, q_y, q_z, ω_x, ω_y, ω_z, Ω_1 … Ω_n]``: the attitude quaternion (body to
Earth, ENU), the body rate in the body frame (rad/s) and the wheel speeds *relative to the body*
(rad/s). Inputs, held over a step: the wheel motor torques ``τ_m`` (N·m, one per wheel, after the
drive's limits), the magnetorquer dipole ``m`` in the body frame (A·m²) and an external torque
``τ_e`` in the body frame (N·m; thrusters, disturbances).

The geometry arrives as arrays so the kernels compile once for every platform:

- ``js_inv`` (3, 3): ``(J − A I_w Aᵀ)⁻¹``;
- ``jt`` (3, 3): ``J``, the inertia about the bearing centre with the wheels held rigid;
- ``axes`` (3, n): the wheel spin axes ``A`` (unit columns, body frame);
- ``wheel`` (4, n): rows ``I_w`` (kg·m²), viscous ``c_w`` (N·m·s/rad), Coulomb ``F_w`` (N·m),
  Coulomb smoothing speed ``ω_c`` (rad/s);
- ``env`` (8,): ``m r_x, m r_y, m r_z`` (kg·m, mass times centre-of-mass offset, body frame),
  ``g`` (m/s²), the lab field ``B_E`` (3, T, Earth frame), the bearing's viscous drag ``c_b``
  (N·m·s/rad).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from poise.rotation.kernels import qrot_inv

Array = NDArray[np.float64]

# env layout
_MRX, _MRY, _MRZ, _G, _BX, _BY, _BZ, _CB = range(8)
ENV_SIZE = 8
# wheel rows
_IW, _CV, _CC, _WC = range(4)


@numba.njit(cache=True)
def rhs_impl(
    x: Array,
    tau_m: Array,
    dipole: Array,
    tau_e: Array,
    js_inv: Array,
    jt: Array,
    axes: Array,
    wheel: Array,
    env: Array,
    out: Array,
) -> None:
    r"""Write ``ẋ = f(x, τ_m, m, τ_e)`` into ``out`` (shape ``(7 + n,)``).

    .. math::

        (J - A I_w A^T)\,\dot\omega &= \tau_g + m \times B_B + \tau_e - c_b\,\omega
            - A(\tau_m - f(\Omega)) - \omega \times (J\omega + A I_w \Omega) \\
        \dot\Omega &= I_w^{-1}(\tau_m - f(\Omega)) - A^T\dot\omega, \qquad
        \dot q = \tfrac12\, q \otimes (0, \omega)

    with ``τ_g = m r × g_B``, ``g_B = Rᵀ(q) (0, 0, −g)`` and ``B_B = Rᵀ(q) B_E``.
    """
    n = axes.shape[1]
    qw, qx, qy, qz = x[0], x[1], x[2], x[3]
    wx, wy, wz = x[4], x[5], x[6]
    g = env[_G]
    gbx, gby, gbz = qrot_inv(qw, qx, qy, qz, 0.0, 0.0, -g)
    mrx, mry, mrz = env[_MRX], env[_MRY], env[_MRZ]
    tx = mry * gbz - mrz * gby
    ty = mrz * gbx - mrx * gbz
    tz = mrx * gby - mry * gbx
    bbx, bby, bbz = qrot_inv(qw, qx, qy, qz, env[_BX], env[_BY], env[_BZ])
    tx += dipole[1] * bbz - dipole[2] * bby + tau_e[0] - env[_CB] * wx
    ty += dipole[2] * bbx - dipole[0] * bbz + tau_e[1] - env[_CB] * wy
    tz += dipole[0] * bby - dipole[1] * bbx + tau_e[2] - env[_CB] * wz
    # angular momentum H = J ω + A I_w Ω, and the torques on the wheels
    hx = jt[0, 0] * wx + jt[0, 1] * wy + jt[0, 2] * wz
    hy = jt[1, 0] * wx + jt[1, 1] * wy + jt[1, 2] * wz
    hz = jt[2, 0] * wx + jt[2, 1] * wy + jt[2, 2] * wz
    for i in range(n):
        om = x[7 + i]
        hw = wheel[_IW, i] * om
        hx += axes[0, i] * hw
        hy += axes[1, i] * hw
        hz += axes[2, i] * hw
        net = tau_m[i] - wheel[_CV, i] * om - wheel[_CC, i] * math.tanh(om / wheel[_WC, i])
        out[7 + i] = net
        tx -= axes[0, i] * net
        ty -= axes[1, i] * net
        tz -= axes[2, i] * net
    tx -= wy * hz - wz * hy
    ty -= wz * hx - wx * hz
    tz -= wx * hy - wy * hx
    ax = js_inv[0, 0] * tx + js_inv[0, 1] * ty + js_inv[0, 2] * tz
    ay = js_inv[1, 0] * tx + js_inv[1, 1] * ty + js_inv[1, 2] * tz
    az = js_inv[2, 0] * tx + js_inv[2, 1] * ty + js_inv[2, 2] * tz
    out[0] = 0.5 * (-qx * wx - qy * wy - qz * wz)
    out[1] = 0.5 * (qw * wx + qy * wz - qz * wy)
    out[2] = 0.5 * (qw * wy + qz * wx - qx * wz)
    out[3] = 0.5 * (qw * wz + qx * wy - qy * wx)
    out[4] = ax
    out[5] = ay
    out[6] = az
    for i in range(n):
        out[7 + i] = out[7 + i] / wheel[_IW, i] - (
            axes[0, i] * ax + axes[1, i] * ay + axes[2, i] * az
        )


@numba.njit(cache=True)
def rk4_impl(
    x: Array,
    tau_m: Array,
    dipole: Array,
    tau_e: Array,
    dt: float,
    substeps: int,
    js_inv: Array,
    jt: Array,
    axes: Array,
    wheel: Array,
    env: Array,
) -> Array:
    """Advance ``x`` by ``substeps`` classical RK4 steps of ``dt / substeps`` with the inputs held.

    The quaternion is renormalised after every step. Returns a new state array.
    """
    m = x.shape[0]
    h = dt / substeps
    y = x.copy()
    k1 = np.empty(m)
    k2 = np.empty(m)
    k3 = np.empty(m)
    k4 = np.empty(m)
    tmp = np.empty(m)
    for _ in range(substeps):
        rhs_impl(y, tau_m, dipole, tau_e, js_inv, jt, axes, wheel, env, k1)
        for j in range(m):
            tmp[j] = y[j] + 0.5 * h * k1[j]
        rhs_impl(tmp, tau_m, dipole, tau_e, js_inv, jt, axes, wheel, env, k2)
        for j in range(m):
            tmp[j] = y[j] + 0.5 * h * k2[j]
        rhs_impl(tmp, tau_m, dipole, tau_e, js_inv, jt, axes, wheel, env, k3)
        for j in range(m):
            tmp[j] = y[j] + h * k3[j]
        rhs_impl(tmp, tau_m, dipole, tau_e, js_inv, jt, axes, wheel, env, k4)
        for j in range(m):
            y[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        nq = math.sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2] + y[3] * y[3])
        for j in range(4):
            y[j] /= nq
    return y


@numba.njit(cache=True)
def wheel_torque_impl(cmd: Array, speed: Array, limits: Array, out: Array) -> None:
    """The motor torque each wheel gets for a commanded torque, after the drive's limits.

    ``limits`` (6, n): rows torque limit (N·m), speed limit (rad/s), torque constant ``k_t``
    (N·m/A), current limit (A), winding resistance (Ω) and supply voltage (V); a zero ``k_t``
    switches the current/voltage limit off. Order: the commanded torque is clipped to the torque
    limit; the current is clipped to the limit and to what the supply can push against the
    back-EMF ``k_t Ω``; at the speed limit, torque that would speed the wheel up is cut.
    """
    for i in range(cmd.shape[0]):
        tmax = limits[0, i]
        t = min(max(cmd[i], -tmax), tmax)
        kt = limits[2, i]
        if kt > 0.0:
            imax, r, v = limits[3, i], limits[4, i], limits[5, i]
            w = speed[i]
            hi = min(imax, (v - kt * w) / r)
            lo = max(-imax, (-v - kt * w) / r)
            cur = min(max(t / kt, lo), hi)
            t = kt * cur
        wmax = limits[1, i]
        if (speed[i] >= wmax and t > 0.0) or (speed[i] <= -wmax and t < 0.0):
            t = 0.0
        out[i] = t
