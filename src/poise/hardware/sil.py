"""Software in the loop: the digital twin's plant and sensors, the firmware as estimator and
controller.

Each twin sensor sample is calibrated as :class:`poise.sim.twin_control.TwinEstimator` does
(``x = (y − b)/s`` per axis with the thesis's constants, when the twin's sensors are
``"calibrated"``), sent to the device as a SENSOR frame (gyro y, the two accelerometers' x/z,
the encoder's wheel speed), and the device's STATE gives both the estimate and the motor
command ``u`` of the firmware's own LQR law. The loop (:func:`poise.sim.simulate_closed_loop`)
arms the device at its first armed control tick; the command of that one tick is 0 (it was
computed while disarmed), later ticks apply the firmware's ``u``. With a
:class:`~poise.hardware.SimulatedDevice` this runs the AVR code on simavr; with a
:class:`~poise.hardware.VirtualDevice` its Python model; with a
:class:`~poise.hardware.SerialDevice` the board's (hardware in the loop).

Estimation only (``run_sil(..., arm=False)``, the default of ``poise firmware sil`` on a real
board): the device is never armed, so its motor output stays 0; the twin is driven by the
firmware's law ``u = −K x`` (the header's gains) evaluated on the host from the device's
estimate.

Device parameters: the firmware defaults (thesis Q, c = 0.97) with ``μ`` of the twin and, as
the twin's own Kalman filter, ``R`` the variance of the dual-accelerometer angle
(:func:`poise.sim.twin_control.dual_accel_angle_std`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from poise.hardware.device import Device, DeviceError
from poise.hardware.protocol import DeviceParams, DeviceState, KalmanGain, Mode, SensorSample
from poise.hardware.virtual import default_params
from poise.sensors.imu import ImuModel

__all__ = ["FirmwareEstimator", "FirmwareController", "sil_params", "run_sil", "SIL_NAMES"]

Array = NDArray[np.float64]

#: Columns of :class:`FirmwareEstimator`'s output.
SIL_NAMES = ("theta", "theta_dot", "wheel_speed", "theta_acc", "gyro_bias", "u")


def sil_params(mu: float, dt: float) -> DeviceParams:
    """Device parameters for the twin: the twin's ``μ`` and its Kalman tuning.

    The twin's own estimator (:class:`poise.sim.twin_control.TwinEstimator`) uses
    :class:`~poise.fusion.kalman1d.ThetaBiasKFParams` with ``R`` the dual-accelerometer angle
    variance; the same ``Q`` and ``R`` go to the device, so the firmware in the loop and the
    twin's Python estimator are the same filter. (The firmware's compile-time defaults are the
    thesis's ``Q = Δt σ²_gyro I``, which is 100× the angle and 3500× the bias process noise of
    a white gyro noise with that variance, and makes the bias estimate, hence the tilt, jitter.)

    Parameters
    ----------
    mu : float
        ``d1 / d2`` of the twin's IMUs.
    dt : float
        Sensor period in s.

    Returns
    -------
    DeviceParams
    """
    from poise.fusion.kalman1d import ThetaBiasKFParams
    from poise.sim.twin_control import dual_accel_angle_std

    p = default_params(dt=dt, mu=mu)
    std = dual_accel_angle_std(mu)
    q = ThetaBiasKFParams(accel_angle_std=std).process_noise(dt)
    return DeviceParams(p.dt, q[0, 0], q[1, 1], std**2, p.comp_gain, p.mu, p.fall_limit)


class FirmwareEstimator:
    """A :class:`poise.sim.closed_loop.Estimator` whose work the device does.

    Parameters
    ----------
    device : Device
        An open device.
    imu1, imu2 : ImuModel
        The twin's IMUs (their error models give the calibration constants).
    calibrated : bool
        Remove bias and scale with the calibration constants before sending.
    mode : {"kalman", "complementary", "kalman_ss"}
        The firmware's estimator (``kalman_ss``: the Kalman filter with the steady-state gain
        of ``params``, uploaded at each :meth:`reset`).
    params : DeviceParams, optional
        Sent at every :meth:`reset` (default: the device's own).
    on_measurement : callable, optional
        ``on_measurement(k, measurement)`` before sample ``k`` (0, 1, … since the last
        :meth:`reset`) goes to the device, with the raw twin measurement (10 columns, before
        the calibration): to record or pace the samples.
    """

    names = SIL_NAMES

    def __init__(
        self,
        device: Device,
        imu1: ImuModel,
        imu2: ImuModel,
        *,
        calibrated: bool = True,
        mode: Mode | str = Mode.KALMAN,
        params: DeviceParams | None = None,
        on_measurement: Callable[[int, Array], None] | None = None,
    ) -> None:
        self.device = device
        self.on_measurement = on_measurement
        self._k = 0
        self.mode = Mode[mode.upper().replace("-", "_")] if isinstance(mode, str) else Mode(mode)
        self.params = params
        self.calibrated = bool(calibrated)
        self._cal = [(m.bias.copy(), m.scale.copy()) for m in (imu1.acc, imu2.acc, imu1.gyr)]
        self.states: list[DeviceState] = []

    def reset(self) -> None:
        """Reset and disarm the device, select the mode, send the parameters."""
        self.device.reset()
        self.device.set_mode(self.mode)
        if self.params is not None:
            self.device.set_params(self.params)
            if self.mode == Mode.KALMAN_SS:  # the firmware does not derive it from the params
                self.device.set_kf_gain(KalmanGain.for_params(self.params))
        self.states = []
        self._k = 0

    def _correct(self, y: Array, which: int) -> Array:
        if not self.calibrated:
            return y
        b, s = self._cal[which]
        return (y - b) / s

    def step(self, measurement: Array) -> Array:
        """``[θ̂, θ̇̂, φ̇, θ_acc, b̂, u]`` from one twin measurement (10 columns).

        Parameters
        ----------
        measurement : array_like, shape (10,)
            ``[acc1 (3), acc2 (3), gyr (3)]`` (m/s², rad/s) and the encoder speed (rad/s).

        Returns
        -------
        ndarray, shape (6,)
            Columns :data:`SIL_NAMES` (rad, rad/s, V), from the device's STATE frame.
        """
        m = np.asarray(measurement, dtype=np.float64)
        if self.on_measurement is not None:
            self.on_measurement(self._k, m)
        self._k += 1
        a1 = self._correct(m[0:3], 0)
        a2 = self._correct(m[3:6], 1)
        g = self._correct(m[6:9], 2)
        st = self.device.sensor(SensorSample(g[1], a1[0], a1[2], a2[0], a2[2], m[9]))
        self.states.append(st)
        return np.array([st.theta, st.rate, m[9], st.theta_acc, st.bias, st.u])


class FirmwareController:
    """A :class:`poise.sim.closed_loop.Controller` that applies the firmware's command.

    The loop resets the controller at the start and at its first armed tick, and only steps
    it while armed. Armed mode (``arm=True``): :meth:`reset` marks the device to be armed, and
    the next :meth:`step` sends ARM and returns the ``u`` column of the estimate (computed by
    the device from the same sample; 0 on that first armed tick). Estimation-only mode
    (``arm=False``, for a real board whose motor must not run): the device is never armed and
    must report ``u = 0``; the command is the firmware's law ``u = −K x`` saturated at
    ``±u_max``, evaluated on the host from the device's estimate.

    Parameters
    ----------
    estimator : FirmwareEstimator
        The estimator that talks to the device.
    arm : bool, default True
        Arm the device and apply its command; False: never arm, apply the host's law.
    K : array_like, shape (3,) or (1, 3), optional
        Gain on ``[θ, θ̇, φ̇]`` for ``arm=False`` (default the firmware's header).
    u_max : float, optional
        Saturation in V for ``arm=False`` (default the header's).
    """

    def __init__(
        self,
        estimator: FirmwareEstimator,
        *,
        arm: bool = True,
        K: np.ndarray | None = None,
        u_max: float | None = None,
    ) -> None:
        self.estimator = estimator
        self.arm = bool(arm)
        self._arm_pending = True
        if not self.arm:
            from poise.hardware.device import _default_gains

            dk, du = _default_gains()
            self.K = np.asarray(dk if K is None else K, dtype=np.float64).reshape(-1)
            self.u_max = float(du if u_max is None else u_max)

    def reset(self) -> None:
        """Arm the device at the next :meth:`step` (armed mode only)."""
        self._arm_pending = True

    def step(self, estimate: Array) -> float:
        """The command in V: the firmware's (ARM first if pending) or the host's law.

        Parameters
        ----------
        estimate : ndarray, shape (6,)
            :class:`FirmwareEstimator`'s output for this tick.

        Returns
        -------
        float

        Raises
        ------
        DeviceError
            ARM refused; or, estimation only, the device reports itself armed or ``u ≠ 0``.
        """
        if not self.arm:
            st = self.estimator.states[-1] if self.estimator.states else None
            if st is not None and (st.armed or st.u != 0.0):
                self.estimator.device.disarm()
                raise DeviceError(
                    f"estimation-only run, but the device reports armed={st.armed}, u={st.u} V"
                )
            x = estimate[[0, 1, 2]]
            u = -float(self.K @ x)
            return max(-self.u_max, min(self.u_max, u))
        if self._arm_pending:
            self.estimator.device.arm()
            self._arm_pending = False
        return float(estimate[SIL_NAMES.index("u")])


def run_sil(
    device: Device,
    *,
    tilt_deg: float = 3.0,
    duration: float = 4.0,
    seed: int = 0,
    mode: Mode | str = Mode.KALMAN,
    twin: object | None = None,
    arm: bool = True,
    on_measurement: Callable[[int, Array], None] | None = None,
):
    """The twin recovering from ``tilt_deg`` with the firmware as estimator and controller.

    Parameters
    ----------
    device : Device
        An open :class:`~poise.hardware.SimulatedDevice` or :class:`~poise.hardware.VirtualDevice`.
    tilt_deg : float, default 3.0
        Initial tilt in degrees (the body is held there for 1 s, the estimator running).
    duration : float, default 4.0
        Simulated time after the release in s.
    seed : int, default 0
        Sensor-noise seed.
    mode : {"kalman", "complementary"}
        Firmware estimator.
    twin : DigitalTwin, optional
        Default ``DigitalTwin()`` (the thesis prototype; its controller/estimator settings are
        not used).
    arm : bool, default True
        Arm the device and apply its command. False: estimation only — the device is never
        armed (its motor output stays 0, checked at every tick) and the firmware's law
        ``u = −K x`` (the header's gains) is evaluated on the host from its estimate: the way
        to run a real board in the loop without its motor.
    on_measurement : callable, optional
        ``on_measurement(k, measurement)`` before each SENSOR frame, with the raw twin
        measurement (:class:`FirmwareEstimator`); the hold's samples count too.

    Returns
    -------
    ClosedLoopTrajectory
        As :meth:`poise.sim.DigitalTwin.run`; ``estimate`` columns :data:`SIL_NAMES`,
        ``info["fallen"]`` and ``info["device_states"]`` (one :class:`DeviceState` per sensor
        sample).
    """
    from poise.sim.closed_loop import simulate_closed_loop
    from poise.sim.twin import DigitalTwin, recovery
    from poise.sim.twin_sensors import TwinSensors

    tw = DigitalTwin() if twin is None else twin
    assert isinstance(tw, DigitalTwin)
    scenario = recovery(tilt_deg, duration)
    sensors = TwinSensors(tw.sensor_spec, tw.preset.params.gravity)
    est = FirmwareEstimator(
        device, sensors.imu1, sensors.imu2,
        calibrated=tw.config.calibration == "calibrated", mode=mode,
        params=sil_params(tw.mu, tw.timing.sensor_dt), on_measurement=on_measurement,
    )  # fmt: skip
    ctrl = FirmwareController(est, arm=arm)
    x0 = np.zeros(tw.plant.n_states)
    x0[0] = scenario.tilt0
    fall = tw.preset.fall_angle
    traj = simulate_closed_loop(
        tw.plant, x0, scenario.duration, tw.timing, sensors, est, ctrl, seed=seed,
        arm_time=scenario.arm_time, hold=scenario.hold, actuator=tw.actuator,
        stop=lambda x: abs(x[0]) >= fall or not np.all(np.isfinite(x)),
    )  # fmt: skip
    traj.info.update(
        fallen=traj.stopped_early, scenario=scenario.name,
        controller="firmware-lqr" if arm else "host-lqr (firmware gains, device disarmed)",
        estimator=f"firmware-{Mode(est.mode).name.lower()}", seed=seed,
        device_states=est.states,
    )  # fmt: skip
    return traj
