r"""The digital twin's estimator chain, controllers, default gains and PWM actuator.

Estimator (one sensor sample at a time, :class:`TwinEstimator`):

1. calibration (``"calibrated"``): each triad's reading is corrected with the calibration
   constants of the thesis, ``x = (y − b)/s`` per axis (5.1, Tables 1–2, gyro bias and scale);
2. gravity from the two accelerometers (5.5, :func:`~poise.measure.pendulum_angle_dual_accel`
   with ``μ = d1/d2``), whose angle ``θ_(5.5)`` is zero hanging down: the tilt from the
   upright is ``θ_acc = wrap(θ_(5.5) − π)``;
3. fusion with the gyro's y rate by the thesis's Kalman filter on [θ, bias] (5.6–5.9,
   :class:`~poise.fusion.ThetaBiasKF`), or the complementary filter with c = 0.97
   (3.39), or the sharpness-adaptive Kalman filter (5.2–5.3). The filters' accelerometer
   noise is that of the dual-accelerometer angle: the at-rest σ of one accelerometer angle
   (√0.1442 °, (5.3)) times the amplification ``√(1 + μ²)/|1 − μ|`` of (5.5) (1.35 for μ = 4.17);
4. rate estimate: gyro minus the Kalman filter's bias estimate (the complementary filter has
   none: the calibrated gyro); wheel speed: the encoder.

Controllers (:class:`LQRController`, :class:`CascadePID`, :class:`TiltPID`) act on the
estimate ``[θ̂, θ̇̂, φ̇̂]`` and saturate at the drive's limit.

Why a cascade for PID. On the voltage-driven thesis plant the transfer function from the input
to the tilt has a zero at ``s = 0``; a PD on the tilt alone (``poise design pid``) leaves the
wheel-speed mode without feedback, and back-EMF makes that mode unstable (a pole at about
+0.44 /s: the wheel runs away and the body falls within seconds). The twin's PID is therefore
the usual cascade of reaction-wheel balancers: an inner PD on the tilt (gains of
:func:`~poise.control.design.default_pd_gains`, a double pole at ``−√(M/J)``) whose setpoint
comes from an outer P loop on the wheel speed, ``θ_ref = −k_w φ̇`` (at low frequency the
wheel obeys ``I_w φ̈ ≈ M θ``, so leaning against the wheel's spin slows it). ``k_w`` is chosen
to minimise the spectral radius of the linearised sampled loop (:func:`design_cascade_pid`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize_scalar

from poise.control.design import default_pd_gains, lqr_design_report
from poise.control.lqr import discretize
from poise.control.pid import PID, PIDParams
from poise.control.state_feedback import StateFeedbackController
from poise.fusion.adaptive import AdaptiveKFParams, AdaptiveThetaBiasKF
from poise.fusion.complementary1d import THESIS_GAIN, Complementary1D, Complementary1DParams
from poise.fusion.kalman1d import THESIS_ACC_ANGLE_VAR, ThetaBiasKF, ThetaBiasKFParams
from poise.measure.dual_accel import lever_arm_ratio, pendulum_angle_dual_accel
from poise.plants.base import ParameterError
from poise.plants.presets import PlantPreset
from poise.sensors.imu import ImuModel

__all__ = [
    "ESTIMATORS",
    "CONTROLLERS",
    "ESTIMATE_NAMES",
    "dual_accel_angle_std",
    "TwinEstimator",
    "LQRController",
    "CascadePIDGains",
    "design_cascade_pid",
    "lqr_gain",
    "CascadePID",
    "TiltPID",
    "PWMActuator",
]

Array = NDArray[np.float64]

#: Estimator choices: the thesis's Kalman filter, the complementary filter (c = 0.97), the
#: sharpness-adaptive Kalman filter, and ``"truth"`` (the true state: an ideal-sensing check).
ESTIMATORS = ("kalman", "complementary", "adaptive", "truth")
#: Controller choices: LQR, the cascaded PID, and the PD on the tilt alone.
CONTROLLERS = ("lqr", "pid", "pid-tilt")
#: Columns of :class:`TwinEstimator`'s output.
ESTIMATE_NAMES = ("theta", "theta_dot", "wheel_speed", "theta_acc", "gyro_bias")


def dual_accel_angle_std(mu: float) -> float:
    """At-rest σ (rad) of the dual-accelerometer tilt: √0.1442 ° · ``√(1 + μ²)/|1 − μ|``.

    The thesis's at-rest variance of one accelerometer angle (5.3) times the noise
    amplification of the dual-accelerometer combination (5.5), for equal, independent noise
    on the two sensors.

    Parameters
    ----------
    mu : float
        Lever-arm ratio ``μ = d1/d2`` (finite, > 0, ≠ 1; the prototype's 4.17).

    Returns
    -------
    float
        Standard deviation of the tilt in rad (8.97e-3 rad = 0.514° for μ = 4.17).

    Raises
    ------
    NonFiniteInputError, DegenerateInputError
        If ``mu`` is not finite, or not positive or 1
        (:func:`~poise.measure.dual_accel.lever_arm_ratio`).
    """
    mu = lever_arm_ratio(mu, 1.0)
    return math.sqrt(THESIS_ACC_ANGLE_VAR) * math.sqrt(1.0 + mu * mu) / abs(1.0 - mu)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class TwinEstimator:
    """Calibration → dual-accelerometer tilt → 1-D fusion with the gyro (module docstring).

    Parameters
    ----------
    kind : {"kalman", "complementary", "adaptive"}
    imu1, imu2 : ImuModel
        The twin's IMUs (their error models give the calibration constants).
    mu : float
        ``d1 / d2``.
    dt : float
        Sensor period in s.
    calibrated : bool
        Remove the sensors' bias and scale with the calibration constants.
    complementary_gain : float, default 0.97
        ``c`` of the complementary filter (3.39).
    """

    names = ESTIMATE_NAMES

    def __init__(
        self,
        kind: str,
        imu1: ImuModel,
        imu2: ImuModel,
        mu: float,
        dt: float,
        *,
        calibrated: bool = True,
        complementary_gain: float = THESIS_GAIN,
    ) -> None:
        if kind not in ESTIMATORS[:3]:
            raise ParameterError(f"unknown estimator {kind!r}; expected one of {ESTIMATORS[:3]}")
        self.kind, self.mu, self.dt = kind, lever_arm_ratio(mu, 1.0), float(dt)
        self.calibrated = bool(calibrated)
        self.complementary_gain = float(complementary_gain)
        self._cal = [
            (m.bias.copy(), m.scale.copy()) for m in (imu1.acc, imu2.acc, imu1.gyr)
        ]  # fmt: skip
        self.acc_angle_std = dual_accel_angle_std(self.mu)
        self.reset()

    def _make_filter(self) -> ThetaBiasKF | Complementary1D:
        if self.kind == "kalman":
            return ThetaBiasKF(ThetaBiasKFParams(accel_angle_std=self.acc_angle_std), dt=self.dt)
        if self.kind == "adaptive":
            return AdaptiveThetaBiasKF(
                AdaptiveKFParams(accel_angle_std=self.acc_angle_std), dt=self.dt
            )
        return Complementary1D(Complementary1DParams(gain=self.complementary_gain), dt=self.dt)

    def reset(self) -> None:
        """A fresh filter."""
        self.filter = self._make_filter()

    def _correct(self, y: Array, which: int) -> Array:
        if not self.calibrated:
            return y
        b, s = self._cal[which]
        return (y - b) / s

    def step(self, measurement: Array) -> Array:
        """``[θ̂, θ̇̂, φ̇̂, θ_acc, b̂]`` (rad, rad/s) from one twin measurement (10 columns).

        Parameters
        ----------
        measurement : array_like, shape (10,)
            One row of :class:`~poise.sim.twin_sensors.TwinSensors`:
            ``[acc1 (3), acc2 (3)]`` in m/s², ``gyr (3)`` in rad/s, wheel speed in rad/s
            (:data:`~poise.sim.twin_sensors.MEASUREMENT_NAMES`).

        Returns
        -------
        ndarray, shape (5,)
            Fused tilt θ̂ (rad), rate θ̇̂ = gyro y − b̂ (rad/s), wheel speed φ̇̂ (rad/s, the
            encoder's), dual-accelerometer tilt θ_acc (rad) and gyro-bias estimate b̂ (rad/s,
            0 for the complementary filter); columns :data:`ESTIMATE_NAMES`.
        """
        m = np.asarray(measurement, dtype=np.float64)
        a1 = self._correct(m[0:3], 0)
        a2 = self._correct(m[3:6], 1)
        gyr = self._correct(m[6:9], 2)
        theta_acc = _wrap(float(pendulum_angle_dual_accel(a1, a2, self.mu).theta) - math.pi)
        rate = float(gyr[1])
        theta = self.filter.update(rate, theta_acc)
        bias = getattr(self.filter, "bias", 0.0)
        return np.array([theta, rate - bias, m[9], theta_acc, bias])


class LQRController:
    """``u = −K x̂`` saturated at ``±u_limit`` (:class:`~poise.control.StateFeedbackController`).

    Parameters
    ----------
    K : array_like, shape (1, 3) or (3,)
        State-feedback gain on ``[θ, θ̇, φ̇]`` in [u]/rad, [u]·s/rad, [u]·s/rad ([u] = V for
        the thesis plant), e.g. :func:`lqr_gain`.
    dt : float
        Control period in s (> 0).
    u_limit : float
        Saturation of the command in [u] (> 0).
    """

    def __init__(self, K: Array, dt: float, u_limit: float) -> None:
        self.K = np.atleast_2d(np.asarray(K, dtype=np.float64))
        self._ctrl = StateFeedbackController(self.K, dt, u_min=-u_limit, u_max=u_limit)

    def reset(self) -> None:
        """Zero the controller's memory."""
        self._ctrl.reset()

    def step(self, estimate: Array) -> float:
        """Command from ``estimate[:3] = [θ̂, θ̇̂, φ̇̂]``.

        Parameters
        ----------
        estimate : array_like, shape (q,), q ≥ 3
            Estimator output; the first three entries are used (rad, rad/s, rad/s).

        Returns
        -------
        float
            ``−K x̂`` clipped to ``±u_limit``, in [u].
        """
        return float(self._ctrl.step(np.asarray(estimate[:3], dtype=np.float64)))


@dataclass(frozen=True)
class CascadePIDGains:
    """Gains of :class:`CascadePID` and the poles of its linearised sampled loop.

    Attributes
    ----------
    kp, kd : float
        Inner PD on the tilt (input unit per rad, per rad/s).
    k_w : float
        Outer loop ``θ_ref = −k_w φ̇`` in rad per rad/s.
    dt : float
        Control period in s.
    theta_ref_limit : float
        Clamp of the outer loop's tilt setpoint in rad.
    poles_z : ndarray
        Closed-loop poles of the linearised sampled loop (z plane).
    """

    kp: float
    kd: float
    k_w: float
    dt: float
    theta_ref_limit: float
    poles_z: Array

    @property
    def poles_s(self) -> NDArray[np.complex128]:
        """``ln(z)/dt`` of :attr:`poles_z` in 1/s."""
        return np.log(self.poles_z.astype(complex)) / self.dt


def _cascade_loop(Ad: Array, Bd: Array, kp: float, kd: float, kw: float, dt: float) -> Array:
    """Sampled loop matrix for state ``[θ, θ̇, φ̇, θ_prev]`` (derivative on measurement)."""
    ku = np.array([-kp - kd / dt, 0.0, -kp * kw, kd / dt])
    F = np.zeros((4, 4))
    F[:3, :3] = Ad
    F[:3, :] += Bd @ ku[None, :]
    F[3, 0] = 1.0
    return F


def design_cascade_pid(preset: PlantPreset, dt: float | None = None) -> CascadePIDGains:
    """Default gains of the cascaded PID for a plant preset (module docstring).

    The inner PD is :func:`~poise.control.design.default_pd_gains`; ``k_w`` minimises the
    spectral radius of the linearised loop sampled at ``dt`` (default the preset's period),
    searched in ``(0, 20 I_w √(M/J) / M]`` (20 times the low-frequency estimate of a loop at
    the inner bandwidth).

    Parameters
    ----------
    preset : PlantPreset
        A reaction-wheel preset with the 3-state plant (e.g. ``get_preset("thesis")``).
    dt : float, optional
        Control period in s (> 0); default ``preset.sample_time``.

    Returns
    -------
    CascadePIDGains
        With ``theta_ref_limit = 0.05`` rad and the loop's poles.

    Raises
    ------
    ParameterError
        If ``dt`` is not a positive period, the plant does not have 3 states, or no
        ``k_w`` in the search interval makes the sampled loop stable.
    """
    period = preset.sample_time if dt is None else float(dt)
    if not (math.isfinite(period) and period > 0):
        raise ParameterError(f"dt must be a positive period in s; got {dt!r}")
    plant = preset.plant()
    if plant.n_states != 3:
        raise ParameterError("the cascaded PID design covers the 3-state plant (L = 0)")
    A, B = plant.linearize()
    Ad, Bd = discretize(A, B, period)
    kp, kd = default_pd_gains(preset)
    prm = preset.params
    scale = prm.wheel_inertia * math.sqrt(prm.gravity_torque / prm.pivot_inertia)
    hi = 20.0 * scale / prm.gravity_torque

    def radius(kw: float) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(_cascade_loop(Ad, Bd, kp, kd, kw, period)))))

    res = minimize_scalar(radius, bounds=(0.0, hi), method="bounded", options={"xatol": 1e-9})
    kw = float(res.x)
    poles = np.linalg.eigvals(_cascade_loop(Ad, Bd, kp, kd, kw, period))
    if np.max(np.abs(poles)) >= 1.0:
        raise ParameterError("no outer wheel-speed gain stabilises the cascaded PID loop")
    return CascadePIDGains(kp, kd, kw, period, 0.05, poles)


