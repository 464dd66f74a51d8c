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
from poise.hardware.linkstats import LatencyHistogram
from poise.hardware.protocol import Mode

__all__ = ["record_sil", "link_snapshot", "sil_samples"]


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


def _mode(mode: Mode | str) -> Mode:
    return Mode[mode.upper().replace("-", "_")] if isinstance(mode, str) else Mode(mode)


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
        As :func:`~poise.hardware.sil.run_sil`; with ``realtime``, ``info["loop_lateness"]``
        is the histogram (:meth:`~poise.hardware.LatencyHistogram.as_dict`) of how late each
        SENSOR frame left against its schedule.
    """
    from poise.hardware.sil import run_sil
    from poise.sim.twin import DigitalTwin, recovery
    from poise.sim.twin_sensors import TwinSensors

    tw = DigitalTwin() if twin is None else twin
    scenario = recovery(tilt_deg, duration)
    sensors = TwinSensors(tw.sensor_spec, tw.preset.params.gravity)  # for the calibration note
    dt = tw.timing.sensor_dt
    recorder.note("sil", {
        "scenario": scenario.name, "tilt_deg": tilt_deg, "duration_s": duration, "seed": seed,
        "mode": _mode(mode).name.lower(),
        "arm": arm, "realtime": realtime, "sensor_dt": dt, "mu": tw.mu,
        "imu_records": "raw twin measurements (before the host's calibration)",
        "calibration": {
            name: {"bias": m.bias, "scale": m.scale}
            for name, m in (("acc", sensors.imu1.acc), ("acc2", sensors.imu2.acc),
                            ("gyr", sensors.imu1.gyr))
        },
    })  # fmt: skip
    if realtime:  # compile the plant's kernel now, not at the release (a 0.5 s stall)
        from poise.plants.integrate import _stepper

        _stepper(tw.plant)(np.zeros(tw.plant.n_states), 0.0, dt, 1)
    t0 = math.nan
    late = LatencyHistogram()

    def record(k: int, m: np.ndarray) -> None:
        nonlocal t0
        if realtime:  # sample k no earlier than k dt of wall time after the first
            now = time.monotonic()
            if k == 0 or math.isnan(t0):
                t0 = now
            delay = t0 + k * dt - now
            if delay > 0:
                time.sleep(delay)
            late.add(max(0.0, -delay))
        recorder.imu(t_sample=k * dt, acc=m[0:3], acc2=m[3:6], gyr=m[6:9], wheel_speed=m[9])
        if on_sample is not None:
            on_sample(k + 1)

    traj = run_sil(
        device, tilt_deg=tilt_deg, duration=duration, seed=seed, mode=mode, twin=tw, arm=arm,
        on_measurement=record,
    )  # fmt: skip
    if realtime:
        traj.info["loop_lateness"] = late.as_dict()
    return traj
