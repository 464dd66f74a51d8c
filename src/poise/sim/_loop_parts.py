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

from poise.plants._rw_kernels import _CB, _CW, _FB, _FW, _IW, _J, _M, _WC, _motor_impl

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


@numba.njit(cache=True)
def _rhs3(th: float, om: float, wr: float, u: float, pp: Array) -> tuple[float, float, float]:
    """``_rw_kernels._rhs_impl`` for the 3-state plant, as scalars (same operations)."""
    tau, _ = _motor_impl(u, wr, 0.0, pp)
    f_b = pp[_CB] * om + pp[_FB] * _tanh(om / pp[_WC])
    f_w = pp[_CW] * wr + pp[_FW] * _tanh(wr / pp[_WC])
    thdd = (pp[_M] * math.sin(th) - tau + f_w - f_b) / pp[_J]
    return om, thdd, (tau - f_w) / pp[_IW] - thdd


@numba.njit(cache=True)
def _rk4_3(
    x0: float, x1: float, x2: float, u: float, pp: Array, h: float
) -> tuple[float, float, float]:
    """One classical RK4 step of ``_rw_kernels._rk4_impl`` (``substeps = 1``), as scalars."""
    hh = 0.5 * h
    a0, a1, a2 = _rhs3(x0, x1, x2, u, pp)
    b0, b1, b2 = _rhs3(x0 + hh * a0, x1 + hh * a1, x2 + hh * a2, u, pp)
    c0, c1, c2 = _rhs3(x0 + hh * b0, x1 + hh * b1, x2 + hh * b2, u, pp)
    d0, d1, d2 = _rhs3(x0 + h * c0, x1 + h * c1, x2 + h * c2, u, pp)
    g = h / 6.0
    return (
        x0 + g * (a0 + 2.0 * b0 + 2.0 * c0 + d0),
        x1 + g * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
        x2 + g * (a2 + 2.0 * b2 + 2.0 * c2 + d2),
    )


@numba.njit(cache=True)
def _triad(
    P: Array, base: int, t0: float, t1: float, t2: float, w2: float, noise: Array, k: int,
    out: Array, o: int,
) -> int:  # fmt: skip
    """``apply_triad_errors`` on one sample (truth ``t``, ``|ω̇|² = w2``); returns the new
    position in ``noise``."""
    m = base + _T_M
    y0 = t0 * P[m] + t1 * P[m + 1] + t2 * P[m + 2] + P[base + _T_B]
    y1 = t0 * P[m + 3] + t1 * P[m + 4] + t2 * P[m + 5] + P[base + _T_B + 1]
    y2 = t0 * P[m + 6] + t1 * P[m + 7] + t2 * P[m + 8] + P[base + _T_B + 2]
    y0 += noise[k] * P[base + _T_SIG]
    y1 += noise[k + 1] * P[base + _T_SIG + 1]
    y2 += noise[k + 2] * P[base + _T_SIG + 2]
    k += 3
    if P[base + _T_SHARP] != 0.0:
        sd = math.sqrt(P[base + _T_INTER] + P[base + _T_SLOPE] * w2)
        y0 += noise[k] * sd
        y1 += noise[k + 1] * sd
        y2 += noise[k + 2] * sd
        k += 3
    q = P[base + _T_Q]
    if q > 0.0:
        y0 = np.rint(y0 / q) * q
        y1 = np.rint(y1 / q) * q
        y2 = np.rint(y2 / q) * q
    rng = P[base + _T_RANGE]
    if math.isfinite(rng):
        y0 = min(max(y0, -rng), rng)
        y1 = min(max(y1, -rng), rng)
        y2 = min(max(y2, -rng), rng)
    out[o] = y0
    out[o + 1] = y1
    out[o + 2] = y2
    return k


@numba.njit(cache=True)
def _pid_step(P: Array, b: int, st: Array, s: int, r: float, y: float) -> float:
    """:meth:`poise.control.pid.PID.step` (enabled, no feedforward); ``st[s:s+4]`` holds
    ``[integral, derivative, previous e_d, has previous]``."""
    e_d = P[b + _P_C] * r - y
    prev = st[s + 2] if st[s + 3] != 0.0 else e_d
    tf = P[b + _P_TF]
    st[s + 1] = (tf * st[s + 1] + P[b + _P_KD] * (e_d - prev)) / (tf + P[b + _P_DT])
    st[s + 2] = e_d
    st[s + 3] = 1.0
    prop = P[b + _P_KP] * (P[b + _P_B] * r - y)
    v = prop + st[s] + st[s + 1] + 0.0
    lo, hi = P[b + _P_LO], P[b + _P_HI]
    u = min(max(v, lo), hi)
    inc = P[b + _P_KIDT] * (r - y)
    aw = P[b + _P_AW]
    if aw == 2.0:
        inc += P[b + _P_AWG] * (u - v)
    elif aw == 1.0 and ((v > hi and inc > 0) or (v < lo and inc < 0)):
        inc = 0.0
    st[s] += inc
    return u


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


@numba.njit(cache=True, inline="always")
def _wrap_pi(a: float) -> float:
    two_pi = 2.0 * math.pi
    r = a - two_pi * math.floor((a + math.pi) / two_pi)
    if r == -math.pi:
        r = math.pi
    return r