def lqr_gain(preset: PlantPreset, dt: float | None = None) -> Array:
    """The LQR gain of ``poise design lqr`` for the preset (Bryson's rule, discrete).

    Parameters
    ----------
    preset : PlantPreset
        The plant preset (looked up again by ``preset.name``).
    dt : float, optional
        Control period in s (> 0); default ``preset.sample_time``.

    Returns
    -------
    ndarray, shape (1, n_states)
        ``K`` of ``u = −K x`` (discrete LQR on the zero-order-hold model,
        :func:`~poise.control.design.lqr_design_report`).

    Raises
    ------
    ParameterError
        If ``dt`` is not a positive period.
    """
    return np.asarray(lqr_design_report(preset.name, dt=dt, capture=False)["K"])


class CascadePID:
    """Inner PD on the tilt, outer P on the wheel speed giving the tilt setpoint (``PID`` x2).

    ``θ_ref = clip(−k_w φ̇̂, ±theta_ref_limit)``, then
    ``u = clip(PD(θ_ref − θ̂), ±u_limit)`` (derivative on the measurement).

    Parameters
    ----------
    gains : CascadePIDGains
        From :func:`design_cascade_pid` (its ``dt`` is the control period).
    u_limit : float
        Saturation of the command in [u] (V for the thesis plant, > 0).
    """

    def __init__(self, gains: CascadePIDGains, u_limit: float) -> None:
        self.gains = gains
        lim = gains.theta_ref_limit
        self._outer = PID(PIDParams(kp=gains.k_w, dt=gains.dt, u_min=-lim, u_max=lim))
        self._inner = PID(
            PIDParams(kp=gains.kp, kd=gains.kd, dt=gains.dt, u_min=-u_limit, u_max=u_limit)
        )

    def reset(self) -> None:
        """Forget both loops' history."""
        self._outer.reset()
        self._inner.reset()

    def step(self, estimate: Array) -> float:
        """Command from ``[θ̂, ·, φ̇̂]``.

        Parameters
        ----------
        estimate : array_like, shape (q,), q ≥ 3
            Estimator output: ``estimate[0]`` the tilt in rad, ``estimate[2]`` the wheel
            speed in rad/s.

        Returns
        -------
        float
            The command in [u], within ``±u_limit``.
        """
        theta_ref = self._outer.step(0.0, float(estimate[2]))
        return self._inner.step(theta_ref, float(estimate[0]))


