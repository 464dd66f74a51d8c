r"""Motion-adaptive Kalman filter: the [θ, b] filter with R from the sharpness model (5.2–5.3).

The accelerometer angle is noisier when the motion is sharp (thesis 5.1, Figs 24–26):

.. math::

    R_k = \sigma^2_{acc,k} = a\,\bar\alpha^2_k + b \quad (5.3)

with :math:`\bar\alpha^2` the mean square of the gyroscope's rate of change (5.2). Everything
else is :class:`poise.fusion.kalman1d.ThetaBiasKF` (5.6–5.9); :math:`b` is that filter's
:math:`\sigma^2_{acc}` (``accel_angle_std²``, the variance at rest).

Online sharpness estimator. Per sample, with :math:`d_k = (\omega_k - \omega_{k-1})/\Delta t_k`
(both rates finite),

.. math::

    s_k = s_{k-1} + \beta_k\,\bigl(d_k^2 - \nu_k - s_{k-1}\bigr), \quad
    \beta_k = \frac{\Delta t_k}{\tau_\alpha + \Delta t_k}, \qquad
    \bar\alpha^2_k = \max(s_k, 0),

an exponentially weighted mean of :math:`d^2` with time constant :math:`\tau_\alpha`
(``sharpness_tau``; causal, O(1), per-sample periods allowed), minus the part
:math:`\nu_k = 2\sigma_\omega^2/\Delta t_k^2` that white gyroscope noise alone puts into
:math:`d_k^2` (``subtract_noise_floor``; without it a noisy gyro reads as "sharp" at rest).
:math:`\bar\alpha^2_k` uses the current sample, so :math:`R_k` is known at the correction of
sample :math:`k`. A NaN/Inf rate leaves :math:`s` unchanged and restarts the difference.

Thesis slip corrected: (5.2) writes :math:`\bar\alpha^2 = \frac{1}{n^2}\sum_k(\cdot)^2`; a mean
of squares needs :math:`1/n`. With :math:`1/n^2` the value (and the fitted coefficient 0.078)
scales with the window length :math:`n`, which the thesis does not give.

Units of the coefficients. In SI, :math:`\bar\alpha^2` is in (rad/s²)² and :math:`R` in rad²,
so :math:`a` is in s⁴ and :math:`b` in rad². The thesis does not state its units:

- read with :math:`\sigma^2` in (°)² and :math:`\bar\alpha^2` in (°/s²)², :math:`a = 0.078`
  s⁴ (degrees cancel) — :data:`THESIS_SHARPNESS_GAIN_DEG`. This is implausibly large:
  :math:`\sigma_{acc}` = 1 rad at :math:`\bar\alpha` = 3.6 rad/s², and a gyro with the thesis's
  noise at 100 Hz already gives :math:`a\,\nu \approx 0.06` rad² at rest, 1 300 times
  :math:`b`;
- read with :math:`\sigma^2` in (°)² and :math:`\bar\alpha^2` in (rad/s²)²,
  :math:`a = 0.078\,(\pi/180)^2 = 2.38\cdot10^{-5}` s⁴ — :data:`THESIS_SHARPNESS_GAIN_MIXED`,
  the default (a 2 cm lever-arm mismatch between the two accelerometers of (5.5) gives this
  order).

:math:`b = 0.1442\ (°)^2 = 4.39\cdot10^{-5}` rad² either way. Fit :math:`a` and :math:`b` to
your own sensors rather than trust either reading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._jit import njit
from poise.fusion._filter1d import (
    Angle1DResult,
    check_units,
    prepare_inputs,
    theta_bias_result,
    theta_bias_step,
)
from poise.fusion.kalman1d import ThetaBiasKF, ThetaBiasKFParams, ThetaBiasKFState

__all__ = [
    "AdaptiveKFParams",
    "AdaptiveKFState",
    "AdaptiveThetaBiasKF",
    "sharpness_variance",
    "THESIS_SHARPNESS_GAIN_DEG",
    "THESIS_SHARPNESS_GAIN_MIXED",
]

Array = NDArray[np.float64]

#: (5.3)'s slope read with σ² in (°)² and ᾱ² in (°/s²)²: 0.078 s⁴ (see the module notes).
THESIS_SHARPNESS_GAIN_DEG = 0.078
#: (5.3)'s slope read with σ² in (°)² and ᾱ² in (rad/s²)²: 0.078 (π/180)² s⁴ (the default).
THESIS_SHARPNESS_GAIN_MIXED = 0.078 * (math.pi / 180.0) ** 2


@dataclass(frozen=True)
class AdaptiveKFParams(ThetaBiasKFParams):
    """Tuning of :class:`AdaptiveThetaBiasKF`: every field of
    :class:`~poise.fusion.kalman1d.ThetaBiasKFParams`, where ``accel_angle_std²`` is the
    intercept :math:`b` of (5.3) (rad²), plus:

    Attributes
    ----------
    sharpness_gain : float, default 2.376e-5
        Slope :math:`a` of (5.3) in s⁴ (:data:`THESIS_SHARPNESS_GAIN_MIXED`), >= 0.
    sharpness_tau : float, default 0.05
        Time constant :math:`\\tau_\\alpha` of the online mean of
        :math:`((\\omega_k - \\omega_{k-1})/\\Delta t)^2`, in s, > 0.
    subtract_noise_floor : bool, default True
        Subtract :math:`2\\sigma_\\omega^2/\\Delta t^2`, the gyro-noise part of that square.
    """

    sharpness_gain: float = THESIS_SHARPNESS_GAIN_MIXED
    sharpness_tau: float = 0.05
    subtract_noise_floor: bool = True

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.sharpness_gain < 0.0:
            raise ValueError(f"sharpness_gain must be >= 0 s^4; got {self.sharpness_gain!r}")
        if self.sharpness_tau <= 0.0:
            raise ValueError(f"sharpness_tau must be > 0 s; got {self.sharpness_tau!r}")


@dataclass
class AdaptiveKFState(ThetaBiasKFState):
    """State of :class:`AdaptiveThetaBiasKF`: the [θ, b] state plus

    Attributes
    ----------
    sharpness : float
        Running :math:`s` of the sharpness mean, (rad/s²)² (may dip below 0; ᾱ² = max(s, 0)).
    omega_prev : float
        Previous finite gyro rate in rad/s (NaN before the first).
    """

    sharpness: float = 0.0
    omega_prev: float = math.nan

    def copy(self) -> AdaptiveKFState:
        return AdaptiveKFState(
            self.x.copy(), self.P.copy(), self.initialized, self.sharpness, self.omega_prev
        )


def sharpness_variance(alpha2: ArrayLike, gain: float, intercept: float) -> Array:
    """Accelerometer-angle noise variance :math:`a\\,\\bar\\alpha^2 + b` (5.3).

    Parameters
    ----------
    alpha2 : array_like
        Sharpness :math:`\\bar\\alpha^2` in (rad/s²)².
    gain : float
        :math:`a` in s⁴.
    intercept : float
        :math:`b` in rad².

    Returns
    -------
    ndarray
        Variance in rad², same shape as ``alpha2``.
    """
    return gain * np.asarray(alpha2, dtype=np.float64) + intercept


@njit(cache=True)
def _adaptive_kf_impl(
    omega: Array,
    theta_acc: Array,
    dt: Array,
    s_w: float,
    s_b: float,
    r0: float,
    a: float,
    tau_a: float,
    floor: bool,
    wrap: bool,
    state: Array,
    initialized: bool,
    out: Array,
    flags: NDArray[np.uint8],
) -> bool:
    """Run the adaptive filter.

    ``state`` is ``[theta, bias, p00, p01, p11, s, omega_prev]`` (updated in place); ``out``
    (6, N) receives theta, bias, p00, p11, R and ᾱ² per sample. Returns ``initialized``.
    """
    n = omega.shape[0]
    per_sample = dt.shape[0] > 1
    h = dt[0]
    qt = (s_w * h) ** 2
    qb = s_b * s_b * h
    beta = h / (tau_a + h)
    nu = 2.0 * s_w * s_w / (h * h) if floor else 0.0
    theta = state[0]
    bias = state[1]
    p00 = state[2]
    p01 = state[3]
    p11 = state[4]
    s = state[5]
    w_prev = state[6]
    for k in range(n):
        if per_sample:
            h = dt[k]
            qt = (s_w * h) ** 2
            qb = s_b * s_b * h
            beta = h / (tau_a + h)
            nu = 2.0 * s_w * s_w / (h * h) if floor else 0.0
        w = omega[k]
        if math.isfinite(w):
            if math.isfinite(w_prev):
                d = (w - w_prev) / h
                s += beta * (d * d - nu - s)
            w_prev = w
        else:
            w_prev = math.nan
        alpha2 = s if s > 0.0 else 0.0
        r = a * alpha2 + r0
        theta, bias, p00, p01, p11, initialized, f = theta_bias_step(
            theta, bias, p00, p01, p11, initialized, w, theta_acc[k], h, qt, qb, r, wrap
        )
        out[0, k] = theta
        out[1, k] = bias
        out[2, k] = p00
        out[3, k] = p11
        out[4, k] = r
        out[5, k] = alpha2
        flags[k] = f
    state[0] = theta
    state[1] = bias
    state[2] = p00
    state[3] = p01
    state[4] = p11
    state[5] = s
    state[6] = w_prev
    return initialized


class AdaptiveThetaBiasKF(ThetaBiasKF):
    """[θ, b] Kalman filter whose R follows the motion-sharpness model (5.2–5.3).

    Same interface as :class:`~poise.fusion.kalman1d.ThetaBiasKF`; :meth:`run` also returns
    ``extra["r"]`` (R per sample, rad²) and ``extra["sharpness"]`` (ᾱ², (rad/s²)²).

    Parameters
    ----------
    params : AdaptiveKFParams, optional
        Tuning; defaults to ``AdaptiveKFParams()``.
    dt : float, default 0.01
        Nominal sample period in s, > 0.
    """

    params: AdaptiveKFParams
    _state: AdaptiveKFState

    def __init__(self, params: AdaptiveKFParams | None = None, dt: float = 0.01) -> None:
        params = AdaptiveKFParams() if params is None else params
        if not isinstance(params, AdaptiveKFParams):
            raise TypeError(f"params must be AdaptiveKFParams; got {type(params).__name__}")
        super().__init__(params, dt)

    def _initial_state(self) -> AdaptiveKFState:
        base = super()._initial_state()
        return AdaptiveKFState(base.x, base.P, base.initialized, 0.0, math.nan)

    @property
    def sharpness(self) -> float:
        """Current ᾱ² in (rad/s²)²."""
        return max(self._state.sharpness, 0.0)

    def run(
        self, omega: ArrayLike, theta_acc: ArrayLike, dt: ArrayLike | None = None
    ) -> Angle1DResult:
        """Filter a batch from the current state (the state advances).

        Parameters
        ----------
        omega : array_like, shape (N,)
            Gyroscope rates in rad/s (NaN/Inf allowed: flagged, state held).
        theta_acc : array_like, shape (N,)
            Accelerometer angles in rad (NaN/Inf allowed: flagged, no correction).
        dt : float or array_like, shape (N,), optional
            Sample period, or the period ending at each sample, in s (> 0).

        Returns
        -------
        Angle1DResult
            As :meth:`ThetaBiasKF.run`, plus ``extra["r"]`` (rad²) and
            ``extra["sharpness"]`` ((rad/s²)²).
        """
        w, z, h = prepare_inputs(omega, theta_acc, dt, self.dt)
        if not self._units_checked:
            self._units_checked = check_units(w, z, h)
        p = self.params
        st = self._state
        state = np.array(
            [st.x[0], st.x[1], st.P[0, 0], st.P[0, 1], st.P[1, 1], st.sharpness, st.omega_prev]
        )
        out = np.empty((6, len(w)))
        flags = np.empty(len(w), dtype=np.uint8)
        init = _adaptive_kf_impl(
            w,
            z,
            h,
            p.gyro_noise_std,
            p.bias_rw_std,
            p.accel_angle_std**2,
            p.sharpness_gain,
            p.sharpness_tau,
            p.subtract_noise_floor,
            p.wrap,
            state,
            st.initialized,
            out,
            flags,
        )
        P = np.array([[state[2], state[3]], [state[3], state[4]]])
        self._state = AdaptiveKFState(
            state[:2].copy(), P, bool(init), float(state[5]), float(state[6])
        )
        res = theta_bias_result(out[:4], flags)
        res.extra = {"r": out[4], "sharpness": out[5]}
        return res

    def set_state(self, state: ThetaBiasKFState) -> None:
        """Restore a state from :meth:`get_state` (an :class:`AdaptiveKFState`).

        Parameters
        ----------
        state : AdaptiveKFState
            The state to restore; copied, so the source stays valid.

        Raises
        ------
        TypeError
            If ``state`` is not an :class:`AdaptiveKFState`.
        """
        if not isinstance(state, AdaptiveKFState):
            raise TypeError(f"state must be AdaptiveKFState; got {type(state).__name__}")
        self._state = state.copy()
