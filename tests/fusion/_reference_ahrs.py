"""Plain-NumPy references of the 3-D complementary, Mahony and Madgwick kernels.

Written from the equations in the modules' docstrings, with rotation matrices (not the
quaternion kernels), scipy's matrix → quaternion conversion for TRIAD, and, for Madgwick, the
gradient of the objective by complex-step differentiation (exact to rounding) instead of the
hand-derived Jacobian. One sample at a time, slow, for comparing the numba kernels sample by
sample (including the bad-input rules, per-sample periods, gaps, gyro dropouts and the flags).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

G = 9.80665
ACC_MIN = 0.05 * G
MAG_MIN_H = 0.01
BITS = {"invalid_gyr": 1, "invalid_acc": 2, "invalid_mag": 4, "acc_rejected": 8, "gap": 64}


def qmul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def rmat(q):
    """Body → Earth rotation matrix of a unit quaternion (the polynomial form)."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def qexp(r):
    a = np.linalg.norm(r)
    if a == 0.0:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.concatenate([[math.cos(a / 2)], math.sin(a / 2) * r / a])


def qz(angle):
    return np.array([math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)])


def unit(q):
    return q / np.linalg.norm(q)


MAX_GYR, MAX_ACC, MAX_MAG = 1e4, 1e5, 1e12  # beyond these a sample is invalid, like NaN


def possible(x, bound):
    """Every component finite and within ±bound."""
    return bool((np.abs(x) <= bound).all())


def acc_status(a, acc_max, acc_reject):
    if not possible(a, MAX_ACC):
        return BITS["invalid_acc"], 0.0
    n = float(np.linalg.norm(a))
    if n < ACC_MIN or n > acc_max:
        return BITS["invalid_acc"], n
    if abs(n - G) > acc_reject:
        return BITS["acc_rejected"], n
    return 0, n


def tilt(a):
    roll = math.atan2(a[1], a[2])
    pitch = math.atan2(-a[0], math.hypot(a[1], a[2]))
    return qmul(
        [math.cos(pitch / 2), 0, math.sin(pitch / 2), 0],
        [math.cos(roll / 2), math.sin(roll / 2), 0, 0],
    )


def triad(a, m):
    up = a / np.linalg.norm(a)
    east = np.cross(m, up)
    if not np.linalg.norm(east) > MAG_MIN_H * np.linalg.norm(m):
        return None
    east /= np.linalg.norm(east)
    north = np.cross(up, east)
    q = Rotation.from_matrix(np.vstack([east, north, up])).as_quat()  # x, y, z, w
    return np.array([q[3], q[0], q[1], q[2]])


def heading_rotate(q, m, frac):
    h = rmat(q) @ m
    if not math.hypot(h[0], h[1]) > MAG_MIN_H * np.linalg.norm(h):
        return False, q
    return True, unit(qmul(qz(frac * math.atan2(h[0], h[1])), q))


def madgwick_objective(q, d, s):
    """The report's f(q) = R(q)^T d - s in its polynomial form (works for complex q)."""
    w, x, y, z = q
    r = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return np.array([sum(r[j][i] * d[j] for j in range(3)) - s[i] for i in range(3)])


def objective_gradient(q, d, s):
    """∇ ½|f|² = J^T f with J by complex-step differentiation (exact to rounding)."""
    h = 1e-30
    f = madgwick_objective(np.asarray(q, dtype=float), d, s)
    J = np.empty((3, 4))
    for i in range(4):
        qc = np.asarray(q, dtype=complex)
        qc[i] += 1j * h
        J[:, i] = madgwick_objective(qc, d, s).imag / h
    return J.T @ f


