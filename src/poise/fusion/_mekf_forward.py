# ruff: noqa: F403, F405
r"""The MEKF's forward pass (private numba kernel of
:func:`poise.fusion._mekf_kernels.mekf_batch_impl`, which documents it and chooses the
specialisation: ``prot=None`` compiles the protections of :mod:`poise.fusion._mekf_bias` and
:mod:`poise.fusion._mekf_mag` out, their parameters becoming constants whose tests fold away).

The magnetometer step is written out in the loop, not in a helper: an array passed into an
inlined numba helper is a new reference, and where the helper branches numba cannot prune the
pair, so every sample paid atomic reference-count updates (five arrays: +20 ns per sample).
Helpers that take arrays are called only on rare paths (or are branch-free).
"""

from __future__ import annotations

import math

from poise._jit import njit
from poise.fusion import _mag_calib_kernels as MC
from poise.fusion import _mekf_consistent as HC
from poise.fusion._ahrs_common import bounded3, held_quat, tilt_quat, unit_quat_ok
from poise.fusion._mekf_bias import acc_repeated, bound_bias_step
from poise.fusion._mekf_guard import (
    ATT_VAR_MAX,
    MAX_NOISE_PERIOD,
    cap_variance,
    initial_covariance_impl,
    reset_impl,
)
from poise.fusion._mekf_init import average_add, average_start, average_tilt
from poise.fusion._mekf_layout import *  # the layout's names (file-level noqa above)
from poise.fusion._mekf_mag import (
    mag_calibrate,
    mag_chi2_reject,
    mag_offset_heading_var,
    mag_return_scale,
)
from poise.fusion._mekf_math import (
    _atan2,
    _inject,
    _m_row,
    _qexp,
    _qnormalize_near,
    _rot,
    _scalar_update,
    _scalar_update_schmidt,
    butter2_coefficients,
)
from poise.fusion.base import MAX_GYR_RATE, MAX_MAG_FIELD, MAX_SPECIFIC_FORCE
from poise.rotation.kernels import qmul

#: LLVM fast-math flags of the batch kernel: contraction (FMA), reassociation, reciprocal and
#: approximate-function use — not ``nnan``/``ninf``, so the NaN/Inf input checks stay exact.
_FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}


