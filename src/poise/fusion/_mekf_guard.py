"""Bounds on the MEKF's state (private numba helpers of
:func:`poise.fusion._mekf_kernels.mekf_batch_impl`): the longest period the process noise
accumulates over, the variance caps, the initial covariance, and the restart after a
non-finite state — so that no input, however long a gap, makes the filter write NaN.
"""

from __future__ import annotations

import math

from poise._jit import njit
from poise.fusion import _mag_calib_kernels as MC
from poise.fusion._mekf_layout import (
    A_GYR_AGE,
    A_MRET_T,
    BIAS_INIT,
    HEADING_INIT,
    N_AUX,
    TILT_INIT,
)

#: Longest period in s over which the process noise accumulates (1e9 s ≈ 32 years): a longer
#: one (a gap, or a corrupt timestamp) adds the noise of this one. The variances reach their
#: caps long before (:data:`ATT_VAR_MAX`), and the gap term :math:`|\omega|^2 (\Delta t -
#: h)^2 / 3` stays finite (≤ 1e26 for gyro samples within
#: :data:`~poise.fusion.base.MAX_GYR_RATE`) where the raw period (≥ 1e155 s) overflows.
MAX_NOISE_PERIOD = 1e9
#: Largest attitude-error variance per axis in rad² (π², a standard deviation of 180°, unless
#: the initial variances are larger): an error beyond it is no more uncertain, and P stays
#: well scaled after a long gap. The bias variance is capped at ``max(bias_init, bias_clip)²``
#: (the estimate is clipped to ``bias_clip``). A variance above its cap is brought to it by
#: scaling its row and column of P, which keeps P positive definite.
ATT_VAR_MAX = math.pi**2


@njit(cache=True)
def initial_covariance_impl(prm, use_mag, p):  # noqa: ANN001, ANN201
    """Write the initial 6×6 error covariance into ``p``."""
    for i in range(6):
        for j in range(6):
            p[i, j] = 0.0
    t2 = prm[TILT_INIT] ** 2
    p[0, 0] = t2
    p[1, 1] = t2
    p[2, 2] = prm[HEADING_INIT] ** 2 if use_mag else t2
    b2 = prm[BIAS_INIT] ** 2
    for i in range(3, 6):
        p[i, i] = b2


@njit(cache=True, inline="always")
def cap_variance(pf, i, cap):  # noqa: ANN001, ANN201
    """Scale row and column ``i`` of P (flat view ``pf``, (36,)) so that ``P_ii ≤ cap``."""
    v = pf[7 * i]
    if v > cap:
        s = math.sqrt(cap / v)
        for j in range(6):
            pf[6 * i + j] *= s
            pf[6 * j + i] *= s


@njit(cache=True)
def reset_impl(prm, use_mag, p, aux, mc):  # noqa: ANN001, ANN201
    """Start over after a non-finite state: initial P, a fresh ``aux`` (not initialised, no
    valid gyro sample), and the magnetometer calibration ``mc`` too when its offset is not
    finite (a finite one, given or fitted, is kept)."""
    initial_covariance_impl(prm, use_mag, p)
    for i in range(N_AUX):
        aux[i] = 0.0
    aux[A_GYR_AGE] = math.inf
    aux[A_MRET_T] = math.inf
    if not math.isfinite(mc[MC.C_OFF] + mc[MC.C_OFF + 1] + mc[MC.C_OFF + 2]):
        for i in range(mc.shape[0]):
            mc[i] = 0.0
        mc[MC.C_SRC_T] = math.inf
