"""Firmware in the loop: the twin's plant driven by the firmware as it runs on the board.

:func:`run_fil` runs the digital twin's nonlinear plant (:mod:`poise.sim.twin`) in lock step
with the unchanged firmware in **standalone** mode on a simulated ATmega328P
(:class:`~poise.hardware.fil_device.FilDevice`): every sensor period the twin's IMU readings
at the plant's state (its sensor model: bias, scale, noise, lever arms,
:class:`poise.sim.twin_sensors.TwinSensors`) go into the two MPU-6050 models as raw register
values at the ranges the firmware configured, which the firmware reads over simulated I²C on
its own timer tick; the wheel angle goes out as quadrature edges on its pin-change pins; and
the plant is driven by the H-bridge voltage read back from Timer2's duty and the direction
pin, ``±duty/255 · u_max``, updated ``substeps`` times per period (so the command reaches
the plant within a quarter period of the firmware setting it). The firmware's calibration
header must match the twin's sensors: :func:`build_fil_firmware` writes it
(:func:`poise.hardware.calib_header.twin_calibration`). Everything is seeded and simulated
time passes only in the loop, so a run is deterministic.

Faults (:class:`FilFault`) are injected at a time: ``"nack"`` (an IMU ignores its address for
some transfers), ``"stuck"`` (a slave holds SDA low: no address is acknowledged and the SDA
pin reads low until the firmware's 9-clock bus recovery frees it, or never), ``"dead"`` (an
IMU stops answering), ``"encoder_noise"`` (pulses on channel A between real edges).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from poise.hardware.build import FirmwareBuild, build_firmware
from poise.hardware.fil_device import FilDevice, period_cycles
from poise.hardware.protocol import (
    DeviceErrorReport,
    ErrorCode,
    KalmanGain,
    Mode,
    MsgType,
    Telemetry,
    encode_frame,
)

__all__ = ["FAULT_KINDS", "FilFault", "FilRun", "build_fil_firmware", "run_fil"]

Array = NDArray[np.float64]

#: What :class:`FilFault` can inject.
FAULT_KINDS = ("nack", "stuck", "dead", "encoder_noise")


@dataclass(frozen=True)
class FilFault:
    """A fault injected into the simulated hardware.

    Attributes
    ----------
    kind : str
        One of :data:`FAULT_KINDS`.
    at : float
        Time in s after the release (the hold comes before 0).
    imu : int, default 0
        IMU index (0: at d1, address 0x68; 1: at d2, 0x69) for ``nack`` and ``dead``.
    count : int, default 1000
        ``nack``: transfers not acknowledged; ``stuck``: SCL clocks before SDA is released
        (0: never); ``encoder_noise``: noise pulses per period, for the rest of the run.
    """

    kind: str
    at: float
    imu: int = 0
    count: int = 1000

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ValueError(f"fault kind must be one of {FAULT_KINDS}; got {self.kind!r}")
        if not (math.isfinite(self.at) and self.imu in (0, 1) and self.count >= 0):
            raise ValueError(f"bad fault {self!r}: finite time, imu 0 or 1, count >= 0")


@dataclass
class FilRun:
    """A firmware-in-the-loop run.

    Attributes
    ----------
    trajectory : ClosedLoopTrajectory
        Per period: the twin's true state, the voltage applied (from the PWM), armed and the
        estimate from the last TELEMETRY frame (columns of :data:`poise.hardware.sil.SIL_NAMES`).
    telemetry : list of Telemetry
        Every TELEMETRY frame, in order.
    errors : list of DeviceErrorReport
        Every ERROR frame the firmware sent (faults are unsolicited, tag 0).
    pwm_hz : float
        PWM frequency read from Timer2's configuration.
    imu_reads : tuple of int
        Burst reads of each IMU's sample registers over the run.
    encoder_edges : int
        The encoder's final count (edges net of direction).
    noise_pulses : int
        Encoder noise pulses driven.
    encoder_at_tick : ndarray of int
        The count the encoder's pins showed at each period's tick (hold included), to
        compare with the firmware's :attr:`Telemetry.encoder_count`.
    profile : dict of str to (int, int)
        ``symbol -> (cycles, entries)`` for the ``profile`` argument of :func:`run_fil`, and
        ``"periods"`` (the periods counted, 0).
    """

    trajectory: object
    telemetry: list[Telemetry] = field(default_factory=list)
    errors: list[DeviceErrorReport] = field(default_factory=list)
    pwm_hz: float = 0.0
    imu_reads: tuple[int, int] = (0, 0)
    encoder_edges: int = 0
    noise_pulses: int = 0
    encoder_at_tick: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    profile: dict[str, tuple[int, int]] = field(default_factory=dict)

    @property
    def error_codes(self) -> list[ErrorCode]:
        """The codes of :attr:`errors`, in order."""
        return [e.code for e in self.errors]


def build_fil_firmware(build_dir: str | Path, twin: object | None = None) -> FirmwareBuild:
    """Build the firmware with the calibration of the twin's IMUs (``calib.h``).

    Parameters
    ----------
    build_dir : str or Path
        Output directory; the header goes into ``build_dir/calib``.
    twin : DigitalTwin, optional
        Default ``DigitalTwin()`` (its sensors ``"calibrated"``: the thesis's errors, which
        the firmware's driver removes with these constants).

    Returns
    -------
    FirmwareBuild
    """
    from poise.hardware.calib_header import calib_header, twin_calibration
    from poise.sim.twin import DigitalTwin

    tw = DigitalTwin() if twin is None else twin
    c1, c2 = twin_calibration(tw)
    cdir = Path(build_dir) / "calib"
    cdir.mkdir(parents=True, exist_ok=True)
    text = calib_header(c1, c2, source="the digital twin's IMU error models")
    path = cdir / "calib.h"
    if not path.is_file() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")
    return build_firmware(build_dir, calib_dir=cdir)


def _apply_fault(dev: FilDevice, f: FilFault) -> None:
    if f.kind == "nack":
        dev.imu_fault(f.imu, nack_next=f.count)
    elif f.kind == "dead":
        dev.imu_fault(f.imu, present=False)
    elif f.kind == "stuck":
        dev.sda_stuck(True, f.count)


def run_fil(
    build: FirmwareBuild,
    *,
    tilt_deg: float = 3.0,
    duration: float = 4.0,
    seed: int = 0,
    mode: Mode | str = Mode.KALMAN,
    twin: object | None = None,
    faults: tuple[FilFault, ...] = (),
    substeps: int = 4,
    arm: bool = True,
    telemetry_div: int = 1,
    hold: float = 1.0,
    profile: tuple[str, ...] = (),
) -> FilRun:
    """The twin recovering from ``tilt_deg`` under the firmware in standalone mode.

    Parameters
    ----------
    build : FirmwareBuild
        From :func:`build_fil_firmware` (its ``calib.h`` must be the twin's).
    tilt_deg : float, default 3.0
        Initial tilt in degrees; the body is held there for the scenario's 1 s first.
    duration : float, default 4.0
        Simulated time after the release in s.
    seed : int, default 0
        Sensor-noise and encoder-phase seed.
    mode : {"kalman", "complementary", "kalman_ss"}
        The firmware's estimator.
    twin : DigitalTwin, optional
        Default ``DigitalTwin()``.
    faults : tuple of FilFault
        Injected faults.
    substeps : int, default 4
        Plant integration steps (and PWM reads) per sensor period, ≥ 1.
    arm : bool, default True
        Send ARM at the release.
    telemetry_div : int, default 1
        A TELEMETRY frame every ``telemetry_div`` loop steps (1 … 255); between them the
        trajectory's estimate columns hold the last one.
    hold : float, default 1.0
        Time in s the body is held at the tilt before the release (the estimator converges).
    profile : tuple of str, optional
        Up to 4 firmware functions (ELF symbols, e.g. ``"__vector_5"`` the encoder interrupt)
        whose cycles are counted from the release on (:attr:`FilRun.profile`); ``"*"`` counts
        the whole program (the CPU's busy cycles; time asleep is not counted).

    Returns
    -------
    FilRun

    Raises
    ------
    DeviceError
        The firmware refused its configuration, or ARM.
    """
    from poise.hardware.sil import SIL_NAMES, sil_params
    from poise.plants.integrate import _stepper
    from poise.sim.closed_loop import ClosedLoopTrajectory
    from poise.sim.twin import DigitalTwin, recovery
    from poise.sim.twin_sensors import TwinSensors

    if not (isinstance(substeps, int) and substeps >= 1):
        raise ValueError(f"substeps must be an integer >= 1; got {substeps!r}")
    if len(profile) > 4:
        raise ValueError(f"at most 4 functions can be profiled; got {len(profile)}")
    if not (isinstance(telemetry_div, int) and 1 <= telemetry_div <= 255):
        raise ValueError(f"telemetry_div must be an integer 1 ... 255; got {telemetry_div!r}")
    tw = DigitalTwin() if twin is None else twin
    assert isinstance(tw, DigitalTwin)
    mode = Mode[mode.upper().replace("-", "_")] if isinstance(mode, str) else Mode(mode)
    scenario = recovery(tilt_deg, duration, hold=hold)
    sensors = TwinSensors(tw.sensor_spec, tw.preset.params.gravity)
    sensors.reset(seed)
    rng = np.random.default_rng([int(seed), 0xF11])
    dt = tw.timing.sensor_dt
    cpr = tw.sensor_spec.encoder_cpr or 2048
    q = 2 * math.pi / cpr
    phase = float(rng.uniform(0.0, q))
    step = _stepper(tw.plant)
    u_max = float(tw.u_limit)
    period = period_cycles(dt)
    sub = [period // substeps] * substeps
    sub[-1] += period - sum(sub)
    x = np.zeros(tw.plant.n_states)
    x[0] = scenario.tilt0
    zeros = np.zeros_like(x)
    params = sil_params(tw.mu, dt)
    pending = sorted(faults, key=lambda f: f.at)
    noise = 0
    rows: dict[str, list] = {k: [] for k in ("t", "x", "u", "armed", "est", "meas", "enc")}
    with FilDevice(build) as dev:
        for i in (0, 1):
            dev.set_imu(i, sensors.specific_force(x[0], 0.0, 0.0, i), np.zeros(3))
        dev.reset()
        dev.set_mode(mode)
        dev.set_params(params)
        if mode == Mode.KALMAN_SS:
            dev.set_kf_gain(KalmanGain.for_params(params))
        dev.set_source("standalone", telemetry_div=telemetry_div)
        dev.advance(2 * period, until_tick=True)  # periods now start at the firmware's ticks
        angle, count0 = 0.0, math.floor(phase / q)
        n_hold = int(round(scenario.hold / dt))
        n_run = int(round(scenario.duration / dt))
        tel: Telemetry | None = None
        u = 0.0
        stopped = False
        for j in range(-n_hold, n_run + 1):
            t = j * dt
            held = j < 0
            while pending and pending[0].at <= t + 1e-12 and not held:
                f = pending.pop(0)
                if f.kind == "encoder_noise":
                    noise += f.count
                else:
                    _apply_fault(dev, f)
            if j == 0:
                for k, name in enumerate(profile):
                    dev.profile(k, name)
                if arm:
                    dev.send_raw(encode_frame(MsgType.ARM, b"", 0xA1))
            xdot = zeros if held else np.asarray(tw.plant.dynamics(x, u), dtype=float)
            integral = np.zeros_like(x)
            m = sensors.sample(t, x.copy(), xdot, zeros if held else integral)
            dev.set_imu(0, m[0:3], m[6:9])
            dev.set_imu(1, m[3:6], m[6:9])
            x_start = x.copy()
            rows["enc"].append(dev.encoder_position)
            for cyc in sub:
                u = dev.motor_voltage(u_max)
                if not held:
                    x_new = step(x, u, dt * cyc / period, 1)
                    angle += 0.5 * dt * cyc / period * float(x[2] + x_new[2])
                    x = x_new
                if noise:
                    dev.encoder_noise(max(1, noise // substeps), cyc)
                dev.encoder_to(math.floor((phase + angle) / q) - count0, cyc)
                dev.advance(cyc)
            for fr in dev.drain():
                if fr.type == MsgType.TELEMETRY:
                    tel = Telemetry.from_payload(fr.payload)
            rows["meas"].append(m)
            if not held:
                est = (
                    [tel.theta, tel.rate, tel.wheel_speed, tel.theta_acc, tel.bias, tel.u]
                    if tel is not None
                    else [0.0] * len(SIL_NAMES)
                )
                rows["t"].append(t)
                rows["x"].append(x_start)
                rows["u"].append(u)
                rows["armed"].append(bool(tel.armed) if tel is not None else False)
                rows["est"].append(est)
            if abs(x[0]) >= tw.preset.fall_angle or not np.all(np.isfinite(x)):
                stopped = True
                break
        _, _, pwm_hz = dev.motor()
        prof = {name: dev.profiled(k) for k, name in enumerate(profile)}
        prof["periods"] = (len(rows["t"]), 0)
        reads = (dev.imu_reads(0), dev.imu_reads(1))
        edges = dev.encoder_position
        pulses = dev.encoder_noise_pulses
        frames = list(dev.frames)
    run = FilRun(
        trajectory=None,
        pwm_hz=pwm_hz,
        imu_reads=reads,
        encoder_edges=edges,
        noise_pulses=pulses,
        encoder_at_tick=np.array(rows["enc"]),
        profile=prof,
    )
    for fr in frames:
        if fr.type == MsgType.TELEMETRY:
            run.telemetry.append(Telemetry.from_payload(fr.payload))
        elif fr.type == MsgType.ERROR:
            run.errors.append(DeviceErrorReport.from_payload(fr.payload))
    n = len(rows["t"])
    meas = np.array(rows["meas"])
    run.trajectory = ClosedLoopTrajectory(
        t=np.array(rows["t"]), x=np.array(rows["x"]), u=np.array(rows["u"]),
        u_cmd=np.array(rows["u"]), armed=np.array(rows["armed"], dtype=bool),
        estimate=np.array(rows["est"]), t_sensor=np.arange(len(meas)) * dt - scenario.hold,
        measurements=meas, estimates=np.array(rows["est"]), x_sensor=np.array(rows["x"]),
        stopped_early=stopped, timing=tw.timing, measurement_names=tuple(sensors.names),
        estimate_names=SIL_NAMES,
        info={"fallen": stopped, "scenario": scenario.name, "controller": "firmware-lqr (FIL)",
              "estimator": f"firmware-{mode.name.lower()}", "seed": seed, "periods": n},
    )  # fmt: skip
    return run
