r"""numba kernels of the MEKF's online magnetometer hard-iron calibration (private).

A field offset fixed to the board (hard iron: a magnet or magnetised part moving with the
sensor) shifts every sample by the same body-frame vector :math:`b`, so the raw samples lie on a
sphere :math:`|m - b| = r` about it. Written in the unknowns :math:`b` and
:math:`d = r^2 - |b|^2` the sphere is linear, :math:`|m|^2 = 2 m^T b + d`; over a window of
samples the least-squares solution is, with the window's covariance
:math:`C = \mathrm{Cov}(m)` and :math:`c = \mathrm{Cov}(m, |m|^2)`,

.. math::
    (C + \varepsilon I)\, b = c/2 + \varepsilon\, b_0, \qquad
    \varepsilon = \kappa\, \mathrm{tr}(C)/3,

a ridge towards the offset in use :math:`b_0`, so a direction the motion has not excited (no
turn about it) keeps its previous value: the observability gate is built into the solution.
The sphere needs no attitude, so a wrong heading cannot corrupt the calibration and the
calibration cannot chase the heading.

Only samples taken while the sensor turns faster than ``mag_new_min_gyr`` enter (a still
sensor repeats one point, which any sphere through it fits: a window dominated by a rest
after a pass by a magnet fits nonsense with a small residual). The samples' moments are
summed in blocks of :data:`BLOCK` s of turning kept in a ring, so a window is a sum of whole
blocks with no tail (an exponential window's tail holds a previous magnet
position for tens of seconds: a quadratic fit weighs those samples heavily). Two windows run
side by side: a slow one (``mag_cal_window`` s) for a low-noise estimate, and a fast one
(``mag_cal_fast_window`` s) that follows a magnet appearing or going within seconds of
turning. At the end of each block both are solved; a fit is *good* when its window is full
(the slow one: at least half full), its radius is the field norm the MEKF expects (within
``mag_norm_th``: a magnet on the board moves the sphere but does not change the Earth field),
the field turned enough about two axes (the rms spread of the samples along their
least-spread direction, :math:`\sqrt{\lambda_{min}(C)}`, ≥ ``mag_cal_min_spread`` · r: an
offset along an axis the motion barely excited is poorly determined, and the ridge would bias
it) and the
sphere explains the samples (rms of :math:`|m - b| - r` ≈ ``rel`` · r with
``rel`` ≤ ``mag_cal_fit_th``; a field that changes with position — an Earth-fixed magnet —
does not fit a sphere). A good fit replaces the offset in use only when it explains the
field markedly better (``mag_cal_min_gain``, :func:`calib_step`): indoor inhomogeneity alone
always lets a fit move the offset by a few µT, which would turn a calibrated sensor's heading
by degrees. The slow fit is preferred; a fast one that wins restarts the slow window from its
statistics (the older samples belong to another offset), and the slow window then refines
the new offset as it fills.

State layout (``mc``, float64, :data:`N_MCAL`): a header, the current block and a ring of
:data:`N_BLOCKS` blocks, each of :data:`NW` sums ``[n, Σm (3), Σ m mᵀ (xx, xy, xz, yy, yz,
zz), Σ|m|², Σ m |m|² (3), Σ|m|⁴]``.
"""

from __future__ import annotations

import math

from poise._jit import njit

#: Length in s of one block of sums (the windows are whole blocks; fits run once a block).
BLOCK = 0.5
#: Blocks in the ring: the longest window is ``N_BLOCKS * BLOCK`` s.
N_BLOCKS = 120
#: Ridge weight κ relative to the mean eigenvalue of C: a direction excited as much as the
#: others moves 1 % of the way less than the plain least squares; one the motion has not
#: excited (a turn about a single axis leaves that axis) keeps the offset in use.
RIDGE = 0.01

