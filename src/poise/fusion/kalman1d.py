r"""The thesis's Kalman filter on one angle and the gyroscope bias (thesis 5.6–5.9, 3.32–3.36).

State :math:`x_k = (\theta_k, b_k)^T` (rad, rad/s) (5.6), input the gyroscope rate
:math:`\omega_k` (rad/s), measurement the accelerometer angle :math:`z_k = \theta_{acc,k}`
(rad):

.. math::

    x^-_k = A x_{k-1} + B\,\omega_k,\quad
    A = \begin{pmatrix}1 & -\Delta t_k\\ 0 & 1\end{pmatrix},\
    B = \begin{pmatrix}\Delta t_k\\ 0\end{pmatrix} \quad (5.8), \qquad
    H = (1,\ 0) \quad (5.7)

.. math::

    P^-_k = A P_{k-1} A^T + Q_k \ (3.33),\quad
    K_k = P^-_k H^T (H P^-_k H^T + R)^{-1} \ (3.35),\quad
    x_k = x^-_k + K_k (z_k - H x^-_k) \ (3.34)

and the covariance in Joseph form, :math:`P_k = (I - K_k H) P^-_k (I - K_k H)^T + K_k R K_k^T`
(equal to (3.36) in exact arithmetic, and kept positive definite in floating point).

Noise model. The discrete model behind (5.8) is
:math:`\theta_k = \theta_{k-1} + \Delta t_k(\omega_k - b_{k-1})`,
:math:`b_k = b_{k-1} + w_{b,k}`, with white gyro noise of standard deviation
:math:`\sigma_\omega` per sample and a bias random walk of density :math:`\sigma_b`, so

.. math::

    Q_k = \operatorname{diag}(\sigma_\omega^2\,\Delta t_k^2,\ \sigma_b^2\,\Delta t_k),
    \qquad R = \sigma_{acc}^2 .

Thesis slips corrected:

- (5.9) writes :math:`Q = \Delta t\,\sigma_{gyro} I`, a standard deviation where a variance
  belongs (the issue's :math:`Q = \Delta t\,\sigma^2_{gyro} I`), and one number for two states
  of different units. :meth:`ThetaBiasKFParams.thesis` reproduces :math:`Q = \Delta t\,
  \sigma^2_{gyro} I` (with :math:`\sigma^2_{gyro} = 0.1166\ (°/s)^2` in SI) for comparison.
- Before (5.7) the thesis says the bias "is not observable". It is: the observability matrix
  :math:`\mathcal O = (H;\ HA) = \begin{pmatrix}1 & 0\\ 1 & -\Delta t\end{pmatrix}` has rank 2
  for :math:`\Delta t \ne 0` (see :func:`observability_matrix`); the bias is not measured
  directly (hence the zero in :math:`H`) but the accelerometer sees its effect on the angle
  over time, which is how the filter estimates it.

Bad input: a NaN/Inf rate holds the state for that sample (no propagation;
:math:`P \leftarrow P + Q_k`); a NaN/Inf accelerometer angle skips the correction; both are
flagged. Per-sample periods handle jitter and gaps; ``dt <= 0`` is refused; a rate that looks
like °/s (peak above 35 rad/s, or the integrated rate against the change of θ_acc:
:func:`poise._gyro_units.angle_rate_unit_evidence`) warns (:class:`poise.errors.UnitsWarning`).

The predict + correct step is :func:`poise.fusion._filter1d.theta_bias_step`, shared with
:mod:`poise.fusion.adaptive`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._jit import njit
from poise.errors import ParameterError
from poise.fusion._filter1d import (
    Angle1DResult,
    check_period,
    check_units,
    prepare_inputs,
    scalar_sample,
    theta_bias_result,
    theta_bias_step,
)

__all__ = [
    "ThetaBiasKFParams",
    "ThetaBiasKFState",
    "ThetaBiasKF",
    "theta_bias_model",
    "observability_matrix",
    "steady_state_gain",
    "THESIS_GYRO_VAR",
    "THESIS_ACC_ANGLE_VAR",
]

Array = NDArray[np.float64]

#: Gyroscope noise variance measured in the thesis (5.1): 0.1166 (°/s)², here in (rad/s)².
THESIS_GYRO_VAR = 0.1166 * (math.pi / 180.0) ** 2
#: Accelerometer-angle noise variance at rest, the intercept of (5.3): 0.1442 (°)², in rad².
THESIS_ACC_ANGLE_VAR = 0.1442 * (math.pi / 180.0) ** 2


@dataclass(frozen=True)
class ThetaBiasKFParams:
    """Tuning of :class:`ThetaBiasKF` (SI units).

    Attributes
    ----------
    gyro_noise_std : float, default 5.965e-3
        :math:`\\sigma_\\omega`, white gyroscope noise per sample in rad/s (thesis 5.1:
        :math:`\\sqrt{0.1166}` °/s). Gives :math:`Q_{\\theta\\theta} = \\sigma_\\omega^2
        \\Delta t^2` (rad²).
    bias_rw_std : float, default 1e-4
        :math:`\\sigma_b`, bias random-walk density in rad/s/√s. Gives
        :math:`Q_{bb} = \\sigma_b^2 \\Delta t` ((rad/s)²).
    accel_angle_std : float, default 6.627e-3
        :math:`\\sigma_{acc}`, accelerometer-angle noise in rad (thesis (5.3) at rest:
        :math:`\\sqrt{0.1442}` °); :math:`R = \\sigma_{acc}^2`.
    theta0 : float, default 0.0
        Initial angle in rad (used until the first finite accelerometer angle when
        ``init_from_acc``).
    theta0_std : float, default π
        Initial angle standard deviation in rad (used when not ``init_from_acc``).
    bias0 : float, default 0.0
        Initial bias in rad/s.
    bias0_std : float, default 0.035
        Initial bias standard deviation in rad/s (2 °/s, the order of the thesis's −1.764 °/s).
    init_from_acc : bool, default True
        At the first finite accelerometer angle set :math:`\\theta = z`,
        :math:`P_{\\theta\\theta} = R`, :math:`P_{\\theta b} = 0` instead of a correction.
    wrap : bool, default False
        Take the innovation modulo 2π and report θ in (-π, π] (heading-like angles).
    """

    gyro_noise_std: float = math.sqrt(THESIS_GYRO_VAR)
    bias_rw_std: float = 1e-4
    accel_angle_std: float = math.sqrt(THESIS_ACC_ANGLE_VAR)
    theta0: float = 0.0
    theta0_std: float = math.pi
    bias0: float = 0.0
    bias0_std: float = 0.035
    init_from_acc: bool = True
    wrap: bool = False

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool):
                continue
            if not math.isfinite(v):
                raise ValueError(f"{f.name} must be finite; got {v!r}")
            if f.name.endswith("_std") and v < 0.0:
                raise ValueError(f"{f.name} must be >= 0; got {v!r}")
        if self.accel_angle_std <= 0.0:
            raise ValueError(f"accel_angle_std must be > 0 rad; got {self.accel_angle_std!r}")

    def process_noise(self, dt: float) -> Array:
        """:math:`Q` (2, 2) for a period ``dt`` in s: diag(σ_ω² dt², σ_b² dt).

        Parameters
        ----------
        dt : float
            Sample period in s.

        Returns
        -------
        ndarray, shape (2, 2)
            Diagonal process noise, rad² and (rad/s)².
        """
        return np.diag([(self.gyro_noise_std * dt) ** 2, self.bias_rw_std**2 * dt])

    @classmethod
    def thesis(cls, dt: float, **overrides: object) -> ThetaBiasKFParams:
        """The thesis's tuning: :math:`Q = \\Delta t\\,\\sigma^2_{gyro} I` (5.9 with the
        variance), :math:`\\sigma^2_{gyro} = 0.1166\\ (°/s)^2`, :math:`R = 0.1442\\ (°)^2`.

        (5.9) mixes units (rad² and (rad/s)² entries from one number); it is mapped here onto
        ``gyro_noise_std = sqrt(σ²/dt)`` and ``bias_rw_std = σ``, exact at period ``dt`` (s).

        Parameters
        ----------
        dt : float
            Sample period in s, finite and > 0.
        **overrides
            Field values by name (any of the class's attributes, e.g. ``wrap=True`` or
            ``bias0=0.03``), replacing the preset's or the default; checked as in the
            constructor.

        Returns
        -------
        ThetaBiasKFParams

        Raises
        ------
        TypeError
            If an override names no field (the message lists the fields).
        ValueError
            If ``dt`` is not a positive finite period or an override is out of range.
        """
        dt = check_period(dt)
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(overrides) - set(names))
        if unknown:
            raise TypeError(
                f"ThetaBiasKFParams has no field {', '.join(unknown)}; fields: {', '.join(names)}"
            )
        base = cls(
            gyro_noise_std=math.sqrt(THESIS_GYRO_VAR / dt),
            bias_rw_std=math.sqrt(THESIS_GYRO_VAR),
            accel_angle_std=math.sqrt(THESIS_ACC_ANGLE_VAR),
        )
        return replace(base, **overrides)  # type: ignore[arg-type]


@dataclass
class ThetaBiasKFState:
    """State of :class:`ThetaBiasKF`.

    Attributes
    ----------
    x : ndarray, shape (2,)
        :math:`(\\theta, b)` in rad and rad/s.
    P : ndarray, shape (2, 2)
        Error covariance (rad², rad²/s, (rad/s)²).
    initialized : bool
        Whether the first accelerometer angle has been seen (``init_from_acc``).
    """

    x: Array
    P: Array
    initialized: bool

    def copy(self) -> ThetaBiasKFState:
        return ThetaBiasKFState(self.x.copy(), self.P.copy(), self.initialized)


def theta_bias_model(dt: float) -> tuple[Array, Array, Array]:
    """Matrices of (5.7)–(5.8) for a period ``dt`` in s.

    Parameters
    ----------
    dt : float
        Sample period in s, finite and > 0.

    Returns
    -------
    A : ndarray, shape (2, 2)
        ``[[1, -dt], [0, 1]]``.
    B : ndarray, shape (2, 1)
        ``[[dt], [0]]``.
    H : ndarray, shape (1, 2)
        ``[[1, 0]]``.
    """
    dt = check_period(dt)
    return np.array([[1.0, -dt], [0.0, 1.0]]), np.array([[dt], [0.0]]), np.array([[1.0, 0.0]])


def observability_matrix(dt: float) -> Array:
    """Observability matrix ``[H; H A]`` (2, 2) of the [θ, b] model (4.20); rank 2 for dt > 0.

    Corrects the thesis's remark before (5.7) that the bias is not observable.

    Parameters
    ----------
    dt : float
        Sample period in s, finite and > 0.

    Returns
    -------
    ndarray, shape (2, 2)
        ``[[1, 0], [1, -dt]]``.
    """
    a, _, h = theta_bias_model(dt)
    return np.vstack([h, h @ a])


def steady_state_gain(q_theta: float, q_bias: float, r: float, dt: float) -> tuple[float, float]:
    """The gain ``[k_θ, k_b]`` the [θ, b] Kalman filter converges to (discrete Riccati equation).

    The a-priori covariance ``P`` solves ``P = A (P − P Hᵀ (H P Hᵀ + R)⁻¹ H P) Aᵀ + Q`` with
    ``A``, ``H`` of :func:`theta_bias_model` and ``Q = diag(q_θ, q_b)`` (scipy's
    ``solve_discrete_are`` on the dual system); the gain is ``P Hᵀ / (H P Hᵀ + R)``. A filter
    with this fixed gain (the firmware's steady-state mode) costs no covariance update and,
    once the full filter has converged, gives the same estimates.

    Parameters
    ----------
    q_theta : float
        Process noise of the angle per step, rad² (≥ 0).
    q_bias : float
        Process noise of the bias per step, (rad/s)² (> 0: a bias that cannot drift is
        learned forever, and the gain tends to 0).
    r : float
        Variance of the accelerometer angle, rad² (> 0).
    dt : float
        Sample period in s (> 0).

    Returns
    -------
    k_theta : float
        Gain on the innovation for the angle (dimensionless, in (0, 1)).
    k_bias : float
        Gain for the bias in 1/s per rad of innovation (negative: the bias enters θ with −dt).

    Raises
    ------
    ParameterError
        If a noise is negative or not finite, or ``q_bias``, ``r`` or ``dt`` is not positive.
    """
    from scipy.linalg import solve_discrete_are

    vals = {"q_theta": q_theta, "q_bias": q_bias, "r": r}
    for name, v in vals.items():
        if not (math.isfinite(v) and v >= 0):
            raise ParameterError(f"{name} must be a finite variance >= 0; got {v!r}")
    if not (q_bias > 0 and r > 0):
        raise ParameterError(f"q_bias and r must be > 0; got {q_bias!r}, {r!r}")
    a, _, h = theta_bias_model(dt)
    P = solve_discrete_are(a.T, h.T, np.diag([q_theta, q_bias]), np.array([[r]]))
    s = P[0, 0] + r
    return float(P[0, 0] / s), float(P[0, 1] / s)


# ---------------------------------------------------------------------------------------------
# kernels
# ---------------------------------------------------------------------------------------------
@njit(cache=True)
def _theta_bias_kf_impl(
    omega: Array,
    theta_acc: Array,
    dt: Array,
    s_w: float,
    s_b: float,
    r: float,
    wrap: bool,
    state: Array,
    initialized: bool,
    out: Array,
    flags: NDArray[np.uint8],
) -> bool:
    """Run the filter over all samples.

    ``state`` is ``[theta, bias, p00, p01, p11]`` (updated in place); ``out`` (4, N) receives
    theta, bias, p00, p11 per sample. Returns the final ``initialized``.
    """
    n = omega.shape[0]
    per_sample = dt.shape[0] > 1
    h = dt[0]
    qt = (s_w * h) ** 2
    qb = s_b * s_b * h
    theta = state[0]
    bias = state[1]
    p00 = state[2]
    p01 = state[3]
    p11 = state[4]
    for k in range(n):
        if per_sample:
            h = dt[k]
            qt = (s_w * h) ** 2
            qb = s_b * s_b * h
        theta, bias, p00, p01, p11, initialized, f = theta_bias_step(
            theta, bias, p00, p01, p11, initialized, omega[k], theta_acc[k], h, qt, qb, r, wrap
        )
        out[0, k] = theta
        out[1, k] = bias
        out[2, k] = p00
        out[3, k] = p11
        flags[k] = f
    state[0] = theta
    state[1] = bias
    state[2] = p00
    state[3] = p01
    state[4] = p11
    return initialized


# ---------------------------------------------------------------------------------------------
# class
# ---------------------------------------------------------------------------------------------
class ThetaBiasKF:
    """Kalman filter on [θ, gyro bias] from a gyro rate and an accelerometer angle (5.6–5.9).

    Parameters
    ----------
    params : ThetaBiasKFParams, optional
        Tuning; defaults to ``ThetaBiasKFParams()``.
    dt : float, default 0.01
        Nominal sample period in s, > 0 (used when ``run``/``update`` get no ``dt``).
    """

    def __init__(self, params: ThetaBiasKFParams | None = None, dt: float = 0.01) -> None:
        self.params = ThetaBiasKFParams() if params is None else params
        if not isinstance(self.params, ThetaBiasKFParams):
            raise TypeError(f"params must be ThetaBiasKFParams; got {type(params).__name__}")
        self.dt = check_period(dt)
        self._state = self._initial_state()
        self._units_checked = False

    def _initial_state(self) -> ThetaBiasKFState:
        p = self.params
        x = np.array([p.theta0, p.bias0])
        P = np.diag([p.theta0_std**2, p.bias0_std**2])
        return ThetaBiasKFState(x, P, not p.init_from_acc)

    @property
    def angle(self) -> float:
        """Current angle estimate in rad."""
        return float(self._state.x[0])

    @property
    def bias(self) -> float:
        """Current gyroscope bias estimate in rad/s."""
        return float(self._state.x[1])

    def update(self, omega: float, theta_acc: float, dt: float | None = None) -> float:
        """Process one sample and return the new angle in rad.

        Parameters
        ----------
        omega : float
            Gyroscope rate in rad/s (NaN: hold).
        theta_acc : float
            Accelerometer angle in rad (NaN: no correction).
        dt : float, optional
            Period ending at this sample in s, > 0; default the nominal ``dt``.
        """
        w = np.array([scalar_sample(omega, "omega")])
        z = np.array([scalar_sample(theta_acc, "theta_acc")])
        return float(self.run(w, z, None if dt is None else float(dt)).angle[0])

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
            ``angle``, ``bias``, ``angle_var``, ``bias_var`` and ``flags`` (the angle–bias
            covariance of the last sample is in :meth:`get_state`).
        """
        w, z, h = prepare_inputs(omega, theta_acc, dt, self.dt)
        if not self._units_checked:
            self._units_checked = check_units(w, z, h)
        p = self.params
        state, out = self._pack(len(w))
        flags = np.empty(len(w), dtype=np.uint8)
        init = _theta_bias_kf_impl(
            w,
            z,
            h,
            p.gyro_noise_std,
            p.bias_rw_std,
            p.accel_angle_std**2,
            p.wrap,
            state,
            self._state.initialized,
            out,
            flags,
        )
        self._unpack(state, bool(init))
        return theta_bias_result(out, flags)

    def _pack(self, n: int) -> tuple[Array, Array]:
        s = self._state
        state = np.array([s.x[0], s.x[1], s.P[0, 0], s.P[0, 1], s.P[1, 1]])
        return state, np.empty((4, n))

    def _unpack(self, state: Array, initialized: bool) -> None:
        x = state[:2].copy()
        P = np.array([[state[2], state[3]], [state[3], state[4]]])
        self._state = ThetaBiasKFState(x, P, initialized)

    def get_state(self) -> ThetaBiasKFState:
        """A copy of the state, for :meth:`set_state` on this or another instance."""
        return self._state.copy()

    def set_state(self, state: ThetaBiasKFState) -> None:
        """Restore a state from :meth:`get_state`.

        Parameters
        ----------
        state : ThetaBiasKFState
            The state to restore; copied, so the source stays valid.

        Raises
        ------
        TypeError
            If ``state`` is not a :class:`ThetaBiasKFState`.
        """
        if not isinstance(state, ThetaBiasKFState):
            raise TypeError(f"state must be ThetaBiasKFState; got {type(state).__name__}")
        self._state = state.copy()

    def reset(self) -> None:
        """Back to the state right after construction."""
        self._state = self._initial_state()
