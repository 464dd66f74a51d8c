"""Cycle cost of the firmware's steps on a simulated ATmega328P at 16 MHz (simavr).

The firmware times each step with Timer1 (one count per CPU cycle) and reports the counts in
every STATE frame; this script feeds it the twin's sensor samples of an LQR recovery from 3°
(raw readings, 100 Hz), once with the Kalman filter and once with the complementary filter,
and prints cycles and µs per step with the Kalman/complementary ratio beside the thesis's
3.24 (Fig. 29, Arduino UNO). The logic is :mod:`poise.hardware.cycles` (also
``poise firmware bench``).

    python benchmarks/bench_firmware.py [--duration 4] [--seed 0] [--build-dir DIR]

Needs gcc-avr, avr-libc, simavr, libsimavr-dev, libelf-dev (see firmware/README.md).
"""

from __future__ import annotations

import argparse
import sys

from poise.hardware import SimulatedDevice, build_firmware, toolchain_problem
from poise.hardware.cycles import F_CPU, format_cycle_report, measure_cycles, twin_sensor_samples


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=4.0, help="twin run length in s")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--build-dir", default=None, help="firmware build directory")
    args = ap.parse_args(argv)
    problem = toolchain_problem()
    if problem:
        print(f"skipped: {problem}")
        return 0
    build = build_firmware(args.build_dir)
    samples = twin_sensor_samples(args.duration, args.seed)
    with SimulatedDevice(build) as dev:
        report = measure_cycles(dev, samples)
    print(f"poise firmware on simulated ATmega328P @ {F_CPU / 1e6:g} MHz (simavr), "
          f"{len(samples)} twin")  # fmt: skip
    print(f"samples (LQR recovery from 3 deg, seed {args.seed}, raw sensors)\n")
    print(format_cycle_report(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