class TiltPID:
    """The PD on the tilt alone of ``poise design pid`` (falls on the thesis plant, see above).

    Parameters
    ----------
    kp : float
        Proportional gain in [u]/rad.
    kd : float
        Derivative gain in [u]·s/rad.
    dt : float
        Control period in s (> 0).
    u_limit : float
        Saturation of the command in [u] (> 0).
    """

    def __init__(self, kp: float, kd: float, dt: float, u_limit: float) -> None:
        self._pid = PID(PIDParams(kp=kp, kd=kd, dt=dt, u_min=-u_limit, u_max=u_limit))

    def reset(self) -> None:
        """Forget history."""
        self._pid.reset()

    def step(self, estimate: Array) -> float:
        """Command from ``θ̂``.

        Parameters
        ----------
        estimate : array_like, shape (q,), q ≥ 1
            Estimator output; ``estimate[0]`` is the tilt in rad (setpoint 0).

        Returns
        -------
        float
            The command in [u], within ``±u_limit``.
        """
        return self._pid.step(0.0, float(estimate[0]))


class PWMActuator:
    """An H-bridge driven by ``bits``-bit PWM: ``u`` rounded to ``V_max/(2^bits − 1)`` steps.

    Calling it clips ``u`` to ``±limit`` and, with ``bits > 0``, rounds to the nearest
    multiple of :attr:`step_size`; ``bits = 0`` only clips (no quantisation).

    Parameters
    ----------
    limit : float
        Full-scale command ``V_max`` in [u] (V for the thesis plant; finite, > 0).
    bits : int, default 8
        PWM resolution in bits, 0 to 16 (8: the Arduino's ``analogWrite``; 0: none).

    Raises
    ------
    ParameterError
        If ``limit`` is not a finite positive number or ``bits`` is not an integer in
        [0, 16].
    """

    def __init__(self, limit: float, bits: int = 8) -> None:
        if isinstance(bits, bool) or not isinstance(bits, int) or not 0 <= bits <= 16:
            raise ParameterError(f"pwm_bits must be an integer in [0, 16]; got {bits!r}")
        if not (math.isfinite(float(limit)) and float(limit) > 0):
            raise ParameterError(f"the PWM full scale must be finite and > 0; got {limit!r}")
        self.limit, self.bits = float(limit), bits
        self.step_size = 0.0 if bits == 0 else self.limit / (2**bits - 1)

    def __call__(self, u: float) -> float:
        v = min(max(float(u), -self.limit), self.limit)
        return v if self.step_size == 0.0 else round(v / self.step_size) * self.step_size
