"""``poise firmware``: build the AVR firmware, measure its cycle cost, run it in the loop with
the digital twin, and monitor a board over its serial port.

Devices: ``simavr`` (the firmware on a simulated ATmega328P; needs the AVR toolchain),
``virtual`` (its pure-Python model) or a serial port (a board running the firmware, e.g.
``/dev/ttyACM0``). Safety: a real board is never armed unless ``--arm`` is given.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import math
import time
from pathlib import Path

import click

from poise.cli._common import (
    NON_NEGATIVE,
    Number,
    PoiseGroup,
    check_paths,
    check_writable,
    echo_result,
    emit_json,
    is_quiet,
    json_option,
    json_to_stdout,
    quiet_flag,
)
from poise.cli._fusion_common import progress

__all__ = ["firmware"]

_SIM_DEVICES = ("simavr", "virtual")


def _serial_options(fn):
    fn = click.option(
        "--timeout", type=Number(ge=0.01, what="a finite time in s"), default=1.0,
        show_default=True,
        help="Seconds to wait for each reply from a serial port.",
    )(fn)  # fmt: skip
    fn = click.option(
        "--reset-delay", type=NON_NEGATIVE, default=2.0, show_default=True,
        help="Seconds to wait after opening a serial port (the UNO resets and runs its "
        "bootloader); 0 for a board without auto-reset.",
    )(fn)  # fmt: skip
    fn = click.option(
        "--baud", type=click.IntRange(min=1), default=1_000_000, show_default=True,
        help="Serial line rate (the firmware's is 1000000).",
    )(fn)  # fmt: skip
    return fn


def _open_serial(port: str, baud: int, timeout: float, reset_delay: float):
    from poise.hardware.link import SerialDevice

    if reset_delay > 0:
        progress(f"opening {port} at {baud} baud, waiting {reset_delay:g} s for the board ...")
    return SerialDevice(port, baud, timeout, reset_delay=reset_delay)


def _open_device(name: str, build_dir: Path | None, baud: int, timeout: float, delay: float):
    from poise.hardware import SimulatedDevice, VirtualDevice, build_firmware

    if name == "virtual":
        return VirtualDevice()
    if name == "simavr":
        progress("building the firmware and the simavr harness ...")
        return SimulatedDevice(build_firmware(build_dir))
    return _open_serial(name, baud, timeout, delay)


@click.group("firmware", cls=PoiseGroup)
def firmware() -> None:
    """The Arduino firmware: build it, count its cycles, run it in the loop, monitor a board.

    DEVICE is 'simavr' (the firmware on a simulated ATmega328P), 'virtual' (its Python
    model) or a serial port of a board running it (e.g. /dev/ttyACM0, COM3). A real board is
    never armed unless --arm is given.
    """


# ---------------------------------------------------------------------------------- build
@firmware.command("build")
@click.option(
    "--out", "out", type=click.Path(file_okay=False, path_type=Path), default=None,
    help="Build directory [default: firmware/build].",
)  # fmt: skip
@click.option(
    "--calib", "calib", type=click.Path(exists=True, dir_okay=False, path_type=Path),
    default=None,
    help="IMU 1's poise calibrate JSON (gyro, accelerometer, two-IMU alignment): written into "
    "OUT/calib/calib.h, which the IMU driver applies to the raw samples.",
)  # fmt: skip
@click.option(
    "--calib2", "calib2", type=click.Path(exists=True, dir_okay=False, path_type=Path),
    default=None,
    help="IMU 2's calibration JSON (its accelerometer); needs --calib.",
)  # fmt: skip
@click.option(
    "--loop-hz", type=Number(ge=10.0, le=1000.0, what="a rate in Hz"), default=None,
    help="Default control-loop rate of the standalone mode [default: the LQR header's].",
)  # fmt: skip
def build_cmd(
    out: Path | None, calib: Path | None, calib2: Path | None, loop_hz: float | None
) -> None:
    """Build the firmware (ELF, HEX) and the simavr harnesses; print their sizes.

    Needs make, gcc-avr, avr-libc, binutils-avr, a host C compiler, libsimavr-dev,
    libelf-dev and pkg-config (Debian/Ubuntu package names).
    """
    from poise.hardware.build import build_firmware, firmware_dir, firmware_size
    from poise.hardware.calib_header import write_calib_header

    if calib2 is not None and calib is None:
        raise click.UsageError("--calib2 needs --calib (IMU 1's file, which holds the alignment)")
    calib_dir = None
    if calib is not None:
        base = out if out is not None else firmware_dir() / "build"
        header = write_calib_header(base / "calib", calib, calib2)
        calib_dir = header.parent
        echo_result(f"calibration:    {header} (from {calib}" + (f", {calib2})" if calib2 else ")"))
    progress("make ...")
    b = build_firmware(out, calib_dir=calib_dir, loop_hz=loop_hz)
    size = firmware_size(b.elf)
    echo_result(f"firmware ELF:   {b.elf}")
    echo_result(f"firmware HEX:   {b.elf.with_suffix('.hex')}")
    echo_result(f"simavr harness: {b.harness}")
    echo_result(f"FIL library:    {b.fil_library}")
    echo_result(f"gain header:    {b.header}")
    echo_result(f"size: text {size.text} B, data {size.data} B, bss {size.bss} B")
    echo_result(size.summary())


# ---------------------------------------------------------------------------------- bench
@firmware.command("bench")
@click.option(
    "--samples", type=click.IntRange(min=2), default=400, show_default=True,
    help="Twin sensor samples per estimator (100 Hz, LQR recovery from 3 deg).",
)  # fmt: skip
@click.option("--seed", type=int, default=0, show_default=True, help="Sensor-noise seed.")
@click.option(
    "--build-dir", type=click.Path(file_okay=False, path_type=Path), default=None,
    help="Firmware build directory [default: firmware/build].",
)  # fmt: skip
@json_option("the cycle counts")
def bench_cmd(samples: int, seed: int, build_dir: Path | None, json_path: Path | None) -> None:
    """Cycle counts of the firmware's steps on a simulated ATmega328P (simavr, 16 MHz).

    The firmware times its dual-accelerometer angle, filter and control steps with Timer1;
    printed with the Kalman/complementary ratio beside the thesis's 3.24 (Fig. 29).
    """
    from poise.hardware import SimulatedDevice, build_firmware
    from poise.hardware.cycles import format_cycle_report, measure_cycles, twin_sensor_samples

    _check_json(json_path)
    progress("building the firmware and the simavr harness ...")
    b = build_firmware(build_dir)
    progress(f"simulating the twin for {samples} samples ...")
    data = twin_sensor_samples(max(samples * 0.01 - 1.0, 0.1), seed)
    if len(data) < samples:
        data = twin_sensor_samples(samples * 0.01, seed)
    data = data[:samples]
    progress(f"running {samples} samples through the firmware, Kalman then complementary ...")
    with SimulatedDevice(b) as dev:
        report = measure_cycles(dev, data)
    echo_result(
        f"poise firmware on a simulated ATmega328P @ 16 MHz (simavr): {len(data)} raw twin "
        f"samples (LQR recovery from 3 deg, seed {seed})\n"
    )
    echo_result(format_cycle_report(report))
    emit_json(json_path, {"samples": len(data), "seed": seed, **dataclasses.asdict(report)})


# ---------------------------------------------------------------------------------- sil
def _check_json(json_path: Path | None) -> None:
    """Before the run: the JSON file can be written."""
    check_paths({"--json": json_path})
    if json_path is not None and not json_to_stdout(json_path):
        check_writable(json_path)


def _fmt(v: float, unit: str, spec: str = ".3g") -> str:
    return "not reached" if not math.isfinite(v) else f"{v:{spec}} {unit}"


@firmware.command("sil")
@click.option(
    "--device", "device_name", default="virtual", show_default=True, metavar="DEVICE",
    help="simavr, virtual, or a serial PORT (hardware in the loop).",
)  # fmt: skip
@click.option(
    "--filter", "filter_name", type=click.Choice(["kalman", "complementary", "kalman-ss"]),
    default="kalman", show_default=True, help="The firmware's estimator.",
)  # fmt: skip
@click.option(
    "--tilt-deg", type=Number(gt=-90, lt=90, what="a finite angle in degrees"), default=3.0,
    show_default=True, help="Initial tilt in degrees.",
)  # fmt: skip
@click.option(
    "--duration", type=Number(ge=0.05, what="a finite time in s"), default=4.0,
    show_default=True,
    help="Simulated time after the release in s (the body is held 1 s before).",
)  # fmt: skip
@click.option(
    "--arm/--no-arm", "arm", default=None,
    help="Arm the device and apply its own command [default: --arm on simavr/virtual, "
    "--no-arm on a serial port: estimation only, the board's motor output stays 0 and the "
    "firmware's law runs on the host].",
)  # fmt: skip
@click.option("--seed", type=int, default=0, show_default=True, help="Sensor-noise seed.")
@click.option(
    "--build-dir", type=click.Path(file_okay=False, path_type=Path), default=None,
    help="Firmware build directory for simavr [default: firmware/build].",
)  # fmt: skip
@_serial_options
@json_option("the recovery metrics and the cycle costs")
def sil_cmd(
    device_name: str, filter_name: str, tilt_deg: float, duration: float, arm: bool | None,
    seed: int, build_dir: Path | None, baud: int, reset_delay: float, timeout: float,
    json_path: Path | None,
) -> None:  # fmt: skip
    """The twin recovering from a tilt with the firmware as estimator (and controller).

    Prints the recovery metrics (settling, overshoot, peak |u|) and the cycle costs the
    device reports.
    """
    import numpy as np

    from poise.hardware.sil import run_sil
    from poise.sim.comparison import run_metrics
    from poise.sim.twin import recovery

    _check_json(json_path)
    real = device_name not in _SIM_DEVICES
    arm = (not real) if arm is None else arm
    if real and arm:
        click.echo(f"WARNING: --arm: the board on {device_name} will be armed and drive its "
                   "motor. Keep clear of the wheel.", err=True)  # fmt: skip
    scenario = recovery(tilt_deg, duration)
    with _open_device(device_name, build_dir, baud, timeout, reset_delay) as dev:
        progress(
            f"running {scenario.name} for {duration:g} s (+1 s hold) on {device_name} "
            f"({filter_name}) ..."
        )
        traj = run_sil(dev, tilt_deg=tilt_deg, duration=duration, seed=seed,
                       mode=filter_name, arm=arm)  # fmt: skip
    m = run_metrics(traj, scenario)
    states = traj.info["device_states"]
    echo_result(f"device:     {device_name}" + (" (serial port)" if real else ""))
    echo_result(f"estimator:  firmware {filter_name}")
    if arm:
        echo_result("controller: the firmware's LQR (device armed, its command applied)")
    else:
        echo_result(
            "controller: the firmware's LQR gains evaluated on the host; estimation only: the "
            "device was never armed, its motor output stayed 0"
            + ("" if real else " (pass --arm to apply its own command)")
        )
    echo_result(f"scenario:   {scenario.name}, {duration:g} s after a 1 s hold, seed {seed}")
    echo_result(f"{len(states)} SENSOR frames, {len(traj.t)} control ticks\n")
    if m.fallen:
        echo_result(f"FELL: peak tilt {m.peak_tilt_deg:.1f} deg, peak |u| {m.u_peak:.2f} V")
    else:
        echo_result("recovery (true tilt of the twin):")
        echo_result(f"  settling time to 2 %:    {_fmt(m.settling_2pct, 's')}")
        echo_result(f"  settling time to 5 %:    {_fmt(m.settling_5pct, 's')}")
        echo_result(f"  overshoot:               {m.overshoot_pct:.1f} % of the initial tilt")
        echo_result(f"  residual tilt (last s):  {m.residual_tilt_rms_deg:.3f} deg RMS")
        echo_result(f"  peak |u|:                {m.u_peak:.2f} V (RMS {m.u_rms:.2f} V)")
    echo_result(f"  estimate error (tilt):   {m.est_rmse_deg:.3f} deg RMS, {m.est_max_deg:.3f} max")
    cyc = np.array([[s.cycles_angle, s.cycles_filter, s.cycles_control] for s in states])
    if cyc.size and cyc.max() > 0:
        mean = cyc[1:].mean(axis=0) if len(cyc) > 1 else cyc.mean(axis=0)
        echo_result("\ncycle cost reported by the device (mean per sample, 16 MHz):")
        for name, c in zip(("dual-accel angle", f"{filter_name} filter", "LQR"), mean,
                           strict=True):  # fmt: skip
            echo_result(f"  {name:<22}{c:8.0f} cycles  {c / 16:6.0f} us")
        echo_result(f"  {'total':<22}{mean.sum():8.0f} cycles  {mean.sum() / 16:6.0f} us")
    else:
        echo_result("\ncycle cost: not reported (the virtual device does not count cycles)")
    cost = None
    if cyc.size and cyc.max() > 0:
        cost = dict(zip(("angle", "filter", "control"), map(float, mean), strict=True))
    emit_json(json_path, {
        "device": device_name, "serial_port": real, "estimator": filter_name, "armed": arm,
        "scenario": scenario.name, "tilt_deg": tilt_deg, "duration_s": duration, "seed": seed,
        "frames": len(states), "ticks": len(traj.t), "metrics": dataclasses.asdict(m),
        "mean_cycles_per_sample": cost,
    })  # fmt: skip


# ---------------------------------------------------------------------------------- fil
def _parse_fault(text: str):
    from poise.hardware.fil import FAULT_KINDS, FilFault

    kind, _, rest = text.partition("@")
    at, _, imu = rest.partition(":")
    try:
        return FilFault(kind, float(at), int(imu) if imu else 0, 1000 if kind != "stuck" else 0)
    except ValueError:
        raise click.BadParameter(
            f"{text!r}: expected KIND@TIME[:IMU] with KIND one of {', '.join(FAULT_KINDS)}",
            param_hint="--fault",
        ) from None


@firmware.command("fil")
@click.option(
    "--filter", "filter_name", type=click.Choice(["kalman", "complementary", "kalman-ss"]),
    default="kalman", show_default=True, help="The firmware's estimator.",
)  # fmt: skip
@click.option("--tilt-deg", type=Number(gt=-30, lt=30, what="an angle in degrees"), default=3.0,
              show_default=True, help="Initial tilt in degrees.")  # fmt: skip
@click.option("--duration", type=Number(ge=0.05, le=60, what="a time in s"), default=4.0,
              show_default=True, help="Simulated time after the 1 s hold, s.")  # fmt: skip
@click.option("--rate-hz", type=click.Choice(["100", "200", "250", "500"]), default="100",
              show_default=True, help="Sensor and loop rate.")  # fmt: skip
@click.option("--seed", type=int, default=0, show_default=True, help="Sensor-noise seed.")
@click.option(
    "--fault", "faults", multiple=True, metavar="KIND@T[:IMU]",
    help="Inject nack, stuck, dead or encoder_noise at T s (IMU 0 or 1), e.g. nack@0.5:1.",
)  # fmt: skip
@click.option(
    "--build-dir", type=click.Path(file_okay=False, path_type=Path), default=None,
    help="Build directory for the twin-calibrated firmware [default: firmware/build/fil].",
)  # fmt: skip
@json_option("the recovery metrics, the loop's cycles, the faults injected and the ERROR frames")
def fil_cmd(
    filter_name: str, tilt_deg: float, duration: float, rate_hz: str, seed: int,
    faults: tuple[str, ...], build_dir: Path | None, json_path: Path | None,
) -> None:  # fmt: skip
    """Firmware in the loop: the firmware in standalone mode on simulated hardware (two I2C
    IMUs, the encoder, the PWM read back) balancing the digital twin; prints the recovery, the
    loop's cycles against its period, and every ERROR frame."""
    from poise.hardware.build import firmware_dir
    from poise.hardware.fil import build_fil_firmware, run_fil
    from poise.sim.comparison import run_metrics
    from poise.sim.twin import DigitalTwin, TwinConfig, recovery

    injected = tuple(_parse_fault(f) for f in faults)
    _check_json(json_path)
    twin = DigitalTwin(TwinConfig(imu_rate_hz=float(rate_hz)))
    progress("building the firmware with the twin's calibration (calib.h) ...")
    build = build_fil_firmware(build_dir or firmware_dir() / "build" / "fil", twin)
    progress(f"running {duration:g} s (+1 s hold) at {rate_hz} Hz ...")
    div = 1 if rate_hz == "100" else 5
    run = run_fil(build, tilt_deg=tilt_deg, duration=duration, seed=seed, mode=filter_name,
                  twin=twin, faults=injected, telemetry_div=div)  # fmt: skip
    m = run_metrics(run.trajectory, recovery(tilt_deg, duration))
    period = 16e6 / float(rate_hz)
    tel = run.telemetry
    worst = max((t.cycles_loop_max for t in tel), default=0)
    overruns = tel[-1].overruns if tel else 0
    bus = max((t.cycles_imu for t in tel), default=0)
    echo_result(f"firmware in the loop: {filter_name}, {rate_hz} Hz, {tilt_deg:g} deg, seed {seed}")
    if m.fallen:
        echo_result(f"FELL: peak tilt {m.peak_tilt_deg:.1f} deg")
    else:
        echo_result(f"  settling 2 % / 5 %: {_fmt(m.settling_2pct, 's')} / "
                    f"{_fmt(m.settling_5pct, 's')}; overshoot {m.overshoot_pct:.1f} %; peak "
                    f"|u| {m.u_peak:.2f} V; residual {m.residual_tilt_rms_deg:.3f}°")  # fmt: skip
    echo_result(f"  loop step worst {worst} cycles of {period:.0f} ({100 * worst / period:.0f} %),"
                f" overruns {overruns}, two IMU bursts {bus} cycles of bus time, PWM "
                f"{run.pwm_hz / 1e3:.1f} kHz")  # fmt: skip
    for e in run.errors:
        echo_result(f"  ERROR {e.code.name} (detail 0x{e.detail:02X})")
    emit_json(json_path, {
        "estimator": filter_name, "rate_hz": int(rate_hz), "tilt_deg": tilt_deg,
        "duration_s": duration, "seed": seed,
        "faults": [dataclasses.asdict(f) for f in injected],
        "metrics": dataclasses.asdict(m),
        "loop": {
            "period_cycles": round(period), "worst_step_cycles": worst,
            "worst_step_of_period": worst / period, "overruns": overruns,
            "bus_cycles_max": bus, "telemetry_frames": len(tel),
        },
        "pwm_hz": run.pwm_hz, "imu_reads": list(run.imu_reads),
        "encoder_edges": run.encoder_edges, "noise_pulses": run.noise_pulses,
        "errors": [{"code": e.code.name, "value": int(e.code), "detail": e.detail}
                   for e in run.errors],
    })  # fmt: skip


