"""A run's sensor samples as an :class:`~poise.io.ImuRecording` (private; the rules are in
:mod:`poise.io.run_timeline`'s docstring)."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from poise.io.run_timeline import DEFAULT_DT

if TYPE_CHECKING:
    from poise.io.recording import ImuRecording
    from poise.io.run_timeline import Run

__all__ = ["imu_recording", "sensor_recording", "default_dt"]


def _source(run: Run, samples: str, rec: ImuRecording) -> dict[str, Any]:
    return {
        **rec.source,
        "format": "poise-run",
        "path": str(run.path),
        "samples": samples,
        "device": run.meta.get("device"),
        "dropped_bytes": run.summary.dropped_bytes,
    }


def imu_recording(run: Run, rate_hz: float | None) -> ImuRecording:
    """The run's IMU records as a recording.

    Parameters
    ----------
    run : Run
        A decoded run file.
    rate_hz : float or None
        Override the sample rate in Hz (samples at ``k / rate_hz``).
    """
    from poise.io.frames import from_arrays

    im = run.imu
    ts = im.t_sample
    timed = rate_hz is None and bool(np.all(np.isfinite(ts))) and np.all(np.diff(ts) > 0)
    dt = run.sensor.dt[0] if len(run.sensor) else default_dt(run)
    rec = from_arrays(
        gyr=im.sensors.get("gyr"), acc=im.sensors.get("acc"), mag=im.sensors.get("mag"),
        gyr2=im.sensors.get("gyr2"), acc2=im.sensors.get("acc2"), mag2=im.sensors.get("mag2"),
        t=(ts - ts[0]) if timed else None,
        rate_hz=rate_hz if rate_hz is not None else (None if timed else 1.0 / dt),
        name=str(run.path),
    )  # fmt: skip
    src = _source(run, "imu-records", rec)
    src["imu_calibrated"] = run.meta.get("imu_calibrated")
    return replace(
        rec, source=src, extra={"host_t_s": im.t.copy(), "wheel_speed_rad_s": im.wheel_speed}
    )


def sensor_recording(run: Run, rate_hz: float | None) -> ImuRecording:
    """The run's SENSOR frames as a recording.

    Parameters
    ----------
    run : Run
        A decoded run file.
    rate_hz : float or None
        Override the sample rate in Hz (samples at ``k / rate_hz``).
    """
    from poise.io.frames import from_arrays

    v, n = run.sensor.values, len(run.sensor)
    z = np.zeros(n)
    dt = run.sensor.dt
    uniform = rate_hz is not None or bool(np.all(dt == dt[0]))
    t = None if uniform else np.concatenate([[0.0], np.cumsum(dt[1:])])
    rec = from_arrays(
        gyr=np.column_stack([z, v[:, 0], z]),
        acc=np.column_stack([v[:, 1], z, v[:, 2]]),
        acc2=np.column_stack([v[:, 3], z, v[:, 4]]),
        t=t,
        rate_hz=rate_hz if rate_hz is not None else (1.0 / dt[0] if uniform else None),
        name=str(run.path),
    )
    src = _source(run, "sensor-frames", rec)
    src["missing_axes"] = (
        "gyr x, z and acc/acc2 y are 0: a SENSOR frame carries only the pivot-axis rate and "
        "the accelerometers' x/z (planar rig)"
    )
    src["time_base"] = "sample index x the device dt (host send times in extra['host_t_s'])"
    return replace(
        rec,
        source=src,
        extra={"host_t_s": run.sensor.t.copy(), "wheel_speed_rad_s": v[:, 5].copy()},
    )


def default_dt(run: Run) -> float:
    """The header's ``params['dt']`` in s, else :data:`DEFAULT_DT`.

    Parameters
    ----------
    run : Run
        A decoded run file.
    """
    p = run.meta.get("params")
    if isinstance(p, dict) and isinstance(p.get("dt"), int | float) and p["dt"] > 0:
        return float(p["dt"])
    return DEFAULT_DT
