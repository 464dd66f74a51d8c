"""Plain NumPy reference of the MEKF (``poise.fusion.mekf``), written in matrix form.

Independent of the numba kernel's unrolled loops: the prediction is ``F P Fᵀ + Q`` with full
matrices, each update the textbook Joseph form ``(I − K H) P (I − K H)ᵀ + K r Kᵀ``, the low-pass
coefficients come from :func:`scipy.signal.butter`, rotations from scipy's ``Rotation``. The
detector logic follows the algorithm described in the module docstring of
:mod:`poise.fusion.mekf`, including per-sample periods (everything over the step uses
``h = min(dt, max_gap)``, the process noise the full ``dt`` plus the unintegrated rotation,
the accelerometer low-pass the nominal period's coefficients; the noise's period at most
1e9 s and the variances capped by scaling their rows and columns of P)
and gyro dropouts bridged with the last valid rate. Slow (pure Python per sample): for short
test sequences only.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import butter
from scipy.spatial.transform import Rotation

F_INVALID_GYR, F_INVALID_ACC, F_INVALID_MAG = 1, 2, 4
F_ACC_REJECTED, F_MAG_DISTURBED, F_REST, F_GAP = 8, 16, 32, 64
MAX_NOISE_PERIOD = 1e9  # s: the longest period the process noise accumulates over
MAX_GYR, MAX_ACC, MAX_MAG = 1e4, 1e5, 1e12  # beyond these a sample is invalid, like NaN


def _possible(x, bound) -> bool:  # noqa: ANN001
    """Every component finite and within ±bound."""
    return bool(np.all(np.abs(x) <= bound))


def _rot(q: np.ndarray) -> np.ndarray:
    """R(q) of a scalar-first quaternion via scipy (scalar-last)."""
    return Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, v1 = a[0], a[1:]
    w2, v2 = b[0], b[1:]
    return np.concatenate([[w1 * w2 - v1 @ v2], w1 * v2 + w2 * v1 + np.cross(v1, v2)])


def _qexp(r: np.ndarray) -> np.ndarray:
    x, y, z, w = Rotation.from_rotvec(r).as_quat()
    return np.array([w, x, y, z])


class ReferenceMekf:
    """One-sample-at-a-time MEKF on NumPy matrices (same algorithm as the kernel)."""

    def __init__(self, p, dt: float, use_mag: bool, max_gap=None, hold_max=0.1) -> None:  # noqa: ANN001
        self.p, self.dt, self.use_mag = p, dt, use_mag
        self.max_gap = 5.0 * dt if max_gap is None else max_gap
        self.hold_max = hold_max
        self.last_g, self.age = np.zeros(3), math.inf
        self.q = np.array([1.0, 0.0, 0.0, 0.0])
        self.b = np.zeros(3)
        self.P = self._p0()
        self.init = False
        self.head_init = False
        fc = math.sqrt(2.0) / (2.0 * math.pi * p.acc_tau)  # low-pass at the nominal period
        bb, aa = butter(2, fc, btype="low", fs=1.0 / dt)
        self.lp_b, self.lp_a = bb / aa[0], aa / aa[0]
        self.s1 = np.zeros(3)
        self.s2 = np.zeros(3)
        self.glp = self.alp = None
        self.rest_t = 0.0
        self.mag_init = False
        self.cur = self.ref = self.cand = None  # (norm, dip)
        self.cand_t = self.dist_t = self.ref_t = 0.0
        self.avg_t = -1.0  # initial averaging phase: time in it (-1: over)
        self.avg_m = np.zeros(3)
        self.avg_c = np.zeros(2)
        # bias protections (poise.fusion._mekf_bias) and the heading χ² state (_mekf_mag)
        self.last_a, self.a_rep_t, self.dw2, self.dyn = np.zeros(3), 0.0, 0.0, 0.0
        self.innov_lp, self.chi_t, self.ret_t = 0.0, 0.0, math.inf

    def _p0(self) -> np.ndarray:
        p = self.p
        h2 = p.heading_init**2 if self.use_mag else p.tilt_init**2
        return np.diag([p.tilt_init**2, p.tilt_init**2, h2] + [p.bias_init**2] * 3)

    @staticmethod
    def _update(P, dx, i, innov, r, first_row, schmidt=False):  # noqa: ANN001, ANN205
        h = np.zeros(6)
        h[i] = 1.0
        k = P @ h / (h @ P @ h + r)
        k[:first_row] = 0.0
        if schmidt:  # the bias is a consider state: no gain on it
            k[3:] = 0.0
        ikh = np.eye(6) - np.outer(k, h)
        return ikh @ P @ ikh.T + r * np.outer(k, k), dx + k * innov

    def step(self, gyr, acc, mag, dt=None):  # noqa: ANN001, ANN201, PLR0912, PLR0915
        """One sample (period ``dt``, default the fixed one); returns (q, b, flags, P diag)."""
        p = self.p
        t_period = self.dt if dt is None else dt
        dt = min(t_period, self.max_gap)  # the step everything but the process noise uses
        self.h = dt
        flags = F_GAP if t_period > self.max_gap else 0
        t_full = min(t_period, MAX_NOISE_PERIOD)  # the process noise's period
        gyr_ok = _possible(gyr, MAX_GYR)
        g_rep = False
        if gyr_ok and p.stale_max > 0.0 and self.age == 0.0:
            g_rep = bool(np.all(np.asarray(gyr) == self.last_g))
            if not g_rep:
                self.dw2 = float(np.sum((np.asarray(gyr) - self.last_g) ** 2))
        if gyr_ok:
            self.last_g, self.age = np.array(gyr, dtype=float), 0.0
            rate = self.last_g
        else:
            flags |= F_INVALID_GYR
            self.age += t_period
            rate = self.last_g if self.age <= self.hold_max else None
        if self.init:
            qa = p.gyr_noise**2 * t_full
            if rate is not None:
                w = rate - self.b
                self.q = _qmul(self.q, _qexp(w * dt))
                self.q /= np.linalg.norm(self.q)
                qa += p.gyr_rate_noise**2 * t_full * (w @ w)
                qa += (w @ w) * max(t_full - dt, 0.0) ** 2 / 3.0  # the rotation not integrated
                if g_rep:
                    qa += self.dw2 * dt * dt / 3.0  # the rate change a hold hides
                f = np.eye(6)
                f[:3, 3:] = -_rot(self.q) * dt
                self.P = f @ self.P @ f.T
            self.P += np.diag([qa] * 3 + [p.bias_rw**2 * t_full] * 3)
            caps = [max(math.pi**2, p.tilt_init**2, p.heading_init**2)] * 3
            caps += [max(p.bias_init**2, p.bias_clip**2)] * 3
            scale = np.sqrt(np.minimum(1.0, np.array(caps) / np.diag(self.P)))
            self.P = self.P * np.outer(scale, scale)
        pb_prior = np.diag(self.P)[3:].copy()
        # accelerometer validity, rest detection
        an = float(np.linalg.norm(acc))
        acc_ok = bool(
            _possible(acc, MAX_ACC) and an >= p.acc_min_norm and np.all(np.abs(acc) < p.acc_range)
        )
        if not acc_ok:
            flags |= F_INVALID_ACC
        rest = False
        if gyr_ok and acc_ok:
            kr = 1.0 - math.exp(-dt / p.rest_tau)
            if self.glp is None:
                self.glp, self.alp = gyr.copy(), acc.copy()
            self.glp = self.glp + kr * (gyr - self.glp)
            self.alp = self.alp + kr * (acc - self.alp)
            still = (
                np.sum((gyr - self.glp) ** 2) < p.rest_gyr_th**2
                and np.sum((acc - self.alp) ** 2) < p.rest_acc_th**2
                and np.sum(self.glp**2) < p.rest_gyr_th**2
            )
            self.rest_t = self.rest_t + dt if still else 0.0
            rest = self.rest_t >= p.rest_time
        else:
            self.rest_t = 0.0
        a_rep = False
        if acc_ok and p.stale_max > 0.0:
            if np.all(np.asarray(acc) == self.last_a):
                self.a_rep_t += dt
                a_rep = self.a_rep_t <= p.stale_max
                if not a_rep:
                    self.a_rep_t = 0.0
            else:
                self.a_rep_t, self.last_a = 0.0, np.array(acc, dtype=float)
        dx = np.zeros(6)
        averaging = reset = False
        b0, b1, b2 = self.lp_b
        a1, a2 = self.lp_a[1], self.lp_a[2]
        if acc_ok:
            just_init = not self.init
            if just_init:
                roll = math.atan2(acc[1], acc[2])
                pitch = math.atan2(-acc[0], math.hypot(acc[1], acc[2]))
                x, y, z, w = Rotation.from_euler("ZYX", [0.0, pitch, roll]).as_quat()
                self.q = np.array([w, x, y, z]) * (1.0 if w >= 0 else -1.0)
                self.init = True
                self.P = self._p0()
                pb_prior = np.diag(self.P)[3:].copy()
                self.dyn = 0.0
                x0 = np.array([0.0, 0.0, an])
                self.s1 = (1.0 - b0) * x0  # steady state of the transposed direct form II
                self.s2 = (b2 - a2) * x0
                self.avg_m, self.avg_c = x0.copy(), np.zeros(2)
                self.avg_t = 0.0 if p.acc_init_average else -1.0
            else:
                x = _rot(self.q) @ acc
                averaging = self.avg_t >= 0.0
                if p.acc_dyn_th < math.inf:  # low-passed motion acceleration power
                    kd = 1.0 - math.exp(-dt / p.acc_tau)
                    self.dyn += kd * (np.sum((x - [0.0, 0.0, p.gravity]) ** 2) - self.dyn)
                if averaging:  # mean of the Earth-frame specific force over acc_tau s
                    self.avg_t += dt
                    self.avg_m = self.avg_m + dt / self.avg_t * (x - self.avg_m)
                    if self.avg_t >= p.acc_tau:
                        reset, self.avg_t = True, -1.0
                if flags & F_GAP:  # restart the low-pass in steady state on this sample
                    self.s1, self.s2 = (1.0 - b0) * x, (b2 - a2) * x
                y = b0 * x + self.s1
                self.s1 = b1 * x - a1 * y + self.s2
                self.s2 = b2 * x - a2 * y
            if averaging:  # the tilt of the mean, every sample, no Kalman update
                u = self.avg_m / np.linalg.norm(self.avg_m)
                axis = np.cross(u, [0.0, 0.0, 1.0])
                sa = np.linalg.norm(axis)
                z = axis * (math.atan2(sa, u[2]) / sa if sa > 1e-12 else 1.0)
                dx[:2] = z[:2]
                self.avg_c += z[:2]
                if reset and self.avg_c @ self.avg_c > max(
                    4.5 * (self.P[0, 0] + self.P[1, 1]), 0.0012
                ):
                    self.P[:3, :] = 0.0
                    self.P[:, :3] = 0.0
                    self.P[:3, :3] = self._p0()[:3, :3]
                    self.s1 = (1.0 - b0) * self.avg_m
                    self.s2 = (b2 - a2) * self.avg_m
                    self.head_init = self.mag_init = False
                else:
                    reset = False
            elif not just_init and abs(np.linalg.norm(y) - p.gravity) > p.acc_reject:
                flags |= F_ACC_REJECTED  # sustained acceleration
            elif not just_init and not a_rep:
                sch = self.dyn > p.acc_dyn_th**2
                u = y / np.linalg.norm(y)
                axis = np.cross(u, [0.0, 0.0, 1.0])  # = (uy, −ux, 0)
                sa = np.linalg.norm(axis)
                z = axis * (math.atan2(sa, u[2]) / sa)
                r = p.acc_noise**2 / dt
                self.P, dx = self._update(self.P, dx, 0, z[0] - dx[0], r, 0, sch)
                self.P, dx = self._update(self.P, dx, 1, z[1] - dx[1], r, 0, sch)
        if self.use_mag and not reset:
            mn = float(np.linalg.norm(mag))
            if not (_possible(mag, MAX_MAG) and mn > 0.0 and self.init):
                flags |= F_INVALID_MAG
            else:
                flags, dx = self._mag(mag, mn, gyr, gyr_ok, flags, dx)
        if rest:
            flags |= F_REST
            for i in range(3):
                self.P, dx = self._update(
                    self.P, dx, 3 + i, gyr[i] - self.b[i] - dx[3 + i], p.rest_noise**2 / dt, 3
                )
        if p.bias_step_k < math.inf:  # the bias moves at most k σ of its correction
            red = np.maximum(pb_prior - np.diag(self.P)[3:], p.bias_rw**2 * t_full)
            lim = p.bias_step_k * np.sqrt(red)
            dx[3:] = np.clip(dx[3:], -lim, lim)
        if np.any(dx != 0.0):
            c = _qexp(dx[:3])
            self.q = _qmul(c, self.q)
            self.q /= np.linalg.norm(self.q)
            rc = _rot(c)
            self.s1, self.s2 = rc @ self.s1, rc @ self.s2
            self.avg_m = rc @ self.avg_m
            self.b = np.clip(self.b + dx[3:], -p.bias_clip, p.bias_clip)
        return self.q.copy(), self.b.copy(), flags, np.diag(self.P).copy()

    def _mag(self, mag, mn, gyr, gyr_ok, flags, dx):  # noqa: ANN001, ANN202
        p, dt = self.p, self.h
        m_e = _rot(self.q) @ mag
        hh = math.hypot(m_e[0], m_e[1])
        dip = math.atan2(-m_e[2], hh)
        if not self.mag_init:
            self.cur = self.ref = self.cand = np.array([mn, dip])
            self.cand_t = self.ref_t = 0.0
            self.mag_init = True
        kc = 1.0 - math.exp(-dt / p.mag_cur_tau)
        self.cur = self.cur + kc * (np.array([mn, dip]) - self.cur)

        def off(a: np.ndarray, ref: np.ndarray) -> bool:
            return abs(a[0] - ref[0]) > p.mag_norm_th * ref[0] or abs(a[1] - ref[1]) > p.mag_dip_th

        disturbed = off(self.cur, self.ref)
        if disturbed:
            if off(self.cur, self.cand):
                self.cand, self.cand_t = self.cur.copy(), 0.0
            else:
                self.cand = self.cand + kc * (self.cur - self.cand)
                if gyr_ok and gyr @ gyr > p.mag_new_min_gyr**2:
                    self.cand_t += dt
            self.dist_t += dt
            if self.cand_t >= p.mag_new_time or self.dist_t >= p.mag_max_reject:
                self.ref, self.ref_t, disturbed = self.cur.copy(), 0.0, False
        if not disturbed:
            self.dist_t = 0.0
            self.cand, self.cand_t = self.cur.copy(), 0.0
            self.ref_t += dt
            self.ref = self.ref + dt / min(self.ref_t, p.mag_ref_tau) * (self.cur - self.ref)
        if hh > 1e-9 * mn:
            zh = math.atan2(m_e[0], m_e[1]) - p.declination
            zh = math.atan2(math.sin(zh), math.cos(zh))
            if not self.head_init:
                if not disturbed:
                    dx[2] = zh
                    self.head_init = True
                    self.innov_lp = 0.0
            else:
                r = p.mag_noise**2 / dt * (mn / hh) ** 2
                innov = zh - dx[2]
                if p.mag_chi2 < math.inf:  # χ² of the low-passed heading innovation
                    k = min(dt / p.mag_innov_tau, 1.0)
                    self.innov_lp += k * (innov - self.innov_lp)
                    if not disturbed:
                        s = self.P[2, 2] + r * k / (2.0 - k)
                        if self.innov_lp**2 > p.mag_chi2 * s and self.chi_t < p.mag_max_reject:
                            self.chi_t += dt
                            disturbed = True
                        else:
                            self.chi_t = 0.0
                if not disturbed:
                    self.ret_t += dt
                    if self.ret_t < p.mag_return_time:  # gradual return after a rejection
                        r *= p.mag_return_time / self.ret_t
                    self.P, dx = self._update(self.P, dx, 2, innov, r, 2)
        if disturbed:
            self.ret_t = 0.0
            flags |= F_MAG_DISTURBED
        return flags, dx

    def run(self, gyr, acc, mag=None, dt=None):  # noqa: ANN001, ANN201
        """All samples (periods ``dt`` (N,) or the fixed one); returns (q (N, 4), b (N, 3),
        flags (N,), P diagonal (N, 6))."""
        out = [
            self.step(
                gyr[k], acc[k], None if mag is None else mag[k], None if dt is None else dt[k]
            )
            for k in range(len(gyr))
        ]
        return (
            np.array([o[0] for o in out]),
            np.array([o[1] for o in out]),
            np.array([o[2] for o in out], dtype=np.uint8),
            np.array([o[3] for o in out]),
        )