@njit(cache=True, fastmath=_FASTMATH, error_model="numpy")
def forward_impl(  # noqa: ANN001, ANN201, PLR0912, PLR0913, PLR0915
    gyr, acc, mag, use_mag, dts, dt_nom, max_gap, hold_max, prm, q, b, p, aux, mc, out_q, out_b,
    out_flags, out_pdiag, out_moff, out_poff, st_h, st_q_prior, st_p_prior, st_p_post, prot, pf,
    mwin, hc, out_hc,
):  # fmt: skip
    """The forward pass of :func:`~poise.fusion._mekf_kernels.mekf_batch_impl` (arguments
    there), with the protections compiled in (``prot``: the packed parameters) or left out
    (``prot=None``). ``pf`` is ``p`` seen as 36 numbers (a view of the same memory) and
    ``mwin`` scratch of ``MC.NW`` numbers, both from the caller, so that the loop allocates
    nothing and calls no run-time helper (what :mod:`poise._native` needs to load it without
    numba). ``hc``: None (compiled out), or the work array of the honest covariance
    (:mod:`poise.fusion._mekf_consistent`, updated beside P with the filter's gains) whose
    attitude block goes to ``out_hc`` (N, 6) every sample."""
    n = gyr.shape[0]
    want_pdiag = out_pdiag.shape[0] == n
    want_moff = out_moff.shape[0] == n
    want_poff = out_poff.shape[0] == n
    store = st_q_prior.shape[0] == n
    vary = dts.shape[0] > 1
    dx = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    # pf, P as a flat view: constant offsets from one base, which the compiler sees do not
    # alias (2-D indexing scales by a run-time row length, so every store into P may hit any
    # entry)
    qt = (q[0], q[1], q[2], q[3])
    bt = (b[0], b[1], b[2])
    s1 = (aux[A_S1], aux[A_S1 + 1], aux[A_S1 + 2])  # the Earth-frame low-pass states
    s2 = (aux[A_S2], aux[A_S2 + 1], aux[A_S2 + 2])

    clip = prm[BIAS_CLIP]
    acc_reject = prm[ACC_REJECT]
    g0 = prm[GRAVITY]
    acc_min = prm[ACC_MIN_NORM]
    acc_range = prm[ACC_RANGE]
    rg2 = prm[REST_GYR_TH] ** 2
    ra2 = prm[REST_ACC_TH] ** 2
    calibrate = prm[MAG_CALIBRATION] != 0.0
    # the protections (_mekf_bias, _mekf_mag): with prot None (all off) compile-time
    # constants, so their tests fold away and the default filter is compiled without them
    bias_k2 = dyn_th2 = chi2 = math.inf
    stale_max = t_ret = 0.0
    dyn_on = False
    if prot is not None:
        bias_k2 = prot[BIAS_STEP_K] ** 2
        dyn_on = prot[ACC_DYN_TH] < math.inf
        dyn_th2 = prot[ACC_DYN_TH] ** 2
        stale_max = prot[STALE_MAX]
        chi2 = prot[MAG_CHI2]
        t_ret = prot[MAG_RETURN_TIME]
    new_gyr2 = prm[MAG_NEW_MIN_GYR] ** 2
    ref_tau = prm[MAG_REF_TAU]
    vgx, vgy, vgz = (
        aux[A_LAST_G],
        aux[A_LAST_G + 1],
        aux[A_LAST_G + 2],
    )  # last valid gyro
    age = aux[A_GYR_AGE]

    # coefficients of the period dt (recomputed only when the period changes)
    dt = dts[0]
    dt_c = -1.0
    q_att = kr2 = q_bias = gap_var = h = 0.0
    r_acc = r_mag0 = r_rest = k_rest = k_cur = k_dyn = k_inn = 0.0
    # the Earth-frame low-pass keeps the nominal period's coefficients: its direct-form states
    # belong to one set of coefficients (changed per sample they would inject transients)
    lb0, lb1, la1, la2 = butter2_coefficients(prm[ACC_TAU], dt_nom)
    att_cap = max(ATT_VAR_MAX, prm[TILT_INIT] ** 2, prm[HEADING_INIT] ** 2)
    bias_cap = max(prm[BIAS_INIT] ** 2, prm[BIAS_CLIP] ** 2)
    if not unit_quat_ok(qt[0], qt[1], qt[2], qt[3]):
        qt = (
            math.nan,
            qt[1],
            qt[2],
            qt[3],
        )  # a corrupted state: the guard restarts on it

    for k in range(n):
        if vary:
            dt = dts[k]
        if dt != dt_c:
            dt_c = dt
            h = min(dt, max_gap)
            dq = min(dt, MAX_NOISE_PERIOD)  # the process noise's period
            q_att = (prm[GYR_NOISE] ** 2) * dq
            kr2 = prm[GYR_RATE_NOISE] ** 2 * dq
            q_bias = (prm[BIAS_RW] ** 2) * dq
            gap_var = (dq - h) * (dq - h) / 3.0 if dq > h else 0.0
            r_acc = prm[ACC_NOISE] ** 2 / h
            r_mag0 = prm[MAG_NOISE] ** 2 / h
            r_rest = prm[REST_NOISE] ** 2 / h
            k_rest = 1.0 - math.exp(-h / prm[REST_TAU])
            k_cur = 1.0 - math.exp(-h / prm[MAG_CUR_TAU])
            k_dyn = 1.0 - math.exp(-h / prm[ACC_TAU])
            k_inn = min(h / prm[MAG_INNOV_TAU], 1.0)
        flags = 0
        if dt > max_gap:
            flags |= F_GAP
        gx, gy, gz = gyr[k, 0], gyr[k, 1], gyr[k, 2]
        ax, ay, az = acc[k, 0], acc[k, 1], acc[k, 2]
        gyr_ok = bounded3(gx, gy, gz, MAX_GYR_RATE)  # False for NaN/Inf too
        g_rep = False  # a repeated gyro sample (stale_max > 0)
        if gyr_ok:
            if stale_max > 0.0 and age == 0.0:
                g_rep = gx == vgx and gy == vgy and gz == vgz
                if not g_rep:
                    aux[A_DW2] = (gx - vgx) ** 2 + (gy - vgy) ** 2 + (gz - vgz) ** 2
            vgx, vgy, vgz = gx, gy, gz
            age = 0.0
            use = True
        else:
            flags |= F_INVALID_GYR
            age += dt
            use = age <= hold_max
        initialised = aux[A_INIT] != 0.0
        tilt_reset = False
        hk = 0.0
        # ---- prediction: q ← q ⊗ exp((ω − b) h); P ← F P Fᵀ + Q -------------------------
        if initialised:
            qa = q_att
            if use:
                hk = h
                wx, wy, wz = vgx - bt[0], vgy - bt[1], vgz - bt[2]
                ew, ex, ey, ez = _qexp(wx * h, wy * h, wz * h)
                w, x, y, z = qmul(qt[0], qt[1], qt[2], qt[3], ew, ex, ey, ez)
                qt = _qnormalize_near(w, x, y, z)
                w2 = wx * wx + wy * wy + wz * wz
                qa += kr2 * w2
                if gap_var > 0.0:
                    qa += gap_var * w2
                if g_rep:  # the rate change the hold hides (_mekf_bias)
                    qa += aux[A_DW2] * h * h / 3.0
                r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rot(qt)
                # A = R h;  M = P_θb − A P_bb (new P_θb);  P_θθ ← P_θθ − A P_bθ − M Aᵀ
                # (A and M as tuples: registers, not reloaded after each store into P)
                am = (
                    (r00 * h, r01 * h, r02 * h),
                    (r10 * h, r11 * h, r12 * h),
                    (r20 * h, r21 * h, r22 * h),
                )
                mm = (_m_row(pf, 0, am[0]), _m_row(pf, 1, am[1]), _m_row(pf, 2, am[2]))
                for i in range(3):
                    a0, a1, a2 = am[i]
                    m0, m1, m2 = mm[i]
                    for j in range(i, 3):
                        n1 = a0 * pf[18 + j] + a1 * pf[24 + j] + a2 * pf[30 + j]
                        n2 = m0 * am[j][0] + m1 * am[j][1] + m2 * am[j][2]
                        v = pf[6 * i + j] - n1 - n2
                        pf[6 * i + j] = v
                        pf[6 * j + i] = v
                for i in range(3):
                    for j in range(3):
                        pf[6 * i + 3 + j] = mm[i][j]
                        pf[18 + 6 * j + i] = mm[i][j]
                if hc is not None:
                    HC.hc_transition(hc, am)
            for i in range(3):
                pf[7 * i] += qa
                pf[21 + 7 * i] += q_bias
            for i in range(6):
                cap_variance(pf, i, att_cap if i < 3 else bias_cap)
            if hc is not None:
                HC.hc_noise(hc, qa, q_bias, att_cap, bias_cap)
        pb3, pb4, pb5 = (
            pf[21],
            pf[28],
            pf[35],
        )  # prior bias variances (the bias-step bound)
        if hk == 0.0:  # not propagated: R(q) still to compute (else done above)
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rot(qt)
        if store:
            st_h[k] = hk
            st_q_prior[k, 0], st_q_prior[k, 1], st_q_prior[k, 2], st_q_prior[k, 3] = qt
            c = 0  # the upper triangle, row by row (P is symmetric): 21 numbers
            for i in range(6):
                for j in range(i, 6):
                    st_p_prior[k, c] = p[i, j]
                    c += 1

        # ---- accelerometer validity and rest detection ------------------------------------
        an = math.sqrt(ax * ax + ay * ay + az * az)
        acc_ok = (
            bounded3(ax, ay, az, MAX_SPECIFIC_FORCE)
            and an >= acc_min
            and abs(ax) < acc_range
            and abs(ay) < acc_range
            and abs(az) < acc_range
        )
        if not acc_ok:
            flags |= F_INVALID_ACC
        rest = False
        if gyr_ok and acc_ok:
            if aux[A_LP_INIT] == 0.0:
                aux[A_GLP], aux[A_GLP + 1], aux[A_GLP + 2] = gx, gy, gz
                aux[A_ALP], aux[A_ALP + 1], aux[A_ALP + 2] = ax, ay, az
                aux[A_LP_INIT] = 1.0
            aux[A_GLP] += k_rest * (gx - aux[A_GLP])
            aux[A_GLP + 1] += k_rest * (gy - aux[A_GLP + 1])
            aux[A_GLP + 2] += k_rest * (gz - aux[A_GLP + 2])
            aux[A_ALP] += k_rest * (ax - aux[A_ALP])
            aux[A_ALP + 1] += k_rest * (ay - aux[A_ALP + 1])
            aux[A_ALP + 2] += k_rest * (az - aux[A_ALP + 2])
            dgx, dgy, dgz = gx - aux[A_GLP], gy - aux[A_GLP + 1], gz - aux[A_GLP + 2]
            dax, day, daz = ax - aux[A_ALP], ay - aux[A_ALP + 1], az - aux[A_ALP + 2]
            lgx, lgy, lgz = aux[A_GLP], aux[A_GLP + 1], aux[A_GLP + 2]
            if (
                dgx * dgx + dgy * dgy + dgz * dgz < rg2
                and dax * dax + day * day + daz * daz < ra2
                and lgx * lgx + lgy * lgy + lgz * lgz < rg2
            ):
                aux[A_REST_T] += h
            else:
                aux[A_REST_T] = 0.0
            rest = aux[A_REST_T] >= prm[REST_TIME]
        else:
            aux[A_REST_T] = 0.0

        # ---- accelerometer: tilt from the Earth-frame low-passed specific force -----------
        a_rep = acc_ok and stale_max > 0.0 and acc_repeated(aux, ax, ay, az, h, stale_max)
        if acc_ok:
            if not initialised:
                # the accelerometer's tilt with zero Z-Y-X yaw (as the other poise filters)
                qt = tilt_quat(ax, ay, az)
                r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rot(qt)
                aux[A_INIT] = 1.0
                initial_covariance_impl(prm, use_mag, p)
                if hc is not None:
                    HC.hc_start(hc, pf)
                    HC.hc_first_tilt(hc, r_acc)
                pb3, pb4, pb5 = pf[21], pf[28], pf[35]
                aux[A_DYN] = 0.0
                s1 = (0.0, 0.0, (1.0 - lb0) * an)
                s2 = (0.0, 0.0, (lb0 - la2) * an)
                # averaging phase (_mekf_init): the first sample's tilt is only a start
                average_start(aux, an, prm[ACC_INIT_AVERAGE] != 0.0)
            else:
                ex_ = r00 * ax + r01 * ay + r02 * az
                ey_ = r10 * ax + r11 * ay + r12 * az
                ez_ = r20 * ax + r21 * ay + r22 * az
                averaging = aux[A_IT] >= 0.0
                if dyn_on:  # motion acceleration power, low-passed (_mekf_bias)
                    d2 = ex_ * ex_ + ey_ * ey_ + (ez_ - g0) * (ez_ - g0)
                    aux[A_DYN] += k_dyn * (d2 - aux[A_DYN])
                if averaging:
                    if hc is not None:
                        hc[HC.KA] = h / (aux[A_IT] + h)
                    tilt_reset = average_add(aux, ex_, ey_, ez_, h, prm[ACC_TAU])
                if flags & F_GAP:
                    # the frame the low-pass lives in was not followed over the gap: restart
                    # it in steady state on this sample (output = input, b2 = b0)
                    s1 = ((1.0 - lb0) * ex_, (1.0 - lb0) * ey_, (1.0 - lb0) * ez_)
                    s2 = ((lb0 - la2) * ex_, (lb0 - la2) * ey_, (lb0 - la2) * ez_)
                if hc is not None:
                    HC.hc_lowpass(hc, flags & F_GAP != 0, lb0, lb1, la1, la2, r_acc)
                lx = lb0 * ex_ + s1[0]
                ly = lb0 * ey_ + s1[1]
                lz = lb0 * ez_ + s1[2]
                s1 = (
                    lb1 * ex_ - la1 * lx + s2[0],
                    lb1 * ey_ - la1 * ly + s2[1],
                    lb1 * ez_ - la1 * lz + s2[2],
                )
                s2 = (lb0 * ex_ - la2 * lx, lb0 * ey_ - la2 * ly, lb0 * ez_ - la2 * lz)
                ln = math.sqrt(lx * lx + ly * ly + lz * lz)
                if averaging:  # no tilt update from the first samples' low-pass
                    dx, tilt_reset = average_tilt(aux, p, dx, tilt_reset, prm, use_mag, lb0, la2)
                    if hc is not None:
                        HC.hc_average(hc, 1.0 - lb0, lb0 - la2, tilt_reset)
                    if tilt_reset:  # the low-pass restarted (in aux) from the phase's mean
                        s1 = (aux[A_S1], aux[A_S1 + 1], aux[A_S1 + 2])
                        s2 = (aux[A_S2], aux[A_S2 + 1], aux[A_S2 + 2])
                elif abs(ln - g0) > acc_reject:  # sustained acceleration the low-pass kept
                    flags |= F_ACC_REJECTED
                elif ln > 0.0 and not a_rep:  # (a repeated sample is no new measurement)
                    ux, uy, uz = lx / ln, ly / ln, lz / ln
                    # rotation vector taking u onto e_z: axis u × e_z = (uy, −ux, 0)
                    s = math.sqrt(ux * ux + uy * uy)
                    if uz > 0.0 and s < 0.01:
                        f = 1.0 + s * s * (1.0 / 6.0 + s * s * (3.0 / 40.0))  # asin(s)/s
                    else:
                        f = math.atan2(s, uz) / s

                    zx = f * uy
                    zy = -f * ux
                    if dyn_on and aux[A_DYN] > dyn_th2:  # high dynamics: leave the bias alone
                        if hc is not None:
                            HC.hc_tilt_update(hc, pf, 0, r_acc, True, 1.0 - lb0, lb0 - la2)
                        dx = _scalar_update_schmidt(pf, dx, 0, zx, r_acc)
                        if hc is not None:
                            HC.hc_tilt_update(hc, pf, 1, r_acc, True, 1.0 - lb0, lb0 - la2)
                        dx = _scalar_update_schmidt(pf, dx, 1, zy - dx[1], r_acc)
                    else:
                        if hc is not None:
                            HC.hc_tilt_update(hc, pf, 0, r_acc, False, 1.0 - lb0, lb0 - la2)
                        dx = _scalar_update(pf, dx, 0, zx, r_acc, 0)
                        if hc is not None:
                            HC.hc_tilt_update(hc, pf, 1, r_acc, False, 1.0 - lb0, lb0 - la2)
                        dx = _scalar_update(pf, dx, 1, zy - dx[1], r_acc, 0)

        # ---- magnetometer: disturbance detection and heading-only update (_mekf_mag) -----
        # (not on a tilt reset's sample: its field would be seen through the old tilt)
        if use_mag and not tilt_reset:
            mx, my, mz = mag[k, 0], mag[k, 1], mag[k, 2]
            mag_ok = bounded3(mx, my, mz, MAX_MAG_FIELD) and aux[A_INIT] != 0.0
            if mag_ok:
                mag_ok = mx * mx + my * my + mz * mz > 0.0
            if not mag_ok:
                flags |= F_INVALID_MAG
            else:
                wb2 = (gx - bt[0]) ** 2 + (gy - bt[1]) ** 2 + (gz - bt[2]) ** 2
                if calibrate and gyr_ok and wb2 > new_gyr2:
                    mag_calibrate(mc, mwin, aux, prm, mx, my, mz, h)
                elif prot is not None and calibrate:
                    MC.still_step(mc, h, prot[MAG_CAL_REJECT_HOLD])
                mx -= mc[MC.C_OFF]
                my -= mc[MC.C_OFF + 1]
                mz -= mc[MC.C_OFF + 2]
                mn = math.sqrt(mx * mx + my * my + mz * mz)
                ex_ = r00 * mx + r01 * my + r02 * mz
                ey_ = r10 * mx + r11 * my + r12 * mz
                ez_ = r20 * mx + r21 * my + r22 * mz
                hh = math.sqrt(ex_ * ex_ + ey_ * ey_)
                dip = _atan2(-ez_, hh)
                if aux[A_MAG_INIT] == 0.0:
                    aux[A_MCUR_N] = mn
                    aux[A_MCUR_D] = dip
                    aux[A_MREF_N] = mn
                    aux[A_MREF_D] = dip
                    aux[A_MCAND_N] = mn
                    aux[A_MCAND_D] = dip
                    aux[A_MCAND_T] = 0.0
                    aux[A_MREF_T] = 0.0
                    aux[A_MAG_INIT] = 1.0
                aux[A_MCUR_N] += k_cur * (mn - aux[A_MCUR_N])
                aux[A_MCUR_D] += k_cur * (dip - aux[A_MCUR_D])
                cn = aux[A_MCUR_N]
                cd = aux[A_MCUR_D]
                disturbed = (
                    abs(cn - aux[A_MREF_N]) > prm[MAG_NORM_TH] * aux[A_MREF_N]
                    or abs(cd - aux[A_MREF_D]) > prm[MAG_DIP_TH]
                )
                if prot is not None and calibrate and mc[MC.C_SUSPECT] != 0.0:
                    disturbed = True  # the offset in use does not explain the field (_mekf_mag)
                if disturbed:
                    # a new homogeneous field: stable norm and dip while the sensor turns
                    if (
                        abs(cn - aux[A_MCAND_N]) > prm[MAG_NORM_TH] * aux[A_MCAND_N]
                        or abs(cd - aux[A_MCAND_D]) > prm[MAG_DIP_TH]
                    ):
                        aux[A_MCAND_N] = cn
                        aux[A_MCAND_D] = cd
                        aux[A_MCAND_T] = 0.0
                    else:
                        aux[A_MCAND_N] += k_cur * (cn - aux[A_MCAND_N])
                        aux[A_MCAND_D] += k_cur * (cd - aux[A_MCAND_D])
                        if gyr_ok and gx * gx + gy * gy + gz * gz > new_gyr2:
                            aux[A_MCAND_T] += h
                    aux[A_MDIST_T] += h
                    if aux[A_MCAND_T] >= prm[MAG_NEW_TIME] or aux[A_MDIST_T] >= prm[MAG_MAX_REJECT]:
                        # the disturbance has become the field: adopt it as the reference
                        aux[A_MREF_N] = cn
                        aux[A_MREF_D] = cd
                        aux[A_MREF_T] = 0.0
                        disturbed = False
                if not disturbed:
                    aux[A_MDIST_T] = 0.0
                    aux[A_MCAND_N] = cn
                    aux[A_MCAND_D] = cd
                    aux[A_MCAND_T] = 0.0
                    # reference: running mean at first, then an exponential one (ref_tau)
                    aux[A_MREF_T] += h
                    k_ref = h / min(aux[A_MREF_T], ref_tau)
                    aux[A_MREF_N] += k_ref * (cn - aux[A_MREF_N])
                    aux[A_MREF_D] += k_ref * (cd - aux[A_MREF_D])
                if hh > 1e-9 * mn and (not disturbed or chi2 < math.inf):
                    # rotation about Earth up taking the field's heading to the declination
                    zh = _atan2(ex_, ey_) - prm[DECLINATION]
                    if zh > math.pi:
                        zh -= 2.0 * math.pi
                    elif zh < -math.pi:
                        zh += 2.0 * math.pi
                    if aux[A_HEAD_INIT] == 0.0:
                        if not disturbed:
                            if hc is not None:
                                HC.hc_heading_start(hc, ex_, ey_, ez_, r_mag0 * (mn / hh) ** 2, zh)
                            dx = (dx[0], dx[1], zh, dx[3], dx[4], dx[5])
                            aux[A_HEAD_INIT] = 1.0
                            aux[A_MINNOV] = 0.0
                    else:
                        rat = mn / hh
                        r = r_mag0 * rat * rat
                        if prot is not None and calibrate:  # (_mekf_mag: the fitted
                            # offset's error seen in the heading, correlated over a time)
                            r += mag_offset_heading_var(
                                mc[MC.C_COV], mc[MC.C_COV + 1], mc[MC.C_COV + 2],
                                mc[MC.C_COV + 3], mc[MC.C_COV + 4], mc[MC.C_COV + 5],
                                r00, r01, r02, r10, r11, r12, ex_, ey_, hh,
                            ) * (2.0 * prot[MAG_CAL_CORR_TIME] / h)  # fmt: skip
                        innov = zh - dx[2]
                        if chi2 < math.inf:  # (_mekf_mag)
                            disturbed = mag_chi2_reject(
                                aux, prm, pf[14], innov, r, k_inn, h, chi2, disturbed
                            )
                        if not disturbed:
                            if t_ret > 0.0:  # (_mekf_mag)
                                r = mag_return_scale(aux, r, h, t_ret)
                            if hc is not None:
                                HC.hc_heading_update(hc, pf, r, ex_, ey_, ez_)
                            dx = _scalar_update(pf, dx, 2, innov, r, 2)
                if disturbed:
                    flags |= F_MAG_DISTURBED
                    aux[A_MRET_T] = 0.0  # (read only with mag_return_time > 0)

        # ---- rest: zero-rate pseudo-measurement on the bias -------------------------------
        if rest:
            flags |= F_REST
            if hc is not None:
                HC.hc_rest_update(hc, pf, 3, r_rest)
            dx = _scalar_update(pf, dx, 3, gx - bt[0] - dx[3], r_rest, 3)
            if hc is not None:
                HC.hc_rest_update(hc, pf, 4, r_rest)
            dx = _scalar_update(pf, dx, 4, gy - bt[1] - dx[4], r_rest, 3)
            if hc is not None:
                HC.hc_rest_update(hc, pf, 5, r_rest)
            dx = _scalar_update(pf, dx, 5, gz - bt[2] - dx[5], r_rest, 3)

        d0, d1, d2, d3, d4, d5 = dx
        if bias_k2 < math.inf and (d3 != 0.0 or d4 != 0.0 or d5 != 0.0):
            # the bias moves at most k σ of its own correction per sample (_mekf_bias)
            d3 = bound_bias_step(d3, pb3, pf[21], q_bias, bias_k2)
            d4 = bound_bias_step(d4, pb4, pf[28], q_bias, bias_k2)
            d5 = bound_bias_step(d5, pb5, pf[35], q_bias, bias_k2)
            dx = (d0, d1, d2, d3, d4, d5)
        if d0 != 0.0 or d1 != 0.0 or d2 != 0.0 or d3 != 0.0 or d4 != 0.0 or d5 != 0.0:
            qt, bt, s1, s2 = _inject(qt, bt, dx, clip, s1, s2, aux)
            dx = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

        # ---- guard: never a NaN or non-unit output; a non-finite state starts over --------
        fin = bt[0] + bt[1] + bt[2] + pf[0] + pf[7] + pf[14] + pf[21] + pf[28] + pf[35]
        fin += s1[0] + s1[1] + s1[2] + s2[0] + s2[1] + s2[2]
        fin += mc[MC.C_OFF] + mc[MC.C_OFF + 1] + mc[MC.C_OFF + 2]
        if not (unit_quat_ok(qt[0], qt[1], qt[2], qt[3]) and math.isfinite(fin)):
            flags |= F_RESET
            if k > 0:  # the previous output, else the state's (identity if corrupted)
                qt = (
                    out_q[k - 1, 0],
                    out_q[k - 1, 1],
                    out_q[k - 1, 2],
                    out_q[k - 1, 3],
                )
            else:
                qt = held_quat(q[0], q[1], q[2], q[3])
            bt = (0.0, 0.0, 0.0)
            s1 = (0.0, 0.0, 0.0)
            s2 = (0.0, 0.0, 0.0)
            dx = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            vgx, vgy, vgz, age = 0.0, 0.0, 0.0, math.inf
            reset_impl(prm, use_mag, p, aux, mc)
            if hc is not None:
                HC.hc_start(hc, pf)
            if store:
                st_h[k] = -1.0  # no transition from the previous sample

        # ---- outputs ----------------------------------------------------------------------
        out_q[k, 0], out_q[k, 1], out_q[k, 2], out_q[k, 3] = qt
        out_b[k, 0], out_b[k, 1], out_b[k, 2] = bt
        out_flags[k] = flags
        if hc is not None:
            HC.hc_output(hc, out_hc, k)
        if want_pdiag:
            for i in range(6):
                out_pdiag[k, i] = pf[7 * i]
        if want_moff:
            for i in range(3):
                out_moff[k, i] = mc[MC.C_OFF + i]
        if want_poff:
            out_poff[k, 0] = pf[1]
            out_poff[k, 1] = pf[2]
            out_poff[k, 2] = pf[8]
        if store:
            c = 0
            for i in range(6):
                for j in range(i, 6):
                    st_p_post[k, c] = p[i, j]
                    c += 1
    q[0], q[1], q[2], q[3] = qt
    b[0], b[1], b[2] = bt
    aux[A_S1], aux[A_S1 + 1], aux[A_S1 + 2] = s1
    aux[A_S2], aux[A_S2 + 1], aux[A_S2 + 2] = s2
    aux[A_LAST_G], aux[A_LAST_G + 1], aux[A_LAST_G + 2] = vgx, vgy, vgz
    aux[A_GYR_AGE] = age