# header
C_OFF = 0  # 0..2 offset in use (units of the magnetometer), body frame
C_VALID = 3  # 1 once a fit has been adopted
C_BLOCK_T = 4  # time in the current block, s
C_RADIUS = 5  # radius r of the adopted fit
C_REL = 6  # relative rms residual of the adopted fit
C_CHANGED = 7  # 1 when the last adoption moved the offset materially (consumed by the MEKF)
C_SRC_T = 8  # window time (s) behind the offset in use; inf for a given offset (trusted)
C_HEAD = 9  # ring index of the next block to write
C_NVALID = 10  # completed blocks that belong to the current offset regime
N_HEAD = 11
NW = 15
CUR = N_HEAD
RING = N_HEAD + NW
N_MCAL = RING + N_BLOCKS * NW


@njit(cache=True, inline="always")
def block_add(mc, mx, my, mz):  # noqa: ANN001, ANN201
    """Add one sample's moments to the current block."""
    y = mx * mx + my * my + mz * mz
    mc[CUR] += 1.0
    mc[CUR + 1] += mx
    mc[CUR + 2] += my
    mc[CUR + 3] += mz
    mc[CUR + 4] += mx * mx
    mc[CUR + 5] += mx * my
    mc[CUR + 6] += mx * mz
    mc[CUR + 7] += my * my
    mc[CUR + 8] += my * mz
    mc[CUR + 9] += mz * mz
    mc[CUR + 10] += y
    mc[CUR + 11] += mx * y
    mc[CUR + 12] += my * y
    mc[CUR + 13] += mz * y
    mc[CUR + 14] += y * y


@njit(cache=True)
def window_means(mc, nblocks, out):  # noqa: ANN001, ANN201
    """Means of the moments over the last ``nblocks`` completed blocks into ``out`` (NW);
    ``out[0]`` is the sample count. Returns False when the window holds no sample."""
    for j in range(NW):
        out[j] = 0.0
    head = int(mc[C_HEAD])
    for i in range(nblocks):
        b = RING + ((head - 1 - i) % N_BLOCKS) * NW
        for j in range(NW):
            out[j] += mc[b + j]
    if not out[0] > 0.0:
        return False
    inv = 1.0 / out[0]
    for j in range(1, NW):
        out[j] *= inv
    return True


@njit(cache=True, inline="always")
def _central(w):  # noqa: ANN001, ANN202
    """Central moments of the window means ``w``: the mean of m, Cov(m) (xx, xy, xz, yy, yz,
    zz), the mean of |m|², Cov(m, |m|²) and Var(|m|²)."""
    ux, uy, uz = w[1], w[2], w[3]
    ybar = w[10]
    return (
        ux, uy, uz,
        w[4] - ux * ux, w[5] - ux * uy, w[6] - ux * uz,
        w[7] - uy * uy, w[8] - uy * uz, w[9] - uz * uz,
        ybar, w[11] - ux * ybar, w[12] - uy * ybar, w[13] - uz * ybar,
        w[14] - ybar * ybar,
    )  # fmt: skip


