r"""numba kernels of the air-bearing platform's closed loop (see :mod:`poise.sim.platform_twin`).

One run, per control period ``Δt`` (ticks ``t_k = k Δt``, ``k = 0 … N``):

1. **sense** at ``x_k``: the IMU at the lever arm ``r`` from the bearing's centre reads the
   rate ``ω``, the specific force ``f = Rᵀ(q)(0, 0, g) + ω̇ × r + ω × (ω × r)`` (``ω̇`` from
   the plant's right-hand side with the inputs of the period just ended) and the lab field
   ``10⁶ Rᵀ(q) B_E`` µT, each through the triad error model of
   :func:`poise.sensors.error_model.apply_triad_errors` (``T x + b + Gauss–Markov drift +
   random walk + white noise``, rounded to the LSB, clipped to the range); the wheel
   encoders count ``⌊phase + θ_w / q⌋`` with the wheel angle ``θ_w`` integrated over the
   substeps (trapezoid) and give the speed as counts × ``q / Δt``;
2. **estimate**: one sample of the MEKF (:func:`poise.fusion._mekf_kernels.mekf_batch_impl`
   on one-row views: its state arrays carry over), or the truth;
3. **control**: the eigen-axis slew reference, then the quaternion PD with gyroscopic
   compensation (body torque, distributed to the wheels by ``τ_m = D τ_b``, ``D = −A⁺``) or
   the LQR ``τ_m = D(J ω̇_ref + ω × (Jω + h)) − K e`` on ``e = [δθ, ω − ω_ref, Ω − Ω_ref]``
   with ``Ω_ref = Ω_0 + I_w⁻¹ D J ω_ref`` (the wheel speeds that hold the reference's
   momentum); optional magnetorquer momentum dumping ``m = k (H × B)/|B|²`` clipped per axis;
   the drives' limits (:func:`poise.plants._rigid_body_kernels.wheel_torque_impl`);
   optional thrusters (:mod:`poise.sim._platform_thrusters`): the thesis's thruster slew with
   the wheels off (``τ_m = 0``), or desaturation while the wheels hold the attitude — then the
   wheels are also told to absorb the thrusters' known impulse (feedforward: the impulse not
   yet absorbed, ``p``, asks for the body torque ``−p/Δt``, scaled to within 80 % of every
   wheel's torque limit; what is left waits for the next tick);
4. **advance** the plant by ``Δt`` in RK4 substeps with the inputs held (with thrusters: per
   segment of constant thruster torque, each with its own RK4 steps).

Everything arrives packed in float64 arrays (layout below, filled by
:mod:`poise.sim._platform_pack`) so each kernel compiles once for every configuration. The
noise is drawn beforehand (``noise``, flat, offsets in ``P``) in the order of
:func:`~poise.sensors.error_model.apply_triad_errors`.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import prange
from numpy.typing import NDArray

from poise.control._attitude_kernels import (
    distribute_impl,
    lqr_apply_impl,
    lqr_error_state_impl,
    magnetic_unload_impl,
    pd_torque_impl,
    slew_reference_impl,
)
from poise.fusion._mekf_kernels import mekf_batch_impl
from poise.plants._actuator_kernels import pwm_on_times_impl, thruster_segments_impl
from poise.plants._rigid_body_kernels import rhs_impl, rk4_impl, wheel_torque_impl
from poise.rotation.kernels import qrot_inv
from poise.sim._platform_thrusters import (
    carry_update_impl,
    desaturation_want_impl,
    segment_substeps,
    thruster_slew_impulse_impl,
    tick_on_times_impl,
)

Array = NDArray[np.float64]

# ---------------------------------------------------------------- layout of P
_DT, _SUB, _NSTEP, _EST, _CTRL, _TSLEW, _ANGLE, _ACC, _RATE = range(9)
_AXIS = 9  # 3
_KP = 12  # 3
_KD = 15  # 3
_LEVER = 18  # 3
_GRAV = 21
_MAGSCALE = 22
_CPR = 23
_MD_GAIN = 24
_MD_MAX = 25  # 3
_PHASE_OFF = 28
_USE_MAG = 29
_TRI = 30  # three triad blocks: gyro, accelerometer, magnetometer
# one triad block
_T, _B, _SIG, _PHI, _GMS, _GM0S, _RWS, _QNT, _RNG, _OGM, _OGM0, _ORW, _OWH = (
    0, 9, 12, 15, 16, 19, 22, 25, 26, 27, 28, 29, 30,
)  # fmt: skip
_TB = 31
# thrusters (after the triads): mode (0 none, 1 thruster slew, 2 desaturation), thrusters
# recorded, PWM period in ticks and in s, minimum on-time, slew gain k_a, attitude dead band,
# impulse dead band, desaturation gain and torque limit
_THR = _TRI + 3 * _TB
_THR_MODE, _NTHR, _THR_TICKS, _THR_PERIOD, _THR_TMIN = _THR, _THR + 1, _THR + 2, _THR + 3, _THR + 4
_TS_KA, _TS_DB, _TS_HDB, _DS_GAIN, _DS_TMAX = _THR + 5, _THR + 6, _THR + 7, _THR + 8, _THR + 9
N_P = _THR + 10
#: Fraction of each wheel's torque limit the desaturation feedforward may use.
FF_MARGIN = 0.8
#: Recorded channels of ``out_s`` (per tick): estimate q (4), reference q (4), reference
#: rate (3), gyro (3), accelerometer (3), magnetometer (3), gyro bias estimate (3), MEKF
#: attitude σ (3, rad, Earth frame), dipole (3); then the measured wheel speeds (n), the
#: commanded (n) and the applied (n) wheel torques; then, with thrusters, each thruster's
#: on-time over the period after the tick (k, s) and the fuel used until the tick (1, kg).
S_QEST, S_QREF, S_WREF, S_GYR, S_ACC, S_MAG, S_BIAS, S_PSIG, S_DIP, S_WHEEL = (
    0, 4, 8, 11, 14, 17, 20, 23, 26, 29,
)  # fmt: skip


@numba.njit(cache=True)
def round_half_even(x: float) -> float:
    """``x`` rounded to the nearest integer, ties to even (as ``numpy.round``)."""
    r = math.floor(x + 0.5)
    if r - x == 0.5 and r % 2.0 != 0.0:
        r -= 1.0
    return r


@numba.njit(cache=True)
def triad_impl(P: Array, base: int, k: int, x: Array, drift: Array, noise: Array, out: Array):  # noqa: ANN201
    """Sample ``k`` of one triad: the reading of the true ``x`` (3,) into ``out`` (3,).

    ``drift`` (6,) holds the Gauss–Markov and random-walk states, updated here.
    """
    for i in range(3):
        y = P[base + _T + 3 * i] * x[0] + P[base + _T + 3 * i + 1] * x[1]
        y += P[base + _T + 3 * i + 2] * x[2]
        y += P[base + _B + i]
        ogm = int(P[base + _OGM])
        if ogm >= 0:
            if k == 0:
                drift[i] = P[base + _GM0S + i] * noise[int(P[base + _OGM0]) + i]
            drift[i] = P[base + _PHI] * drift[i] + P[base + _GMS + i] * noise[ogm + 3 * k + i]
            y += drift[i]
        orw = int(P[base + _ORW])
        if orw >= 0:
            if k > 0:
                drift[3 + i] += P[base + _RWS + i] * noise[orw + 3 * k + i]
            y += drift[3 + i]
        y += P[base + _SIG + i] * noise[int(P[base + _OWH]) + 3 * k + i]
        q = P[base + _QNT]
        if q > 0.0:
            y = round_half_even(y / q) * q
        rng = P[base + _RNG]
        out[i] = min(max(y, -rng), rng)


@numba.njit(cache=True)
def run_impl(  # noqa: PLR0913, PLR0915
    x0: Array, P: Array, noise: Array, js_inv: Array, jt: Array, axes: Array, wheel: Array,
    env: Array, limits: Array, dist: Array, gain: Array, q_start: Array, mprm: Array,
    mdt: Array, mq: Array, mb: Array, mp: Array, maux: Array, mmc: Array, tmat: Array,
    gtor: Array, gcost: Array, grp: NDArray[np.int64], flow: Array, out_x: Array, out_s: Array,
) -> None:  # fmt: skip
    """One closed-loop run (module docstring); writes ``out_x`` (N + 1, 7 + n) and ``out_s``.

    ``x0`` (7 + n,) the initial state; ``dist`` (n, 3) ``D = −A⁺``; ``gain`` (n, 6 + n) the
    LQR gain; ``q_start`` (4,) the reference before the slew; ``mprm`` the MEKF's packed
    parameters, ``mdt`` (nominal period, max gap, gyro hold time) and its state ``mq, mb,
    mp, maux, mmc`` (updated in place); the thrusters' ``tmat`` (3, k) torque per thruster
    (N·m), ``gtor`` (3, G), ``gcost`` (G,), ``grp`` (k,) as
    :func:`~poise.plants._actuator_kernels.pwm_on_times_impl` takes them and ``flow`` (k,) the
    mass flows (kg/s) (any shapes when ``P[_THR_MODE]`` is 0).
    """
    n = axes.shape[1]
    nx = 7 + n
    dt, sub, nstep = P[_DT], int(P[_SUB]), int(P[_NSTEP])
    est_kind, ctrl_kind = int(P[_EST]), int(P[_CTRL])
    use_mag = P[_USE_MAG] != 0.0
    h = dt / sub
    cpr = P[_CPR]
    qe = 2.0 * math.pi / cpr if cpr > 0.0 else 0.0
    # MEKF one-row views and outputs
    g1, a1, m1 = np.empty((1, 3)), np.empty((1, 3)), np.empty((1, 3))
    m_in = m1 if use_mag else np.zeros((0, 3))
    dts = np.array([mdt[0]])
    o_q, o_b, o_f = np.empty((1, 4)), np.empty((1, 3)), np.empty(1, dtype=np.uint8)
    e6, e3, e0 = np.empty((0, 6)), np.empty((0, 3)), np.empty(0)
    e4, e21 = np.empty((0, 4)), np.empty((0, 21))
    # scratch
    x = x0.copy()
    xd = np.empty(nx)
    tau = np.zeros(n)
    cmd = np.zeros(n)
    dip = np.zeros(3)
    zero3 = np.zeros(3)
    drift = np.zeros((3, 6))
    tru = np.empty(3)
    rd = np.empty(3)
    gyr, acc, mag = np.empty(3), np.empty(3), np.empty(3)
    g_e = np.array([0.0, 0.0, P[_GRAV]])
    b_e = env[4:7].copy()
    enc = np.empty(n)
    angle = np.zeros(n)
    count = np.zeros(n)
    qref, wref, wdref = np.empty(4), np.empty(3), np.empty(3)
    hw = np.empty(3)
    tb = np.empty(3)
    err = np.empty(6 + n)
    xm = np.empty(nx)
    ufb = np.empty(n)
    bb, dh = np.empty(3), np.empty(3)
    md_max = P[_MD_MAX : _MD_MAX + 3].copy()
    speed_ref = x0[7:].copy()
    q_c, w_c = np.empty(4), np.empty(3)
    lever = P[_LEVER : _LEVER + 3]
    axis = P[_AXIS : _AXIS + 3]
    kp, kd = P[_KP : _KP + 3], P[_KD : _KD + 3]
    ph = int(P[_PHASE_OFF])
    # thrusters
    thr_mode, nthr = int(P[_THR_MODE]), int(P[_NTHR])
    m_pwm, pp, tmin = max(1, int(P[_THR_TICKS])), P[_THR_PERIOD], P[_THR_TMIN]
    kt = tmat.shape[1]
    on, on_t = np.zeros(kt), np.zeros(kt)
    carry, pend, ffw, want = np.zeros(3), np.zeros(3), np.empty(n), np.zeros(3)
    h_imp, tq, qn, wn, wdn = np.empty(3), np.zeros(3), np.empty(4), np.empty(3), np.empty(3)
    seg_end, seg_tq = np.empty(kt + 1), np.empty((3, kt + 1))
    fuel = 0.0
    s_thr = S_WHEEL + 3 * n
    for k in range(nstep + 1):
        t = k * dt
        # ---- sense
        rhs_impl(x, tau, dip, zero3, js_inv, jt, axes, wheel, env, xd)
        w = x[4:7]
        cx = w[1] * lever[2] - w[2] * lever[1]
        cy = w[2] * lever[0] - w[0] * lever[2]
        cz = w[0] * lever[1] - w[1] * lever[0]
        rd[0], rd[1], rd[2] = qrot_inv(x[0], x[1], x[2], x[3], g_e[0], g_e[1], g_e[2])
        tru[0] = rd[0] + (xd[5] * lever[2] - xd[6] * lever[1]) + (w[1] * cz - w[2] * cy)
        tru[1] = rd[1] + (xd[6] * lever[0] - xd[4] * lever[2]) + (w[2] * cx - w[0] * cz)
        tru[2] = rd[2] + (xd[4] * lever[1] - xd[5] * lever[0]) + (w[0] * cy - w[1] * cx)
        triad_impl(P, _TRI, k, w, drift[0], noise, gyr)
        triad_impl(P, _TRI + _TB, k, tru, drift[1], noise, acc)
        rd[0], rd[1], rd[2] = qrot_inv(x[0], x[1], x[2], x[3], b_e[0], b_e[1], b_e[2])
        for i in range(3):
            rd[i] *= P[_MAGSCALE]
        triad_impl(P, _TRI + 2 * _TB, k, rd, drift[2], noise, mag)
        for i in range(n):
            if k == 0:
                count[i] = math.floor(noise[ph + i] + angle[i] / qe) if qe > 0.0 else 0.0
                enc[i] = x[7 + i]
            elif qe > 0.0:
                c = math.floor(noise[ph + i] + angle[i] / qe)
                enc[i] = (c - count[i]) * qe / dt
                count[i] = c
            else:
                enc[i] = angle[i] / dt
                angle[i] = 0.0
        # ---- estimate
        if est_kind == 1:
            for i in range(3):
                g1[0, i], a1[0, i], m1[0, i] = gyr[i], acc[i], mag[i]
            mekf_batch_impl(
                g1, a1, m_in, use_mag, dts, mdt[0], mdt[1], mdt[2], mprm, mq, mb, mp, maux,
                mmc, o_q, o_b, o_f, e6, e3, e3, e0, e4, e21, e21,
            )  # fmt: skip
            for i in range(4):
                q_c[i] = o_q[0, i]
            for i in range(3):
                w_c[i] = gyr[i] - o_b[0, i]
        else:
            for i in range(4):
                q_c[i] = x[i]
            for i in range(3):
                w_c[i] = x[4 + i]
        # ---- control
        slew_reference_impl(
            t - P[_TSLEW], q_start, axis, P[_ANGLE], P[_ACC], P[_RATE], qref, wref, wdref
        )
        for i in range(3):
            hw[i] = 0.0
            for j in range(n):
                hw[i] += axes[i, j] * wheel[0, j] * enc[j]
        if thr_mode == 1:  # the thruster slew: the wheels are off
            for j in range(n):
                cmd[j] = 0.0
        elif ctrl_kind == 0:
            pd_torque_impl(q_c, w_c, qref, wref, wdref, hw, jt, kp, kd, tb)
            distribute_impl(tb, dist, cmd)
        else:
            # feedforward J ω̇_r + ω × H (the PD law with zero gains), then u = D τ_ff − K e
            pd_torque_impl(q_c, w_c, qref, wref, wdref, hw, jt, zero3, zero3, tb)
            distribute_impl(tb, dist, cmd)
            for i in range(4):
                xm[i] = q_c[i]
            for i in range(3):
                xm[4 + i] = w_c[i]
            for j in range(n):
                xm[7 + j] = enc[j]
            lqr_error_state_impl(xm, qref, wref, speed_ref, err)
            lqr_apply_impl(gain, err, ufb)
            for j in range(n):
                cmd[j] += ufb[j]
        # momentum dumping by magnetorquers: m = k (B × Δh)/|B|², Δh = −H (to zero momentum)
        kmd = P[_MD_GAIN]
        if kmd > 0.0:
            for i in range(3):
                bb[i] = mag[i] / P[_MAGSCALE]
                dh[i] = -(jt[i, 0] * w_c[0] + jt[i, 1] * w_c[1] + jt[i, 2] * w_c[2] + hw[i])
            magnetic_unload_impl(bb, dh, kmd, md_max, dip)
        if thr_mode != 0:
            pk_ = k % m_pwm
            if pk_ == 0:  # a new PWM period: the on-times from its start
                if thr_mode == 1:
                    slew_reference_impl(t - P[_TSLEW] + pp, q_start, axis, P[_ANGLE], P[_ACC],
                                        P[_RATE], qn, wn, wdn)  # fmt: skip
                    thruster_slew_impulse_impl(q_c, w_c, qref, wn, jt, pp, P[_TS_KA],
                                               P[_TS_DB], P[_TS_HDB], h_imp)  # fmt: skip
                    for i in range(3):
                        tq[i] = h_imp[i] / pp
                else:
                    for i in range(3):
                        dh[i] = jt[i, 0] * wref[0] + jt[i, 1] * wref[1] + jt[i, 2] * wref[2] + hw[i]
                    desaturation_want_impl(dh, P[_DS_GAIN], P[_DS_TMAX], pp, carry, want)
                    for i in range(3):
                        tq[i] = want[i] / pp
                pwm_on_times_impl(tq, pp, gtor, gcost, grp, tmin, on)
                if thr_mode == 2:
                    carry_update_impl(want, tmat, on, carry)
            tick_on_times_impl(on, pk_ * dt, dt, on_t)
            if thr_mode == 2:  # the wheels absorb the thrusters' impulse (feedforward)
                for i in range(3):
                    for j in range(kt):
                        pend[i] += tmat[i, j] * on_t[j]
                distribute_impl(pend, dist, ffw)
                sc = 1.0
                for j in range(n):
                    a = abs(ffw[j]) / dt
                    if a > FF_MARGIN * limits[0, j]:
                        sc = min(sc, FF_MARGIN * limits[0, j] / a)
                for j in range(n):
                    cmd[j] -= sc * ffw[j] / dt
                for i in range(3):
                    pend[i] -= sc * pend[i]
        wheel_torque_impl(cmd, x[7:], limits, tau)
        # ---- record
        for i in range(nx):
            out_x[k, i] = x[i]
        for i in range(4):
            out_s[k, S_QEST + i] = q_c[i]
            out_s[k, S_QREF + i] = qref[i]
        for i in range(3):
            out_s[k, S_WREF + i] = wref[i]
            out_s[k, S_GYR + i] = gyr[i]
            out_s[k, S_ACC + i] = acc[i]
            out_s[k, S_MAG + i] = mag[i]
            out_s[k, S_BIAS + i] = o_b[0, i] if est_kind == 1 else 0.0
            out_s[k, S_PSIG + i] = math.sqrt(mp[i, i]) if est_kind == 1 else 0.0
            out_s[k, S_DIP + i] = dip[i]
        for j in range(n):
            out_s[k, S_WHEEL + j] = enc[j]
            out_s[k, S_WHEEL + n + j] = cmd[j]
            out_s[k, S_WHEEL + 2 * n + j] = tau[j]
        if nthr > 0:
            for j in range(nthr):
                out_s[k, s_thr + j] = on_t[j]
            out_s[k, s_thr + nthr] = fuel
            for j in range(kt):
                fuel += flow[j] * on_t[j]
        if k == nstep:
            break
        # ---- advance: per segment of constant thruster torque (one segment without
        # thrusters), each in RK4 steps of about h (exactly h without thrusters), the wheel
        # angle by the trapezoid
        n_seg = 1
        if thr_mode != 0:
            n_seg = thruster_segments_impl(on_t, dt, tmat, seg_end, seg_tq)
        start = 0.0
        for sg in range(n_seg):
            if thr_mode != 0:
                seg_len = seg_end[sg] - start
                start = seg_end[sg]
                ms = segment_substeps(seg_len, h)
                hs = seg_len / ms
                for i in range(3):
                    tq[i] = seg_tq[i, sg]
            else:
                ms, hs = sub, h
                for i in range(3):
                    tq[i] = 0.0
            for _ in range(ms):
                y = rk4_impl(x, tau, dip, tq, hs, 1, js_inv, jt, axes, wheel, env)
                for j in range(n):
                    angle[j] += 0.5 * hs * (x[7 + j] + y[7 + j])
                x = y


@numba.njit(cache=True, parallel=True)
def run_batch_impl(
    x0: Array, P: Array, noise: Array, js_inv: Array, jt: Array, axes: Array, wheel: Array,
    env: Array, limits: Array, dist: Array, gain: Array, q_start: Array, mprm: Array,
    mdt: Array, mq: Array, mb: Array, mp: Array, maux: Array, mmc: Array, tmat: Array,
    gtor: Array, gcost: Array, grp: NDArray[np.int64], flow: Array, out_x: Array, out_s: Array,
) -> None:  # fmt: skip
    """:func:`run_impl` for ``R`` runs in parallel: ``noise`` (R, m), ``out_x`` (R, N + 1, ·),
    ``out_s`` (R, N + 1, ·); every run starts from copies of the MEKF state."""
    for r in prange(noise.shape[0]):
        run_impl(
            x0, P, noise[r], js_inv, jt, axes, wheel, env, limits, dist, gain, q_start, mprm,
            mdt, mq.copy(), mb.copy(), mp.copy(), maux.copy(), mmc.copy(), tmat, gtor, gcost,
            grp, flow, out_x[r], out_s[r],
        )  # fmt: skip
