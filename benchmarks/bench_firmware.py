"""Cycle cost of the firmware on a simulated ATmega328P at 16 MHz (simavr), its drivers, its
timer-driven loop, its size, and firmware-in-the-loop recovery beside SIL and the twin.

1. Host-sensor mode (the firmware times each step with Timer1 and reports it in every STATE
   frame): the twin's raw samples of an LQR recovery from 3° (100 Hz) through each estimator;
   cycles and µs per step, the Kalman/complementary ratios beside the thesis's 3.24 (Fig. 29).
   The logic is :mod:`poise.hardware.cycles` (also ``poise firmware bench``).
2. Standalone mode on simulated hardware (:mod:`poise.hardware.fil`: two MPU-6050 I²C models
   at 400 kHz bit timing, the encoder on pin-change interrupts, the PWM read back), the
   unchanged firmware balancing the twin from 3°: the drivers' cost (the two 14-byte burst
   reads' bus time and the TWI interrupt's CPU cycles, the encoder interrupt per edge), the
   whole loop step (tick to motor) per filter at 100 Hz and 500 Hz, its worst case against the
   period, and the CPU's busy share of a period (interrupts included).
3. Flash and RAM (``avr-size``, as ``make size``).
4. Recovery from 3° (settling, overshoot, peak voltage, residual tilt, estimate error): the
   twin with its own Python estimator and controller, software in the loop (SENSOR frames:
   the firmware's Python model and the AVR firmware on simavr), firmware in the loop.

    python benchmarks/bench_firmware.py [--duration 4] [--seed 0] [--build-dir DIR] [--quick]

Needs gcc-avr, avr-libc, simavr, libsimavr-dev, libelf-dev (see firmware/README.md).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from poise.hardware import SimulatedDevice, VirtualDevice, build_firmware, toolchain_problem
from poise.hardware.build import firmware_size
from poise.hardware.cycles import F_CPU, format_cycle_report, measure_cycles, twin_sensor_samples
from poise.hardware.fil import build_fil_firmware, run_fil
from poise.hardware.sil import run_sil
from poise.sim.comparison import run_metrics
from poise.sim.twin import DigitalTwin, TwinConfig, recovery

PROFILE = ("*", "__vector_24", "__vector_5", "__vector_19")  # busy, TWI, encoder, UART TX
FILTERS = ("kalman", "kalman_ss", "complementary")


def _loop_table(build, rate_hz: float, duration: float, seed: int) -> tuple[list[str], dict]:
    tw = DigitalTwin(TwinConfig(imu_rate_hz=rate_hz))
    period = F_CPU / rate_hz
    lines = [
        f"standalone loop at {rate_hz:g} Hz (period {period:.0f} cycles), both IMUs over "
        "400 kHz I2C, LQR recovery from 3 deg:",
        f"  {'filter':<14}{'step mean':>10}{'step max':>10}{'of period':>10}{'angle':>8}"
        f"{'filter':>8}{'LQR':>6}{'busy':>7}{'overruns':>9}",
    ]
    runs = {}
    div = 1 if rate_hz <= 100 else 5
    for mode in FILTERS:
        r = run_fil(build, twin=tw, duration=duration, seed=seed, mode=mode, telemetry_div=div,
                    profile=PROFILE)  # fmt: skip
        runs[mode] = r
        tel = r.telemetry[int(1.0 * rate_hz / div) :]  # after the hold
        step = np.array([t.cycles_loop for t in tel])
        worst = max(t.cycles_loop_max for t in r.telemetry)
        busy = r.profile["*"][0] / max(r.profile["periods"][0], 1)
        lines.append(
            f"  {mode:<14}{step.mean():>10.0f}{worst:>10d}{worst / period:>9.0%}"
            f"{np.mean([t.cycles_angle for t in tel]):>8.0f}"
            f"{np.mean([t.cycles_filter for t in tel]):>8.0f}"
            f"{np.mean([t.cycles_control for t in tel]):>6.0f}{busy / period:>7.0%}"
            f"{r.telemetry[-1].overruns:>9d}"
        )
    return lines, runs


def _driver_lines(run) -> list[str]:
    tel = run.telemetry[100:]
    bus = np.array([t.cycles_imu for t in tel])
    periods = max(run.profile["periods"][0], 1)
    twi_c, twi_n = run.profile["__vector_24"]
    enc_c, enc_n = run.profile["__vector_5"]
    tx_c, tx_n = run.profile["__vector_19"]
    bits = 2 * (1 + 9 + 9 + 1 + 9 + 14 * 9 + 1)
    return [
        "drivers (standalone, full Kalman run at 100 Hz):",
        f"  two 14-byte burst reads, bus time:     {bus.mean():7.0f} cycles mean, {bus.max():d} "
        f"max ({bus.mean() / 16:.0f} us; the 400 kHz bus alone: {bits} bits x 40 = {bits * 40} "
        "cycles, of which simavr skips about 880: START, SLA+W, STOP)",
        f"  TWI interrupt, CPU:                    {twi_c / periods:7.0f} cycles per period "
        f"({twi_n / periods:.0f} entries, {twi_c / max(twi_n, 1):.0f} cycles each; in the "
        "background, before the tick)",
        f"  encoder interrupt (PCINT2, 4x):        {enc_c / max(enc_n, 1):7.1f} cycles per edge "
        f"({enc_n} edges, + 7 cycles of vectoring)",
        f"  UART transmit interrupt:               {tx_c / max(tx_n, 1):7.1f} cycles per byte",
    ]


def _metrics_line(name: str, traj, scenario) -> str:
    m = run_metrics(traj, scenario)
    if m.fallen:
        return f"  {name:<34} FELL (peak {m.peak_tilt_deg:.1f} deg)"
    return (
        f"  {name:<34}{m.settling_2pct:>7.2f}{m.settling_5pct:>7.2f}{m.overshoot_pct:>8.1f}"
        f"{m.u_peak:>7.2f}{m.residual_tilt_rms_deg:>9.3f}{m.est_rmse_deg:>8.3f}"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=4.0, help="run length after the hold, s")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--build-dir", default=None, help="firmware build directory")
    ap.add_argument("--quick", action="store_true", help="2 s runs, 500 Hz loop only")
    args = ap.parse_args(argv)
    problem = toolchain_problem()
    if problem:
        print(f"skipped: {problem}")
        return 0
    t_start = time.perf_counter()
    build = build_firmware(args.build_dir)
    duration = 2.0 if args.quick else args.duration

    # 1. host-sensor mode
    samples = twin_sensor_samples(duration, args.seed)
    with SimulatedDevice(build) as dev:
        report = measure_cycles(dev, samples)
    print(f"poise firmware on a simulated ATmega328P @ {F_CPU / 1e6:g} MHz (simavr)\n")
    print(f"1. host-sensor mode: {len(samples)} raw twin samples (LQR recovery from 3 deg, "
          f"seed {args.seed})\n")  # fmt: skip
    print(format_cycle_report(report))

    # 2. standalone mode, firmware in the loop
    fil_dir = Path(args.build_dir) / "fil" if args.build_dir else Path(tempfile.mkdtemp())
    fil = build_fil_firmware(fil_dir)
    print("\n2. standalone mode on simulated hardware (firmware in the loop)\n")
    runs100 = {}
    for rate in (500.0,) if args.quick else (100.0, 500.0):
        lines, runs = _loop_table(fil, rate, duration, args.seed)
        runs100 = runs100 or runs
        print("\n".join(lines) + "\n")
    print("  step = tick to motor output (the reads are done by then); busy = CPU cycles of a")
    print("  period in use, interrupts included (the background reads, encoder, UART).\n")
    print("\n".join(_driver_lines(runs100["kalman"])))

    # 3. size
    size = firmware_size(build.elf)
    print(f"\n3. size (avr-size): text {size.text} B, data {size.data} B, bss {size.bss} B")
    print(f"   {size.summary()}")

    # 4. recovery metrics
    scenario = recovery(3.0, duration)
    print(f"\n4. recovery from 3 deg, {duration:g} s after a 1 s hold, seed {args.seed}:")
    print(f"  {'':<34}{'t2%':>7}{'t5%':>7}{'over%':>8}{'|u|pk':>7}{'resid':>9}{'est':>8}")
    print("  " + " " * 34 + f"{'s':>7}{'s':>7}{'':>8}{'V':>7}{'deg':>9}{'deg':>8}")
    twin = DigitalTwin()
    print(_metrics_line("twin (Python Kalman + LQR)", twin.run(scenario, seed=args.seed),
                        scenario))  # fmt: skip
    with VirtualDevice() as dev:
        traj = run_sil(dev, duration=duration, seed=args.seed)
    print(_metrics_line("SIL, firmware model (VirtualDevice)", traj, scenario))
    with SimulatedDevice(build) as dev:
        traj = run_sil(dev, duration=duration, seed=args.seed)
    print(_metrics_line("SIL, AVR firmware on simavr", traj, scenario))
    for mode in FILTERS:
        r = runs100.get(mode) or run_fil(fil, duration=duration, seed=args.seed, mode=mode)
        label = f"FIL {mode}, I2C, {'100' if not args.quick else '500'} Hz"
        print(_metrics_line(label, r.trajectory, scenario))
    print(f"\n(total {time.perf_counter() - t_start:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