@njit(cache=True)
def window_fit(w, bx0, by0, bz0):  # noqa: ANN001, ANN201
    r"""Ridge sphere fit of the window means ``w`` towards the offset ``b0``.

    Returns ``(bx, by, bz, r, rel, spread, ok)``: the offset, the radius, the relative rms
    residual, the rms spread of the samples along their least-spread direction relative to r
    (:math:`\sqrt{\lambda_{min}(C)}/r`), and False when the system is
    singular or the fitted radius is not real.
    """
    ux, uy, uz, cxx, cxy, cxz, cyy, cyz, czz, ybar, cx, cy, cz, _ = _central(w)
    tr = cxx + cyy + czz
    if not tr > 0.0:
        return bx0, by0, bz0, 0.0, math.inf, 0.0, False
    eps = RIDGE * tr / 3.0
    a00, a01, a02 = cxx + eps, cxy, cxz
    a11, a12, a22 = cyy + eps, cyz, czz + eps
    rx = 0.5 * cx + eps * bx0
    ry = 0.5 * cy + eps * by0
    rz = 0.5 * cz + eps * bz0
    # symmetric 3×3 solve by the adjugate
    i00 = a11 * a22 - a12 * a12
    i01 = a02 * a12 - a01 * a22
    i02 = a01 * a12 - a02 * a11
    i11 = a00 * a22 - a02 * a02
    i12 = a01 * a02 - a00 * a12
    i22 = a00 * a11 - a01 * a01
    det = a00 * i00 + a01 * i01 + a02 * i02
    if not det > 0.0:
        return bx0, by0, bz0, 0.0, math.inf, 0.0, False
    inv = 1.0 / det
    bx = (i00 * rx + i01 * ry + i02 * rz) * inv
    by = (i01 * rx + i11 * ry + i12 * rz) * inv
    bz = (i02 * rx + i12 * ry + i22 * rz) * inv
    rel = window_residual(w, bx, by, bz)
    r2 = ybar - 2.0 * (ux * bx + uy * by + uz * bz) + bx * bx + by * by + bz * bz
    if not r2 > 0.0 or not math.isfinite(rel):
        return bx0, by0, bz0, 0.0, math.inf, 0.0, False
    lmin = sym3_min_eigenvalue(cxx, cxy, cxz, cyy, cyz, czz)
    return bx, by, bz, math.sqrt(r2), rel, math.sqrt(max(lmin, 0.0) / r2), True


@njit(cache=True)
def sym3_min_eigenvalue(a00, a01, a02, a11, a12, a22):  # noqa: ANN001, ANN201
    """Smallest eigenvalue of a symmetric 3×3 matrix (closed form, trigonometric)."""
    p1 = a01 * a01 + a02 * a02 + a12 * a12
    q = (a00 + a11 + a22) / 3.0
    if p1 == 0.0:
        return min(a00, min(a11, a22))
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p = math.sqrt((b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * p1) / 6.0)
    if p == 0.0:
        return q
    det = b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02)
    det = (det + a02 * (a01 * a12 - b11 * a02)) / (p * p * p)
    r = min(max(det / 2.0, -1.0), 1.0)
    phi = math.acos(r) / 3.0
    return q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)


@njit(cache=True)
def window_residual(w, bx, by, bz):  # noqa: ANN001, ANN201
    """Relative rms residual ``rms(|m − b|² − r²) / (2 r²)`` of the window means ``w`` for the
    offset ``b`` (r² = E|m − b|²); inf when r² ≤ 0."""
    ux, uy, uz, cxx, cxy, cxz, cyy, cyz, czz, ybar, cx, cy, cz, vy = _central(w)
    bcb = (
        bx * (cxx * bx + cxy * by + cxz * bz)
        + by * (cxy * bx + cyy * by + cyz * bz)
        + bz * (cxz * bx + cyz * by + czz * bz)
    )
    res = vy - 4.0 * (bx * cx + by * cy + bz * cz) + 4.0 * bcb
    if res < 0.0:
        res = 0.0
    r2 = ybar - 2.0 * (ux * bx + uy * by + uz * bz) + bx * bx + by * by + bz * bz
    if not r2 > 0.0:
        return math.inf
    return math.sqrt(res) / (2.0 * r2)


