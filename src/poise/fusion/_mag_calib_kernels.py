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
The ridge is solved :data:`RIDGE_ITER` times, each towards the previous solution, so that it
leaves no bias along the directions the motion did excite (one solve kept 14 % of the way to
a large magnet's offset along a direction at the spread gate: several µT).

**Uncertainty.** The least squares' covariance is
:math:`\Sigma_b = \sigma_e^2 (4 N C)^{-1} = r^4\,\mathrm{rel}^2\,(C + \varepsilon I)^{-1} / N`
(:math:`\sigma_e = 2 r^2 \mathrm{rel}` the rms residual of :math:`|m|^2 - 2 m^T b - d`), with
:math:`N` not the sample count but the window's turning time over :data:`MISFIT_TIME`: the
misfit (soft iron, field inhomogeneity, sensor errors) is correlated, not white. It is stored
with the offset in use (a given offset, or the starting zero, has :math:`\Sigma_b = 0`:
trusted), and the MEKF adds its effect on the heading, :math:`g^T \Sigma_b g`
(:func:`poise.fusion._mekf_mag.mag_offset_heading_var`), to the heading measurement's
variance as an error correlated over ``mag_cal_corr_time`` (white-equivalent
:math:`2\tau/\Delta t` times it): an offset a few µT off turns a 20 µT horizontal field by
degrees, and would otherwise pull the heading there with the full weight of the magnetometer.

**Regimes.** A fit that differs from the offset in use significantly (Mahalanobis² of the
difference under both covariances ≥ :data:`PREV_CHI2`) starts a new regime; the offset in use
before is remembered with its covariance. At every block's end the two known offsets are
compared on the last :data:`N_BACK` blocks against the expected field norm
(:func:`ref_residual`): when the previous one explains them markedly better
(``mag_cal_min_gain``) it takes over at once — a magnet that went leaves the board with the
offset it had, known exactly, within a second of turning instead of a new fit's 4 s and its
errors; a new fit consistent with it brings it back as well.

**Rejection.** With ``reject_th`` finite, the same test of the offset in use on the last
blocks sets ``mc[C_SUSPECT]`` while it explains them worse than ``reject_th``
(:func:`ref_residual`): the MEKF then skips the heading update, as for a disturbed field. A
magnet of a few µT moves the norm by less than ``mag_norm_th`` but turns a 20 µT horizontal
field by degrees, and a fit of it needs more turning than a test of the offset in use. The
test runs on turning samples only; after ``mag_cal_reject_hold`` s without turning the MEKF
clears the flag (:func:`still_step`), and the norm and dip tests judge the field again (a
sensor put down away from an Earth-fixed magnet it passed).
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
``mag_norm_th``: a magnet on the board moves the sphere but does not change the Earth field)
— once that norm is known to be a field norm (``mc[C_REF_OK]``: the offset in use explained a
well-turned fast window, a fit was adopted, or the offset was given; an offset in every sample
from the first spoils the norm the MEKF learns, and until then the radius must be a
geomagnetic field norm, :data:`GEO_MIN`–:data:`GEO_MAX` µT, and the rejection test waits),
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

