"""Pieces of the compiled twin loop (:mod:`poise.sim._loop_kernels`): the layout of the packed
parameter vector ``P`` and the per-sample numba functions — plant right-hand side and RK4
step, one sensor triad's error model, one PID step, the running tilt metrics.

Each repeats, as scalar code, the floating-point operations of the object it stands for
(:mod:`poise.plants._rw_kernels`, :func:`poise.sensors.error_model.apply_triad_errors`,
:class:`poise.control.pid.PID`), in the same order, so that the compiled loop gives the object
loop's trajectory bit for bit.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from poise.plants._rw_kernels import (
    _CB,
    _CW,
    _FB,
    _FW,
    _IMAX,
    _IW,
    _J,
    _KE,
    _KT,
    _L,
    _M,
    _MODE,
    _R,
    _VMAX,
    _WC,
    _WMAX,
)

Array = NDArray[np.float64]

# ---------------------------------------------------------------- layout of P
# loop: sensor period, RK4 step, ratio, substeps, samples after t = 0 (n_ticks·ratio), hold
# samples, delays (samples, ticks), arm time, fall angle, x0 (3), number of events
_HS, _H, _RATIO, _SUB, _NSAMP, _NHOLD, _SDELAY, _ADELAY, _ARM, _FALL = range(10)
_X0 = 10  # 3 entries
_NEV = 13
# sensors: kind (0 full state, 1 twin), arms d1 d2 (m), g (m/s²), encoder period (s), counts per
# revolution (0 = exact), encoder phase (rad), then three triad blocks (acc1, acc2, gyr)
_SENS, _D1, _D2, _GRAV, _ENC_H, _CPR, _PHASE = range(14, 21)
_TRI = 21
_TB = 21  # triad block: matrix T (9, row-major), bias (3), white σ (3), motion-noise slope,
_T_M, _T_B, _T_SIG, _T_SLOPE, _T_INTER, _T_SHARP, _T_Q, _T_RANGE = 0, 9, 12, 15, 16, 17, 18, 19
# intercept, 1 if motion noise is drawn, LSB (0 = none), range (inf = none)
_EST0 = _TRI + 3 * _TB  # 84
# estimator: kind (0 truth, 1 kalman, 2 complementary, 3 adaptive), calibrated flag,
# calibration bias (9: acc1, acc2, gyr) and scale (9), μ, sensor period (s)
_EST, _CAL = _EST0, _EST0 + 1
_CALB, _CALS = _EST0 + 2, _EST0 + 11
_MU, _EDT = _EST0 + 20, _EST0 + 21
# [θ, b] Kalman filter (kalman and adaptive): σ_ω, σ_b, R, θ0, b0, P00, P11 initial,
# initialised at start, wrap; adaptive: slope a (s⁴), τ_α (s), subtract the noise floor;
# complementary: τ (s), θ0, initialised at start, wrap
(_KF_SW, _KF_SB, _KF_R, _KF_TH0, _KF_B0, _KF_P00, _KF_P11, _KF_INIT, _KF_WRAP, _AD_A, _AD_TAU,
 _AD_FLOOR, _CF_TAU, _CF_TH0, _CF_INIT, _CF_WRAP) = range(_EST0 + 22, _EST0 + 38)  # fmt: skip
_CTRL0 = _EST0 + 38  # 122
# controller: kind (0 lqr, 1 cascaded PID, 2 tilt PID); LQR −K (3), x_ref (3), limits;
# PID blocks A (outer loop / tilt PID) and B (inner loop)
_CTRL = _CTRL0
_LQR_NK, _LQR_XREF, _LQR_LO, _LQR_HI = _CTRL0 + 1, _CTRL0 + 4, _CTRL0 + 7, _CTRL0 + 8
_PIDA, _PIDB = _CTRL0 + 9, _CTRL0 + 21
_PB = 12  # PID block: kp, ki·dt, kd, dt, T_f, b, c, u_min, u_max, anti-windup (0 none,
_P_KP, _P_KIDT, _P_KD, _P_DT, _P_TF, _P_B, _P_C, _P_LO, _P_HI, _P_AW, _P_AWG, _P_KI = range(12)
# 1 clamping, 2 back-calculation), min(1, dt/T_t), ki
_ACT0 = _PIDB + _PB  # 155
# actuator: on (0: identity), full scale, PWM step (0: clip only); metrics: settling band (rad)
_ACT_ON, _ACT_LIM, _ACT_STEP, _SETTLE_BAND = range(_ACT0, _ACT0 + 4)
#: Length of the packed parameter vector ``P``.
N_PARAMS = _ACT0 + 4

#: Status codes returned by the kernels (0: the run completed).
STATUS_OK, STATUS_PID_NONFINITE, STATUS_LQR_NONFINITE, STATUS_ZERO_GRAVITY = 0, 1, 2, 3

#: Per-run metrics written by the kernels (index → name; see ``poise.sim.compiled``).
METRIC_NAMES = (
    "fallen", "t_end", "theta_final", "theta_dot_final", "wheel_speed_final",
    "max_abs_theta", "rms_theta", "settling_time", "max_abs_u", "u_energy", "n_ticks",
)  # fmt: skip
N_METRICS = len(METRIC_NAMES)


# ---------------------------------------------------------------- pieces
#: ``|a|`` from which libm's ``tanh(a)`` is exactly ±1 (glibc: "|x| >= 22, return ±1"; the
#: double nearest ``tanh`` is already 1 from |a| ≈ 19.06); pinned by a test.
TANH_ONE = 22.0


@numba.njit(cache=True)
def _tanh(a: float) -> float:
    """``math.tanh`` without the call where it is exactly ±1 (the wheel spins at ≫ ω_c)."""
    if a >= TANH_ONE:
        return 1.0
    if a <= -TANH_ONE:
        return -1.0
    return math.tanh(a)


# The per-step functions below take scalars and tuples of floats, never an array: an array
# argument costs numba an atomic reference-count increment and decrement per call (seen in the
# LLVM IR: 9 pairs per RK4 step before) and keeps the call out of line.


@numba.njit(cache=True)
def plant_consts(pp: Array) -> tuple:
    """The plant vector ``pp`` (16,) (:mod:`poise.plants._rw_kernels` layout) as a tuple of
    16 floats: ``(J, I_w, m g l, c_b, c_w, f_b, f_w, ω_c, k_t, k_e, R, L, i_max, v_max, ω_max,
    mode)``, SI units."""
    return (pp[_J], pp[_IW], pp[_M], pp[_CB], pp[_CW], pp[_FB], pp[_FW], pp[_WC], pp[_KT],
            pp[_KE], pp[_R], pp[_L], pp[_IMAX], pp[_VMAX], pp[_WMAX], pp[_MODE])  # fmt: skip


@numba.njit(cache=True)
def _motor3(u: float, wr: float, c: tuple) -> float:
    """``_rw_kernels._motor_impl`` with no current state (3-state plant): torque, N·m."""
    kt, ke, r, ind, imax, vmax, wmax = c[8], c[9], c[10], c[11], c[12], c[13], c[14]
    if c[15] == 0.0:
        i = min(max(u, (-vmax - ke * wr) / r), (vmax - ke * wr) / r)
        i = min(max(i, -imax), imax)
    else:
        v = min(max(u, -vmax), vmax)
        # with inductance the current is a state; the 3-state plant holds it at 0
        i = min(max((v - ke * wr) / r if ind == 0.0 else 0.0, -imax), imax)
    tau = kt * i
    if (wr >= wmax and tau > 0.0) or (wr <= -wmax and tau < 0.0):
        tau = 0.0
    return tau


@numba.njit(cache=True)
def _rhs3(th: float, om: float, wr: float, u: float, c: tuple) -> tuple[float, float, float]:
    """``_rw_kernels._rhs_impl`` for the 3-state plant, as scalars (same operations);
    ``c`` from :func:`plant_consts`."""
    tau = _motor3(u, wr, c)
    f_b = c[3] * om + c[5] * _tanh(om / c[7])
    f_w = c[4] * wr + c[6] * _tanh(wr / c[7])
    thdd = (c[2] * math.sin(th) - tau + f_w - f_b) / c[0]
    return om, thdd, (tau - f_w) / c[1] - thdd


@numba.njit(cache=True, inline="always")  # LLVM kept it out of line: 5-10 % slower
def _rk4_3(
    x0: float, x1: float, x2: float, u: float, c: tuple, h: float
) -> tuple[float, float, float]:
    """One classical RK4 step of ``_rw_kernels._rk4_impl`` (``substeps = 1``), as scalars."""
    hh = 0.5 * h
    a0, a1, a2 = _rhs3(x0, x1, x2, u, c)
    b0, b1, b2 = _rhs3(x0 + hh * a0, x1 + hh * a1, x2 + hh * a2, u, c)
    c0, c1, c2 = _rhs3(x0 + hh * b0, x1 + hh * b1, x2 + hh * b2, u, c)
    d0, d1, d2 = _rhs3(x0 + h * c0, x1 + h * c1, x2 + h * c2, u, c)
    g = h / 6.0
    return (
        x0 + g * (a0 + 2.0 * b0 + 2.0 * c0 + d0),
        x1 + g * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
        x2 + g * (a2 + 2.0 * b2 + 2.0 * c2 + d2),
    )


@numba.njit(cache=True)
def triad_consts(P: Array, base: int) -> tuple:
    """One triad block of ``P`` (layout above) as a tuple of :data:`_TB` floats."""
    return (P[base], P[base + 1], P[base + 2], P[base + 3], P[base + 4], P[base + 5],
            P[base + 6], P[base + 7], P[base + 8], P[base + 9], P[base + 10], P[base + 11],
            P[base + 12], P[base + 13], P[base + 14], P[base + 15], P[base + 16],
            P[base + 17], P[base + 18], P[base + 19], P[base + 20])  # fmt: skip


@numba.njit(cache=True)
def _triad(
    c: tuple, t0: float, t1: float, t2: float, w2: float, n0: float, n1: float, n2: float,
    m0: float, m1: float, m2: float,
) -> tuple[float, float, float]:  # fmt: skip
    """``apply_triad_errors`` on one sample: truth ``t``, ``|ω̇|² = w2``, white normals ``n``
    and motion normals ``m`` (used when the triad draws them); ``c`` from
    :func:`triad_consts`."""
    y0 = t0 * c[_T_M] + t1 * c[_T_M + 1] + t2 * c[_T_M + 2] + c[_T_B]
    y1 = t0 * c[_T_M + 3] + t1 * c[_T_M + 4] + t2 * c[_T_M + 5] + c[_T_B + 1]
    y2 = t0 * c[_T_M + 6] + t1 * c[_T_M + 7] + t2 * c[_T_M + 8] + c[_T_B + 2]
    y0 += n0 * c[_T_SIG]
    y1 += n1 * c[_T_SIG + 1]
    y2 += n2 * c[_T_SIG + 2]
    if c[_T_SHARP] != 0.0:
        sd = math.sqrt(c[_T_INTER] + c[_T_SLOPE] * w2)
        y0 += m0 * sd
        y1 += m1 * sd
        y2 += m2 * sd
    q = c[_T_Q]
    if q > 0.0:
        y0 = np.rint(y0 / q) * q
        y1 = np.rint(y1 / q) * q
        y2 = np.rint(y2 / q) * q
    rng = c[_T_RANGE]
    if math.isfinite(rng):
        y0 = min(max(y0, -rng), rng)
        y1 = min(max(y1, -rng), rng)
        y2 = min(max(y2, -rng), rng)
    return y0, y1, y2


@numba.njit(cache=True)
def pid_consts(P: Array, b: int) -> tuple:
    """One PID block of ``P`` as a tuple of :data:`_PB` floats."""
    return (P[b], P[b + 1], P[b + 2], P[b + 3], P[b + 4], P[b + 5], P[b + 6], P[b + 7],
            P[b + 8], P[b + 9], P[b + 10], P[b + 11])  # fmt: skip


@numba.njit(cache=True)
def _pid_step(
    c: tuple, st: tuple[float, float, float, float], r: float, y: float
) -> tuple[float, tuple[float, float, float, float]]:
    """:meth:`poise.control.pid.PID.step` (enabled, no feedforward): ``(u, new state)``; the
    state is ``(integral, derivative, previous e_d, has previous)``, ``c`` from
    :func:`pid_consts`."""
    integ, deriv, prev_ed, has_prev = st
    e_d = c[_P_C] * r - y
    prev = prev_ed if has_prev != 0.0 else e_d
    tf = c[_P_TF]
    deriv = (tf * deriv + c[_P_KD] * (e_d - prev)) / (tf + c[_P_DT])
    prop = c[_P_KP] * (c[_P_B] * r - y)
    v = prop + integ + deriv + 0.0
    lo, hi = c[_P_LO], c[_P_HI]
    u = min(max(v, lo), hi)
    inc = c[_P_KIDT] * (r - y)
    aw = c[_P_AW]
    if aw == 2.0:
        inc += c[_P_AWG] * (u - v)
    elif aw == 1.0 and ((v > hi and inc > 0) or (v < lo and inc < 0)):
        inc = 0.0
    return u, (integ + inc, deriv, e_d, 1.0)


@numba.njit(cache=True)
def _theta_metrics(
    th: float, t: float, band: float, max_th: float, sum_th2: float, settle: float, pending: bool
) -> tuple[float, float, float, bool]:
    """Running max |θ|, Σθ² and settling time (first tick after which |θ| ≤ band)."""
    ath = abs(th)
    if not ath <= max_th:
        max_th = ath
    sum_th2 += th * th
    if not ath <= band:
        pending = True
    elif pending:
        settle, pending = t, False
    return max_th, sum_th2, settle, pending


TWO_PI = 2.0 * math.pi


@numba.njit(cache=True)
def _mod_2pi(a: float) -> float:
    """Python's ``a % (2π)`` (rad), without the ``fmod`` call where it is exact: for
    ``0 < a < 2π`` ``fmod`` returns ``a``, for ``−2π < a < 0`` Python adds 2π to it; anything
    else (0, −0, NaN, |a| ≥ 2π) goes through ``%``. Pinned against ``%`` by a test."""
    if 0.0 < a < TWO_PI:
        return a
    if -TWO_PI < a < 0.0:
        return a + TWO_PI
    return a % TWO_PI


@numba.njit(cache=True, inline="always")
def _wrap_pi(a: float) -> float:
    two_pi = 2.0 * math.pi
    r = a - two_pi * math.floor((a + math.pi) / two_pi)
    if r == -math.pi:
        r = math.pi
    return r
