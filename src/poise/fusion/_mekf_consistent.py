r"""The MEKF's honest attitude covariance (private numba helpers of
:func:`poise.fusion._mekf_forward.forward_impl`, called only when the covariance is asked for).

Why the filter's own P is not the error covariance
--------------------------------------------------
The tilt measurement of :mod:`poise.fusion.mekf` is the accelerometer low-passed in the
Earth frame (second-order Butterworth, time constant ``acc_tau``), used at every sample with
the variance :math:`r_a = \sigma_a^2/\Delta t` (``acc_noise`` σ_a, rad/√Hz) of one *raw*
sample, as if each low-passed sample carried independent white noise. The low-pass output is
correlated over ≈ ``acc_tau``, and it lags: it holds the attitude error of the last
≈ ``acc_tau`` s, not of this sample. The filter therefore counts the same information many
times, and its P is too small — by 10× and more at the default 3 s (tests/fusion/
test_mekf_covariance.py). The estimate is good (its gains were chosen on data), so it is kept,
and the covariance of *its* error is computed alongside: the covariance of a suboptimal
filter, with the filter's gains and the measurement's true (coloured) error.

The joint error
---------------
All errors are first order, in rad (attitude, low-pass states) and rad/s (bias). The
reported covariance :math:`\Sigma` (16 × 16) is that of

.. math::

    y = [\,e_\theta\ (3),\ e_b\ (3),\ \sigma_1\ (2),\ \sigma_2\ (2),\ t\ (2),\ c\ (2),\
    \nu\ (2)\,]

* :math:`e = [e_\theta, e_b]`: the true error of the estimate with the corrections of this
  sample applied so far (:math:`q = \exp(e_\theta) \otimes \hat q`, Earth frame,
  :math:`b = \hat b + e_b`);
* :math:`\sigma_1, \sigma_2`: the error parts of the Butterworth's two direct-form states,
  as tilt angles about Earth x and y (the states' horizontal components over g, in the
  coordinates of the tilt measurement :math:`z = (u_y, -u_x)`);
* :math:`t`: the tilt error of this sample's prior (before any correction), which the
  low-pass input and the heading measurement see;
* :math:`c = y_{lp} - t`: this sample's low-pass output minus the prior tilt error, the
  error of the tilt measurement;
* :math:`\nu`: this sample's raw accelerometer direction noise (white, variance
  :math:`r_a` per axis).

:math:`t, c, \nu` are scratch: rewritten every sample.

One sample, exactly as the filter runs it:

1. **Prediction**: :math:`e_\theta \leftarrow e_\theta - A e_b + w_\theta`,
   :math:`e_b \leftarrow e_b + w_b` (:math:`A = R(\hat q)\,h`, the filter's :math:`q_\theta`,
   :math:`q_b`, and its variance caps): :math:`\Sigma \leftarrow F \Sigma F^T + Q`;
   then :math:`t \leftarrow e_{\theta,xy}`.
2. **Low-pass** (every valid accelerometer sample): the input of the filter is
   :math:`R(\hat q) a`, whose horizontal error, as a tilt, is :math:`x = t + \nu`. A past
   sample stored in the states was seen with the error of its own time; every correction
   :math:`\Delta` injected since rotated the states (they live in the estimated Earth frame),
   which subtracts :math:`k_1 \Delta_{xy}` from :math:`\sigma_1` and :math:`k_2 \Delta_{xy}`
   from :math:`\sigma_2`, :math:`k_1 = 1 - b_0`, :math:`k_2 = b_0 - a_2` (the states'
   vertical parts over g: a unit step's steady state). With the coefficients
   :math:`(b_0, b_1, a_1, a_2)` of :func:`~poise.fusion._mekf_math.butter2_coefficients`:

   .. math::

       c = (b_0 - 1)\,t + b_0 \nu + \sigma_1,\qquad
       \sigma_1 \leftarrow (b_1 - a_1)\,t + b_1 \nu - a_1 c + \sigma_2,\qquad
       \sigma_2 \leftarrow (b_0 - a_2)\,t + b_0 \nu - a_2 c

   (the direct form :math:`y = b_0 x + s_1`, :math:`s_1 \leftarrow b_1 x - a_1 y + s_2`,
   :math:`s_2 \leftarrow b_0 x - a_2 y` on the errors, :math:`y = t + c`). A gap restarts
   them in steady state on the sample: :math:`\sigma_1 = k_1 x`, :math:`\sigma_2 = k_2 x`.
3. **Tilt updates** (axis :math:`i = 0, 1`): the filter's innovation is
   :math:`z_i - \delta x_i = e_i + c_i` and its gain :math:`K = P e_i / (P_{ii} + r_a)`
   (the rows it updates; the Schmidt update's bias rows are zero). With the extended gain
   :math:`\tilde K = [K,\ k_1 K_{xy},\ k_2 K_{xy},\ 0]` (the correction also rotates the
   low-pass states) and :math:`h = e_i + c_i`, the Joseph form for any gain,

   .. math::

       \Sigma \leftarrow (I - \tilde K h^T)\,\Sigma\,(I - \tilde K h^T)^T + r\,\tilde K
       \tilde K^T,

   holds with :math:`r = 0`: the measurement noise is in :math:`c` (and correlated with
   :math:`\sigma` and, through :math:`t`, with :math:`e`). This is the step the filter's own P
   gets wrong: it assumes :math:`h = e_i` and white noise of variance :math:`r_a`.
4. **Initial averaging** (``acc_init_average``): the tilt is set to that of the running mean
   of the Earth-frame samples, weight :math:`k_a = h / T` (T the phase's time so far); the
   mean is rotated with the attitude, so it has no error left after each correction, and the
   correction is :math:`\Delta_{xy} = k_a (t + \nu)` with unit gain on :math:`e_{\theta,xy}`
   (and :math:`k_1, k_2` on the states). A restart at the phase's end sets the low-pass
   states from the mean, which leaves them without error.
5. **Heading** (magnetometer, neither low-passed nor gated by anything this covariance
   models: the norm/dip/χ² tests only decide whether it is used): the filter measures
   :math:`z_h = \mathrm{atan2}(m_{E,x}, m_{E,y}) - \delta` through the prior tilt, so
   :math:`z_h - \delta x_2 = e_{\theta,z} + J_x t_x + J_y t_y + v` with
   :math:`J_x = -m_{E,x} m_{E,z}/|m_{E,xy}|^2`, :math:`J_y = -m_{E,y} m_{E,z}/|m_{E,xy}|^2`
   (the dip couples a tilt error into the heading: :math:`J_y = \tan(\mathrm{dip})` facing
   north; the filter's :math:`H = e_3^T` leaves it out) and :math:`v` white, the filter's
   :math:`r = \sigma_m^2/\Delta t\,(|m|/|m_{E,xy}|)^2` (white noise of
   :math:`\sigma_m |m| / \sqrt{\Delta t}` per axis of the raw field). Gain: the filter's
   (tilt rows zero). The heading's first setting, :math:`\delta x_2 = z_h`, leaves
   :math:`e_{\theta,z} = -(J_x t_x + J_y t_y + v)`; that correction is not small, and it
   turns the Earth-frame tilt error (the body's up is kept) and the low-pass states' errors
   about up by :math:`z_h`. (Every other correction is small: its rotation of the errors is
   second order.)
6. **Rest**: :math:`h = e_{b,i}`, white :math:`r = \sigma_{rest}^2/\Delta t` (taken, as the
   filter does, independent of the gyro noise of the prediction), the filter's gain.

The attitude block :math:`\Sigma_{0:3,0:3}` is then the covariance of the actual attitude
error to first order under the raw-sensor model the filter's parameters state: white gyro
noise of density ``gyr_noise`` (plus ``gyr_rate_noise`` × rate) and a bias random walk
``bias_rw``, white accelerometer direction noise of density ``acc_noise`` *before* the
low-pass, white magnetometer noise as above. It starts, on the initialising sample, from the
filter's initial P for the heading and the bias and from one raw sample's noise
(:math:`r_a` per axis) for the tilt, which that sample sets; the low-pass states start
without error (from the sample's own reading). Not modelled: the
clipping of the bias (``bias_clip``) and of its steps (``bias_step_k``), motion
acceleration, disturbances the detectors miss (a start in motion included). Cost: ≈ 0.9 µs
per 9-D sample here, only when asked for (:class:`~poise.fusion.mekf.Mekf` runs it in a pass
of its own, so that the estimates stay bit-identical).

Checked (tests/fusion/test_mekf_covariance.py, white noise of the tuned densities, bias drawn
from ``bias_init``, ``acc_tau`` = 3 s): the ensemble variance of the error over 2 000 seeds at
samples 0–10 and over 1 000 seeds at 1–10 s is 0.92–1.10 times the mean reported variance
per axis; the time-averaged NEES after 20 s over 400 seeds is 1.02, 1.02, 1.03.

Layout of the work array ``hc`` (float64, :data:`N_HC`): :math:`\Sigma` row major
(:data:`NS` × :data:`NS` from :data:`SIG`), the extended gain (:data:`KT`, :data:`NS`),
scratch (:data:`V`, :data:`NS`), the averaging weight (:data:`KA`) and a validity mark
(:data:`VALID`: 1 when :math:`\Sigma` follows the filter's state).
"""

