r"""Attitude-control kernels the platform twin uses while :mod:`poise.control` has none.

Private module. They have the signatures agreed for ``poise.control._attitude_kernels``
(issue 13, item 2), so the twin's kernels (:mod:`poise.sim._platform_kernels`) take
:mod:`poise.control`'s when it provides them (:data:`SOURCE` says which are in use) and these
otherwise:

- :func:`quat_error_impl`: ``δθ = 2 sgn(δq_w) δq_v`` with ``δq = q_ref* ⊗ q`` — the body-frame
  rotation from the reference to the attitude, the short way;
- :func:`pd_torque_impl`: quaternion-error PD with gyroscopic compensation and feedforward,

  .. math::

      \tau = -k_p \circ \delta\theta - k_d \circ (\omega - \omega_{ref})
             + J \dot\omega_{ref} + \omega \times (J\omega + h);

- :func:`slew_reference_impl`: the rest-to-rest eigen-axis slew ``q_ref(t) = q_0 ⊗
  exp(φ(t) a / 2)`` with a trapezoidal (or, when the rate limit is not reached, triangular)
  angle profile ``φ(t)`` of acceleration ``acc_max`` and rate ``rate_max``.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@numba.njit(cache=True)
def _local_quat_error(q: Array, q_ref: Array, out: Array) -> None:
    """Write ``δθ`` (rad, body frame, shape (3,)) of ``q`` from ``q_ref`` into ``out``."""
    rw, rx, ry, rz = q_ref[0], -q_ref[1], -q_ref[2], -q_ref[3]
    w, x, y, z = q[0], q[1], q[2], q[3]
    ew = rw * w - rx * x - ry * y - rz * z
    ex = rw * x + rx * w + ry * z - rz * y
    ey = rw * y - rx * z + ry * w + rz * x
    ez = rw * z + rx * y - ry * x + rz * w
    s = 2.0 if ew >= 0.0 else -2.0
    out[0] = s * ex
    out[1] = s * ey
    out[2] = s * ez


@numba.njit(cache=True)
def _local_pd_torque(
    q: Array, w: Array, q_ref: Array, w_ref: Array, wdot_ref: Array, h_body: Array,
    jt: Array, kp: Array, kd: Array, out: Array,
) -> None:  # fmt: skip
    """Write the PD body-torque command (N·m, shape (3,)) into ``out`` (module docstring).

    ``q``, ``q_ref`` (4,); ``w``, ``w_ref`` (rad/s), ``wdot_ref`` (rad/s²), ``h_body`` (the
    wheels' momentum, N·m·s), all body frame, shape (3,); ``jt`` (3, 3) kg·m²; ``kp`` (N·m/rad)
    and ``kd`` (N·m·s/rad), shape (3,).
    """
    e = np.empty(3)
    _local_quat_error(q, q_ref, e)
    hx = jt[0, 0] * w[0] + jt[0, 1] * w[1] + jt[0, 2] * w[2] + h_body[0]
    hy = jt[1, 0] * w[0] + jt[1, 1] * w[1] + jt[1, 2] * w[2] + h_body[1]
    hz = jt[2, 0] * w[0] + jt[2, 1] * w[1] + jt[2, 2] * w[2] + h_body[2]
    gx = w[1] * hz - w[2] * hy
    gy = w[2] * hx - w[0] * hz
    gz = w[0] * hy - w[1] * hx
    for i in range(3):
        ff = jt[i, 0] * wdot_ref[0] + jt[i, 1] * wdot_ref[1] + jt[i, 2] * wdot_ref[2]
        out[i] = -kp[i] * e[i] - kd[i] * (w[i] - w_ref[i]) + ff
    out[0] += gx
    out[1] += gy
    out[2] += gz


@numba.njit(cache=True)
def _local_slew_reference(
    t: float, q0: Array, axis: Array, angle: float, acc_max: float, rate_max: float,
    out_q: Array, out_w: Array, out_wdot: Array,
) -> None:  # fmt: skip
    """Write the slew's reference at ``t`` s (from its start): attitude, rate, acceleration.

    ``axis`` is a unit body-frame vector, ``angle`` rad (either sign), ``acc_max`` rad/s² and
    ``rate_max`` rad/s (> 0). Before 0 and after the end the reference rests.
    """
    th = abs(angle)
    sg = 1.0 if angle >= 0.0 else -1.0
    a, v = acc_max, rate_max
    if th * a < v * v:  # triangle: the rate limit is not reached
        t1 = math.sqrt(th / a)
        t2 = t1
        vp = a * t1
    else:
        t1 = v / a
        t2 = th / v
        vp = v
    t_end = t1 + t2
    if t <= 0.0:
        phi, rate, acc = 0.0, 0.0, 0.0
    elif t < t1:
        phi, rate, acc = 0.5 * a * t * t, a * t, a
    elif t < t2:
        phi, rate, acc = 0.5 * a * t1 * t1 + vp * (t - t1), vp, 0.0
    elif t < t_end:
        r = t_end - t
        phi, rate, acc = th - 0.5 * a * r * r, a * r, -a
    else:
        phi, rate, acc = th, 0.0, 0.0
    phi *= sg
    c, s = math.cos(0.5 * phi), math.sin(0.5 * phi)
    ew, ex, ey, ez = c, s * axis[0], s * axis[1], s * axis[2]
    out_q[0] = q0[0] * ew - q0[1] * ex - q0[2] * ey - q0[3] * ez
    out_q[1] = q0[0] * ex + q0[1] * ew + q0[2] * ez - q0[3] * ey
    out_q[2] = q0[0] * ey - q0[1] * ez + q0[2] * ew + q0[3] * ex
    out_q[3] = q0[0] * ez + q0[1] * ey - q0[2] * ex + q0[3] * ew
    for i in range(3):
        out_w[i] = sg * rate * axis[i]
        out_wdot[i] = sg * acc * axis[i]


def slew_duration(angle: float, acc_max: float, rate_max: float) -> float:
    """Length in s of the profile of :func:`slew_reference_impl` (NumPy side).

    Trapezoidal ``ω_max/α_max + θ/ω_max`` when the rate limit is reached
    (``θ α_max ≥ ω_max²``), triangular ``2 √(θ/α_max)`` otherwise.

    Parameters
    ----------
    angle : float
        Slew angle ``θ`` in rad (either sign: only its magnitude counts).
    acc_max : float
        Angular acceleration limit ``α_max`` of the profile in rad/s² (> 0).
    rate_max : float
        Angular rate limit ``ω_max`` of the profile in rad/s (> 0).

    Returns
    -------
    float
        Time from the slew's start to its end (rest to rest) in s.
    """
    th = abs(angle)
    if th * acc_max < rate_max * rate_max:
        return 2.0 * math.sqrt(th / acc_max)
    return rate_max / acc_max + th / rate_max


@numba.njit(cache=True)
def _local_lqr_error_state(x: Array, q_ref: Array, w_ref: Array, speed_ref: Array, out: Array):  # noqa: ANN202
    """``[δθ, ω − ω_ref, Ω − Ω_ref]`` (6 + n,) of a plant state ``x`` (rates not rotated)."""
    e = np.empty(3)
    _local_quat_error(x[:4], q_ref, e)
    for i in range(3):
        out[i] = e[i]
        out[3 + i] = x[4 + i] - w_ref[i]
    for i in range(speed_ref.shape[0]):
        out[6 + i] = x[7 + i] - speed_ref[i]


@numba.njit(cache=True)
def _local_lqr_apply(gain: Array, x_err: Array, out: Array) -> None:
    """``u = −K x_err``."""
    for i in range(gain.shape[0]):
        acc = 0.0
        for j in range(gain.shape[1]):
            acc += gain[i, j] * x_err[j]
        out[i] = -acc


@numba.njit(cache=True)
def _local_magnetic_unload(b_body: Array, dh: Array, gain: float, max_dipole: Array, out: Array):  # noqa: ANN202
    """``m = k (B × Δh)/|B|²`` scaled down as a whole to within ``max_dipole``."""
    b2 = b_body[0] * b_body[0] + b_body[1] * b_body[1] + b_body[2] * b_body[2]
    c = gain / b2 if b2 > 0.0 else 0.0
    out[0] = c * (b_body[1] * dh[2] - b_body[2] * dh[1])
    out[1] = c * (b_body[2] * dh[0] - b_body[0] * dh[2])
    out[2] = c * (b_body[0] * dh[1] - b_body[1] * dh[0])
    scale = 1.0
    for k in range(3):
        a = abs(out[k])
        if a > max_dipole[k]:
            scale = min(scale, max_dipole[k] / a)
    for k in range(3):
        out[k] *= scale


@numba.njit(cache=True)
def _local_distribute(tau_b: Array, alloc: Array, out: Array) -> None:
    """``τ_m = alloc τ_b`` with ``alloc = −A⁺`` (n, 3)."""
    for i in range(alloc.shape[0]):
        out[i] = alloc[i, 0] * tau_b[0] + alloc[i, 1] * tau_b[1] + alloc[i, 2] * tau_b[2]


try:  # poise.control's kernels (issue 13, item 2) when present
    from poise.control._attitude_kernels import (
        distribute_impl,
        lqr_apply_impl,
        lqr_error_state_impl,
        magnetic_unload_impl,
        pd_torque_impl,
        slew_reference_impl,
    )

    #: Where the control kernels come from.
    SOURCE = "poise.control._attitude_kernels"
except ImportError:  # pragma: no cover - only before poise.control has them
    pd_torque_impl = _local_pd_torque
    distribute_impl = _local_distribute
    slew_reference_impl = _local_slew_reference
    lqr_error_state_impl = _local_lqr_error_state
    lqr_apply_impl = _local_lqr_apply
    magnetic_unload_impl = _local_magnetic_unload
    SOURCE = "poise.sim._platform_control"

__all__ = [
    "SOURCE",
    "distribute_impl",
    "lqr_apply_impl",
    "lqr_error_state_impl",
    "magnetic_unload_impl",
    "pd_torque_impl",
    "slew_duration",
    "slew_reference_impl",
]
