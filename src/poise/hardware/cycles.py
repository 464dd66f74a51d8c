"""Cycle cost of the firmware's steps, from the Timer1 counts its STATE frames report.

The firmware times the dual-accelerometer angle (5.5), the filter step and the control step
with Timer1 at the CPU clock (one count per cycle, ``firmware/PROTOCOL.md``).
:func:`measure_cycles` feeds a device the twin's raw sensor samples of an LQR recovery
(:func:`twin_sensor_samples`), once per estimator, and collects the counts;
:func:`format_cycle_report` prints them beside the thesis's Kalman/complementary running-time
ratio (3.24, Fig. 29, Arduino UNO). On simavr the counts are exact; a real board reports the
same; a :class:`~poise.hardware.VirtualDevice` reports zeros.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from poise.errors import InputShapeError
from poise.hardware.device import Device

__all__ = [
    "F_CPU",
    "THESIS_RATIO",
    "StepCycles",
    "CycleReport",
    "twin_sensor_samples",
    "measure_cycles",
    "format_cycle_report",
]

#: The ATmega328P's clock on the Arduino UNO, Hz.
F_CPU = 16e6
#: Thesis Fig. 29: Kalman filter / complementary filter running time on the Arduino.
THESIS_RATIO = 3.24


@dataclass(frozen=True)
class StepCycles:
    """CPU cycles of one firmware step over a run.

    Attributes
    ----------
    name : str
    mean : float
    min, max : int
    n : int
        Samples counted.
    """

    name: str
    mean: float
    min: int
    max: int
    n: int

    @property
    def mean_us(self) -> float:
        """Mean time in µs at :data:`F_CPU`."""
        return self.mean / F_CPU * 1e6


@dataclass(frozen=True)
class CycleReport:
    """Cycle counts of the firmware's steps, and the host's frame rate.

    Attributes
    ----------
    steps : dict of str to StepCycles
        ``"angle"`` (dual-accelerometer tilt), ``"kalman"``, ``"complementary"``,
        ``"kalman_ss"`` (filter steps; the last the Kalman filter with its steady-state
        gain), ``"control"`` (LQR and saturation).
    frames_per_s : dict of str to float
        SENSOR frames per second of wall time through the device, per estimator.
    dt : float
        Sample period of the samples in s (for the share of the period a cycle takes).
    """

    steps: dict[str, StepCycles]
    frames_per_s: dict[str, float]
    dt: float = 0.01

    @property
    def measured(self) -> bool:
        """Whether the device reported cycle counts (a virtual device reports zeros)."""
        return any(s.max > 0 for s in self.steps.values())

    @property
    def filter_ratio(self) -> float:
        """Kalman / complementary, filter step only (NaN without counts)."""
        k, c = self.steps["kalman"].mean, self.steps["complementary"].mean
        return k / c if c > 0 else float("nan")

    @property
    def steady_state_ratio(self) -> float:
        """Steady-state Kalman / complementary, filter step only (NaN without counts)."""
        k, c = self.steps["kalman_ss"].mean, self.steps["complementary"].mean
        return k / c if c > 0 else float("nan")

    @property
    def ratio_with_angle(self) -> float:
        """Kalman / complementary including the angle step (NaN without counts)."""
        a = self.steps["angle"].mean
        k, c = self.steps["kalman"].mean, self.steps["complementary"].mean
        return (a + k) / (a + c) if a + c > 0 else float("nan")

    @property
    def kalman_cycle(self) -> float:
        """Mean cycles of a whole Kalman cycle: angle + filter + control."""
        return self.steps["angle"].mean + self.steps["kalman"].mean + self.steps["control"].mean


def twin_sensor_samples(duration: float = 4.0, seed: int = 0) -> np.ndarray:
    """Raw twin sensor samples (100 Hz) of an LQR recovery from 3°, as SENSOR frame columns.

    Parameters
    ----------
    duration : float, default 4.0
        Run length after the release in s (the 1 s hold comes first).
    seed : int, default 0
        Sensor-noise seed.

    Returns
    -------
    ndarray, shape (N, 6)
        gyro y (rad/s), acc1 x, acc1 z, acc2 x, acc2 z (m/s²), encoder wheel speed (rad/s);
        uncalibrated (the thesis's gyro bias and scale errors included).
    """
    from poise.sim.twin import DigitalTwin, TwinConfig, recovery

    traj = DigitalTwin(TwinConfig(calibration="raw")).run(recovery(3.0, duration), seed=seed)
    m = traj.measurements
    return np.column_stack([m[:, 7], m[:, 0], m[:, 2], m[:, 3], m[:, 5], m[:, 9]])


def _stats(name: str, values: list[int]) -> StepCycles:
    a = np.asarray(values, dtype=float)
    return StepCycles(name, float(a.mean()), int(a.min()), int(a.max()), int(a.size))


def measure_cycles(
    device: Device, samples: ArrayLike, *, dt: float = 0.01, arm: bool = False
) -> CycleReport:
    """Run ``samples`` through ``device`` with each estimator and collect the cycle counts.

    For each mode: RESET, SET_MODE, one sample to initialise the estimator, then the rest
    (the counts of the initialising sample are left out). The control step runs whether or
    not the device is armed, so arming does not change the counts.

    Parameters
    ----------
    device : Device
        An open device (its parameters are left as they are).
    samples : array_like, shape (N, 6)
        SENSOR columns (:func:`twin_sensor_samples`), N ≥ 2.
    dt : float, default 0.01
        Their sample period in s.
    arm : bool, default False
        Arm after the first sample (never do this with a real board's motor connected).

    Returns
    -------
    CycleReport

    Raises
    ------
    InputShapeError
        ``samples`` not of shape (N ≥ 2, 6).
    """
    arr = np.asarray(samples, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 6 or arr.shape[0] < 2:
        raise InputShapeError(f"samples must have shape (N >= 2, 6); got {arr.shape}")
    steps: dict[str, StepCycles] = {}
    rate: dict[str, float] = {}
    for mode in ("kalman", "complementary", "kalman_ss"):
        device.reset()
        device.set_mode(mode)
        device.sensor(arr[0])
        if arm:
            device.arm()
        t0 = time.perf_counter()
        states = device.run(arr[1:])
        rate[mode] = (len(arr) - 1) / max(time.perf_counter() - t0, 1e-9)
        name = "steady-state Kalman" if mode == "kalman_ss" else mode
        steps[mode] = _stats(f"{name} filter", [s.cycles_filter for s in states])
        if mode == "kalman":
            steps["angle"] = _stats("dual-accel angle (5.5)", [s.cycles_angle for s in states])
            steps["control"] = _stats("LQR u = -Kx, saturation", [s.cycles_control for s in states])
    if arm:
        device.disarm()
    order = ("angle", "kalman", "complementary", "kalman_ss", "control")
    return CycleReport({k: steps[k] for k in order}, rate, dt)


def format_cycle_report(report: CycleReport) -> str:
    """The report as a table with the Kalman/complementary ratios and the thesis's.

    Parameters
    ----------
    report : CycleReport
        From :func:`measure_cycles`.

    Returns
    -------
    str
        Several lines, no trailing newline.
    """
    lines = [f"{'step':<26}{'cycles mean':>12}{'min':>8}{'max':>8}{'us mean':>10}"]
    for s in report.steps.values():
        lines.append(f"{s.name:<26}{s.mean:>12.1f}{s.min:>8d}{s.max:>8d}{s.mean_us:>10.1f}")
    if not report.measured:
        lines.append("\n(the device reports no cycle counts: a virtual device)")
        return "\n".join(lines)
    total = report.kalman_cycle
    lines += [
        "",
        f"Kalman / complementary, filter step only:          {report.filter_ratio:6.2f}",
        f"Kalman / complementary, angle (5.5) + filter step: {report.ratio_with_angle:6.2f}",
        f"steady-state Kalman / complementary, filter step:  {report.steady_state_ratio:6.2f}",
        f"thesis (Fig. 29, Arduino UNO):                     {THESIS_RATIO:6.2f}",
        "",
        f"whole Kalman cycle (angle + filter + LQR): {total:.0f} cycles = "
        f"{total / F_CPU * 1e6:.0f} us, {100 * total / F_CPU / report.dt:.1f} % of the "
        f"{report.dt * 1e3:g} ms period",
    ]
    for mode, fps in report.frames_per_s.items():
        lines.append(
            f"host: {mode}: {fps:,.0f} frames/s through the device "
            f"({fps * report.dt:.1f}x real time)"
        )
    return "\n".join(lines)