from __future__ import annotations

import math

from poise._jit import njit

#: Slots of the joint error.
NS = 16
E_B = 3  # e_b, 3..5
S1 = 6  # σ1, 6..7
S2 = 8  # σ2, 8..9
T = 10  # t, 10..11
C = 12  # c, 12..13
NU = 14  # ν, 14..15
#: Offsets in ``hc``.
SIG = 0
KT = NS * NS
V = KT + NS
KA = V + NS
VALID = KA + 1
N_HC = VALID + 1


@njit(cache=True, inline="always")
def _assign(hc, d, i0, a0, i1, a1, i2, a2, i3, a3):  # noqa: ANN001, ANN201, PLR0913
    """Slot ``d`` ← ``a0 y[i0] + a1 y[i1] + a2 y[i2] + a3 y[i3]`` in Σ (``d`` not an input
    with a non-zero coefficient): row and column ``d`` become ``Σ a``, the diagonal
    ``aᵀ Σ a``."""
    for m in range(NS):
        hc[V + m] = (
            a0 * hc[i0 * NS + m] + a1 * hc[i1 * NS + m] + a2 * hc[i2 * NS + m]
            + a3 * hc[i3 * NS + m]
        )  # fmt: skip
    vdd = a0 * hc[V + i0] + a1 * hc[V + i1] + a2 * hc[V + i2] + a3 * hc[V + i3]
    for m in range(NS):
        hc[d * NS + m] = hc[V + m]
        hc[m * NS + d] = hc[V + m]
    hc[d * NS + d] = vdd


