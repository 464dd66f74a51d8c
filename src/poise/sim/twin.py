r"""The digital twin of the thesis prototype (ch. 5): plant, sensors, estimator, controller.

What is simulated (every part is an existing poise model; this module wires them):

- **plant** — the nonlinear reaction-wheel pendulum of the ``"thesis"`` preset
  (:mod:`poise.plants.presets`): voltage-driven DC motor with back-EMF, current, voltage and
  speed limits, viscous and Coulomb friction at pivot and wheel, integrated by RK4 with the
  input held between controller ticks;
- **sensors** (:mod:`poise.sim.twin_sensors`) — the two IMUs of the prototype at ``d1`` and
  ``d2`` from the pivot (μ = 4.17), read from the plant's actual motion (gravity, tangential
  and centripetal terms) with the thesis's error figures, and a wheel encoder;
- **estimator** and **controller** (:mod:`poise.sim.twin_control`) — dual-accelerometer tilt
  (5.5) fused with the gyro by the thesis's Kalman filter (or the complementary filter,
  c = 0.97, or the adaptive filter), then LQR or the cascaded PID; an 8-bit PWM actuator;
- **loop** (:func:`poise.sim.closed_loop.simulate_closed_loop`) — sensor rate, control
  rate, sensing and actuation delays in samples, an ``armed`` switch (the motor is off until
  ``arm_time``), taps (impulses on the body) and the fall (the run ends when ``|θ|`` reaches
  the preset's fall angle).

A tap is a torque impulse ``P`` (N·m·s) on the body about the pivot, short against the
dynamics. It changes the body rate by ``P/J`` and leaves the wheel's absolute angular
momentum ``I_w (θ̇ + φ̇)`` unchanged (the bearing passes no impulsive torque), so
``Δθ̇ = P/J`` and ``Δφ̇ = −P/J``; the total angular momentum changes by exactly ``P``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from poise.plants.base import ParameterError
from poise.plants.presets import get_preset
from poise.sim.closed_loop import (
    ClosedLoopTrajectory,
    Controller,
    FullStateSensor,
    LoopTiming,
    PassThroughEstimator,
    check_delay,
    simulate_closed_loop,
)
from poise.sim.twin_control import (
    CONTROLLERS,
    ESTIMATORS,
    CascadePID,
    LQRController,
    PWMActuator,
    TiltPID,
    TwinEstimator,
    design_cascade_pid,
    dual_accel_angle_std,
    lqr_gain,
)
from poise.sim.twin_sensors import TwinSensors, TwinSensorSpec

__all__ = ["TwinConfig", "Scenario", "recovery", "tap", "DigitalTwin"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class TwinConfig:
    """Configuration of the digital twin (defaults: the thesis prototype as built).

    Attributes
    ----------
    preset : str
        Plant preset (``"thesis"``; ``"cubli"`` works with assumed IMU arms d1 = 0.125 m,
        d2 = 0.03 m).
    controller : str
        One of :data:`~poise.sim.twin_control.CONTROLLERS` (default ``"lqr"``).
    estimator : str
        One of :data:`~poise.sim.twin_control.ESTIMATORS` (default ``"kalman"``).
    imu_rate_hz : float
        IMU sample rate in Hz (default 100; an integer multiple of the control rate).
    control_dt : float or None
        Control period in s (default the preset's, 10 ms for the thesis).
    substeps : int
        RK4 steps per IMU period (default 4).
    noise : bool
        Sensor noise on (default) or off.
    calibration : str
        ``"calibrated"`` (default), ``"raw"`` or ``"ideal"`` (see
        :data:`~poise.sim.twin_sensors.SENSOR_CALIBRATIONS`).
    sharpness_noise : bool
        Motion-dependent accelerometer noise (5.3) (default True).
    encoder_cpr : int
        Wheel encoder counts per revolution (default 2048; 0 = exact speed).
    pwm_bits : int
        PWM resolution of the H-bridge (default 8, the Arduino's ``analogWrite``; 0 = none).
    sensing_delay, actuation_delay : int
        Delays in IMU samples and control ticks (default 0).
    complementary_gain : float
        ``c`` of the complementary filter (default 0.97).
    """

    preset: str = "thesis"
    controller: str = "lqr"
    estimator: str = "kalman"
    imu_rate_hz: float = 100.0
    control_dt: float | None = None
    substeps: int = 4
    noise: bool = True
    calibration: str = "calibrated"
    sharpness_noise: bool = True
    encoder_cpr: int = 2048
    pwm_bits: int = 8
    sensing_delay: int = 0
    actuation_delay: int = 0
    complementary_gain: float = 0.97

    def __post_init__(self) -> None:
        get_preset(self.preset)  # unknown preset → ParameterError naming the choices
        if self.controller not in CONTROLLERS:
            raise ParameterError(
                f"unknown controller {self.controller!r}; expected one of {CONTROLLERS}"
            )
        if self.estimator not in ESTIMATORS:
            raise ParameterError(
                f"unknown estimator {self.estimator!r}; expected one of {ESTIMATORS}"
            )
        rate = self.imu_rate_hz
        if isinstance(rate, bool) or not (
            isinstance(rate, int | float) and math.isfinite(rate) and rate > 0
        ):
            raise ParameterError(f"imu_rate_hz must be a positive rate in Hz; got {rate!r}")
        if self.control_dt is not None and not (
            isinstance(self.control_dt, int | float)
            and math.isfinite(self.control_dt)
            and self.control_dt > 0
        ):
            raise ParameterError(
                f"control_dt must be a positive period in s; got {self.control_dt!r}"
            )
        check_delay(self.sensing_delay, "sensing_delay")
        check_delay(self.actuation_delay, "actuation_delay")
        if not 0.0 <= self.complementary_gain < 1.0:
            raise ParameterError(
                f"complementary_gain must lie in [0, 1); got {self.complementary_gain!r}"
            )


@dataclass(frozen=True)
class Scenario:
    """One experiment on the twin.

    Attributes
    ----------
    name : str
    tilt0 : float
        Initial tilt in rad (body and wheel at rest).
    duration : float
        Simulated time in s.
    tap_impulse : float
        Torque impulse on the body in N·m·s (0: none).
    tap_time : float
        When the tap happens, s.
    arm_time : float
        When the motor is armed, s (``math.inf``: never).
    hold : float
        Time in s the body is held still at ``tilt0`` before its release at ``t = 0``, the
        estimator running (default 1 s: on the bench the rig is held, then let go).
    """

    name: str
    tilt0: float = 0.0
    duration: float = 4.0
    tap_impulse: float = 0.0
    tap_time: float = 0.5
    arm_time: float = 0.0
    hold: float = 1.0

    def __post_init__(self) -> None:
        for fname in ("tilt0", "tap_impulse", "tap_time"):
            if not math.isfinite(getattr(self, fname)):
                raise ParameterError(f"Scenario.{fname} must be finite; got {getattr(self, fname)}")
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ParameterError(f"Scenario.duration must be > 0 s; got {self.duration!r}")
        if not (math.isfinite(self.hold) and self.hold >= 0):
            raise ParameterError(f"Scenario.hold must be >= 0 s; got {self.hold!r}")
        if math.isnan(self.arm_time):
            raise ParameterError("Scenario.arm_time must be a time in s or math.inf")


_RECOVERY_KEYS = ("tap_impulse", "tap_time", "arm_time", "hold")
_TAP_KEYS = ("tilt0", "arm_time", "hold")


def _check_keys(func: str, kw: dict[str, Any], accepted: tuple[str, ...]) -> None:
    unknown = sorted(set(kw) - set(accepted))
    if unknown:
        raise ParameterError(
            f"{func}() got unknown keyword argument(s) {', '.join(map(repr, unknown))}; "
            f"it accepts the Scenario fields {', '.join(accepted)}"
        )


def recovery(tilt_deg: float = 3.0, duration: float = 4.0, **kw: Any) -> Scenario:
    """Recovery from an initial tilt of ``tilt_deg`` degrees, body and wheel at rest.

    Parameters
    ----------
    tilt_deg : float, default 3.0
        Initial tilt in degrees (finite; stored in rad as ``Scenario.tilt0``).
    duration : float, default 4.0
        Simulated time in s (> 0).
    **kw
        Other :class:`Scenario` fields: ``tap_impulse`` (N·m·s, default 0: no tap),
        ``tap_time`` (s, default 0.5), ``arm_time`` (s, default 0; ``math.inf``: never) and
        ``hold`` (s, default 1).

    Returns
    -------
    Scenario
        Named ``"recovery from <tilt_deg>°"``.

    Raises
    ------
    ParameterError
        For a keyword not listed above, or a value :class:`Scenario` rejects.
    """
    _check_keys("recovery", kw, _RECOVERY_KEYS)
    return Scenario(f"recovery from {tilt_deg:g}°", tilt0=math.radians(tilt_deg),
                    duration=duration, **kw)  # fmt: skip


def tap(impulse: float = 2e-3, at: float = 0.5, duration: float = 4.0, **kw: Any) -> Scenario:
    """A tap of ``impulse`` N·m·s on the upright body at ``at`` s.

    Parameters
    ----------
    impulse : float, default 2e-3
        Torque impulse on the body about the pivot in N·m·s (signed; module docstring).
    at : float, default 0.5
        Time of the tap in s after the release.
    duration : float, default 4.0
        Simulated time in s (> 0).
    **kw
        Other :class:`Scenario` fields: ``tilt0`` (initial tilt in rad, default 0),
        ``arm_time`` (s, default 0; ``math.inf``: never) and ``hold`` (s, default 1).

    Returns
    -------
    Scenario
        Named ``"tap <impulse in mN·m·s> mN·m·s"``.

    Raises
    ------
    ParameterError
        For a keyword not listed above, or a value :class:`Scenario` rejects.
    """
    _check_keys("tap", kw, _TAP_KEYS)
    return Scenario(f"tap {impulse * 1e3:g} mN·m·s", tap_impulse=impulse, tap_time=at,
                    duration=duration, **kw)  # fmt: skip


@dataclass
class DigitalTwin:
    """The prototype's digital twin; :meth:`run` a :class:`Scenario` with a seed.

    Parameters
    ----------
    config : TwinConfig, optional
    """

    config: TwinConfig = field(default_factory=TwinConfig)

    def __post_init__(self) -> None:
        cfg = self.config
        self.preset = get_preset(cfg.preset)
        self.plant = self.preset.plant()
        d = self.preset.imu_distances or (0.125, 0.030)
        self.sensor_spec = TwinSensorSpec(
            d1=d[0], d2=d[1], rate_hz=float(cfg.imu_rate_hz), noise=cfg.noise,
            calibration=cfg.calibration, sharpness_noise=cfg.sharpness_noise,
            encoder_cpr=cfg.encoder_cpr,
        )  # fmt: skip
        self.control_dt = self.preset.sample_time if cfg.control_dt is None else cfg.control_dt
        self.timing = LoopTiming.from_rates(
            cfg.imu_rate_hz, 1.0 / self.control_dt, substeps=cfg.substeps,
            sensing_delay=cfg.sensing_delay, actuation_delay=cfg.actuation_delay,
        )  # fmt: skip
        self.mu = d[0] / d[1]
        self.u_limit = self.plant.input_limit
        self.actuator = PWMActuator(self.u_limit, cfg.pwm_bits)
        self._gains: dict[str, Any] = {}

    # ------------------------------------------------------------------ parts
    def gains(self) -> dict[str, Any]:
        """The default gains: LQR ``K`` (``poise design lqr``) and the cascaded PID's."""
        if not self._gains:
            self._gains = {
                "lqr_K": lqr_gain(self.preset, self.control_dt),
                "pid": design_cascade_pid(self.preset, self.control_dt),
            }
        return self._gains

    def make_controller(self, kind: str | None = None) -> Controller:
        """A fresh controller of ``kind`` (default the config's), with the default gains.

        Parameters
        ----------
        kind : {"lqr", "pid", "pid-tilt"}, optional
            :class:`~poise.sim.twin_control.LQRController`,
            :class:`~poise.sim.twin_control.CascadePID` or
            :class:`~poise.sim.twin_control.TiltPID` (:meth:`gains`, the twin's control
            period and the drive's input limit); default ``config.controller``.

        Returns
        -------
        Controller

        Raises
        ------
        ParameterError
            If ``kind`` is not one of :data:`~poise.sim.twin_control.CONTROLLERS`.
        """
        kind = self.config.controller if kind is None else kind
        g = self.gains()
        if kind == "lqr":
            return LQRController(g["lqr_K"], self.control_dt, self.u_limit)
        if kind == "pid":
            return CascadePID(g["pid"], self.u_limit)
        if kind == "pid-tilt":
            return TiltPID(g["pid"].kp, g["pid"].kd, self.control_dt, self.u_limit)
        raise ParameterError(f"unknown controller {kind!r}; expected one of {CONTROLLERS}")

    def make_sensing(self, estimator: str | None = None) -> tuple[Any, Any]:
        """``(sensor, estimator)`` for ``estimator`` (default the config's).

        Parameters
        ----------
        estimator : {"kalman", "complementary", "adaptive", "truth"}, optional
            Default ``config.estimator``. ``"truth"`` gives an ideal full-state sensor and a
            pass-through estimator; the others the twin's sensors
            (:class:`~poise.sim.twin_sensors.TwinSensors`) and a
            :class:`~poise.sim.twin_control.TwinEstimator` of that kind.

        Returns
        -------
        sensor : Sensor
        estimator : Estimator

        Raises
        ------
        ParameterError
            If ``estimator`` is not one of :data:`~poise.sim.twin_control.ESTIMATORS`.
        """
        kind = self.config.estimator if estimator is None else estimator
        if kind == "truth":
            names = self.plant.state_names
            return FullStateSensor(names), PassThroughEstimator(names)
        sensors = TwinSensors(self.sensor_spec, self.preset.params.gravity)
        est = TwinEstimator(
            kind, sensors.imu1, sensors.imu2, self.mu, self.timing.sensor_dt,
            calibrated=self.config.calibration == "calibrated",
            complementary_gain=self.config.complementary_gain,
        )  # fmt: skip
        return sensors, est

    def tap_event(self, impulse: float) -> Any:
        """``x ↦ x'`` of a torque impulse ``impulse`` (N·m·s) on the body (module docstring).

        Parameters
        ----------
        impulse : float
            Torque impulse about the pivot in N·m·s (signed, as the tilt).

        Returns
        -------
        callable
            ``apply(x) -> x'`` on a state ``[θ, θ̇, φ̇]`` (rad, rad/s, rad/s): returns a copy
            with ``θ̇ += P/J`` and ``φ̇ −= P/J`` (``J`` the pivot inertia, kg·m²).
        """
        J = self.preset.params.pivot_inertia

        def apply(x: Array) -> Array:
            y = np.array(x, dtype=np.float64)
            y[1] += impulse / J
            y[2] -= impulse / J
            return y

        return apply

    # ------------------------------------------------------------------ run
    def run(
        self,
        scenario: Scenario,
        seed: int = 0,
        *,
        controller: str | None = None,
        estimator: str | None = None,
        engine: str = "compiled",
    ) -> ClosedLoopTrajectory:
        """Simulate ``scenario``; the controller and estimator default to the config's.

        The body starts at rest at ``scenario.tilt0`` (held for ``scenario.hold`` s), and the
        run stops early when ``|θ|`` reaches the preset's fall angle or the state turns
        non-finite.

        The compiled loop (:mod:`poise.sim.compiled`) and the object loop
        (:func:`~poise.sim.closed_loop.simulate_closed_loop`, the reference) give the same
        trajectory on the same seed (tested to 1e-9).

        Parameters
        ----------
        scenario : Scenario
            What to simulate.
        seed : int, default 0
            Sensor-noise seed.
        controller : {"lqr", "pid", "pid-tilt"}, optional
            Default ``config.controller``.
        estimator : {"kalman", "complementary", "adaptive", "truth"}, optional
            Default ``config.estimator``.
        engine : {"compiled", "object"}, default "compiled"
            The compiled loop — or the object loop where it does not cover the configuration
            (:func:`~poise.sim.compiled.compiled_coverage`) — or the object loop.

        Returns
        -------
        ClosedLoopTrajectory
            ``info`` holds ``fallen`` (the body reached the fall angle), the scenario, the
            controller, the estimator, the seed, ``engine`` (the one that ran) and, after a
            fallback, ``engine_fallback`` (why).

        Raises
        ------
        ParameterError
            If ``scenario`` is not a :class:`Scenario`, the controller or estimator is
            unknown, or ``engine`` is neither ``"compiled"`` nor ``"object"``.
        """
        if not isinstance(scenario, Scenario):
            raise ParameterError(f"scenario must be a Scenario; got {type(scenario).__name__}")
        ctrl_kind = self.config.controller if controller is None else controller
        est_kind = self.config.estimator if estimator is None else estimator
        if est_kind not in ESTIMATORS:
            raise ParameterError(f"unknown estimator {est_kind!r}; expected one of {ESTIMATORS}")
        if engine not in ("compiled", "object"):
            raise ParameterError(f"engine must be 'compiled' or 'object'; got {engine!r}")
        fallback = None
        if engine == "compiled":
            from poise.sim import compiled  # the kernels load on first use

            try:
                return compiled.run_compiled(
                    self, scenario, seed, controller=ctrl_kind, estimator=est_kind
                )
            except compiled.NotCompiledError as exc:
                fallback = str(exc)
        ctrl = self.make_controller(ctrl_kind)
        sensor, est = self.make_sensing(est_kind)
        x0 = np.zeros(self.plant.n_states)
        x0[0] = scenario.tilt0
        events = []
        if scenario.tap_impulse != 0.0:
            events.append((scenario.tap_time, self.tap_event(scenario.tap_impulse)))
        fall = self.preset.fall_angle
        traj = simulate_closed_loop(
            self.plant, x0, scenario.duration, self.timing, sensor, est, ctrl, seed=seed,
            arm_time=scenario.arm_time, hold=scenario.hold, actuator=self.actuator, events=events,
            stop=lambda x: abs(x[0]) >= fall or not np.all(np.isfinite(x)),
        )  # fmt: skip
        traj.info.update(
            fallen=traj.stopped_early, scenario=scenario.name, controller=ctrl_kind,
            estimator=est_kind, seed=seed, engine="object",
        )  # fmt: skip
        if fallback is not None:
            traj.info["engine_fallback"] = fallback
        return traj

    # ------------------------------------------------------------------ description
    def describe(self) -> dict[str, Any]:
        """Plant, sensors, rates, estimator and controller gains, as a JSON-ready dict."""
        prm, cfg, sp = self.preset.params, self.config, self.sensor_spec
        g = self.gains()
        imu1 = TwinSensors(sp, prm.gravity).imu1
        acc_sigma_rest = math.sqrt(imu1.acc.sharpness_noise[1]) if cfg.noise else 0.0
        return {
            "plant": {
                "preset": self.preset.name,
                "description": self.preset.description,
                "input": f"{self.plant.input_name} [{self.plant.input_unit}]",
                "input_limit": self.u_limit,
                "unstable_pole": self.plant.unstable_pole(),
                "sqrt_M_over_J": math.sqrt(prm.gravity_torque / prm.pivot_inertia),
                "pivot_inertia": prm.pivot_inertia,
                "wheel_inertia": prm.wheel_inertia,
                "gravity_torque": prm.gravity_torque,
                "fall_angle_deg": math.degrees(self.preset.fall_angle),
                "friction": {
                    "pivot_viscous": prm.pivot_viscous,
                    "pivot_coulomb": prm.pivot_coulomb,
                    "wheel_viscous": prm.wheel_viscous,
                    "wheel_coulomb": prm.wheel_coulomb,
                },  # fmt: skip
                "assumed": list(self.preset.assumptions),
            },
            "sensors": {
                "imu_rate_hz": sp.rate_hz,
                "d1": sp.d1,
                "d2": sp.d2,
                "mu": self.mu,
                "noise": cfg.noise,
                "calibration": cfg.calibration,
                "gyro_bias_deg_s": math.degrees(float(imu1.gyr.bias[1])),
                "gyro_scale": float(imu1.gyr.scale[1]),
                "gyro_sigma_deg_s": math.degrees(float(imu1.gyr.white_sigma(sp.rate_hz)[1])),
                "acc_sigma_at_rest": acc_sigma_rest,
                "dual_accel_angle_sigma_deg": math.degrees(dual_accel_angle_std(self.mu)),
                "encoder_cpr": sp.encoder_cpr,
                "encoder_speed_quantum": sp.encoder_speed_quantum,
            },  # fmt: skip
            "loop": {
                "control_dt": self.control_dt,
                "substeps_per_imu_sample": self.timing.substeps,
                "sensing_delay_samples": self.timing.sensing_delay,
                "actuation_delay_ticks": self.timing.actuation_delay,
                "pwm_bits": cfg.pwm_bits,
                "pwm_step": self.actuator.step_size,
            },
            "estimator": cfg.estimator,
            "controller": cfg.controller,
            "gains": {
                "lqr_K": np.asarray(g["lqr_K"]).ravel().tolist(),
                "pid": {
                    "kp": g["pid"].kp,
                    "kd": g["pid"].kd,
                    "k_w": g["pid"].k_w,
                    "theta_ref_limit": g["pid"].theta_ref_limit,
                    "slowest_pole_s": float(np.max(g["pid"].poles_s.real)),
                },  # fmt: skip
            },
        }