@njit(cache=True)
def calib_step(mc, mx, my, mz, h, t_slow, t_fast, fit_th, min_spread, min_gain, r_ref, r_tol, w):  # noqa: ANN001, ANN201, PLR0913
    """Add a raw sample and, at the end of a block, refit the two windows.

    ``t_slow``, ``t_fast`` are the window lengths in s; ``w`` is scratch of :data:`NW`
    floats. ``r_ref`` is the field norm the MEKF expects (its reference, learned while
    undisturbed; ≤ 0: unknown) and ``r_tol`` the relative tolerance on it: a magnet on the
    board moves the sphere, it does not change the Earth field's norm, so a fit whose radius
    is off by more than ``r_tol · r_ref`` (one mixing two offsets, or an Earth-fixed field) is
    not a calibration. A good fit (module docstring)
    replaces the offset in use ``b0`` when it explains the field markedly better,
    ``sqrt(rel(b0)² − rel(b)²) ≥ min_gain`` (a change: a magnet came or went), or, within
    10 % of r of ``b0``, when its window is 1.5 × as long as the fit in use's (a refinement
    after a change). Updates ``mc`` in place and sets ``mc[C_CHANGED]`` when the offset moved
    by more than 5 % of the field radius.
    """
    block_add(mc, mx, my, mz)
    mc[C_BLOCK_T] += h  # turning time: a block is BLOCK s of turning
    if mc[C_BLOCK_T] < BLOCK:
        return
    # close the block into the ring
    mc[C_BLOCK_T] = 0.0
    head = int(mc[C_HEAD])
    b = RING + head * NW
    for j in range(NW):
        mc[b + j] = mc[CUR + j]
        mc[CUR + j] = 0.0
    mc[C_HEAD] = (head + 1) % N_BLOCKS
    mc[C_NVALID] = min(mc[C_NVALID] + 1.0, float(N_BLOCKS))
    nv = int(mc[C_NVALID])
    n_slow = min(max(int(round(t_slow / BLOCK)), 1), N_BLOCKS)
    n_fast = min(max(int(round(t_fast / BLOCK)), 1), N_BLOCKS)
    b0x, b0y, b0z = mc[C_OFF], mc[C_OFF + 1], mc[C_OFF + 2]
    use = 0  # 1 slow, 2 fast
    s_good = False
    sx = sy = sz = sr = srel = 0.0
    s_time = min(nv, n_slow) * BLOCK
    if 2 * nv >= n_slow and window_means(mc, min(nv, n_slow), w):
        sx, sy, sz, sr, srel, sspr, sok = window_fit(w, b0x, b0y, b0z)
        s_good = sok and srel <= fit_th and sspr >= min_spread
        if r_ref > 0.0 and abs(sr - r_ref) > r_tol * r_ref:
            s_good = False
        if s_good:
            r0 = window_residual(w, b0x, b0y, b0z)
            if r0 * r0 - srel * srel >= min_gain * min_gain:
                use = 1
    fx = fy = fz = fr = frel = 0.0
    if use == 0 and nv >= n_fast and window_means(mc, n_fast, w):
        fx, fy, fz, fr, frel, fspr, fok = window_fit(w, b0x, b0y, b0z)
        f_good = fok and frel <= fit_th and fspr >= min_spread
        if r_ref > 0.0 and abs(fr - r_ref) > r_tol * r_ref:
            f_good = False
        if f_good:
            r0 = window_residual(w, b0x, b0y, b0z)
            if r0 * r0 - frel * frel >= min_gain * min_gain:
                use = 2
                mc[C_NVALID] = n_fast  # the slow window's older blocks: another offset
                s_time = n_fast * BLOCK
    near = (sx - b0x) ** 2 + (sy - b0y) ** 2 + (sz - b0z) ** 2 <= (0.1 * sr) ** 2
    if use == 0 and s_good and s_time >= 1.5 * mc[C_SRC_T] and near:
        use = 1
    if use == 0:
        return
    if use == 2:
        bx, by, bz, r, rel = fx, fy, fz, fr, frel
    else:
        bx, by, bz, r, rel = sx, sy, sz, sr, srel
    dbx, dby, dbz = bx - b0x, by - b0y, bz - b0z
    if math.sqrt(dbx * dbx + dby * dby + dbz * dbz) > 0.05 * r:
        mc[C_CHANGED] = 1.0
    mc[C_OFF], mc[C_OFF + 1], mc[C_OFF + 2] = bx, by, bz
    mc[C_VALID] = 1.0
    mc[C_RADIUS] = r
    mc[C_REL] = rel
    mc[C_SRC_T] = s_time