@njit(cache=True, inline="always")
def _white(hc, d, var):  # noqa: ANN001, ANN201
    """Slot ``d`` ← fresh white noise of variance ``var`` (uncorrelated with every slot)."""
    for m in range(NS):
        hc[d * NS + m] = 0.0
        hc[m * NS + d] = 0.0
    hc[d * NS + d] = var


@njit(cache=True, inline="always")
def _correct(hc, j0, h0, j1, h1, j2, h2, r, lo, hi):  # noqa: ANN001, ANN201, PLR0913
    r"""Joseph form for the extended gain in ``hc[KT:KT+NS]`` (zero outside slots
    ``lo ≤ a < hi``) and the innovation :math:`h^T y + v`, :math:`h` sparse (slots
    ``j0..j2``, coefficients ``h0..h2``), ``v`` white of variance ``r``:
    :math:`\Sigma \leftarrow \Sigma - \tilde K g^T - g \tilde K^T + (h^T g + r) \tilde K
    \tilde K^T`, :math:`g = \Sigma h`. Only the rows and columns of the gain's slots change
    (computed once per pair, mirrored)."""
    for m in range(NS):
        hc[V + m] = h0 * hc[j0 * NS + m] + h1 * hc[j1 * NS + m] + h2 * hc[j2 * NS + m]
    s = h0 * hc[V + j0] + h1 * hc[V + j1] + h2 * hc[V + j2] + r
    for a in range(lo, hi):
        ka = hc[KT + a]
        va = hc[V + a]
        for b in range(NS):
            if lo <= b < a:
                continue  # (b, a) done
            kb = hc[KT + b]
            x = hc[a * NS + b] - ka * hc[V + b] - va * kb + s * ka * kb
            hc[a * NS + b] = x
            hc[b * NS + a] = x


@njit(cache=True, inline="always")
def _gain(hc, pf, i, r, lo, hi, k1, k2):  # noqa: ANN001, ANN201, PLR0913
    """The filter's gain ``P e_i / (P_ii + r)`` on rows ``lo ≤ j < hi`` (``pf``: its P as a
    flat (36,) view, before the update) into ``hc[KT:]``, extended by the rotation of the
    low-pass states (``k1, k2`` times the tilt rows)."""
    g = 1.0 / (pf[7 * i] + r)
    for j in range(NS):
        hc[KT + j] = 0.0
    for j in range(lo, hi):
        hc[KT + j] = pf[6 * j + i] * g
    hc[KT + S1] = k1 * hc[KT]
    hc[KT + S1 + 1] = k1 * hc[KT + 1]
    hc[KT + S2] = k2 * hc[KT]
    hc[KT + S2 + 1] = k2 * hc[KT + 1]


