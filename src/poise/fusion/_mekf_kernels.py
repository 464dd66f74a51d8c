r"""numba forward kernel of the multiplicative (error-state) Kalman filter ``mekf``.

Private module: :mod:`poise.fusion.mekf` wraps it with checked classes and documents the
algorithm; the RTS backward pass is in :mod:`poise.fusion._mekf_rts`. The layout of the packed
parameter vector (``prm``), of the auxiliary state (``aux``) and of the flag bits is defined
in :mod:`poise.fusion._mekf_layout` (re-exported here); the loop itself is in
:mod:`poise.fusion._mekf_forward`. The loop allocates nothing: scratch arrays are created once
before it.

Error state: :math:`\delta x = [\delta\theta_E, \delta b]` with the attitude error in the
*Earth* frame, :math:`q_{true} = \exp(\delta\theta_E) \otimes \hat q`, and
:math:`b_{true} = \hat b + \delta b` (rad/s, body frame).
"""

from __future__ import annotations

import math

import numpy as np

from poise._jit import njit
from poise.fusion import _mag_calib_kernels as MC
from poise.fusion._mekf_forward import forward_impl  # noqa: F401 - also used by mekf.py
from poise.fusion._mekf_guard import (  # noqa: F401 - initial_covariance_impl: used by mekf.py
    ATT_VAR_MAX,
    MAX_NOISE_PERIOD,
    initial_covariance_impl,
    reset_impl,
)
from poise.fusion._mekf_layout import *  # the layout, re-exported (pyproject: F403/F405)
from poise.fusion._mekf_math import (  # noqa: F401 - re-exported helpers
    _atan2,
    _clip,
    _inject,
    _m_row,
    _qexp,
    _qnormalize_near,
    _rot,
    _rot3,
    _rotate_aux,
    _rotq,
    _scalar_update,
    _scalar_update_schmidt,
    butter2_coefficients,
)


@njit(cache=True)
def protections_on(prm):  # noqa: ANN001, ANN201
    """True when any of the protections of :mod:`poise.fusion._mekf_bias` or the χ² test,
    gradual return or online calibration (its offset covariance in the heading update) of
    :mod:`poise.fusion._mekf_mag` is switched on in ``prm``."""
    return (
        prm[MAG_CALIBRATION] != 0.0
        or prm[BIAS_STEP_K] < math.inf
        or prm[ACC_DYN_TH] < math.inf
        or prm[STALE_MAX] > 0.0
        or prm[MAG_CHI2] < math.inf
        or prm[MAG_RETURN_TIME] > 0.0
    )


@njit(cache=True)
def mekf_batch_impl(  # noqa: ANN001, ANN201, PLR0913
    gyr, acc, mag, use_mag, dts, dt_nom, max_gap, hold_max, prm, q, b, p, aux, mc, out_q, out_b,
    out_flags, out_pdiag, out_moff, out_poff, st_h, st_q_prior, st_p_prior, st_p_post,
):  # fmt: skip
    r"""Run the MEKF over ``N`` samples, updating ``q, b, p, aux`` in place (``q``, ``b``, the
    Earth-frame low-pass states and the last valid gyro sample are loop locals, written back
    at the end; ``δx`` is a local 6-tuple).

    ``dts`` holds one sample period (used for every sample) or ``N``. A period above
    ``max_gap`` is a gap (flag ``F_GAP``): everything that acts over the step uses
    ``h = min(dt, max_gap)`` (rotation, ``F``, detector coefficients, timers, measurement
    variances), the process noise the full period, plus
    :math:`|\omega|^2 (dt - h)^2 / 3` per attitude axis for the rotation not integrated, and
    the Earth-frame accelerometer low-pass restarts on the gap sample. That low-pass runs with
    the coefficients of the nominal period ``dt_nom`` for every sample. The process noise
    uses at most :data:`~poise.fusion._mekf_guard.MAX_NOISE_PERIOD`, and the variances are capped
    (:data:`~poise.fusion._mekf_guard.ATT_VAR_MAX`).
    Guard: when, after a sample, ``q`` is not a finite unit quaternion or ``b``, the diagonal
    of ``P``, the low-pass states or the magnetometer offset are not finite, the sample
    reports the previous orientation with ``F_RESET`` and the filter restarts
    (:func:`~poise.fusion._mekf_guard.reset_impl`; it initialises again from the next valid
    accelerometer sample), and ``st_h`` of that sample is -1 (no transition for the smoother).
    A sample with a component beyond its bound of :mod:`poise.fusion.base` (``MAX_GYR_RATE``,
    ``MAX_SPECIFIC_FORCE``, ``MAX_MAG_FIELD``) is invalid exactly as a NaN one (the same test).
    An invalid gyro sample is predicted with the last valid one (minus the current bias)
    while its age is at most ``hold_max`` s. ``out_pdiag`` may have 0 rows (not written);
    ``st_*`` have ``N`` rows when the smoother needs the propagation step used (``st_h``: h,
    or 0 when the attitude was not propagated), the prior orientation and the prior/posterior
    covariances, else 0 rows.

    With every protection off (:func:`protections_on`: the defaults) the loop
    (:func:`~poise.fusion._mekf_forward.forward_impl`) runs as compiled with them left out
    (``prot=None``: numba prunes their branches and their parameters are constants), so the
    default filter pays nothing for them; else as compiled with them (``prot=prm``). For
    numba callers (the platform twin); :class:`poise.fusion.mekf.Mekf` makes that choice once
    in Python and calls ``forward_impl`` itself: a numba caller links and optimises its own copy
    of the loop, whose rounding (fast-math) may differ from the directly compiled one by ~1e-13.
    The honest covariance (:mod:`poise.fusion._mekf_consistent`) is not computed here
    (``hc=None``: compiled out).
    """
    if protections_on(prm):
        forward_impl(
            gyr, acc, mag, use_mag, dts, dt_nom, max_gap, hold_max, prm, q, b, p, aux, mc,
            out_q, out_b, out_flags, out_pdiag, out_moff, out_poff, st_h, st_q_prior,
            st_p_prior, st_p_post, prm, p.reshape(36), np.empty(MC.NW), None,
            np.empty((0, 6)),
        )  # fmt: skip
    else:
        forward_impl(
            gyr, acc, mag, use_mag, dts, dt_nom, max_gap, hold_max, prm, q, b, p, aux, mc,
            out_q, out_b, out_flags, out_pdiag, out_moff, out_poff, st_h, st_q_prior,
            st_p_prior, st_p_post, None, p.reshape(36), np.empty(MC.NW), None,
            np.empty((0, 6)),
        )  # fmt: skip
