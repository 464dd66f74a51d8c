"""The measurement experiment behind ``poise demo``.

A seeded synthetic motion (:func:`poise.sim.motion.synthetic_motion`) is measured by an
accelerometer, a magnetometer and a gyroscope with simple additive errors; attitude is then

1. measured from single samples — roll and pitch from the accelerometer (thesis 3.3–3.5),
   tilt-compensated yaw from the magnetometer (3.6–3.10), and the full TRIAD attitude; and
2. integrated from the gyroscope with every :class:`~poise.rotation.IntegrationMethod`
   (naive Euler increments 3.11, Euler-rate kinematics, DCM 3.19, quaternion 3.20 first order
   and exact), once from an ideal gyro and once from a noisy, biased one.

The sensor-error model here is deliberately simple (constant bias plus white noise); the full
error models and the digital twin of the prototype replace it when they land.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from poise.measure import attitude_from_accel_mag, roll_pitch_from_accel, yaw_from_mag
from poise.rotation import (
    Frame,
    IntegrationMethod,
    euler_from_quaternion,
    integrate_gyro,
    quat_distance,
)
from poise.sim.motion import Motion, MotionSpec, synthetic_motion

__all__ = ["SensorNoise", "ErrorRow", "DemoResult", "run_measurement_experiment"]

Array = NDArray[np.float64]

METHOD_LABELS = {
    IntegrationMethod.NAIVE_EULER: "naive Euler increments (3.11)",
    IntegrationMethod.EULER_RATES: "Euler-rate kinematics",
    IntegrationMethod.DCM: "DCM first order (3.19)",
    IntegrationMethod.QUATERNION_FIRST_ORDER: "quaternion first order (3.20)",
    IntegrationMethod.QUATERNION_EXACT: "quaternion exact (exp map)",
}


@dataclass(frozen=True)
class SensorNoise:
    """Additive sensor errors of the demo (standard deviations per sample, per axis).

    Attributes
    ----------
    gyr_noise : float
        Gyroscope white noise in rad/s (default 0.002 rad/s ≈ 0.11 °/s).
    gyr_bias : float
        Standard deviation of the constant gyro bias drawn per axis, rad/s (default 0.005).
    acc_noise : float
        Accelerometer white noise in m/s² (default 0.03).
    mag_noise : float
        Magnetometer white noise, unit of the field (default 0.3 µT).
    """

    gyr_noise: float = 0.002
    gyr_bias: float = 0.005
    acc_noise: float = 0.03
    mag_noise: float = 0.3


@dataclass(frozen=True)
class ErrorRow:
    """Errors of one estimate against the truth, in degrees.

    ``roll/pitch/yaw_rmse_deg`` are RMS Z-Y-X angle errors (wrapped to ±180°), ``total_*`` the
    rotation angle between estimate and truth; ``final_deg`` the total error at the end.
    """

    name: str
    roll_rmse_deg: float
    pitch_rmse_deg: float
    yaw_rmse_deg: float
    total_rmse_deg: float
    total_max_deg: float
    final_deg: float
    ns_per_sample: float = float("nan")


@dataclass
class DemoResult:
    """Everything ``poise demo`` prints and plots."""

    motion: Motion
    noise: SensorNoise
    seed: int
    single_sample: list[ErrorRow]
    gyro_ideal: list[ErrorRow]
    gyro_noisy: list[ErrorRow]
    series: dict[str, Array] = field(default_factory=dict)


def _wrap_deg(x: Array) -> Array:
    return np.degrees((x + np.pi) % (2 * np.pi) - np.pi)


def _errors(name: str, q_est: Array, q_true: Array, ns: float = float("nan")) -> ErrorRow:
    e_est = euler_from_quaternion(q_est, "ZYX", return_flags=True)[0]
    e_true = euler_from_quaternion(q_true, "ZYX", return_flags=True)[0]
    d = _wrap_deg(e_est - e_true)
    tot = np.degrees(quat_distance(q_est, q_true))
    rms = np.sqrt(np.mean(d**2, axis=0))
    return ErrorRow(
        name,
        roll_rmse_deg=float(rms[2]),
        pitch_rmse_deg=float(rms[1]),
        yaw_rmse_deg=float(rms[0]),
        total_rmse_deg=float(np.sqrt(np.mean(tot**2))),
        total_max_deg=float(tot.max()),
        final_deg=float(tot[-1]),
        ns_per_sample=ns,
    )


def _integrate_all(gyr: Array, dt: float, q0: Array, q_after: Array) -> tuple[list, dict]:
    rows, series = [], {}
    for method, label in METHOD_LABELS.items():
        integrate_gyro(gyr[:10], dt, q0, method=method)  # compile outside the timing
        t0 = time.perf_counter()
        q = integrate_gyro(gyr, dt, q0, method=method)
        ns = (time.perf_counter() - t0) / len(gyr) * 1e9
        rows.append(_errors(label, q, q_after, ns))
        series[method.value] = np.degrees(quat_distance(q, q_after))
    return rows, series


def run_measurement_experiment(
    spec: MotionSpec | None = None, noise: SensorNoise | None = None, seed: int = 0
) -> DemoResult:
    """Run the demo experiment: single-sample attitude and gyro integration, with errors.

    Parameters
    ----------
    spec : MotionSpec, optional
        The motion (default 60 s at 100 Hz).
    noise : SensorNoise, optional
        Sensor errors (defaults of :class:`SensorNoise`).
    seed : int, default 0
        Seeds the motion and the sensor errors; the same seed gives the same numbers.

    Returns
    -------
    DemoResult
    """
    spec = spec or MotionSpec()
    noise = noise or SensorNoise()
    motion = synthetic_motion(spec, seed)
    rng = np.random.default_rng([seed, 1])
    n = len(motion.t)

    acc = motion.acc + rng.normal(scale=noise.acc_noise, size=(n, 3))
    mag = motion.mag + rng.normal(scale=noise.mag_noise, size=(n, 3))
    decl = spec.declination
    q_triad = attitude_from_accel_mag(acc, mag, frame=Frame.ENU, declination=decl)
    rp = roll_pitch_from_accel(acc, frame=Frame.ENU)
    yaw = yaw_from_mag(mag, rp, frame=Frame.ENU, declination=decl)
    single = [_errors("accelerometer + magnetometer (TRIAD)", q_triad, motion.q)]
    true_e = motion.euler
    d_roll = _wrap_deg(rp[:, 0] - true_e[:, 2])
    d_pitch = _wrap_deg(rp[:, 1] - true_e[:, 1])
    d_yaw = _wrap_deg(yaw - true_e[:, 0])

    # Gyro sample k is held over [t_k, t_k+1]; the ideal gyro reports the rate at mid-step,
    # so every integrator's error is its own (plus the motion's coning within a step).
    mid = synthetic_motion(spec, seed, time_offset=0.5 * motion.dt)
    gyr_ideal = mid.gyr[:-1]
    bias = rng.normal(scale=noise.gyr_bias, size=3)
    gyr_noisy = gyr_ideal + bias + rng.normal(scale=noise.gyr_noise, size=gyr_ideal.shape)
    q_after = motion.q[1:]
    ideal_rows, ideal_series = _integrate_all(gyr_ideal, motion.dt, motion.q[0], q_after)
    noisy_rows, noisy_series = _integrate_all(gyr_noisy, motion.dt, motion.q[0], q_after)

    series: dict[str, Array] = {
        "t": motion.t,
        "roll_true_deg": np.degrees(true_e[:, 2]),
        "pitch_true_deg": np.degrees(true_e[:, 1]),
        "yaw_true_deg": _wrap_deg(true_e[:, 0]),
        "roll_acc_deg": np.degrees(rp[:, 0]),
        "pitch_acc_deg": np.degrees(rp[:, 1]),
        "yaw_mag_deg": np.degrees(yaw),
        "roll_err_deg": d_roll,
        "pitch_err_deg": d_pitch,
        "yaw_err_deg": d_yaw,
    }
    series.update({f"ideal/{k}": v for k, v in ideal_series.items()})
    series.update({f"noisy/{k}": v for k, v in noisy_series.items()})
    return DemoResult(motion, noise, seed, single, ideal_rows, noisy_rows, series)
