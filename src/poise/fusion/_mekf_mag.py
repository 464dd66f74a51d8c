r"""The MEKF's magnetometer step: online hard-iron calibration, disturbance detection by field
norm, dip and the χ² of the heading innovation, the gradual return after a rejection, and the
heading-only update. The step itself is written out in the loop
(:func:`poise.fusion._mekf_forward.forward_impl`: an inlined helper taking the state arrays
cost atomic reference-count updates on every sample); this module holds its description and
the private numba helpers of its rare paths: the calibration step, the χ² test and the return
(called only with those switched on).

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

With ``mag_calibration``, two more (compiled only in the protections' specialisation): the
fitted offset's covariance adds :func:`mag_offset_heading_var` (times
:math:`2\tau/\Delta t`, ``mag_cal_corr_time`` τ) to the heading measurement's variance, and a
field the offset in use does not explain on the last second of turning
(``mag_cal_reject_th``, :mod:`poise.fusion._mag_calib_kernels`) is rejected.

While rejected, the heading coasts on the gyro with its estimated bias (no update; P grows).
On return, for ``mag_return_time`` s the measurement variance is scaled by
:math:`T/t` (t since the rejection ended), so the heading error accumulated while coasting is
taken back gradually instead of in one jump.
"""

from __future__ import annotations

from poise._jit import njit
from poise.fusion import _mag_calib_kernels as MC
from poise.fusion._mekf_layout import (
    A_MAG_INIT,
    A_MCHI_T,
    A_MINNOV,
    A_MREF_N,
    A_MRET_T,
    MAG_CAL_CHI2,
    MAG_CAL_FAST_WINDOW,
    MAG_CAL_FIT_TH,
    MAG_CAL_MIN_GAIN,
    MAG_CAL_MIN_SPREAD,
    MAG_CAL_REJECT_TH,
    MAG_CAL_WINDOW,
    MAG_MAX_REJECT,
    MAG_NORM_TH,
)


@njit(cache=True, inline="always")
def mag_calibrate(mc, mwin, aux, prm, mx, my, mz, h):  # noqa: ANN001, ANN201, PLR0913
    """Hard iron: one step of the sphere fit of the raw samples ``(mx, my, mz)`` taken while
    turning (a still sensor adds a point any sphere passes through); when the offset changes,
    the field statistics are learned anew (seen through the new offset)."""
    MC.calib_step(
        mc, mx, my, mz, h, prm[MAG_CAL_WINDOW], prm[MAG_CAL_FAST_WINDOW],
        prm[MAG_CAL_FIT_TH], prm[MAG_CAL_MIN_SPREAD], prm[MAG_CAL_MIN_GAIN],
        aux[A_MREF_N] if aux[A_MAG_INIT] != 0.0 else 0.0, prm[MAG_NORM_TH], mwin,
        prm[MAG_CAL_CHI2], prm[MAG_CAL_REJECT_TH],
    )  # fmt: skip
    if mc[MC.C_CHANGED] != 0.0:
        mc[MC.C_CHANGED] = 0.0
        aux[A_MAG_INIT] = 0.0


@njit(cache=True, inline="always")
def mag_chi2_reject(aux, prm, p_zz, innov, r, k, h, chi2, disturbed):  # noqa: ANN001, ANN201
    """The χ² test (``mag_chi2``): low-pass the heading innovation ``innov`` (gain ``k``) and,
    unless ``disturbed`` already, reject the sample when its square exceeds ``chi2`` times its
    predicted variance ``p_zz + r k/(2 − k)`` (for at most ``mag_max_reject`` s); returns the new
    ``disturbed``."""
    aux[A_MINNOV] += k * (innov - aux[A_MINNOV])
    if not disturbed:
        s = p_zz + r * k / (2.0 - k)
        if aux[A_MINNOV] ** 2 > chi2 * s and aux[A_MCHI_T] < prm[MAG_MAX_REJECT]:
            aux[A_MCHI_T] += h
            disturbed = True
        else:
            aux[A_MCHI_T] = 0.0
    return disturbed


@njit(cache=True, inline="always")
def mag_return_scale(aux, r, h, t_ret):  # noqa: ANN001, ANN201
    """The gradual return (``mag_return_time`` = ``t_ret``): ``r`` scaled by ``T/t``, t the time
    since the last rejection (advanced by ``h``), while t < T."""
    aux[A_MRET_T] += h
    if aux[A_MRET_T] < t_ret:
        r *= t_ret / aux[A_MRET_T]
    return r


@njit(cache=True, inline="always")
def mag_offset_heading_var(c00, c01, c02, c11, c12, c22, r00, r01, r02, r10, r11, r12, ex, ey, hh):  # noqa: ANN001, ANN201, PLR0913
    r"""Variance (rad²) of the heading measurement caused by an error of the fitted offset.

    ``c..`` is the offset's covariance (upper triangle, µT²), ``r..`` the first two rows of
    R(q) and ``(ex, ey)`` the horizontal field (``hh`` its norm). The heading
    :math:`z_h = \mathrm{atan2}(e_x, e_y)` of :math:`e = R (m - b)` moves with the offset by
    :math:`g^T \delta b`, :math:`g = -(e_y R_{0,:} - e_x R_{1,:}) / h^2`, so its variance is
    :math:`g^T \Sigma_b g`.
    """
    s = 1.0 / (hh * hh)
    gx = (ey * r00 - ex * r10) * s
    gy = (ey * r01 - ex * r11) * s
    gz = (ey * r02 - ex * r12) * s
    return (
        gx * (c00 * gx + 2.0 * (c01 * gy + c02 * gz))
        + gy * (c11 * gy + 2.0 * c12 * gz)
        + c22 * gz * gz
    )