class Reference:
    """One of "complementary", "mahony", "madgwick" with the kernels' parameters.

    Timing rules (poise.fusion.base): sample k acts over its period ``dt``; the rate is
    integrated over ``h = min(dt, max_gap)`` (a longer period is flagged "gap"); a non-finite
    gyro sample is replaced by the last finite one while the time since it is ≤ ``hold_max``.
    """

    def __init__(self, kind, dt, max_gap=None, hold_max=0.1, **p):
        self.kind, self.dt, self.p = kind, dt, p
        self.max_gap = 5.0 * dt if max_gap is None else max_gap
        self.hold_max = hold_max
        self.q = np.array([1.0, 0.0, 0.0, 0.0])
        self.xi = np.zeros(3)  # Mahony integral
        self.init = False
        self.hinit = False
        self.last_g = np.zeros(3)
        self.age = math.inf  # time since the last finite gyro sample

    def step(self, g, a, m, dt=None):
        p = self.p
        self.dt_k = self.dt if dt is None else dt  # this sample's period
        self.h = min(self.dt_k, self.max_gap)  # its integration step
        fl = BITS["gap"] if self.dt_k > self.max_gap else 0
        g_ok = possible(g, MAX_GYR)
        if g_ok:
            self.last_g, self.age = np.array(g, dtype=float), 0.0
            self.rate = self.last_g
        else:
            fl |= BITS["invalid_gyr"]
            self.age += self.dt_k
            self.rate = self.last_g if self.age <= self.hold_max else None
        ast, an = acc_status(a, p["acc_max"], p["acc_reject"])
        fl |= ast
        mok = False
        mu = None
        if m is not None:
            if possible(m, MAX_MAG) and np.linalg.norm(m) > 0:
                mok, mu = True, m / np.linalg.norm(m)
            else:
                fl |= BITS["invalid_mag"]
        if not self.init:
            if not ast & BITS["invalid_acc"]:
                q = triad(a, mu) if mok else None
                if mok and q is None:
                    fl |= BITS["invalid_mag"]
                self.hinit = q is not None
                self.q = tilt(a) if q is None else q
                self.init = True
            return self.q.copy(), fl
        fl = getattr(self, "_" + self.kind)(g, g_ok, a, ast, an, mok, mu, fl)
        return self.q.copy(), fl

    def _complementary(self, g, g_ok, a, ast, an, mok, mu, fl):
        p, dt = self.p, self.dt_k  # the fractions use the full period
        ka = 0.0 if math.isinf(p["tau_acc"]) else dt / (p["tau_acc"] + dt)
        km = 0.0 if math.isinf(p["tau_mag"]) else dt / (p["tau_mag"] + dt)
        q = self.q
        if self.rate is not None:
            q = unit(qmul(q, qexp(self.rate * self.h)))
        if ast == 0 and ka > 0:
            e = rmat(q) @ (a / an)
            axis = np.cross(e, [0.0, 0.0, 1.0])
            sn = np.linalg.norm(axis)
            if sn > 1e-12:
                r = ka * math.atan2(sn, e[2]) * axis / sn
            elif e[2] < 0:
                r = np.array([ka * math.pi, 0.0, 0.0])
            else:
                r = np.zeros(3)
            q = unit(qmul(qexp(r), q))
        if mok:
            ok, q = heading_rotate(q, mu, km if self.hinit else 1.0)
            if ok:
                self.hinit = True
            else:
                fl |= BITS["invalid_mag"]
        self.q = q
        return fl

    def _mahony(self, g, g_ok, a, ast, an, mok, mu, fl):
        p, dt = self.p, self.h
        q = self.q
        if mok and not self.hinit:
            self.hinit, q = heading_rotate(q, mu, 1.0)
        R = rmat(q)
        e = np.zeros(3)
        if ast == 0:
            e += np.cross(a / an, R.T @ [0.0, 0.0, 1.0])
        if mok:
            h = R @ mu
            bh = math.hypot(h[0], h[1])
            if bh > MAG_MIN_H:
                e += p["mag_weight"] * np.cross(mu, R.T @ [0.0, bh, h[2]])
            else:
                fl |= BITS["invalid_mag"]
        if g_ok and p["ki"] > 0:
            self.xi = self.xi + p["ki"] * e * dt
        w = p["kp"] * e if self.rate is None else self.rate + p["kp"] * e + self.xi
        if p.get("euler"):  # ahrs' first-order step q + ½ q ⊗ ω Δt, for comparisons
            self.q = unit(q + 0.5 * qmul(q, [0.0, *w]) * dt)
        else:
            self.q = unit(qmul(q, qexp(w * dt)))
        return fl

    def _madgwick(self, g, g_ok, a, ast, an, mok, mu, fl):
        p, dt = self.p, self.h
        q = self.q
        if mok and not self.hinit:
            self.hinit, q = heading_rotate(q, mu, 1.0)
        qdot = 0.5 * qmul(q, [0.0, *self.rate]) if self.rate is not None else np.zeros(4)
        grad = np.zeros(4)
        if ast == 0:
            grad += objective_gradient(q, [0.0, 0.0, 1.0], a / an)
        if mok:
            h = rmat(q) @ mu
            bh = math.hypot(h[0], h[1])
            if bh > MAG_MIN_H:
                # the report's objective in its x-north Earth frame (NWU), chain rule back
                qn = qmul(qz(-math.pi / 2), q)
                gn = objective_gradient(qn, [bh, 0.0, h[2]], mu)
                grad += p["mag_weight"] * qmul(qz(math.pi / 2), gn)
            else:
                fl |= BITS["invalid_mag"]
        gn = np.linalg.norm(grad)
        if gn > 0:
            qdot = qdot - p["beta"] * grad / gn
        self.q = unit(q + qdot * dt)
        return fl

    def run(self, gyr, acc, mag=None, dt=None):
        qs, fs = [], []
        for k in range(len(gyr)):
            dtk = None if dt is None else float(dt[k])
            q, f = self.step(gyr[k], acc[k], None if mag is None else mag[k], dtk)
            qs.append(q)
            fs.append(f)
        return np.array(qs), np.array(fs, dtype=np.uint8)

    @property
    def bias(self):
        return -self.xi
