r"""The MEKF's magnetometer step (private numba helper of
:func:`poise.fusion._mekf_kernels.mekf_batch_impl`): online hard-iron calibration, disturbance
detection by field norm, dip and the χ² of the heading innovation, the gradual return after a
rejection, and the heading-only update.

Detection (the module docstring of :mod:`poise.fusion.mekf` has the norm and dip tests):

* **norm and dip** of the field low-passed over ``mag_cur_tau`` against references learned
  while undisturbed;
* **χ² of the heading innovation** (``mag_chi2``): an Earth-fixed disturbance can turn the
  horizontal field without changing its norm or dip much. The innovation
  :math:`\nu = z_h - \delta\theta_z` is low-passed, :math:`\bar\nu \leftarrow \bar\nu +
  k(\nu - \bar\nu)` with :math:`k = h/\tau` (``mag_innov_tau``), and compared with its
  predicted variance :math:`S = P_{\theta_z} + r\,k/(2-k)` (the variance of a first-order
  low-pass of white noise of variance r, plus the heading uncertainty, which passes the
  low-pass). :math:`\bar\nu^2 > \chi^2_{th} S` rejects the sample. The low-pass runs on every
  sample whose heading is defined, rejected or not, so a return after a norm/dip rejection
  also waits until the innovation is consistent again; while the filter coasts on the gyro,
  :math:`P_{\theta_z}` grows with the gyro noise, and a rejection lasting ``mag_max_reject``
  s ends (the field is then trusted again).

While rejected, the heading coasts on the gyro with its estimated bias (no update; P grows).
On return, for ``mag_return_time`` s the measurement variance is scaled by
:math:`T/t` (t since the rejection ended), so the heading error accumulated while coasting is
taken back gradually instead of in one jump.
"""

from __future__ import annotations

import math

from numba import njit

from poise.fusion import _mag_calib_kernels as MC
from poise.fusion._mekf_layout import (
    A_HEAD_INIT,
    A_MAG_INIT,
    A_MCAND_D,
    A_MCAND_N,
    A_MCAND_T,
    A_MCHI_T,
    A_MCUR_D,
    A_MCUR_N,
    A_MDIST_T,
    A_MINNOV,
    A_MREF_D,
    A_MREF_N,
    A_MREF_T,
    A_MRET_T,
    DECLINATION,
    F_MAG_DISTURBED,
    MAG_CAL_FAST_WINDOW,
    MAG_CAL_FIT_TH,
    MAG_CAL_MIN_GAIN,
    MAG_CAL_MIN_SPREAD,
    MAG_CAL_WINDOW,
    MAG_CALIBRATION,
    MAG_CHI2,
    MAG_DIP_TH,
    MAG_MAX_REJECT,
    MAG_NEW_MIN_GYR,
    MAG_NEW_TIME,
    MAG_NORM_TH,
    MAG_REF_TAU,
    MAG_RETURN_TIME,
)
from poise.fusion._mekf_math import _atan2, _scalar_update


