"""Recording a device session into a run file (:class:`poise.io.run_file.Recorder`).

:func:`record_sil` runs the software-in-the-loop recovery of :func:`poise.hardware.sil.run_sil`
with a recorder attached to the device: every frame goes into the file through the device's
tap, and each raw twin measurement (3-axis accelerometers of both IMUs, the gyro, the wheel
encoder — before the host's calibration) as an IMU record, so ``poise calibrate`` can be run
on the recording. ``realtime`` paces the SENSOR frames at the sensor period on the wall clock,
as a board in the loop would see them. :func:`link_snapshot` is the link's counters and
latency histogram as a note.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from poise.hardware.base import Device
from poise.hardware.protocol import Mode
from poise.hardware.sil import FirmwareController, FirmwareEstimator, sil_params

__all__ = ["RecordingEstimator", "record_sil", "link_snapshot", "sil_samples"]


def link_snapshot(device: Device) -> dict[str, Any]:
    """The device's link counters and latency histogram (empty where it has none).

    Parameters
    ----------
    device : Device
        An open device.

    Returns
    -------
    dict
        ``{"stats": {...}, "latency": {...}}`` (JSON-ready).
    """
    out: dict[str, Any] = {}
    for name in ("stats", "latency"):
        obj = getattr(device, name, None)
        if obj is not None and hasattr(obj, "as_dict"):
            out[name] = obj.as_dict()
    return out


class RecordingEstimator(FirmwareEstimator):
    """:class:`~poise.hardware.sil.FirmwareEstimator` that records each raw measurement.

    Parameters
    ----------
    *args
        As :class:`~poise.hardware.sil.FirmwareEstimator` (device, imu1, imu2).
    recorder : Recorder
        Where the IMU records go (``recorder.imu(...)``).
    dt : float
        Sensor period in s (the IMU records' ``t_sample`` is ``k dt``).
    realtime : bool, default False
        Send sample ``k`` no earlier than ``k dt`` s of wall time after the first.
    on_sample : callable, optional
        ``on_sample(k)`` after each sample (progress).
    **kwargs
        As :class:`~poise.hardware.sil.FirmwareEstimator` (calibrated, mode, params).
    """

    def __init__(
        self,
        *args: Any,
        recorder: Any,
        dt: float,
        realtime: bool = False,
        on_sample: Callable[[int], None] | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(*args, **kwargs)
        self.recorder = recorder
        self.dt = float(dt)
        self.realtime = bool(realtime)
        self.on_sample = on_sample
        self._k = 0
        self._t0 = math.nan

    def reset(self) -> None:
        """As the base class; the sample count and the pacing clock restart."""
        super().reset()
        self._k = 0
        self._t0 = math.nan

    def step(self, measurement: Any) -> np.ndarray:
        """Record the raw measurement, pace (``realtime``), then the device's estimate.

        Parameters
        ----------
        measurement : array_like, shape (10,)
            ``[acc1 (3), acc2 (3), gyr (3)]`` (m/s², rad/s) and the encoder speed (rad/s).

        Returns
        -------
        ndarray, shape (6,)
            As :meth:`FirmwareEstimator.step`.
        """
        m = np.asarray(measurement, dtype=np.float64)
        if self.realtime:
            now = time.monotonic()
            if math.isnan(self._t0):
                self._t0 = now
            delay = self._t0 + self._k * self.dt - now
            if delay > 0:
                time.sleep(delay)
        self.recorder.imu(
            t_sample=self._k * self.dt, acc=m[0:3], acc2=m[3:6], gyr=m[6:9], wheel_speed=m[9]
        )
        self._k += 1
        out = super().step(m)
        if self.on_sample is not None:
            self.on_sample(self._k)
        return out


def sil_samples(duration: float, twin: Any | None = None) -> int:
    """SENSOR frames :func:`record_sil` sends for ``duration`` s after the 1 s hold.

    Parameters
    ----------
    duration : float
        Simulated time after the release in s.
    twin : DigitalTwin, optional
        Default ``DigitalTwin()``.
    """
    from poise.sim.twin import DigitalTwin, recovery

    tw = DigitalTwin() if twin is None else twin
    sc = recovery(3.0, duration)
    dt = tw.timing.sensor_dt
    return int(round(sc.hold / dt)) + int(round(sc.duration / dt)) + 1


def record_sil(
    device: Device,
    recorder: Any,
    *,
    tilt_deg: float = 3.0,
    duration: float = 4.0,
    seed: int = 0,
    mode: Mode | str = Mode.KALMAN,
    arm: bool = True,
    realtime: bool = False,
    twin: Any | None = None,
    on_sample: Callable[[int], None] | None = None,
):
    """:func:`poise.hardware.sil.run_sil` with the raw measurements recorded (and paced).

    Parameters
    ----------
    device : Device
        An open device; the recorder should be attached to it (its frames are the link's).
    recorder : Recorder
        Receives the IMU records and a ``"sil"`` note (settings, the twin's calibration).
    tilt_deg : float, default 3.0
        Initial tilt in degrees (held 1 s, then released).
    duration : float, default 4.0
        Simulated time after the release in s.
    seed : int, default 0
        Sensor-noise seed.
    mode : {"kalman", "complementary"}
        Firmware estimator.
    arm : bool, default True
        Arm the device and apply its command; False: estimation only (never armed).
    realtime : bool, default False
        Pace the SENSOR frames at the sensor period on the wall clock.
    twin : DigitalTwin, optional
        Default ``DigitalTwin()``.
    on_sample : callable, optional
        ``on_sample(k)`` after each of the SENSOR frames.

    Returns
    -------
    ClosedLoopTrajectory
        As :func:`~poise.hardware.sil.run_sil`.
    """
    from poise.sim.closed_loop import simulate_closed_loop
    from poise.sim.twin import DigitalTwin, recovery
    from poise.sim.twin_sensors import TwinSensors

    tw = DigitalTwin() if twin is None else twin
    scenario = recovery(tilt_deg, duration)
    sensors = TwinSensors(tw.sensor_spec, tw.preset.params.gravity)
    dt = tw.timing.sensor_dt
    est = RecordingEstimator(
        device, sensors.imu1, sensors.imu2, recorder=recorder, dt=dt, realtime=realtime,
        on_sample=on_sample, calibrated=tw.config.calibration == "calibrated", mode=mode,
        params=sil_params(tw.mu, dt),
    )  # fmt: skip
    recorder.note("sil", {
        "scenario": scenario.name, "tilt_deg": tilt_deg, "duration_s": duration, "seed": seed,
        "mode": Mode[mode.upper()].name.lower() if isinstance(mode, str) else Mode(mode).name,
        "arm": arm, "realtime": realtime, "sensor_dt": dt, "mu": tw.mu,
        "imu_records": "raw twin measurements (before the host's calibration)",
        "calibration": {
            name: {"bias": m.bias, "scale": m.scale}
            for name, m in (("acc", sensors.imu1.acc), ("acc2", sensors.imu2.acc),
                            ("gyr", sensors.imu1.gyr))
        },
    })  # fmt: skip
    ctrl = FirmwareController(est, arm=arm)
    if realtime:  # compile the plant's kernel now, not at the release (a 0.5 s stall)
        from poise.plants.integrate import _stepper

        _stepper(tw.plant)(np.zeros(tw.plant.n_states), 0.0, dt, 1)
    x0 = np.zeros(tw.plant.n_states)
    x0[0] = scenario.tilt0
    fall = tw.preset.fall_angle
    traj = simulate_closed_loop(
        tw.plant, x0, scenario.duration, tw.timing, sensors, est, ctrl, seed=seed,
        arm_time=scenario.arm_time, hold=scenario.hold, actuator=tw.actuator,
        stop=lambda x: abs(x[0]) >= fall or not np.all(np.isfinite(x)),
    )  # fmt: skip
    traj.info.update(
        fallen=traj.stopped_early, scenario=scenario.name, seed=seed, device_states=est.states,
        controller="firmware-lqr" if arm else "host-lqr (firmware gains, device disarmed)",
        estimator=f"firmware-{Mode(est.mode).name.lower()}",
    )  # fmt: skip
    return traj