@njit(cache=True, inline="always")
def hc_first_tilt(hc, r):  # noqa: ANN001, ANN201
    """After :func:`hc_start` on the initialising sample: the tilt taken from one raw sample
    has that sample's noise as its error (variance ``r`` per axis, uncorrelated), not the
    filter's ``tilt_init`` (which also covers a start in motion, not in this model)."""
    for i in range(2):
        _white(hc, i, r)
        _assign(hc, T + i, i, 1.0, i, 0.0, i, 0.0, i, 0.0)


@njit(cache=True)
def hc_start(hc, pf):  # noqa: ANN001, ANN201
    """Σ ← the filter's P (``pf``, flat (36,)) for ``e``, the rest without error (the
    low-pass states start from the sample's own reading); ``t`` ← ``e_θ,xy``."""
    for i in range(NS * NS):
        hc[SIG + i] = 0.0
    for i in range(6):
        for j in range(6):
            hc[i * NS + j] = pf[6 * i + j]
    _assign(hc, T, 0, 1.0, 0, 0.0, 0, 0.0, 0, 0.0)
    _assign(hc, T + 1, 1, 1.0, 1, 0.0, 1, 0.0, 1, 0.0)
    hc[VALID] = 1.0


@njit(cache=True, inline="always")
def hc_transition(hc, am):  # noqa: ANN001, ANN201
    """Σ ← F Σ Fᵀ for ``e_θ ← e_θ − A e_b`` (``am``: A = R(q̂) h as three row 3-tuples):
    the rows, then the columns."""
    for i in range(3):
        a0, a1, a2 = am[i]
        for m in range(NS):
            hc[i * NS + m] -= a0 * hc[3 * NS + m] + a1 * hc[4 * NS + m] + a2 * hc[5 * NS + m]
    for i in range(3):
        a0, a1, a2 = am[i]
        for m in range(NS):
            hc[m * NS + i] -= a0 * hc[m * NS + 3] + a1 * hc[m * NS + 4] + a2 * hc[m * NS + 5]


@njit(cache=True, inline="always")
def hc_noise(hc, qa, qb, att_cap, bias_cap):  # noqa: ANN001, ANN201
    """The process noise (the filter's ``q_θ``, ``q_b``), the filter's variance caps (row and
    column scaled), and ``t`` ← ``e_θ,xy`` (this sample's prior tilt error)."""
    for i in range(3):
        hc[i * (NS + 1)] += qa
        hc[(3 + i) * (NS + 1)] += qb
    for i in range(6):
        v = hc[i * (NS + 1)]
        cap = att_cap if i < 3 else bias_cap
        if v > cap:
            s = (cap / v) ** 0.5
            for m in range(NS):
                hc[i * NS + m] *= s
                hc[m * NS + i] *= s
    _assign(hc, T, 0, 1.0, 0, 0.0, 0, 0.0, 0, 0.0)
    _assign(hc, T + 1, 1, 1.0, 1, 0.0, 1, 0.0, 1, 0.0)


@njit(cache=True, inline="always")
def hc_lowpass(hc, gap, b0, b1, a1, a2, r):  # noqa: ANN001, ANN201, PLR0913
    """One step of the Earth-frame low-pass on the errors (module docstring, step 2): fresh
    ``ν`` (variance ``r`` per axis), the gap's restart when ``gap``, then ``c``, ``σ1``,
    ``σ2``."""
    for a in range(2):
        t, nu, s1, s2, c = T + a, NU + a, S1 + a, S2 + a, C + a
        _white(hc, nu, r)
        if gap:
            _assign(hc, s1, t, 1.0 - b0, nu, 1.0 - b0, t, 0.0, t, 0.0)
            _assign(hc, s2, t, b0 - a2, nu, b0 - a2, t, 0.0, t, 0.0)
        _assign(hc, c, t, b0 - 1.0, nu, b0, s1, 1.0, t, 0.0)
        _assign(hc, s1, t, b1 - a1, nu, b1, c, -a1, s2, 1.0)
        _assign(hc, s2, t, b0 - a2, nu, b0, c, -a2, t, 0.0)


@njit(cache=True, inline="always")
def hc_tilt_update(hc, pf, i, r, schmidt, k1, k2):  # noqa: ANN001, ANN201, PLR0913
    """The filter's tilt update on axis ``i`` (0 or 1; ``schmidt``: bias rows of the gain
    zero), innovation ``e_i + c_i`` (step 3); call before the filter updates ``pf``."""
    _gain(hc, pf, i, r, 0, 3 if schmidt else 6, k1, k2)
    _correct(hc, i, 1.0, C + i, 1.0, C + i, 0.0, 0.0, 0, S2 + 2)


