r"""The MEKF's initial averaging phase (private numba helpers of
:func:`poise.fusion._mekf_kernels.mekf_batch_impl`).

The first valid accelerometer sample sets the tilt, but a sensor that is swinging or being
shaken reads its motion too. For the first ``acc_tau`` s the kernel therefore averages the
Earth-frame specific force :math:`f_E = R(\hat q) a` (in the frame the gyro integrates, where
gravity is constant and bounded motion averages out) and sets the tilt, every sample, to the
tilt of that mean — no Kalman update, since the samples of a swing are not independent
measurements. At the end of the phase, if it moved the tilt by more than 3σ of the tilt
covariance (and at least 2°), the start was in motion: the attitude covariance, the
Earth-frame low-pass, the heading and the field statistics start over from the mean.
"""

from __future__ import annotations

import math

from poise._jit import njit
from poise.fusion._mekf_layout import (
    A_HEAD_INIT,
    A_IC,
    A_IM,
    A_IT,
    A_MAG_INIT,
    A_S1,
    A_S2,
    HEADING_INIT,
    TILT_INIT,
)

#: Smallest tilt change in rad² (2°)² over the phase that counts as a start in motion.
MIN_RESET2 = 0.0012


@njit(cache=True, inline="always")
def average_start(aux, an, enabled):  # noqa: ANN001, ANN201
    """Start the phase on the initialising sample (norm ``an``, tilt taken from it)."""
    aux[A_IM], aux[A_IM + 1], aux[A_IM + 2] = 0.0, 0.0, an
    aux[A_IT] = 0.0 if enabled else -1.0
    aux[A_IC] = 0.0
    aux[A_IC + 1] = 0.0


@njit(cache=True, inline="always")
def average_add(aux, ex, ey, ez, h, tau):  # noqa: ANN001, ANN201
    """Add the Earth-frame sample ``(ex, ey, ez)`` (step ``h`` s) to the running mean; True
    on the sample that ends the phase (``tau`` s)."""
    aux[A_IT] += h
    ka = h / aux[A_IT]
    aux[A_IM] += ka * (ex - aux[A_IM])
    aux[A_IM + 1] += ka * (ey - aux[A_IM + 1])
    aux[A_IM + 2] += ka * (ez - aux[A_IM + 2])
    if aux[A_IT] >= tau:
        aux[A_IT] = -1.0
        return True
    return False


@njit(cache=True, inline="always")
def average_tilt(aux, p, dx, end, prm, use_mag, lb0, la2):  # noqa: ANN001, ANN201
    """The tilt of the mean written into ``dx`` (a 6-tuple) and, at the phase's ``end``, start
    over when the phase moved the tilt by more than 3σ; returns the new ``dx`` and True when it
    did (a reset, which writes the Earth-frame low-pass states and init flags into ``aux``)."""
    mx, my, mz = aux[A_IM], aux[A_IM + 1], aux[A_IM + 2]
    mnorm = math.sqrt(mx * mx + my * my + mz * mz)
    if mnorm > 0.0:
        ux, uy, uz = mx / mnorm, my / mnorm, mz / mnorm
        s = math.sqrt(ux * ux + uy * uy)
        f = 1.0 if s < 1e-12 else math.atan2(s, uz) / s
        dx = (f * uy, -f * ux, dx[2], dx[3], dx[4], dx[5])
        aux[A_IC] += dx[0]
        aux[A_IC + 1] += dx[1]
    if not end:
        return dx, False
    c2 = aux[A_IC] ** 2 + aux[A_IC + 1] ** 2
    if c2 <= max(4.5 * (p[0, 0] + p[1, 1]), MIN_RESET2):
        return dx, False
    for i in range(3):
        for j in range(6):
            p[i, j] = 0.0
            p[j, i] = 0.0
    t2 = prm[TILT_INIT] ** 2
    p[0, 0] = t2
    p[1, 1] = t2
    p[2, 2] = prm[HEADING_INIT] ** 2 if use_mag else t2
    for i in range(3):
        aux[A_S1 + i] = (1.0 - lb0) * aux[A_IM + i]
        aux[A_S2 + i] = (lb0 - la2) * aux[A_IM + i]
    aux[A_HEAD_INIT] = 0.0
    aux[A_MAG_INIT] = 0.0  # the field's dip was seen through the old tilt
    return dx, True
