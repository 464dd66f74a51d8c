"""Cycle cost of the firmware's steps on a simulated ATmega328P at 16 MHz (simavr).

The firmware times each step with Timer1 (one count per CPU cycle) and reports the counts in
every STATE frame; this script feeds it the twin's sensor samples of an LQR recovery from 3°
(raw readings, 100 Hz), once with the Kalman filter and once with the complementary filter,
and prints cycles and µs per step with the Kalman/complementary ratio beside the thesis's
3.24 (Fig. 29, Arduino UNO).

    python benchmarks/bench_firmware.py [--duration 4] [--seed 0] [--build-dir DIR]

Needs gcc-avr, avr-libc, simavr, libsimavr-dev, libelf-dev (see firmware/README.md).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from poise.hardware import SimulatedDevice, build_firmware, toolchain_problem

F_CPU = 16e6
THESIS_RATIO = 3.24


def twin_samples(duration: float, seed: int) -> np.ndarray:
    from poise.sim.twin import DigitalTwin, TwinConfig, recovery

    traj = DigitalTwin(TwinConfig(calibration="raw")).run(recovery(3.0, duration), seed=seed)
    m = traj.measurements
    return np.column_stack([m[:, 7], m[:, 0], m[:, 2], m[:, 3], m[:, 5], m[:, 9]])


def stats(values: list[int]) -> tuple[float, int, int]:
    a = np.asarray(values, dtype=float)
    return float(a.mean()), int(a.min()), int(a.max())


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
    samples = twin_samples(args.duration, args.seed)
    n = len(samples)
    rows: dict[str, tuple[float, int, int]] = {}
    wall: dict[str, float] = {}
    with SimulatedDevice(build) as dev:
        for mode in ("kalman", "complementary"):
            dev.reset()
            dev.set_mode(mode)
            dev.sensor(samples[0])
            dev.arm()
            t0 = time.perf_counter()
            states = dev.run(samples[1:])
            wall[mode] = time.perf_counter() - t0
            rows[f"{mode} filter"] = stats([s.cycles_filter for s in states])
            if mode == "kalman":
                rows["dual-accel angle (5.5)"] = stats([s.cycles_angle for s in states])
                rows["LQR u = -Kx, saturation"] = stats([s.cycles_control for s in states])
    print(f"poise firmware on simulated ATmega328P @ {F_CPU / 1e6:g} MHz (simavr), {n} twin")
    print(f"samples (LQR recovery from 3 deg, seed {args.seed}, raw sensors)\n")
    print(f"{'step':<26}{'cycles mean':>12}{'min':>8}{'max':>8}{'us mean':>10}")
    for name, (mean, lo, hi) in rows.items():
        print(f"{name:<26}{mean:>12.1f}{lo:>8d}{hi:>8d}{mean / F_CPU * 1e6:>10.1f}")
    kal, comp = rows["kalman filter"][0], rows["complementary filter"][0]
    ang, ctl = rows["dual-accel angle (5.5)"][0], rows["LQR u = -Kx, saturation"][0]
    print()
    print(f"Kalman / complementary, filter step only:          {kal / comp:6.2f}")
    print(f"Kalman / complementary, angle (5.5) + filter step: {(ang + kal) / (ang + comp):6.2f}")
    print(f"thesis (Fig. 29, Arduino UNO):                     {THESIS_RATIO:6.2f}")
    total = ang + kal + ctl
    print(
        f"\nwhole Kalman cycle (angle + filter + LQR): {total:.0f} cycles = "
        f"{total / F_CPU * 1e6:.0f} us, {100 * total / F_CPU / 0.01:.1f} % of the 10 ms period"
    )
    for mode, w in wall.items():
        sim_t = (n - 1) * 0.01
        print(
            f"host: {mode}: {(n - 1) / w:,.0f} frames/s through the simulator "
            f"({sim_t / w:.1f}x real time)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