State layout (``mc``, float64, :data:`N_MCAL`): a header (offset in use, its covariance and
window time, the previous regime's), the current block and a ring of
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
#: Ridge solves per fit, each one's ridge towards the previous solution: the bias towards
#: ``b0`` along a direction of eigenvalue λ shrinks as ``(ε/(λ + ε))^RIDGE_ITER`` (one solve
#: leaves 14 % of the way to a 150 µT magnet along a direction at the spread gate, 6 % of
#: the field radius, so 20 µT; three leave 0.4 µT), while a direction the motion has not
#: excited at all still keeps ``b0``.
RIDGE_ITER = 3
#: Turning time (s) over which the fit's misfit (soft iron, field inhomogeneity, the sensor's
#: own errors) stays correlated: the offset's covariance counts one independent residual per
#: this long, not per sample. From the synthetic suite's attached magnets (12 seeds, the
#: adopted fits' errors against the truth): 1.5 s gives a median Mahalanobis² per axis near
#: χ²₃'s; one per 0.5 s block underestimates the variance 2.8-fold.
MISFIT_TIME = 1.5
#: Mahalanobis² below which a new fit is the offset held before the last change (χ²₃'s
#: 0.99 quantile): the magnet went, and the board is back to the offset it had.
PREV_CHI2 = 11.34
#: Blocks (of :data:`BLOCK` s of turning) on which the offset in use and the previous one
#: are compared at every block's end: 1 s of turning tells two known offsets apart, where a
#: new fit needs ``mag_cal_fast_window``.
N_BACK = 2
#: Field norms (µT, poise's magnetometer unit) a fit's radius may have while the reference
#: norm is not yet known to be one: the geomagnetic field at the Earth's surface is 22–67 µT.
GEO_MIN, GEO_MAX = 20.0, 70.0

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
C_COV = 11  # 11..16 covariance of the offset in use (xx, xy, xz, yy, yz, zz), units²
C_PREV = 17  # 17..19 the offset in use before the last change (a magnet that came)
C_PCOV = 20  # 20..25 its covariance
C_PSRC_T = 26  # its window time
C_HAS_PREV = 27  # 1 when C_PREV holds one
C_SUSPECT = 28  # 1 while the offset in use does not explain the last blocks (reject_th)
C_STILL_T = 29  # time since the last turning sample, s (the rejection's hold)
C_REF_OK = 30  # 1 once the MEKF's reference norm is a field norm (see calib_step)
N_HEAD = 31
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


@njit(cache=True, inline="always")
def _adjugate3(c0, c1, c2, c3, c4, c5):  # noqa: ANN001, ANN202, PLR0913
    """Adjugate (upper triangle ``i00, i01, i02, i11, i12, i22``) and determinant of the
    symmetric 3×3 matrix with upper triangle ``c0, c1, c2`` (row 0), ``c3, c4`` (row 1), ``c5``."""
    i00 = c3 * c5 - c4 * c4
    i01 = c2 * c4 - c1 * c5
    i02 = c1 * c4 - c2 * c3
    i11 = c0 * c5 - c2 * c2
    i12 = c1 * c2 - c0 * c4
    i22 = c0 * c3 - c1 * c1
    return i00, i01, i02, i11, i12, i22, c0 * i00 + c1 * i01 + c2 * i02


@njit(cache=True)
def window_fit(w, bx0, by0, bz0):  # noqa: ANN001, ANN201
    r"""Ridge sphere fit of the window means ``w`` towards the offset ``b0``.

    Returns ``(bx, by, bz, r, rel, spread, ok, i00, i01, i02, i11, i12, i22)``: the offset,
    the radius, the relative rms residual, the rms spread of the samples along their
    least-spread direction relative to r (:math:`\sqrt{\lambda_{min}(C)}/r`), False when the
    system is singular or the fitted radius is not real, and :math:`(C + \varepsilon I)^{-1}`
    (upper triangle, 1/units²), from which :func:`calib_step` forms the offset's covariance.
    The ridge solve is repeated :data:`RIDGE_ITER` times, each towards the previous solution.
    """
    ux, uy, uz, cxx, cxy, cxz, cyy, cyz, czz, ybar, cx, cy, cz, _ = _central(w)
    tr = cxx + cyy + czz
    if not tr > 0.0:
        return bx0, by0, bz0, 0.0, math.inf, 0.0, False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    eps = RIDGE * tr / 3.0
    a00, a01, a02 = cxx + eps, cxy, cxz
    a11, a12, a22 = cyy + eps, cyz, czz + eps
    # symmetric 3×3 inverse by the adjugate
    i00, i01, i02, i11, i12, i22, det = _adjugate3(a00, a01, a02, a11, a12, a22)
    if not det > 0.0:
        return bx0, by0, bz0, 0.0, math.inf, 0.0, False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    inv = 1.0 / det
    i00, i01, i02, i11, i12, i22 = i00 * inv, i01 * inv, i02 * inv, i11 * inv, i12 * inv, i22 * inv
    bx, by, bz = bx0, by0, bz0
    for _ in range(RIDGE_ITER):
        rx = 0.5 * cx + eps * bx
        ry = 0.5 * cy + eps * by
        rz = 0.5 * cz + eps * bz
        bx = i00 * rx + i01 * ry + i02 * rz
        by = i01 * rx + i11 * ry + i12 * rz
        bz = i02 * rx + i12 * ry + i22 * rz
    rel = window_residual(w, bx, by, bz)
    r2 = ybar - 2.0 * (ux * bx + uy * by + uz * bz) + bx * bx + by * by + bz * bz
    if not r2 > 0.0 or not math.isfinite(rel):
        return bx0, by0, bz0, 0.0, math.inf, 0.0, False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    lmin = sym3_min_eigenvalue(cxx, cxy, cxz, cyy, cyz, czz)
    spread = math.sqrt(max(lmin, 0.0) / r2)
    return bx, by, bz, math.sqrt(r2), rel, spread, True, i00, i01, i02, i11, i12, i22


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


@njit(cache=True, inline="always")
def _maha(dx, dy, dz, c0, c1, c2, c3, c4, c5):  # noqa: ANN001, ANN202, PLR0913
    """``dᵀ C⁻¹ d`` for the symmetric C (upper triangle ``c0..c5``); inf when C is singular."""
    i00, i01, i02, i11, i12, i22, det = _adjugate3(c0, c1, c2, c3, c4, c5)
    if not det > 0.0:
        return math.inf
    q = dx * (i00 * dx + 2.0 * (i01 * dy + i02 * dz)) + dy * (i11 * dy + 2.0 * i12 * dz)
    return (q + i22 * dz * dz) / det


@njit(cache=True)
def ref_residual(w, bx, by, bz, r_ref):  # noqa: ANN001, ANN201
    """Relative rms ``rms(|m − b|² − r_ref²) / (2 r_ref²)`` of the window means ``w`` about
    the expected radius ``r_ref`` (> 0) for the offset ``b``: the spread of the norm and its
    mean's distance from ``r_ref`` together."""
    ux, uy, uz, cxx, cxy, cxz, cyy, cyz, czz, ybar, cx, cy, cz, vy = _central(w)
    bcb = (
        bx * (cxx * bx + cxy * by + cxz * bz)
        + by * (cxy * bx + cyy * by + cyz * bz)
        + bz * (cxz * bx + cyz * by + czz * bz)
    )
    res = max(vy - 4.0 * (bx * cx + by * cy + bz * cz) + 4.0 * bcb, 0.0)
    r2 = ybar - 2.0 * (ux * bx + uy * by + uz * bz) + bx * bx + by * by + bz * bz
    d = r2 - r_ref * r_ref
    return math.sqrt(res + d * d) / (2.0 * r_ref * r_ref)


@njit(cache=True)
def _swap_prev(mc):  # noqa: ANN001, ANN202
    """Exchange the offset in use (with its covariance and window time) and the previous one."""
    for i in range(3):
        mc[C_OFF + i], mc[C_PREV + i] = mc[C_PREV + i], mc[C_OFF + i]
    for i in range(6):
        mc[C_COV + i], mc[C_PCOV + i] = mc[C_PCOV + i], mc[C_COV + i]
    mc[C_SRC_T], mc[C_PSRC_T] = mc[C_PSRC_T], mc[C_SRC_T]


@njit(cache=True, inline="always")
def _radius_ok(r, r_ref, r_tol, ref_ok):  # noqa: ANN001, ANN201
    """A fit's radius ``r`` is a plausible field norm: within ``r_tol · r_ref`` of the
    reference when that is known to be a field norm (``ref_ok``), else in
    [:data:`GEO_MIN`, :data:`GEO_MAX`]; any radius while the reference is unknown
    (``r_ref`` ≤ 0, just after a change of offset)."""
    if not ref_ok:
        return GEO_MIN <= r <= GEO_MAX
    return r_ref <= 0.0 or abs(r - r_ref) <= r_tol * r_ref


@njit(cache=True)
def calib_step(
    mc,
    mx,
    my,
    mz,
    h,
    t_slow,
    t_fast,
    fit_th,
    min_spread,
    min_gain,
    r_ref,
    r_tol,
    w,
    chi2,
    reject_th,
):  # noqa: ANN001, ANN201, PLR0913, PLR0915
    """Add a raw sample and, at the end of a block, refit the two windows.

    ``t_slow``, ``t_fast`` are the window lengths in s; ``w`` is scratch of :data:`NW`
    floats. ``r_ref`` is the field norm the MEKF expects (its reference, learned while
    undisturbed; ≤ 0: unknown) and ``r_tol`` the relative tolerance on it: a magnet on the
    board moves the sphere, it does not change the Earth field's norm, so a fit whose radius
    is off by more than ``r_tol · r_ref`` (one mixing two offsets, or an Earth-fixed field) is
    not a calibration. A good fit (module docstring) replaces the offset in use ``b0`` when it
    explains the field markedly better, ``sqrt(rel(b0)² − rel(b)²) ≥ min_gain``, or when it
    differs from ``b0`` significantly, ``(b − b0)ᵀ (Σ + Σ0)⁻¹ (b − b0) ≥ chi2`` (Σ, Σ0 the
    two offsets' covariances; ``chi2`` inf: not used) — a change: a magnet came or went —
    or, within 10 % of r of ``b0``, when its window is 1.5 × as long as the fit in use's (a
    refinement after a change). ``reject_th``: the rejection test (module docstring; inf:
    off). On a change to a new regime (the fit inconsistent with
    ``b0``: Mahalanobis² ≥ :data:`PREV_CHI2`), the offset in use before is remembered; a new
    fit consistent with it (Mahalanobis² below :data:`PREV_CHI2`: the magnet went) brings it
    back with its own, usually smaller, covariance instead of the new fit's. Updates ``mc``
    in place and sets ``mc[C_CHANGED]`` when the offset moved by more than 5 % of the field
    radius.
    """
    block_add(mc, mx, my, mz)
    mc[C_STILL_T] = 0.0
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
    ref_ok = mc[C_REF_OK] != 0.0
    if not ref_ok and nv >= n_fast and window_means(mc, n_fast, w):
        # the offset in use explains a well-turned window (the fast one's turning): the norm
        # the MEKF learned through it is the field's (with an offset there from the start,
        # it is not)
        fit = window_fit(w, b0x, b0y, b0z)
        if fit[6] and fit[5] >= min_spread and window_residual(w, b0x, b0y, b0z) <= fit_th:
            mc[C_REF_OK] = 1.0
            ref_ok = True
    if (
        reject_th < math.inf
        and r_ref > 0.0
        and ref_ok
        and nv >= N_BACK
        and window_means(mc, N_BACK, w)
    ):
        # the offset in use against the expected norm on the last blocks: a field it does not
        # explain (a small magnet the norm test misses) is not used until it does again
        rc = ref_residual(w, b0x, b0y, b0z, r_ref)
        mc[C_SUSPECT] = 1.0 if rc > reject_th else 0.0
    if mc[C_HAS_PREV] != 0.0 and r_ref > 0.0 and nv >= N_BACK and window_means(mc, N_BACK, w):
        # the two offsets known, tested on the last blocks against the expected field norm:
        # one that explains them markedly better than the offset in use takes over at once
        # (a magnet went, or came back)
        rp = ref_residual(w, mc[C_PREV], mc[C_PREV + 1], mc[C_PREV + 2], r_ref)
        rc = ref_residual(w, b0x, b0y, b0z, r_ref)
        if rp <= fit_th and rc * rc - rp * rp >= min_gain * min_gain:
            _swap_prev(mc)
            mc[C_NVALID] = N_BACK
            mc[C_CHANGED] = 1.0
            return
    k0, k1, k2 = mc[C_COV], mc[C_COV + 1], mc[C_COV + 2]
    k3, k4, k5 = mc[C_COV + 3], mc[C_COV + 4], mc[C_COV + 5]
    use = 0  # 1 slow, 2 fast
    s_good = False
    sx = sy = sz = sr = srel = s0 = s1 = s2 = s3 = s4 = s5 = 0.0
    s_time = min(nv, n_slow) * BLOCK
    if 2 * nv >= n_slow and window_means(mc, min(nv, n_slow), w):
        sx, sy, sz, sr, srel, sspr, sok, s0, s1, s2, s3, s4, s5 = window_fit(w, b0x, b0y, b0z)
        s_good = sok and srel <= fit_th and sspr >= min_spread
        if not _radius_ok(sr, r_ref, r_tol, ref_ok):
            s_good = False
        if s_good:
            cs = sr * sr * sr * sr * srel * srel * MISFIT_TIME / s_time
            s0, s1, s2, s3, s4, s5 = cs * s0, cs * s1, cs * s2, cs * s3, cs * s4, cs * s5
            r0 = window_residual(w, b0x, b0y, b0z)
            if r0 * r0 - srel * srel >= min_gain * min_gain:
                use = 1
            elif chi2 < math.inf:
                d2 = _maha(
                    sx - b0x, sy - b0y, sz - b0z,
                    s0 + k0, s1 + k1, s2 + k2, s3 + k3, s4 + k4, s5 + k5,
                )  # fmt: skip
                if d2 >= chi2:
                    use = 1
    fx = fy = fz = fr = frel = f0 = f1 = f2 = f3 = f4 = f5 = 0.0
    if use == 0 and nv >= n_fast and window_means(mc, n_fast, w):
        fx, fy, fz, fr, frel, fspr, fok, f0, f1, f2, f3, f4, f5 = window_fit(w, b0x, b0y, b0z)
        f_good = fok and frel <= fit_th and fspr >= min_spread
        if not _radius_ok(fr, r_ref, r_tol, ref_ok):
            f_good = False
        if f_good:
            cs = fr * fr * fr * fr * frel * frel * MISFIT_TIME / (n_fast * BLOCK)
            f0, f1, f2, f3, f4, f5 = cs * f0, cs * f1, cs * f2, cs * f3, cs * f4, cs * f5
            r0 = window_residual(w, b0x, b0y, b0z)
            if r0 * r0 - frel * frel >= min_gain * min_gain:
                use = 2
            elif chi2 < math.inf:
                d2 = _maha(
                    fx - b0x, fy - b0y, fz - b0z,
                    f0 + k0, f1 + k1, f2 + k2, f3 + k3, f4 + k4, f5 + k5,
                )  # fmt: skip
                if d2 >= chi2:
                    use = 2
            if use == 2:
                mc[C_NVALID] = n_fast  # the slow window's older blocks: another offset
                s_time = n_fast * BLOCK
    change = use != 0
    near = (sx - b0x) ** 2 + (sy - b0y) ** 2 + (sz - b0z) ** 2 <= (0.1 * sr) ** 2
    if use == 0 and s_good and s_time >= 1.5 * mc[C_SRC_T] and near:
        use = 1
    if use == 0:
        return
    if use == 2:
        bx, by, bz, r, rel = fx, fy, fz, fr, frel
        i0, i1, i2, i3, i4, i5 = f0, f1, f2, f3, f4, f5
    else:
        bx, by, bz, r, rel = sx, sy, sz, sr, srel
        i0, i1, i2, i3, i4, i5 = s0, s1, s2, s3, s4, s5
    if change:  # a new regime (a magnet came or went), or a correction within one?
        change = _maha(
            bx - b0x, by - b0y, bz - b0z, i0 + k0, i1 + k1, i2 + k2, i3 + k3, i4 + k4, i5 + k5
        ) >= PREV_CHI2  # fmt: skip
    if change:
        back = False
        if mc[C_HAS_PREV] != 0.0:  # the offset before the last change: did the magnet go?
            p = C_PCOV
            d2 = _maha(
                bx - mc[C_PREV], by - mc[C_PREV + 1], bz - mc[C_PREV + 2],
                i0 + mc[p], i1 + mc[p + 1], i2 + mc[p + 2],
                i3 + mc[p + 3], i4 + mc[p + 4], i5 + mc[p + 5],
            )  # fmt: skip
            back = d2 < PREV_CHI2
        # remember the offset in use (swap it with the previous one when going back)
        px, py, pz = mc[C_PREV], mc[C_PREV + 1], mc[C_PREV + 2]
        pc0, pc1, pc2 = mc[C_PCOV], mc[C_PCOV + 1], mc[C_PCOV + 2]
        pc3, pc4, pc5, pst = mc[C_PCOV + 3], mc[C_PCOV + 4], mc[C_PCOV + 5], mc[C_PSRC_T]
        mc[C_PREV], mc[C_PREV + 1], mc[C_PREV + 2] = b0x, b0y, b0z
        mc[C_PCOV], mc[C_PCOV + 1], mc[C_PCOV + 2] = k0, k1, k2
        mc[C_PCOV + 3], mc[C_PCOV + 4], mc[C_PCOV + 5] = k3, k4, k5
        mc[C_PSRC_T] = mc[C_SRC_T]
        mc[C_HAS_PREV] = 1.0
        if back:
            bx, by, bz = px, py, pz
            i0, i1, i2, i3, i4, i5 = pc0, pc1, pc2, pc3, pc4, pc5
            s_time = pst
    dbx, dby, dbz = bx - b0x, by - b0y, bz - b0z
    if math.sqrt(dbx * dbx + dby * dby + dbz * dbz) > 0.05 * r:
        mc[C_CHANGED] = 1.0
    mc[C_OFF], mc[C_OFF + 1], mc[C_OFF + 2] = bx, by, bz
    mc[C_COV], mc[C_COV + 1], mc[C_COV + 2] = i0, i1, i2
    mc[C_COV + 3], mc[C_COV + 4], mc[C_COV + 5] = i3, i4, i5
    mc[C_VALID] = 1.0
    mc[C_REF_OK] = 1.0  # the MEKF learns its reference anew, through this offset
    mc[C_SUSPECT] = 0.0
    mc[C_RADIUS] = r
    mc[C_REL] = rel
    mc[C_SRC_T] = s_time


@njit(cache=True, inline="always")
def still_step(mc, h, hold):  # noqa: ANN001, ANN201
    """A sample taken without turning: advance the time since the last turning one by ``h``
    and clear the rejection flag once it exceeds ``hold`` s."""
    mc[C_STILL_T] += h
    if mc[C_STILL_T] > hold:
        mc[C_SUSPECT] = 0.0
