r"""numba kernels of the digital twin's closed loop (see :mod:`poise.sim.compiled`).

One run of :func:`poise.sim.closed_loop.simulate_closed_loop` as the twin wires it —
reaction-wheel plant (3 states) integrated by RK4 substeps with the input held, the two IMUs
and the encoder of :class:`~poise.sim.twin_sensors.TwinSensors` (or the ideal full-state
sensor), the :class:`~poise.sim.twin_control.TwinEstimator` chain (or the pass-through
"truth"), the LQR / cascaded PID / tilt PID controllers, the PWM actuator, the sensing and
actuation FIFOs, arming, the hold phase, tap events and the fall stop — written as scalar code
that repeats the object loop's floating-point operations in the same order, so that both give
the same trajectory on the same random stream (tested to 1e-9; in practice bit for bit).

Everything a run needs arrives packed in float64 arrays (layouts below, filled by
``poise.sim.compiled``), so each kernel compiles once for every configuration:

- ``pp`` (16,): the plant's packed parameters (:mod:`poise.plants._rw_kernels` layout);
- ``P`` (:data:`N_PARAMS`,): timing, sensors, estimator, controller and actuator;
- ``noise`` (n,): the standard normal draws of the sensors, pre-drawn in the object loop's
  order (per sample: IMU 1 accelerometer white then motion noise, IMU 2 accelerometer white
  then motion noise, gyro white then motion noise; a triad without motion noise draws none);
- ``events`` (k, 3): ``(time s, Δθ̇ rad/s, Δφ̇ rad/s)`` impulses sorted by time.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import prange
from numpy.typing import NDArray

from poise.fusion._filter1d import theta_bias_step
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
@numba.njit(cache=True)
def _rhs3(th: float, om: float, wr: float, u: float, pp: Array) -> tuple[float, float, float]:
    """``_rw_kernels._rhs_impl`` for the 3-state plant, as scalars (same operations)."""
    tau, _ = _motor_impl(u, wr, 0.0, pp)
    f_b = pp[_CB] * om + pp[_FB] * math.tanh(om / pp[_WC])
    f_w = pp[_CW] * wr + pp[_FW] * math.tanh(wr / pp[_WC])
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


# ---------------------------------------------------------------- one run
@numba.njit(cache=True)
def _loop_core(
    pp: Array, P: Array, noise: Array, events: Array, rec: bool,
    t_tk: Array, x_tk: Array, u_tk: Array, cmd_tk: Array, arm_tk: Array, est_tk: Array,
    t_s: Array, meas_s: Array, est_s: Array, x_s: Array, metrics: Array,
) -> tuple[int, int, int, bool]:  # fmt: skip
    """One closed-loop run; returns ``(ticks, samples, status, stopped)``."""
    hs, h = P[_HS], P[_H]
    ratio, sub = int(P[_RATIO]), int(P[_SUB])
    n_samples, n_hold = int(P[_NSAMP]), int(P[_NHOLD])
    sdelay, adelay = int(P[_SDELAY]), int(P[_ADELAY])
    arm_time, fall = P[_ARM], P[_FALL]
    n_ev = int(P[_NEV])
    twin = P[_SENS] != 0.0
    est_kind, ctrl_kind = int(P[_EST]), int(P[_CTRL])
    p_meas = 10 if twin else 3
    q_est = 5 if est_kind != 0 else 3
    d1, d2, grav = P[_D1], P[_D2], P[_GRAV]
    enc_h, cpr, phase = P[_ENC_H], P[_CPR], P[_PHASE]
    enc_q = 2 * math.pi / cpr if cpr > 0 else 0.0
    calibrated = P[_CAL] != 0.0
    mu = P[_MU]
    edt = P[_EDT]
    # estimator state
    kf_sw, kf_sb, kf_r = P[_KF_SW], P[_KF_SB], P[_KF_R]
    kf_wrap = P[_KF_WRAP] != 0.0
    theta, bias = P[_KF_TH0], P[_KF_B0]
    p00, p01, p11 = P[_KF_P00], 0.0, P[_KF_P11]
    kf_init = P[_KF_INIT] != 0.0
    qt = (kf_sw * edt) ** 2
    qb = kf_sb * kf_sb * edt
    ad_a, tau_a = P[_AD_A], P[_AD_TAU]
    beta, nu, cf_g = 0.0, 0.0, 0.0
    if est_kind == 3:
        beta = edt / (tau_a + edt)
        nu = 2.0 * kf_sw * kf_sw / (edt * edt) if P[_AD_FLOOR] != 0.0 else 0.0
    sharp, w_prev = 0.0, math.nan
    if est_kind == 2:
        cf_g = edt / (P[_CF_TAU] + edt)
    cf_theta, cf_init, cf_wrap = P[_CF_TH0], P[_CF_INIT] != 0.0, P[_CF_WRAP] != 0.0
    if est_kind == 2:
        theta = cf_theta
    # encoder state
    enc_angle, enc_count, enc_has_count, enc_first = 0.0, 0.0, False, True
    # FIFOs (deques) of measurements and commands
    cap_m = sdelay + 2
    ring_m = np.zeros((cap_m, p_meas))
    m_head, m_len = 0, 0
    cap_c = adelay + 1
    ring_c = np.zeros(cap_c)
    c_head, c_len = 0, adelay
    pid_st = np.zeros(8)
    mrow = np.empty(p_meas)
    est = np.zeros(q_est)
    # metrics
    max_th, sum_th2, max_u, energy = 0.0, 0.0, 0.0, 0.0
    band = P[_SETTLE_BAND]
    settle, pending = 0.0, False
    prev_t, prev_u = 0.0, 0.0
    x0, x1, x2 = P[_X0], P[_X0 + 1], P[_X0 + 2]
    u_held, cmd = 0.0, 0.0
    i0, i1, i2 = 0.0, 0.0, 0.0
    was_armed, armed = False, False
    stopped = False
    ev_i = 0
    k_noise = 0
    n_tk = 0
    n_s = 0
    status = STATUS_OK
    for jj in range(-n_hold, n_samples + 1):
        hold = jj < 0
        t = jj * hs
        if hold:
            xd1 = 0.0
            xd2 = 0.0
        else:
            _, xd1, _ = _rhs3(x0, x1, x2, u_held, pp)
        # ---- sensor
        if twin:
            c, s = math.cos(x0), math.sin(x0)
            rate, accel = x1, xd1
            w2 = accel * accel
            fx0 = -s * grav + accel * d1
            fz0 = c * grav - rate * (rate * d1)
            k_noise = _triad(P, _TRI, fx0, 0.0, fz0, w2, noise, k_noise, mrow, 0)
            fx1 = -s * grav + accel * d2
            fz1 = c * grav - rate * (rate * d2)
            k_noise = _triad(P, _TRI + _TB, fx1, 0.0, fz1, w2, noise, k_noise, mrow, 3)
            k_noise = _triad(P, _TRI + 2 * _TB, 0.0, rate, 0.0, 0.0, noise, k_noise, mrow, 6)
            # encoder
            if not enc_first:
                enc_angle += i2
            if cpr == 0.0:
                speed = x2 if enc_first else i2 / enc_h
            else:
                count = float(math.floor((phase + enc_angle) / enc_q))
                prev = enc_count if enc_has_count else count
                enc_count, enc_has_count = count, True
                speed = (count - prev) * enc_q / enc_h
            enc_first = False
            mrow[9] = speed
        else:
            mrow[0] = x0
            mrow[1] = x1
            mrow[2] = x2
        if rec and not hold:
            t_s[n_s] = t
            x_s[n_s, 0] = x0
            x_s[n_s, 1] = x1
            x_s[n_s, 2] = x2
            for i in range(p_meas):
                meas_s[n_s, i] = mrow[i]
        # ---- sensing FIFO
        if not hold and m_len == 0:
            for _ in range(sdelay):
                ring_m[(m_head + m_len) % cap_m, :] = mrow
                m_len += 1
        ring_m[(m_head + m_len) % cap_m, :] = mrow
        m_len += 1
        if hold and m_len <= sdelay:
            continue
        m = ring_m[m_head]
        m_head = (m_head + 1) % cap_m
        m_len -= 1
        # ---- estimator
        if est_kind == 0:
            est[0] = m[0]
            est[1] = m[1]
            est[2] = m[2]
        else:
            if calibrated:
                a1x = (m[0] - P[_CALB]) / P[_CALS]
                a1y = (m[1] - P[_CALB + 1]) / P[_CALS + 1]
                a1z = (m[2] - P[_CALB + 2]) / P[_CALS + 2]
                a2x = (m[3] - P[_CALB + 3]) / P[_CALS + 3]
                a2y = (m[4] - P[_CALB + 4]) / P[_CALS + 4]
                a2z = (m[5] - P[_CALB + 5]) / P[_CALS + 5]
                rate_m = (m[7] - P[_CALB + 7]) / P[_CALS + 7]
            else:
                a1x, a1y, a1z, a2x, a2y, a2z, rate_m = m[0], m[1], m[2], m[3], m[4], m[5], m[7]
            kk = 1.0 / (1.0 - mu)
            gx = (a1x - mu * a2x) * kk
            gy = (a1y - mu * a2y) * kk
            gz = (a1z - mu * a2z) * kk
            if gx * gx + gy * gy + gz * gz == 0.0:
                status = STATUS_ZERO_GRAVITY
                break
            th_pend = math.atan2(gx, -gz)
            theta_acc = (th_pend - math.pi + math.pi) % (2.0 * math.pi) - math.pi
            if est_kind == 2:
                w = rate_m
                if math.isfinite(w):
                    cf_theta += edt * w
                if math.isfinite(theta_acc):
                    if cf_init:
                        e = theta_acc - cf_theta
                        if cf_wrap:
                            e = _wrap_pi(e)
                        cf_theta += cf_g * e
                    else:
                        cf_theta = theta_acc
                        cf_init = True
                if cf_wrap:
                    cf_theta = _wrap_pi(cf_theta)
                theta = cf_theta
                b_est = 0.0
            else:
                r = kf_r
                if est_kind == 3:
                    w = rate_m
                    if math.isfinite(w):
                        if math.isfinite(w_prev):
                            dd = (w - w_prev) / edt
                            sharp += beta * (dd * dd - nu - sharp)
                        w_prev = w
                    else:
                        w_prev = math.nan
                    alpha2 = sharp if sharp > 0.0 else 0.0
                    r = ad_a * alpha2 + kf_r
                theta, bias, p00, p01, p11, kf_init, _ = theta_bias_step(
                    theta, bias, p00, p01, p11, kf_init, rate_m, theta_acc, edt, qt, qb, r,
                    kf_wrap,
                )  # fmt: skip
                b_est = bias
            est[0] = theta
            est[1] = rate_m - b_est
            est[2] = m[9]
            est[3] = theta_acc
            est[4] = b_est
        if hold:
            continue
        j = jj
        if rec:
            for i in range(q_est):
                est_s[n_s, i] = est[i]
        n_s += 1
        # ---- controller on ticks
        if j % ratio == 0:
            armed = t >= arm_time
            if armed and not was_armed:
                pid_st[:] = 0.0
            was_armed = armed
            if armed:
                if ctrl_kind == 0:
                    if not (
                        math.isfinite(est[0]) and math.isfinite(est[1]) and math.isfinite(est[2])
                    ):
                        status = STATUS_LQR_NONFINITE
                        break
                    e0 = est[0] - P[_LQR_XREF]
                    e1 = est[1] - P[_LQR_XREF + 1]
                    e2 = est[2] - P[_LQR_XREF + 2]
                    v = P[_LQR_NK] * e0 + P[_LQR_NK + 1] * e1 + P[_LQR_NK + 2] * e2 - 0.0
                    cmd = min(max(v, P[_LQR_LO]), P[_LQR_HI])
                elif ctrl_kind == 1:
                    if not (math.isfinite(est[2]) and math.isfinite(est[0])):
                        status = STATUS_PID_NONFINITE
                        break
                    ref = _pid_step(P, _PIDA, pid_st, 0, 0.0, est[2])
                    cmd = _pid_step(P, _PIDB, pid_st, 4, ref, est[0])
                else:
                    if not math.isfinite(est[0]):
                        status = STATUS_PID_NONFINITE
                        break
                    cmd = _pid_step(P, _PIDA, pid_st, 0, 0.0, est[0])
            else:
                cmd = 0.0
            ring_c[(c_head + c_len) % cap_c] = cmd
            c_len += 1
            u_c = ring_c[c_head]
            c_head = (c_head + 1) % cap_c
            c_len -= 1
            if P[_ACT_ON] != 0.0:
                lim = P[_ACT_LIM]
                vv = min(max(u_c, -lim), lim)
                stp = P[_ACT_STEP]
                u_held = vv if stp == 0.0 else np.rint(vv / stp) * stp
            else:
                u_held = u_c
            if rec:
                t_tk[n_tk] = t
                x_tk[n_tk, 0] = x0
                x_tk[n_tk, 1] = x1
                x_tk[n_tk, 2] = x2
                u_tk[n_tk] = u_held
                cmd_tk[n_tk] = cmd
                arm_tk[n_tk] = 1.0 if armed else 0.0
                for i in range(q_est):
                    est_tk[n_tk, i] = est[i]
            # metrics of the tick (energy: the previous tick's input over the interval)
            max_th, sum_th2, settle, pending = _theta_metrics(x0, t, band, max_th, sum_th2,
                                                              settle, pending)  # fmt: skip
            if n_tk > 0:
                energy += prev_u * prev_u * (t - prev_t)
                max_u = max(max_u, abs(prev_u))
            prev_t, prev_u = t, u_held
            n_tk += 1
        if j == n_samples:
            break
        # ---- plant over one sensor period, events on step boundaries
        i0, i1, i2 = 0.0, 0.0, 0.0
        for i in range(sub):
            t_sub = t + i * h
            while ev_i < n_ev and events[ev_i, 0] <= t_sub + 1e-9 * h:
                x1 = x1 + events[ev_i, 1]
                x2 = x2 + events[ev_i, 2]
                ev_i += 1
            n0, n1, n2 = _rk4_3(x0, x1, x2, u_held, pp, h)
            hh = 0.5 * h
            i0 += hh * (x0 + n0)
            i1 += hh * (x1 + n1)
            i2 += hh * (x2 + n2)
            x0, x1, x2 = n0, n1, n2
        if abs(x0) >= fall or not (math.isfinite(x0) and math.isfinite(x1) and math.isfinite(x2)):
            stopped = True
            t_stop = (j + 1) * hs
            if rec:
                t_tk[n_tk] = t_stop
                x_tk[n_tk, 0] = x0
                x_tk[n_tk, 1] = x1
                x_tk[n_tk, 2] = x2
                u_tk[n_tk] = u_held
                cmd_tk[n_tk] = cmd
                arm_tk[n_tk] = arm_tk[n_tk - 1] if n_tk > 0 else 0.0
                for i in range(q_est):
                    est_tk[n_tk, i] = est[i]
            max_th, sum_th2, settle, pending = _theta_metrics(x0, t_stop, band, max_th, sum_th2,
                                                              settle, pending)  # fmt: skip
            energy += prev_u * prev_u * (t_stop - prev_t)
            max_u = max(max_u, abs(prev_u))
            prev_t = t_stop
            n_tk += 1
            break
    if rec and status == STATUS_OK and not stopped and n_tk > 1:
        u_tk[n_tk - 1] = u_tk[n_tk - 2]  # the input after the last tick is not applied
    if n_tk == 1:
        max_u = abs(prev_u)
    metrics[0] = 1.0 if stopped else 0.0
    metrics[1] = prev_t
    metrics[2] = x0
    metrics[3] = x1
    metrics[4] = x2
    metrics[5] = max_th
    metrics[6] = math.sqrt(sum_th2 / n_tk) if n_tk > 0 else math.nan
    metrics[7] = math.nan if (pending or stopped) else settle
    metrics[8] = max_u
    metrics[9] = energy
    metrics[10] = n_tk
    return n_tk, n_s, status, stopped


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


# ---------------------------------------------------------------- entry points
@numba.njit(cache=True)
def run_loop(
    pp: Array, P: Array, noise: Array, events: Array,
    t_tk: Array, x_tk: Array, u_tk: Array, cmd_tk: Array, arm_tk: Array, est_tk: Array,
    t_s: Array, meas_s: Array, est_s: Array, x_s: Array, metrics: Array,
) -> tuple[int, int, int, bool]:  # fmt: skip
    """One recorded run: fills the tick arrays (``n_ticks + 2`` rows), the sample arrays
    (``n_samples + 1`` rows) and ``metrics`` (:data:`N_METRICS`); returns
    ``(ticks written, samples written, status, stopped early)``."""
    return _loop_core(pp, P, noise, events, True, t_tk, x_tk, u_tk, cmd_tk, arm_tk, est_tk,
                      t_s, meas_s, est_s, x_s, metrics)  # fmt: skip


@numba.njit(cache=True, parallel=True)
def run_batch_metrics(
    pp: Array, P: Array, noise: Array, events: Array, metrics: Array, status: NDArray[np.int64]
) -> None:
    """Runs ``r = 0 … R−1`` (rows of ``pp`` (R, 16), ``P`` (R, N_PARAMS), ``noise`` (R, n),
    ``events`` (R, k, 3)) in parallel, unrecorded: ``metrics`` (R, N_METRICS), ``status`` (R,)."""
    e1 = np.empty(0)
    e2 = np.empty((0, 0))
    for r in prange(pp.shape[0]):
        _, _, st, _ = _loop_core(pp[r], P[r], noise[r], events[r], False, e1, e2, e1, e1, e1,
                                 e2, e1, e2, e2, e2, metrics[r])  # fmt: skip
        status[r] = st
