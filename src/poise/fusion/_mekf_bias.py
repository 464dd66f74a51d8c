r"""Protections of the MEKF's gyro-bias estimate (private numba helpers of
:func:`poise.fusion._mekf_kernels.mekf_batch_impl`): the bias must not absorb motion the
filter does not model — centripetal and tangential acceleration on a swing, samples a logger
repeats, scale-factor error at high rate.

* **Bounded bias step** (``bias_step_k``): per sample and axis the bias correction is clipped
  to :math:`k \max(\sigma_b\sqrt{\Delta t},\ \sqrt{P^-_{b,ii} - P^+_{b,ii}})`. Under the
  filter's model the correction :math:`K\nu` has covariance :math:`K S K^T = P^- - P^+`; in
  steady state the reduction equals what the bias random walk adds per step,
  :math:`\sigma_b^2\Delta t`. A larger correction comes from an innovation beyond k σ. For a
  single scalar update the clip is the same as clipping the normalised innovation at k for the
  bias rows only (a Huber-like update of the bias; the attitude takes the full correction).
* **Dynamics gate** (``acc_dyn_th``): the rms motion acceleration
  :math:`\|R(\hat q) a - g e_z\|`, low-passed over ``acc_tau`` (the memory of the tilt
  measurement's low-pass); above the threshold the tilt updates are Schmidt updates
  (:func:`~poise.fusion._mekf_math._scalar_update_schmidt`): attitude corrected, bias not.
* **Repeated samples** (``stale_max``): an accelerometer sample bit-identical to the previous
  one carries no new information (a logger holding it) and gets no tilt update, for at most
  ``stale_max`` s; a repeated gyro sample is integrated with extra process noise
  :math:`|\Delta\omega|^2 \Delta t^2/3` per axis (Δω: the jump between the last two distinct
  samples, the rate change a hold hides).
"""

from __future__ import annotations

import math

from poise._jit import njit
from poise.fusion._mekf_layout import A_ASTALE_T, A_LAST_A


@njit(cache=True, inline="always")
def bound_bias_step(d, p_prior, p_post, q_bias, k2):  # noqa: ANN001, ANN201
    """The bias correction ``d`` (rad/s, one axis) clipped to
    ``k·max(√q_bias, √(p_prior − p_post))`` (``k2 = k²``; variances in rad²/s²)."""
    lim2 = k2 * max(p_prior - p_post, q_bias)
    if d * d > lim2:
        return math.copysign(math.sqrt(lim2), d)
    return d


@njit(cache=True, inline="always")
def acc_repeated(aux, ax, ay, az, h, stale_max):  # noqa: ANN001, ANN201
    """True when ``(ax, ay, az)`` repeats the previous sample exactly and has done so for at
    most ``stale_max`` s (then it counts as a new measurement and the clock restarts);
    remembers the sample."""
    rep = False
    if ax == aux[A_LAST_A] and ay == aux[A_LAST_A + 1] and az == aux[A_LAST_A + 2]:
        aux[A_ASTALE_T] += h
        if aux[A_ASTALE_T] <= stale_max:
            rep = True
        else:
            aux[A_ASTALE_T] = 0.0
    else:
        aux[A_ASTALE_T] = 0.0
        aux[A_LAST_A], aux[A_LAST_A + 1], aux[A_LAST_A + 2] = ax, ay, az
    return rep
