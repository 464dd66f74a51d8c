r"""numba kernels of the 3-D actuators (see :mod:`poise.plants.actuators3d`).

Pure functions on arrays, callable from other ``@njit`` code (the platform twin's compiled
loop). Units: dipoles in A·m², fields in T, torques in N·m, times in s, impulses in N·m·s,
fuel in kg.

Thrusters are allocated over *groups* (couples: thrusters that always fire together, e.g. the
two thrusters of a couple, so the group makes a pure torque and no net force). The arrays:

- ``group_torque`` (3, G): the body torque of group ``g`` while it is on (N·m);
- ``group_cost`` (G,): the fuel flow of group ``g`` while it is on (kg/s);
- ``group_of`` (k,) int64: the group of each thruster;
- ``torque_matrix`` (3, k): the body torque of each thruster while on (N·m).
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

SAT_PER_AXIS = 0
SAT_DIRECTION = 1


@numba.njit(cache=True)
def saturate_dipole_impl(dipole: Array, max_dipole: Array, mode: int, out: Array) -> None:
    """Limit a commanded dipole to ``|m_i| ≤ m_max,i`` on every axis; write it into ``out``.

    ``mode`` :data:`SAT_PER_AXIS` (0) clips each axis on its own (the direction may turn);
    :data:`SAT_DIRECTION` (1) scales the whole vector by ``min(1, min_i m_max,i / |m_i|)`` so
    the direction is kept (the torque keeps its direction too).
    """
    if mode == SAT_PER_AXIS:
        for i in range(3):
            out[i] = min(max(dipole[i], -max_dipole[i]), max_dipole[i])
        return
    s = 1.0
    for i in range(3):
        a = abs(dipole[i])
        if a > max_dipole[i]:
            s = min(s, max_dipole[i] / a)
    for i in range(3):
        out[i] = s * dipole[i]


@numba.njit(cache=True)
def magnetic_torque_impl(dipole: Array, field_body: Array, out: Array) -> None:
    """``τ = m × B_B`` (N·m) for a dipole (A·m²) in a body-frame field (T)."""
    out[0] = dipole[1] * field_body[2] - dipole[2] * field_body[1]
    out[1] = dipole[2] * field_body[0] - dipole[0] * field_body[2]
    out[2] = dipole[0] * field_body[1] - dipole[1] * field_body[0]


@numba.njit(cache=True)
def _solve_subset(
    cols: Array, idx: NDArray[np.int64], s: int, target: Array, t: Array
) -> tuple[bool, float]:
    """Least squares ``min |C_S t − target|`` on the ``s`` columns ``idx``; (ok, residual²).

    Normal equations solved by Gaussian elimination with partial pivoting; a Gram matrix
    whose pivot falls below 1e-12 of its scale (dependent columns) returns ok = False.
    """
    g = np.zeros((3, 3))
    b = np.zeros(3)
    for a in range(s):
        ca = idx[a]
        for c in range(s):
            cc = idx[c]
            g[a, c] = (
                cols[0, ca] * cols[0, cc] + cols[1, ca] * cols[1, cc] + cols[2, ca] * cols[2, cc]
            )
        b[a] = cols[0, ca] * target[0] + cols[1, ca] * target[1] + cols[2, ca] * target[2]
    scale = 0.0
    for a in range(s):
        scale = max(scale, g[a, a])
    if scale <= 0.0:
        return False, 0.0
    for a in range(s):
        p = a
        for r in range(a + 1, s):
            if abs(g[r, a]) > abs(g[p, a]):
                p = r
        if abs(g[p, a]) <= 1e-12 * scale:
            return False, 0.0
        if p != a:
            for c in range(s):
                g[a, c], g[p, c] = g[p, c], g[a, c]
            b[a], b[p] = b[p], b[a]
        for r in range(a + 1, s):
            f = g[r, a] / g[a, a]
            for c in range(a, s):
                g[r, c] -= f * g[a, c]
            b[r] -= f * b[a]
    for a in range(s - 1, -1, -1):
        acc = b[a]
        for c in range(a + 1, s):
            acc -= g[a, c] * t[c]
        t[a] = acc / g[a, a]
    res = 0.0
    for i in range(3):
        r = -target[i]
        for a in range(s):
            r += cols[i, idx[a]] * t[a]
        res += r * r
    return True, res


@numba.njit(cache=True)
def _consider(
    cols: Array,
    cost: Array,
    idx: NDArray[np.int64],
    s: int,
    target: Array,
    tol: float,
    t: Array,
    best: Array,
    best_idx: NDArray[np.int64],
    best_t: Array,
) -> None:
    """Solve on the subset ``idx[:s]``; keep it in ``best`` if non-negative and better."""
    ok, res = _solve_subset(cols, idx, s, target, t)
    if not ok:
        return
    fuel = 0.0
    for a in range(s):
        if t[a] < 0.0:
            return
        fuel += cost[idx[a]] * t[a]
    if res < best[0] - tol or (res <= best[0] + tol and fuel < best[1]):
        best[0] = min(res, best[0])
        best[1] = fuel
        best[2] = s
        for a in range(s):
            best_idx[a] = idx[a]
            best_t[a] = t[a]


@numba.njit(cache=True)
def allocate_groups_impl(target: Array, group_torque: Array, group_cost: Array, out: Array) -> None:
    r"""Non-negative group "on-amounts" ``u ≥ 0`` (s) with ``C u ≈ target`` at least fuel.

    Solves, exactly, ``min_u |C u − h|`` over ``u ≥ 0`` (non-negative least squares) and,
    among the minimisers (residual within ``1e-9 |h|`` of the best), the least
    fuel ``Σ c_g u_g`` — the linear programme's optimum when ``h`` is reachable. An optimum of
    either problem sits on a vertex: a set of at most 3 linearly independent columns whose
    least-squares solution is non-negative, so the kernel enumerates every such subset of one,
    two and three groups (G + G(G−1)/2 + G(G−1)(G−2)/6 small solves; 298 for G = 12).

    Parameters
    ----------
    target : ndarray, shape (3,)
        ``h``: the angular impulse to realise (N·m·s).
    group_torque : ndarray, shape (3, G)
        ``C``: the torque of each group while it is on (N·m).
    group_cost : ndarray, shape (G,)
        Fuel flow of each group while it is on (kg/s).
    out : ndarray, shape (G,)
        The on-times ``u`` (s), no upper bound applied.
    """
    ng = group_torque.shape[1]
    for g in range(ng):
        out[g] = 0.0
    hn2 = target[0] * target[0] + target[1] * target[1] + target[2] * target[2]
    if hn2 == 0.0:
        return
    best = np.array([hn2, 0.0, 0.0])  # residual², fuel, subset size (u = 0 to start)
    tol = 1e-18 * hn2  # residual within 1e-9 |h|
    idx = np.zeros(3, dtype=np.int64)
    t = np.zeros(3)
    best_idx = np.zeros(3, dtype=np.int64)
    best_t = np.zeros(3)
    for i0 in range(ng):
        idx[0] = i0
        _consider(group_torque, group_cost, idx, 1, target, tol, t, best, best_idx, best_t)
        for i1 in range(i0 + 1, ng):
            idx[1] = i1
            _consider(group_torque, group_cost, idx, 2, target, tol, t, best, best_idx, best_t)
            for i2 in range(i1 + 1, ng):
                idx[2] = i2
                _consider(group_torque, group_cost, idx, 3, target, tol, t, best, best_idx, best_t)
    best_s = int(best[2])
    for a in range(best_s):
        out[best_idx[a]] += best_t[a]


@numba.njit(cache=True)
def pwm_on_times_impl(
    command_torque: Array,
    period: float,
    group_torque: Array,
    group_cost: Array,
    group_of: NDArray[np.int64],
    min_on_time: float,
    out: Array,
) -> None:
    r"""Per-thruster on-times (s) that realise ``command_torque`` (N·m) over one period (s).

    1. Allocate the angular impulse ``h = τ_cmd · period`` over the groups
       (:func:`allocate_groups_impl`, fuel-optimal non-negative least squares).
    2. Saturate: if a group would be on longer than the period, scale *all* on-times by
       ``period / max u`` (the realised torque keeps the commanded direction).
    3. Quantise to the minimum impulse bit ``t_min``: ``u < t_min / 2`` → 0 (off);
       ``t_min / 2 ≤ u < t_min`` → ``t_min`` (rounding to the nearest realisable pulse);
       longer pulses are kept (the valve's timing resolution is not modelled).
    4. Every thruster of a group gets the group's on-time.

    ``out`` has shape (k,), the number of thrusters. Thrusters fire from the start of the
    period (:func:`thruster_torque_at_impl`).
    """
    ng = group_torque.shape[1]
    h = np.empty(3)
    for i in range(3):
        h[i] = command_torque[i] * period
    u = np.empty(ng)
    allocate_groups_impl(h, group_torque, group_cost, u)
    umax = 0.0
    for g in range(ng):
        umax = max(umax, u[g])
    if umax > period:
        s = period / umax
        for g in range(ng):
            u[g] *= s
    for g in range(ng):
        if u[g] < 0.5 * min_on_time:
            u[g] = 0.0
        elif u[g] < min_on_time:
            u[g] = min(min_on_time, period)
        u[g] = min(u[g], period)
    for j in range(group_of.shape[0]):
        out[j] = u[group_of[j]]


@numba.njit(cache=True)
def thruster_impulse_impl(on_time: Array, torque_matrix: Array, out: Array) -> None:
    """The angular impulse ``Σ_j τ_j t_j`` (N·m·s, body frame) of on-times ``t_j`` (s)."""
    for i in range(3):
        acc = 0.0
        for j in range(on_time.shape[0]):
            acc += torque_matrix[i, j] * on_time[j]
        out[i] = acc


@numba.njit(cache=True)
def thruster_torque_at_impl(
    on_time: Array, since_start: float, torque_matrix: Array, out: Array
) -> None:
    """The body torque (N·m) at ``since_start`` s into a period: thrusters with ``t_j > s`` on."""
    for i in range(3):
        out[i] = 0.0
    for j in range(on_time.shape[0]):
        if since_start < on_time[j]:
            for i in range(3):
                out[i] += torque_matrix[i, j]


@numba.njit(cache=True)
def thruster_fuel_impl(on_time: Array, mass_flow: Array) -> float:
    """Fuel used (kg): ``Σ_j ṁ_j t_j`` with the mass flows ``ṁ_j = F_j / (I_sp g₀)`` (kg/s)."""
    acc = 0.0
    for j in range(on_time.shape[0]):
        acc += mass_flow[j] * on_time[j]
    return acc


@numba.njit(cache=True)
def thruster_segments_impl(
    on_time: Array, period: float, torque_matrix: Array, seg_end: Array, seg_torque: Array
) -> int:
    """Split a period into the intervals where the set of firing thrusters is constant.

    Returns the number ``s`` of segments (1 … k + 1); segment ``i`` ends at ``seg_end[i]`` s
    from the start of the period (the last at ``period``) and holds the constant body torque
    ``seg_torque[:, i]`` (N·m), so a plant integrated segment by segment sees the PWM torque
    exactly. ``seg_end`` needs shape (k + 1,) and ``seg_torque`` (3, k + 1).
    """
    k = on_time.shape[0]
    ends = np.empty(k + 1)
    m = 0
    for j in range(k):
        if 0.0 < on_time[j] < period:
            ends[m] = on_time[j]
            m += 1
    ends[m] = period
    m += 1
    ends_sorted = np.sort(ends[:m])
    s = 0
    start = 0.0
    tau = np.empty(3)
    for i in range(m):
        e = ends_sorted[i]
        if e <= start:
            continue
        thruster_torque_at_impl(on_time, 0.5 * (start + e), torque_matrix, tau)
        seg_end[s] = e
        for r in range(3):
            seg_torque[r, s] = tau[r]
        s += 1
        start = e
    return s
