"""The experiments behind ``poise demo``: the digital twin's comparisons, and measurement.

:func:`run_twin_demo` runs the digital twin of the prototype
(:class:`poise.sim.twin.DigitalTwin`): PID against LQR (recovery from a tilt and a tap, over
several noise seeds, with the capture regions) and the estimators in the loop
(:mod:`poise.sim.comparison`).

:func:`run_measurement_experiment` is the measurement experiment on a 3-D motion: a seeded
synthetic motion (:func:`poise.sensors.motion.synthetic_motion`) is measured by an accelerometer,
a magnetometer and a gyroscope with simple additive errors; attitude is then

1. measured from single samples — roll and pitch from the accelerometer (thesis 3.3–3.5),
   tilt-compensated yaw from the magnetometer (3.6–3.10), and the full TRIAD attitude; and
2. integrated from the gyroscope with every :class:`~poise.rotation.IntegrationMethod`
   (naive Euler increments 3.11, Euler-rate kinematics, DCM 3.19, quaternion 3.20 first order
   and exact), once from an ideal gyro and once from a noisy, biased one.

The sensor-error model of that experiment is deliberately simple (constant bias plus white
noise): it isolates the measurement and integration formulas; the twin uses the full models.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from poise.control.capture import physical_limit
from poise.measure import attitude_from_accel_mag, roll_pitch_from_accel, yaw_from_mag
from poise.rotation import (
    Frame,
    IntegrationMethod,
    euler_from_quaternion,
    integrate_gyro,
    quat_distance,
)
from poise.sensors.motion import Motion, MotionSpec, synthetic_motion
from poise.sim.closed_loop import ClosedLoopTrajectory
from poise.sim.comparison import Summary, compare_controllers, compare_estimators
from poise.sim.twin import DigitalTwin, Scenario, TwinConfig, recovery, tap

__all__ = [
    "SensorNoise",
    "ErrorRow",
    "DemoResult",
    "run_measurement_experiment",
    "TwinDemoResult",
    "run_twin_demo",
]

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


@dataclass
class TwinDemoResult:
    """Everything the twin part of ``poise demo`` prints and plots.

    Attributes
    ----------
    description : dict
        :meth:`DigitalTwin.describe`.
    scenarios : list of Scenario
    seeds : list of int
    controllers : list of Summary
        PID and LQR per scenario (capture region on each controller's first row).
    estimators : list of Summary
        Kalman, complementary and adaptive filters in the loop (LQR, first scenario).
    runs : dict
        ``"controller/scenario"`` and ``"estimator:name"`` → the seed-0 trajectory.
    """

    description: dict
    scenarios: list[Scenario]
    seeds: list[int]
    controllers: list[Summary]
    estimators: list[Summary]
    runs: dict[str, ClosedLoopTrajectory]


def run_twin_demo(
    *,
    seed: int = 0,
    n_seeds: int = 5,
    duration: float = 4.0,
    imu_rate_hz: float = 100.0,
    tilt_deg: float = 3.0,
    tap_impulse: float = 2e-3,
    estimator: str = "kalman",
    capture: bool = True,
    capture_resolution_deg: float = 0.1,
    progress: Callable[[int, int, str], None] | None = None,
) -> TwinDemoResult:
    """PID vs LQR and the estimators in the loop, on the twin of the thesis prototype.

    Parameters
    ----------
    seed : int, default 0
        First noise seed; the runs use ``seed, seed + 1, …, seed + n_seeds − 1``.
    n_seeds : int, default 5
    duration : float, default 4
        Simulated time of each run in s.
    imu_rate_hz : float, default 100
        IMU rate (an integer multiple of the 100 Hz control rate).
    tilt_deg : float, default 3
        Initial tilt of the recovery scenario in degrees.
    tap_impulse : float, default 2e-3
        Impulse of the tap scenario in N·m·s (Δθ̇ = P/J = 0.72 rad/s on the thesis plant).
    estimator : str, default "kalman"
        Estimator used in the controller comparison.
    capture : bool, default True
        Compute each controller's capture region.
    capture_resolution_deg : float, default 0.1
    progress : callable, optional
        ``progress(done, total, label)`` after each twin run and capture search.
    """
    if n_seeds < 1:
        raise ValueError(f"n_seeds must be >= 1; got {n_seeds}")
    twin = DigitalTwin(TwinConfig(imu_rate_hz=imu_rate_hz, estimator=estimator))
    seeds = [seed + i for i in range(n_seeds)]
    scenarios = [recovery(tilt_deg, duration), tap(tap_impulse, 0.5, duration)]
    n_ctrl, n_est = 2, 3  # compare_controllers' and compare_estimators' defaults
    total = n_ctrl * (len(scenarios) * n_seeds + int(capture)) + n_est * n_seeds
    done = [0]

    def step(label: str) -> None:
        done[0] += 1
        if progress is not None:
            progress(done[0], total, label)

    ctrl, ctrl_runs = compare_controllers(
        twin,
        scenarios,
        seeds,
        capture=capture,
        capture_resolution_deg=capture_resolution_deg,
        step=step,
    )
    est, est_runs = compare_estimators(twin, scenarios[0], seeds, step=step)
    runs = {k: v[0] for k, v in ctrl_runs.items()}
    runs.update({f"estimator:{k}": v[0] for k, v in est_runs.items()})
    desc = twin.describe()
    lim = physical_limit(twin.plant, fall_angle=twin.preset.fall_angle)
    desc["physical_limit_deg"] = lim.angle_deg
    return TwinDemoResult(desc, scenarios, seeds, ctrl, est, runs)