@njit(cache=True, inline="always")
def hc_average(hc, k1, k2, restart):  # noqa: ANN001, ANN201
    """The averaging phase's correction ``k_a (t + ν)`` (``k_a`` in ``hc[KA]``) with unit gain
    (step 4); ``restart``: the low-pass states start over from the mean (no error)."""
    ka = hc[KA]
    for a in range(2):
        for j in range(NS):
            hc[KT + j] = 0.0
        hc[KT + a] = 1.0
        hc[KT + S1 + a] = k1
        hc[KT + S2 + a] = k2
        _correct(hc, T + a, ka, NU + a, ka, T + a, 0.0, 0.0, 0, S2 + 2)
    if restart:
        for s in range(S1, S2 + 2):
            _white(hc, s, 0.0)


@njit(cache=True, inline="always")
def _rotate_pair(hc, i, c, s):  # noqa: ANN001, ANN201
    """Slots ``(i, i + 1)`` ← ``R_z(φ)`` of them (``c, s`` = cos φ, sin φ): rows, then
    columns."""
    for m in range(NS):
        x, y = hc[i * NS + m], hc[(i + 1) * NS + m]
        hc[i * NS + m] = c * x - s * y
        hc[(i + 1) * NS + m] = s * x + c * y
    for m in range(NS):
        x, y = hc[m * NS + i], hc[m * NS + i + 1]
        hc[m * NS + i] = c * x - s * y
        hc[m * NS + i + 1] = s * x + c * y


@njit(cache=True, inline="always")
def _heading_coupling(mx, my, mz):  # noqa: ANN001, ANN201
    """``(J_x, J_y)``: the heading's sensitivity to the tilt error, from the field in the
    estimated Earth frame ``m_E`` (any unit; its horizontal part non-zero)."""
    hh2 = mx * mx + my * my
    return -mx * mz / hh2, -my * mz / hh2


@njit(cache=True, inline="always")
def hc_heading_start(hc, mx, my, mz, r, phi):  # noqa: ANN001, ANN201, PLR0913
    """The heading set in full from the field ``m_E = (mx, my, mz)`` (step 5):
    ``e_θ,z ← −(J_x t_x + J_y t_y + v)``, ``v`` white of variance ``r``; the correction ``φ``
    (rad, about up: not small here) turns the Earth-frame tilt error and the low-pass states'
    errors with it, ``R_z(φ)``."""
    jx, jy = _heading_coupling(mx, my, mz)
    _white(hc, NU, r)  # this sample's ν_x is no longer needed: the slot holds v
    _assign(hc, 2, T, -jx, T + 1, -jy, NU, -1.0, T, 0.0)
    c, s = math.cos(phi), math.sin(phi)
    for i in (0, S1, S2):
        _rotate_pair(hc, i, c, s)


@njit(cache=True, inline="always")
def hc_heading_update(hc, pf, r, mx, my, mz):  # noqa: ANN001, ANN201, PLR0913
    """The filter's heading update (step 5) with the field ``m_E = (mx, my, mz)``: its gain
    (rows 2..5), innovation ``e_θ,z + J_x t_x + J_y t_y + v``; call before the filter
    updates ``pf``."""
    jx, jy = _heading_coupling(mx, my, mz)
    _gain(hc, pf, 2, r, 2, 6, 0.0, 0.0)
    _correct(hc, 2, 1.0, T, jx, T + 1, jy, r, 2, 6)


@njit(cache=True, inline="always")
def hc_rest_update(hc, pf, i, r):  # noqa: ANN001, ANN201
    """The filter's zero-rate update of bias axis ``i`` (3..5; step 6)."""
    _gain(hc, pf, i, r, 3, 6, 0.0, 0.0)
    _correct(hc, i, 1.0, i, 0.0, i, 0.0, r, 3, 6)


@njit(cache=True, inline="always")
def hc_output(hc, out, k):  # noqa: ANN001, ANN201
    """Row ``k`` of ``out`` (N, 6) ← the attitude block: xx, yy, zz, xy, xz, yz (rad²)."""
    out[k, 0] = hc[0]
    out[k, 1] = hc[NS + 1]
    out[k, 2] = hc[2 * NS + 2]
    out[k, 3] = hc[1]
    out[k, 4] = hc[2]
    out[k, 5] = hc[NS + 2]