@njit(cache=True, inline="always")
def mag_step(  # noqa: ANN201, PLR0913, PLR0915
    mx,  # noqa: ANN001
    my,  # noqa: ANN001
    mz,  # noqa: ANN001
    rm,  # noqa: ANN001
    gx,  # noqa: ANN001
    gy,  # noqa: ANN001
    gz,  # noqa: ANN001
    gyr_ok,  # noqa: ANN001
    bt,  # noqa: ANN001
    h,  # noqa: ANN001
    k_cur,  # noqa: ANN001
    k_inn,  # noqa: ANN001
    r_mag0,  # noqa: ANN001
    prm,  # noqa: ANN001
    pf,  # noqa: ANN001
    dx,  # noqa: ANN001
    aux,  # noqa: ANN001
    mc,  # noqa: ANN001
    mwin,  # noqa: ANN001
    flags,  # noqa: ANN001
):
    """One valid magnetometer sample ``(mx, my, mz)`` (``rm``: the 9 entries of R(q)); returns
    the new ``(dx, flags)``. ``k_cur`` and ``k_inn`` are the low-pass gains of the field
    statistics and of the heading innovation for the step ``h``; ``r_mag0`` the measurement
    variance of a level field."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rm
    new_gyr2 = prm[MAG_NEW_MIN_GYR] ** 2
    wb2 = (gx - bt[0]) ** 2 + (gy - bt[1]) ** 2 + (gz - bt[2]) ** 2
    if prm[MAG_CALIBRATION] != 0.0 and gyr_ok and wb2 > new_gyr2:
        # hard iron: sphere fit of the raw samples taken while turning (a still sensor adds
        # a point any sphere passes through), the offset removed
        MC.calib_step(
            mc, mx, my, mz, h, prm[MAG_CAL_WINDOW], prm[MAG_CAL_FAST_WINDOW],
            prm[MAG_CAL_FIT_TH], prm[MAG_CAL_MIN_SPREAD], prm[MAG_CAL_MIN_GAIN],
            aux[A_MREF_N] if aux[A_MAG_INIT] != 0.0 else 0.0, prm[MAG_NORM_TH], mwin,
        )  # fmt: skip
        if mc[MC.C_CHANGED] != 0.0:
            # the field seen through the new offset: learn its statistics anew
            mc[MC.C_CHANGED] = 0.0
            aux[A_MAG_INIT] = 0.0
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
    norm_th = prm[MAG_NORM_TH]
    dip_th = prm[MAG_DIP_TH]
    disturbed = (
        abs(cn - aux[A_MREF_N]) > norm_th * aux[A_MREF_N] or abs(cd - aux[A_MREF_D]) > dip_th
    )
    if disturbed:
        # a new homogeneous field: stable norm and dip while the sensor turns
        if abs(cn - aux[A_MCAND_N]) > norm_th * aux[A_MCAND_N] or abs(cd - aux[A_MCAND_D]) > dip_th:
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
        k_ref = h / min(aux[A_MREF_T], prm[MAG_REF_TAU])
        aux[A_MREF_N] += k_ref * (cn - aux[A_MREF_N])
        aux[A_MREF_D] += k_ref * (cd - aux[A_MREF_D])
    if hh > 1e-9 * mn:
        # rotation about Earth up taking the field's heading to the declination
        zh = _atan2(ex_, ey_) - prm[DECLINATION]
        if zh > math.pi:
            zh -= 2.0 * math.pi
        elif zh < -math.pi:
            zh += 2.0 * math.pi
        if aux[A_HEAD_INIT] == 0.0:
            if not disturbed:
                dx = (dx[0], dx[1], zh, dx[3], dx[4], dx[5])
                aux[A_HEAD_INIT] = 1.0
                aux[A_MINNOV] = 0.0
        else:
            rat = mn / hh
            r = r_mag0 * rat * rat
            innov = zh - dx[2]
            chi2 = prm[MAG_CHI2]
            if chi2 < math.inf:
                aux[A_MINNOV] += k_inn * (innov - aux[A_MINNOV])
                if not disturbed:
                    s = pf[14] + r * k_inn / (2.0 - k_inn)
                    if aux[A_MINNOV] ** 2 > chi2 * s and aux[A_MCHI_T] < prm[MAG_MAX_REJECT]:
                        aux[A_MCHI_T] += h
                        disturbed = True
                    else:
                        aux[A_MCHI_T] = 0.0
            if not disturbed:
                t_ret = prm[MAG_RETURN_TIME]
                if t_ret > 0.0:
                    aux[A_MRET_T] += h
                    if aux[A_MRET_T] < t_ret:
                        r *= t_ret / aux[A_MRET_T]
                dx = _scalar_update(pf, dx, 2, innov, r, 2)
    if disturbed:
        flags |= F_MAG_DISTURBED
        aux[A_MRET_T] = 0.0  # (read only with mag_return_time > 0)
    return dx, flags
