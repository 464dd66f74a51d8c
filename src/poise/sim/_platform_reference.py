"""The platform twin's loop in plain Python: the reference of the compiled kernel (private).

The same sequence as :func:`poise.sim._platform_kernels.run_impl`, written on the public
objects — :meth:`AirBearingPlatform.dynamics <poise.plants.air_bearing.AirBearingPlatform.
dynamics>`, :meth:`~poise.plants.air_bearing.AirBearingPlatform.step` and
:meth:`~poise.plants.air_bearing.AirBearingPlatform.wheel_torque`, :meth:`Mekf.update
<poise.fusion.mekf.Mekf.update>`, the triad error model in NumPy, the control kernels called
from Python — on the same pre-drawn random stream; the thrusters through
:class:`~poise.plants.actuators3d.Thrusters` (``pulse_width_modulate``, ``segments``,
``fuel``), the thruster slew's impulse through :class:`~poise.control.thruster_slew.
ThrusterSlew` and desaturation through :class:`~poise.control.momentum.ThrusterDesaturator`
(its ``h_target`` set to ``−J ω_ref`` each period, so that it unloads the stored momentum as
the kernel does). Slow (a few thousand periods per second);
:meth:`PlatformTwin.run(engine="python") <poise.sim.platform_twin.PlatformTwin.run>` runs it.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from poise.control._attitude_kernels import (
    distribute_impl,
    lqr_apply_impl,
    lqr_error_state_impl,
    magnetic_unload_impl,
    pd_torque_impl,
    slew_reference_impl,
)
from poise.rotation.dcm import matrix_from_quaternion
from poise.sim import _platform_kernels as K
from poise.sim._platform_pack import T_TO_UT, Packed

Array = NDArray[np.float64]


class _Triad:
    """One triad's error model on the pre-drawn stream, NumPy arithmetic."""

    def __init__(self, P: Array, base: int, noise: Array, n: int) -> None:
        self.T = P[base + K._T : base + K._T + 9].reshape(3, 3)
        self.b = P[base + K._B : base + K._B + 3]
        self.sig = P[base + K._SIG : base + K._SIG + 3]
        self.phi = P[base + K._PHI]
        self.gms = P[base + K._GMS : base + K._GMS + 3]
        self.gm0s = P[base + K._GM0S : base + K._GM0S + 3]
        self.rws = P[base + K._RWS : base + K._RWS + 3]
        self.q, self.range = P[base + K._QNT], P[base + K._RNG]
        o = [int(P[base + i]) for i in (K._OGM, K._OGM0, K._ORW, K._OWH)]
        self.gm = noise[o[0] : o[0] + 3 * n].reshape(n, 3) if o[0] >= 0 else None
        self.gm0 = noise[o[1] : o[1] + 3] if o[1] >= 0 else None
        self.rw = noise[o[2] : o[2] + 3 * n].reshape(n, 3) if o[2] >= 0 else None
        self.white = noise[o[3] : o[3] + 3 * n].reshape(n, 3)
        self.d_gm = np.zeros(3)
        self.d_rw = np.zeros(3)

    def read(self, k: int, x: Array) -> Array:
        y = self.T @ x + self.b
        if self.gm is not None:
            if k == 0:
                self.d_gm = self.gm0s * self.gm0
            self.d_gm = self.phi * self.d_gm + self.gms * self.gm[k]
            y = y + self.d_gm
        if self.rw is not None:
            if k > 0:
                self.d_rw = self.d_rw + self.rws * self.rw[k]
            y = y + self.d_rw
        y = y + self.sig * self.white[k]
        if self.q > 0:
            y = np.round(y / self.q) * self.q
        return np.clip(y, -self.range, self.range)