# ---------------------------------------------------------------------------------- monitor
_CSV_COLUMNS = (
    "t_s", "seq", "theta_rad", "rate_rad_s", "bias_rad_s", "theta_acc_rad", "u_V", "armed",
    "mode", "flags", "cycles_angle", "cycles_filter", "cycles_control",
)  # fmt: skip


@firmware.command("monitor")
@click.argument("port")
@click.option(
    "--count", type=click.IntRange(min=0), default=0, show_default=True,
    help="States to ask for (0: until Ctrl-C); a corrupt or lost reply is skipped and counted.",
)  # fmt: skip
@click.option(
    "--rate", type=Number(ge=0.1, le=1000.0, what="a finite rate in Hz"), default=20.0,
    show_default=True,
    help="GET_STATE polls per second.",
)  # fmt: skip
@click.option(
    "--csv", "csv_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
    help="Also write the states to this CSV file (SI units).",
)  # fmt: skip
@click.option(
    "--max-lost", type=click.IntRange(min=1), default=5, show_default=True,
    help="Give up after this many replies in a row are lost (the board stopped answering).",
)  # fmt: skip
@json_option("the link counters and the latency histograms")
@quiet_flag("No notes on stderr; with --csv, no rows on stdout either (they are in the file).")
@_serial_options
def monitor_cmd(
    port: str, count: int, rate: float, csv_path: Path | None, max_lost: int,
    json_path: Path | None, baud: int, reset_delay: float, timeout: float,
) -> None:  # fmt: skip
    """Read the state of the board on PORT (GET_STATE polling): its angles, live.

    Never arms the board (and sends DISARM when it closes the port). Rows: host time, sample
    counter, tilt, rate and bias estimates, accelerometer tilt (degrees), motor command,
    armed, estimator, flags. The --csv file is written as the rows come (a stopped monitor
    keeps the rows read so far). At the end: the link's counters (corrupt, stale,
    out-of-order, lost replies) and histograms of the round trip and of the poll loop's
    lateness.
    """
    from poise.hardware.linkstats import LatencyHistogram, format_link_report

    period = 1.0 / rate
    quiet = is_quiet() and csv_path is not None  # the rows are the results: kept without --csv
    _check_json(json_path)
    if csv_path is not None:
        check_writable(csv_path)
    late = LatencyHistogram()
    with contextlib.ExitStack() as stack:
        dev = stack.enter_context(_open_serial(port, baud, timeout, reset_delay))
        writer = None
        if csv_path is not None:
            fh = stack.enter_context(csv_path.open("w", newline="", encoding="utf-8"))
            writer = csv.writer(fh)
            writer.writerow(_CSV_COLUMNS)
        if not quiet and not json_to_stdout(json_path):
            click.echo(f"{'t [s]':>8} {'seq':>6} {'theta':>9} {'rate':>9} {'bias':>8} "
                       f"{'theta_acc':>9} {'u [V]':>7} armed mode          flags")  # fmt: skip
            click.echo(f"{'':>8} {'':>6} {'[deg]':>9} {'[deg/s]':>9} {'[deg/s]':>8} {'[deg]':>9}")
        from poise.hardware.device import DeviceError, DeviceTimeout

        t0 = time.monotonic()
        n = asked = bad = lost = in_a_row = 0
        try:
            while count == 0 or asked < count:
                late.add(max(0.0, time.monotonic() - (t0 + asked * period)))
                asked += 1
                try:
                    st = dev.get_state()
                    in_a_row = 0
                except DeviceTimeout as exc:  # lost or corrupt: the state is unknown, go on
                    lost += 1
                    in_a_row += 1
                    if in_a_row >= max_lost:
                        raise DeviceTimeout(f"{in_a_row} replies in a row lost: {exc}") from None
                    progress(f"no reply: {exc}")
                    continue
                except DeviceError as exc:  # a malformed reply: say so, go on
                    bad += 1
                    progress(f"skipped a reply: {exc}")
                    time.sleep(max(0.0, t0 + asked * period - time.monotonic()))
                    continue
                t = time.monotonic() - t0
                n += 1
                if writer is not None:
                    writer.writerow([f"{t:.4f}", st.seq, st.theta, st.rate, st.bias,
                                     st.theta_acc, st.u, int(st.armed), st.mode.name.lower(),
                                     int(st.flags), st.cycles_angle, st.cycles_filter,
                                     st.cycles_control])  # fmt: skip
                if not quiet and not json_to_stdout(json_path):
                    flags = "|".join(f.name.lower() for f in type(st.flags) if f in st.flags)
                    click.echo(
                        f"{t:8.3f} {st.seq:6d} {math.degrees(st.theta):9.3f} "
                        f"{math.degrees(st.rate):9.3f} {math.degrees(st.bias):8.3f} "
                        f"{math.degrees(st.theta_acc):9.3f} {st.u:7.2f} {int(st.armed):5d} "
                        f"{st.mode.name.lower():<13} {flags or '-'}"
                    )
                next_t = t0 + asked * period
                delay = next_t - time.monotonic()
                if delay > 0 and (count == 0 or asked < count):
                    time.sleep(delay)
        except KeyboardInterrupt:
            progress("interrupted")
        word = "reply" if bad == 1 else "replies"
        skipped = f"; {bad} malformed {word} skipped" if bad else ""
        skipped += f"; {lost} lost (state unknown)" if lost else ""
        progress(
            f"{n} states read from {port}"
            + (f", written to {csv_path}" if writer else "")
            + skipped
        )
        progress(format_link_report(dev.stats.as_dict(), dev.latency, late, period))
        emit_json(
            json_path,
            {"port": port, "states": n, "asked": asked, "malformed": bad, "lost": lost,
             "link": dev.stats.as_dict(), "round_trip": dev.latency.as_dict(),
             "poll_lateness": late.as_dict(), "poll_period_s": period},
        )  # fmt: skip
