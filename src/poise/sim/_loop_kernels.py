r"""numba kernels of the digital twin's closed loop (see :mod:`poise.sim.compiled`).

One run of :func:`poise.sim.closed_loop.simulate_closed_loop` as the twin wires it —
reaction-wheel plant (3 states) integrated by RK4 substeps with the input held, the two IMUs
and the encoder of :class:`~poise.sim.twin_sensors.TwinSensors` (or the ideal full-state
sensor), the :class:`~poise.sim.twin_control.TwinEstimator` chain (or the pass-through
"truth"), the LQR / cascaded PID / tilt PID controllers, the PWM actuator, the sensing and
actuation FIFOs, arming, the hold phase, tap events and the fall stop — written as scalar code
that repeats the object loop's floating-point operations in the same order, so that both give
the same trajectory on the same random stream (tested to 1e-9; in practice bit for bit).

Everything a run needs arrives packed in float64 arrays (layouts in
:mod:`poise.sim._loop_parts`, filled by :mod:`poise.sim._loop_pack`), so each kernel compiles
once for every configuration:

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
from poise.sim._loop_parts import (
    _ACT_LIM,
    _ACT_ON,
    _ACT_STEP,
    _AD_A,
    _AD_FLOOR,
    _AD_TAU,
    _ADELAY,
    _ARM,
    _CAL,
    _CALB,
    _CALS,
    _CF_INIT,
    _CF_TAU,
    _CF_TH0,
    _CF_WRAP,
    _CPR,
    _CTRL,
    _D1,
    _D2,
    _EDT,
    _ENC_H,
    _EST,
    _FALL,
    _GRAV,
    _H,
    _HS,
    _KF_B0,
    _KF_INIT,
    _KF_P00,
    _KF_P11,
    _KF_R,
    _KF_SB,
    _KF_SW,
    _KF_TH0,
    _KF_WRAP,
    _LQR_HI,
    _LQR_LO,
    _LQR_NK,
    _LQR_XREF,
    _MU,
    _NEV,
    _NHOLD,
    _NSAMP,
    _PHASE,
    _PIDA,
    _PIDB,
    _RATIO,
    _SDELAY,
    _SENS,
    _SETTLE_BAND,
    _SUB,
    _T_SHARP,
    _TB,
    _TRI,
    _X0,
    STATUS_LQR_NONFINITE,
    STATUS_OK,
    STATUS_PID_NONFINITE,
    STATUS_ZERO_GRAVITY,
    _mod_2pi,
    _pid_step,
    _rhs3,
    _rk4_3,
    _theta_metrics,
    _triad,
    _wrap_pi,
    pid_consts,
    plant_consts,
    triad_consts,
)

Array = NDArray[np.float64]


# ---------------------------------------------------------------- one run
@numba.njit(cache=True)
def _loop_core(
    pp: Array, P: Array, noise: Array, events: Array, rec: bool,
    t_tk: Array, x_tk: Array, u_tk: Array, cmd_tk: Array, arm_tk: Array, est_tk: Array,
    t_s: Array, meas_s: Array, est_s: Array, x_s: Array, metrics: Array,
) -> tuple[int, int, int, bool]:  # fmt: skip
    """One closed-loop run; returns ``(ticks, samples, status, stopped)``.

    Written for speed as well as equality: every constant is read out of ``P`` into a local
    (or a tuple) before the loop, the per-step functions take scalars and tuples only (no
    reference counting, inlined), the FIFOs are skipped when their delay is zero and wrap
    without an integer division otherwise, and the sample's measurement and estimate are
    scalars.
    """
    hs, h = P[_HS], P[_H]
    ratio, sub = int(P[_RATIO]), int(P[_SUB])
    n_samples, n_hold = int(P[_NSAMP]), int(P[_NHOLD])
    sdelay, adelay = int(P[_SDELAY]), int(P[_ADELAY])
    arm_time, fall = P[_ARM], P[_FALL]
    n_ev = int(P[_NEV])
    twin = P[_SENS] != 0.0
    est_kind, ctrl_kind = int(P[_EST]), int(P[_CTRL])
    q_est = 5 if est_kind != 0 else 3
    pc = plant_consts(pp)
    # sensors: triad constants, and where each triad's normals sit in a sample's block
    tc1, tc2, tcg = (
        triad_consts(P, _TRI),
        triad_consts(P, _TRI + _TB),
        triad_consts(P, _TRI + 2 * _TB),
    )
    o1m = 3 if tc1[_T_SHARP] != 0.0 else 0  # a triad without motion noise draws none: its
    o2 = o1m + 3  # motion normals are then read at its white ones and not used
    o2m = o2 + 3 if tc2[_T_SHARP] != 0.0 else o2
    o3 = o2m + 3
    o3m = o3 + 3 if tcg[_T_SHARP] != 0.0 else o3
    per_sample = o3m + 3
    d1, d2, grav = P[_D1], P[_D2], P[_GRAV]
    enc_h, cpr, phase = P[_ENC_H], P[_CPR], P[_PHASE]
    enc_q = 2 * math.pi / cpr if cpr > 0 else 0.0
    calibrated = P[_CAL] != 0.0
    cb0, cb1, cb2, cb3 = P[_CALB], P[_CALB + 1], P[_CALB + 2], P[_CALB + 3]
    cb4, cb5, cb7 = P[_CALB + 4], P[_CALB + 5], P[_CALB + 7]
    cs0, cs1, cs2, cs3 = P[_CALS], P[_CALS + 1], P[_CALS + 2], P[_CALS + 3]
    cs4, cs5, cs7 = P[_CALS + 4], P[_CALS + 5], P[_CALS + 7]
    mu = P[_MU]
    kk = 1.0 / (1.0 - mu)  # dual-accelerometer gravity: (a1 − μ a2) / (1 − μ)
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
    # controller and actuator constants
    nk0, nk1, nk2 = P[_LQR_NK], P[_LQR_NK + 1], P[_LQR_NK + 2]
    xr0, xr1, xr2 = P[_LQR_XREF], P[_LQR_XREF + 1], P[_LQR_XREF + 2]
    lqr_lo, lqr_hi = P[_LQR_LO], P[_LQR_HI]
    pca, pcb = pid_consts(P, _PIDA), pid_consts(P, _PIDB)
    zero4 = (0.0, 0.0, 0.0, 0.0)
    sta, stb = zero4, zero4
    act_on, act_lim, act_step = P[_ACT_ON] != 0.0, P[_ACT_LIM], P[_ACT_STEP]
    # encoder state
    enc_angle, enc_count, enc_has_count, enc_first = 0.0, 0.0, False, True
    # FIFOs (deques) of measurements (10 columns) and commands
    cap_m = sdelay + 2
    ring_m = np.zeros((cap_m, 10))
    m_head, m_len = 0, 0
    cap_c = adelay + 1
    ring_c = np.zeros(cap_c)
    c_head, c_len = 0, adelay
    m0 = m1 = m2 = m3 = m4 = m5 = m6 = m7 = m8 = m9 = 0.0
    e0 = e1 = e2 = e3 = e4 = 0.0
    # metrics
    max_th, sum_th2, max_u, energy = 0.0, 0.0, 0.0, 0.0
    band = P[_SETTLE_BAND]
    settle, pending = 0.0, False
    prev_t, prev_u = 0.0, 0.0
    x0, x1, x2 = P[_X0], P[_X0 + 1], P[_X0 + 2]
    u_held, cmd = 0.0, 0.0
    i2 = 0.0  # ∫φ̇ dt over the last sensor period (the encoder's; trapezoid over the steps)
    was_armed, armed = False, False
    stopped = False
    ev_i = 0
    kb = 0  # first normal of the sample's block
    n_tk = 0
    n_s = 0
    phase_c = 0  # j mod ratio
    status = STATUS_OK
    for jj in range(-n_hold, n_samples + 1):
        hold = jj < 0
        t = jj * hs
        # ---- sensor
        if twin:
            xd1 = 0.0 if hold else _rhs3(x0, x1, x2, u_held, pc)[1]
            c, s = math.cos(x0), math.sin(x0)
            rate, accel = x1, xd1
            w2 = accel * accel
            fx0 = -s * grav + accel * d1
            fz0 = c * grav - rate * (rate * d1)
            m0, m1, m2 = _triad(tc1, fx0, 0.0, fz0, w2, noise[kb], noise[kb + 1],
                                noise[kb + 2], noise[kb + o1m], noise[kb + o1m + 1],
                                noise[kb + o1m + 2])  # fmt: skip
            fx1 = -s * grav + accel * d2
            fz1 = c * grav - rate * (rate * d2)
            m3, m4, m5 = _triad(tc2, fx1, 0.0, fz1, w2, noise[kb + o2], noise[kb + o2 + 1],
                                noise[kb + o2 + 2], noise[kb + o2m], noise[kb + o2m + 1],
                                noise[kb + o2m + 2])  # fmt: skip
            m6, m7, m8 = _triad(tcg, 0.0, rate, 0.0, 0.0, noise[kb + o3], noise[kb + o3 + 1],
                                noise[kb + o3 + 2], noise[kb + o3m], noise[kb + o3m + 1],
                                noise[kb + o3m + 2])  # fmt: skip
            kb += per_sample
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
            m9 = speed
        else:
            m0, m1, m2 = x0, x1, x2
        if rec and not hold:
            t_s[n_s] = t
            x_s[n_s, 0], x_s[n_s, 1], x_s[n_s, 2] = x0, x1, x2
            meas_s[n_s, 0], meas_s[n_s, 1], meas_s[n_s, 2] = m0, m1, m2
            if twin:
                meas_s[n_s, 3], meas_s[n_s, 4], meas_s[n_s, 5] = m3, m4, m5
                meas_s[n_s, 6], meas_s[n_s, 7], meas_s[n_s, 8] = m6, m7, m8
                meas_s[n_s, 9] = m9
        # ---- sensing FIFO (with no delay, the sample itself)
        if sdelay != 0:
            pushes = sdelay + 1 if (not hold and m_len == 0) else 1
            for _ in range(pushes):
                tail = m_head + m_len
                if tail >= cap_m:
                    tail -= cap_m
                row = ring_m[tail]
                row[0], row[1], row[2], row[3], row[4] = m0, m1, m2, m3, m4
                row[5], row[6], row[7], row[8], row[9] = m5, m6, m7, m8, m9
                m_len += 1
            if hold and m_len <= sdelay:
                continue
            row = ring_m[m_head]
            q0, q1, q2, q3, q4, q5, q7, q9 = (
                row[0],
                row[1],
                row[2],
                row[3],
                row[4],
                row[5],
                row[7],
                row[9],
            )
            m_head += 1
            if m_head == cap_m:
                m_head = 0
            m_len -= 1
        else:
            q0, q1, q2, q3, q4, q5, q7, q9 = m0, m1, m2, m3, m4, m5, m7, m9
        # ---- estimator
        if est_kind == 0:
            e0, e1, e2 = q0, q1, q2
        else:
            if calibrated:
                a1x = (q0 - cb0) / cs0
                a1y = (q1 - cb1) / cs1
                a1z = (q2 - cb2) / cs2
                a2x = (q3 - cb3) / cs3
                a2y = (q4 - cb4) / cs4
                a2z = (q5 - cb5) / cs5
                rate_m = (q7 - cb7) / cs7
            else:
                a1x, a1y, a1z, a2x, a2y, a2z, rate_m = q0, q1, q2, q3, q4, q5, q7
            gx = (a1x - mu * a2x) * kk
            gy = (a1y - mu * a2y) * kk
            gz = (a1z - mu * a2z) * kk
            if gx * gx + gy * gy + gz * gz == 0.0:
                status = STATUS_ZERO_GRAVITY
                break
            th_pend = math.atan2(gx, -gz)
            theta_acc = _mod_2pi(th_pend - math.pi + math.pi) - math.pi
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
            e0, e1, e2, e3, e4 = theta, rate_m - b_est, q9, theta_acc, b_est
        if hold:
            continue
        j = jj
        if rec:
            est_s[n_s, 0], est_s[n_s, 1], est_s[n_s, 2] = e0, e1, e2
            if q_est == 5:
                est_s[n_s, 3], est_s[n_s, 4] = e3, e4
        n_s += 1
        # ---- controller on ticks
        if phase_c == 0:
            armed = t >= arm_time
            if armed and not was_armed:
                sta, stb = zero4, zero4
            was_armed = armed
            if armed:
                if ctrl_kind == 0:
                    if not (math.isfinite(e0) and math.isfinite(e1) and math.isfinite(e2)):
                        status = STATUS_LQR_NONFINITE
                        break
                    v = nk0 * (e0 - xr0) + nk1 * (e1 - xr1) + nk2 * (e2 - xr2) - 0.0
                    cmd = min(max(v, lqr_lo), lqr_hi)
                elif ctrl_kind == 1:
                    if not (math.isfinite(e2) and math.isfinite(e0)):
                        status = STATUS_PID_NONFINITE
                        break
                    ref, sta = _pid_step(pca, sta, 0.0, e2)
                    cmd, stb = _pid_step(pcb, stb, ref, e0)
                else:
                    if not math.isfinite(e0):
                        status = STATUS_PID_NONFINITE
                        break
                    cmd, sta = _pid_step(pca, sta, 0.0, e0)
            else:
                cmd = 0.0
            if adelay != 0:  # actuation FIFO
                tail = c_head + c_len
                if tail >= cap_c:
                    tail -= cap_c
                ring_c[tail] = cmd
                u_c = ring_c[c_head]
                c_head += 1
                if c_head == cap_c:
                    c_head = 0
            else:
                u_c = cmd
            if act_on:
                vv = min(max(u_c, -act_lim), act_lim)
                u_held = vv if act_step == 0.0 else np.rint(vv / act_step) * act_step
            else:
                u_held = u_c
            if rec:
                t_tk[n_tk] = t
                x_tk[n_tk, 0], x_tk[n_tk, 1], x_tk[n_tk, 2] = x0, x1, x2
                u_tk[n_tk], cmd_tk[n_tk] = u_held, cmd
                arm_tk[n_tk] = 1.0 if armed else 0.0
                est_tk[n_tk, 0], est_tk[n_tk, 1], est_tk[n_tk, 2] = e0, e1, e2
                if q_est == 5:
                    est_tk[n_tk, 3], est_tk[n_tk, 4] = e3, e4
            # metrics of the tick (energy: the previous tick's input over the interval)
            max_th, sum_th2, settle, pending = _theta_metrics(x0, t, band, max_th, sum_th2,
                                                              settle, pending)  # fmt: skip
            if n_tk > 0:
                energy += prev_u * prev_u * (t - prev_t)
                max_u = max(max_u, abs(prev_u))
            prev_t, prev_u = t, u_held
            n_tk += 1
        phase_c += 1
        if phase_c == ratio:
            phase_c = 0
        if j == n_samples:
            break
        # ---- plant over one sensor period, events on step boundaries
        i2 = 0.0
        for i in range(sub):
            t_sub = t + i * h
            while ev_i < n_ev and events[ev_i, 0] <= t_sub + 1e-9 * h:
                x1 = x1 + events[ev_i, 1]
                x2 = x2 + events[ev_i, 2]
                ev_i += 1
            n0, n1, n2 = _rk4_3(x0, x1, x2, u_held, pc, h)
            hh = 0.5 * h
            i2 += hh * (x2 + n2)
            x0, x1, x2 = n0, n1, n2
        if abs(x0) >= fall or not (math.isfinite(x0) and math.isfinite(x1) and math.isfinite(x2)):
            stopped = True
            t_stop = (j + 1) * hs
            if rec:
                t_tk[n_tk] = t_stop
                x_tk[n_tk, 0], x_tk[n_tk, 1], x_tk[n_tk, 2] = x0, x1, x2
                u_tk[n_tk], cmd_tk[n_tk] = u_held, cmd
                arm_tk[n_tk] = arm_tk[n_tk - 1] if n_tk > 0 else 0.0
                est_tk[n_tk, 0], est_tk[n_tk, 1], est_tk[n_tk, 2] = e0, e1, e2
                if q_est == 5:
                    est_tk[n_tk, 3], est_tk[n_tk, 4] = e3, e4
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