def run_python(twin: object, pk: Packed, noise: Array, out_x: Array, out_s: Array) -> None:
    """Fill ``out_x`` and ``out_s`` as :func:`~poise.sim._platform_kernels.run_impl` does."""
    plant = twin.plant  # type: ignore[attr-defined]
    cfg = twin.config  # type: ignore[attr-defined]
    P = pk.P
    n = pk.n_wheels
    ns = pk.n_ticks + 1
    dt, sub = P[K._DT], int(P[K._SUB])
    h = dt / sub
    est_mekf, ctrl_pd = P[K._EST] == 1.0, P[K._CTRL] == 0.0
    mekf = twin.new_mekf()  # type: ignore[attr-defined]
    triads = [_Triad(P, K._TRI + i * K._TB, noise, ns) for i in range(3)]
    phase = noise[pk.phase_offset : pk.phase_offset + n]
    cpr = P[K._CPR]
    qe = 2.0 * math.pi / cpr if cpr > 0 else 0.0
    w_sp = cfg.params.wheels
    jt = np.ascontiguousarray(cfg.params.inertia)
    lever = P[K._LEVER : K._LEVER + 3]
    axis = P[K._AXIS : K._AXIS + 3].copy()
    kp, kd = P[K._KP : K._KP + 3].copy(), P[K._KD : K._KD + 3].copy()
    speed_ref = pk.x0[7:].copy()
    x = pk.x0.copy()
    tau, dip = np.zeros(n), np.zeros(3)
    angle, count = np.zeros(n), np.zeros(n)
    enc = np.zeros(n)
    qref, wref, wdref = np.empty(4), np.empty(3), np.empty(3)
    thr_mode, thr = int(P[K._THR_MODE]), cfg.thrusters
    m_pwm, pp = max(1, int(P[K._THR_TICKS])), P[K._THR_PERIOD]
    if thr_mode == 1:
        ts = twin.thruster_slew(P[K._ANGLE], axis)  # type: ignore[attr-defined]
    elif thr_mode == 2:
        from poise.control.momentum import ThrusterDesaturator

        desat = ThrusterDesaturator(plant, thr, gain=cfg.desat_gain,
                                    torque_max=cfg.desat_torque_max, period=pp)  # fmt: skip
    on = on_t = np.zeros(pk.n_thr)
    pend, fuel = np.zeros(3), 0.0
    lim = plant.limit_rows[0]
    for k in range(ns):
        t = k * dt
        xd = plant.dynamics(x, tau, dip, None)
        w, wd = x[4:7], xd[4:7]
        r = matrix_from_quaternion(x[:4])
        f = r.T @ np.array([0.0, 0.0, P[K._GRAV]]) + np.cross(wd, lever)
        f = f + np.cross(w, np.cross(w, lever))
        gyr = triads[0].read(k, w)
        acc = triads[1].read(k, f)
        mag = triads[2].read(k, (r.T @ cfg.params.lab_field) * T_TO_UT)
        if k == 0:
            count = np.floor(phase + angle / qe) if qe > 0 else np.zeros(n)
            enc = x[7:].copy()
        elif qe > 0:
            c = np.floor(phase + angle / qe)
            enc = (c - count) * qe / dt
            count = c
        else:
            enc = angle / dt
            angle = np.zeros(n)
        if est_mekf:
            q_c = mekf.update(gyr, acc, mag if cfg.use_mag else None)
            w_c = gyr - mekf.bias
        else:
            q_c, w_c = x[:4].copy(), x[4:7].copy()
        slew_reference_impl(t - P[K._TSLEW], pk.q_start, axis, P[K._ANGLE], P[K._ACC],
                            P[K._RATE], qref, wref, wdref)  # fmt: skip
        hw = w_sp.axes @ (w_sp.inertias * enc)
        tb = np.empty(3)
        cmd = np.empty(n)
        if thr_mode == 1:
            cmd = np.zeros(n)
        elif ctrl_pd:
            pd_torque_impl(q_c, w_c, qref, wref, wdref, hw, jt, kp, kd, tb)
            distribute_impl(tb, pk.dist, cmd)
        else:
            pd_torque_impl(q_c, w_c, qref, wref, wdref, hw, jt, np.zeros(3), np.zeros(3), tb)
            distribute_impl(tb, pk.dist, cmd)
            err, ufb = np.empty(6 + n), np.empty(n)
            lqr_error_state_impl(np.r_[q_c, w_c, enc], qref, wref, speed_ref, err)
            lqr_apply_impl(pk.gain, err, ufb)
            cmd = cmd + ufb
        if P[K._MD_GAIN] > 0:
            dh = -(jt @ w_c + hw)
            dip = np.empty(3)
            magnetic_unload_impl(mag / T_TO_UT, dh, P[K._MD_GAIN],
                                 P[K._MD_MAX : K._MD_MAX + 3].copy(), dip)  # fmt: skip
        if thr_mode:
            ph = k % m_pwm
            if ph == 0:
                xm = np.r_[q_c, w_c, enc]
                if thr_mode == 1:
                    h_imp = ts._impulse(xm, t - P[K._TSLEW])
                    on = thr.pulse_width_modulate(h_imp / pp, pp)
                else:
                    desat.h_target = -(jt @ wref)
                    on = desat.on_times(xm)
            on_t = np.clip(on - ph * dt, 0.0, dt)
            if thr_mode == 2:  # the wheels absorb the thrusters' impulse (feedforward)
                pend = pend + thr.torque_matrix @ on_t
                ffw = pk.dist @ pend
                a = np.abs(ffw) / dt
                big = a > K.FF_MARGIN * lim
                sc = min(1.0, float(np.min(K.FF_MARGIN * lim[big] / a[big]))) if big.any() else 1.0
                cmd = cmd - sc * ffw / dt
                pend = pend - sc * pend
        tau = plant.wheel_torque(cmd, x[7:])
        out_x[k] = x
        s = out_s[k]
        s[K.S_QEST : K.S_QEST + 4], s[K.S_QREF : K.S_QREF + 4] = q_c, qref
        s[K.S_WREF : K.S_WREF + 3], s[K.S_GYR : K.S_GYR + 3] = wref, gyr
        s[K.S_ACC : K.S_ACC + 3], s[K.S_MAG : K.S_MAG + 3] = acc, mag
        s[K.S_BIAS : K.S_BIAS + 3] = mekf.bias if est_mekf else 0.0
        s[K.S_PSIG : K.S_PSIG + 3] = np.sqrt(np.diag(mekf._state.P)[:3]) if est_mekf else 0.0
        s[K.S_DIP : K.S_DIP + 3] = dip
        s[K.S_WHEEL : K.S_WHEEL + n] = enc
        s[K.S_WHEEL + n : K.S_WHEEL + 2 * n] = cmd
        s[K.S_WHEEL + 2 * n : K.S_WHEEL + 3 * n] = tau
        if pk.n_thr:
            s[K.S_WHEEL + 3 * n : K.S_WHEEL + 3 * n + pk.n_thr] = on_t
            s[K.S_WHEEL + 3 * n + pk.n_thr] = fuel
            fuel += thr.fuel(on_t)
        if k == ns - 1:
            break
        if thr_mode:
            for seg_len, tq in zip(*thr.segments(on_t, dt), strict=True):
                ms = max(1, math.ceil(seg_len / h - 1e-9))
                for _ in range(ms):
                    y = plant.step(x, seg_len / ms, tau, dip, tq, substeps=1)
                    angle = angle + 0.5 * (seg_len / ms) * (x[7:] + y[7:])
                    x = y
            continue
        for _ in range(sub):
            y = plant.step(x, h, tau, dip, None, substeps=1)
            angle = angle + 0.5 * h * (x[7:] + y[7:])
            x = y
