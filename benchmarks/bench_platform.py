"""The air-bearing platform's twin: the 90° eigen-axis slew of the preset, and its speed.

Run:  python benchmarks/bench_platform.py [--seeds 8] [--duration 60] [--python-seconds 10]
      [--hold 600]

Prints, for the CubeSat-class preset (balanced, three orthogonal wheels, the calibrated
consumer-MEMS IMU at 100 Hz, PD control with gyroscopic compensation):

* the 90° slew about body z with the true attitude in the loop: settling time (2 % band),
  overshoot, peak wheel speed, and the time against the time-optimal bounds for the torque
  limit (bang–bang) and for the torque and momentum limits (trapezoid) — the PD and the LQR;
* with the MEKF in the loop over ``--seeds`` noise seeds (one parallel ``run_batch``): the
  steady-state pointing error (true attitude against the reference) against the estimator's
  own error (estimate against truth) and the MEKF's own 1σ, mean and range over the seeds;
* the thesis's thruster slew (wheels off, cold-gas couples with PWM, the true attitude):
  fuel against ``γ · 2 I ω_max`` and the settling time against ``α/ω_max`` for coast rates
  of 2, 5 and 10 °/s;
* momentum management over a ``--hold`` s hold (MEKF in the loop, seed 0): the preset's
  level gravity torque ``M g |r_xy|`` fills a wheel in about six minutes; the fullest wheel
  against its capacity, the momentum unloaded, the fuel and the pointing error, without
  unloading, with magnetorquers (the part along the lab field out of their reach) and with
  thruster desaturation;
* the compiled loop's speed as a ratio against the Python reference loop
  (``engine="python"``), both on the same ``--python-seconds`` s slew in this run (best of 3
  compiled, one Python run; the numba cache warmed first).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from poise.cli._platform_cli import DESAT_GAIN, DUMP_GAIN
from poise.plants.actuators3d import cubesat_magnetorquers, cubesat_thrusters
from poise.sim.platform_twin import PlatformConfig, PlatformTwin


def thruster_slews() -> None:
    """The thesis's thruster slew: fuel against γ·2·I·ω_max, time against α/ω_max."""
    print("thruster slew 90° about body z, wheels off, PWM 0.1 s, true attitude:")
    for rate in (2.0, 5.0, 10.0):
        cfg = PlatformConfig(actuator="thrusters", thrusters=cubesat_thrusters(),
                             estimator="truth", thruster_rate_max=math.radians(rate))  # fmt: skip
        tw = PlatformTwin(cfg)
        dur = 5.0 + 90.0 / rate + 15.0
        m = tw.run(math.pi / 2, (0, 0, 1), dur).thruster_metrics()
        print(f"  ω_max {rate:4.1f} °/s: fuel {1e6 * m['fuel_slew']:6.1f} mg vs γ·2·I·ω_max "
              f"{1e6 * m['ideal_fuel']:6.1f} mg ({m['fuel_ratio']:.3f}x; L1 least "
              f"{1e6 * m['l1_fuel']:.1f} mg), settling (0.1°) {m['settling_time']:6.2f} s vs "
              f"α/ω_max {m['impulsive_time']:.2f} s ({m['time_ratio']:.3f}x), "
              f"{m['pulses']} firings, final error "
              f"{math.degrees(m['final_error']):.3f}°")  # fmt: skip


def momentum_management(hold: float) -> None:
    """A hold with no unloading, magnetorquers and thrusters (module docstring)."""
    p = PlatformConfig().params
    tg = float(np.linalg.norm(p.unbalance[:2])) * p.gravity
    cap = float(np.min(p.wheels.momentum_limits))
    print(f"momentum management, {hold:g} s hold, MEKF + PD, seed 0: level gravity torque "
          f"{tg:.3g} N·m fills a wheel's {1e3 * cap:.3g} mN·m·s in {cap / tg:.0f} s")  # fmt: skip
    cases = {
        "none": {},
        "magnetorquers": {"magnetorquers": cubesat_magnetorquers(), "dump_gain": DUMP_GAIN},
        "thrusters": {"thrusters": cubesat_thrusters(), "desat_gain": DESAT_GAIN},
    }
    for name, extra in cases.items():
        run = PlatformTwin(PlatformConfig(**extra)).run(0.0, (0, 0, 1), hold)
        m = run.momentum_metrics()
        fill = run.wheel_fill.max(axis=1)
        mid = fill[int(round(0.5 * hold / run.dt))]
        print(f"  {name:>13}: fullest wheel {100 * mid:5.1f} % at {0.5 * hold:g} s, "
              f"{100 * m['wheel_fill_end']:5.1f} % at the end (peak "
              f"{100 * m['wheel_fill_peak']:.1f} %); unloaded "
              f"{1e3 * m['unloaded_momentum']:.3g} mN·m·s, fuel "
              f"{1e3 * m['fuel']:.3g} g ({m['pulses']} firings); pointing from 10 s "
              f"{math.degrees(m['pointing_rms']):.3f}° RMS, max "
              f"{math.degrees(m['pointing_max']):.3f}°")  # fmt: skip
        if name == "magnetorquers":
            print(f"{'':17}wheel momentum at the end along the lab field "
                  f"{1e3 * m['along_field_end']:.3g} mN·m·s (no dipole reaches it), normal "
                  f"{1e3 * m['normal_to_field_end']:.3g} mN·m·s (the coils' 0.2 A·m² × 48 µT ≈ "
                  f"1e-5 N·m is below the gravity torque: they slow the filling, do not stop "
                  "it)")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--python-seconds", type=float, default=10.0)
    ap.add_argument("--hold", type=float, default=600.0)
    a = ap.parse_args()
    d = math.degrees
    print("90° eigen-axis slew about body z, CubeSat-class preset (balanced), 100 Hz")
    for ctrl in ("pd", "lqr"):
        tw = PlatformTwin(PlatformConfig(controller=ctrl, estimator="truth"))
        m = tw.run(math.pi / 2, (0, 0, 1), a.duration).metrics()
        rpm = m["peak_wheel_speed"] * 30 / math.pi
        print(f"  {ctrl:>3}, true attitude: settling {m['settling_time']:.2f} s, overshoot "
              f"{m['overshoot_pct']:.3f} %, peak wheel speed {rpm:.0f} rpm "
              f"({100 * m['peak_wheel_speed_fraction']:.1f} % of the limit); bound "
              f"{m['t_torque_momentum']:.2f} s (torque + momentum), {m['t_torque']:.2f} s "
              f"(torque only): {m['slew_time_ratio']:.3f} x the bound; steady pointing "
              f"{d(m['pointing_rms']):.3f}° RMS")  # fmt: skip
    tw = PlatformTwin()
    runs = tw.run_batch(np.arange(a.seeds), math.pi / 2, (0, 0, 1), a.duration)
    ms = [r.metrics() for r in runs]

    def col(k: str) -> np.ndarray:
        return np.array([m[k] for m in ms])

    def span(k: str, deg: bool = True) -> str:
        v = np.degrees(col(k)) if deg else col(k)
        return f"{v.mean():.3f} [{v.min():.3f}, {v.max():.3f}]"

    print(f"MEKF in the loop, PD, {a.seeds} seeds, steady state t >= {ms[0]['steady_from']:.1f} s "
          "(mean [min, max]):")  # fmt: skip
    print(f"  settling time             {span('settling_time', False)} s")
    print(f"  pointing error (true)     {span('pointing_rms')}° RMS")
    print(f"  estimation error (MEKF)   {span('estimation_rms')}° RMS")
    print(f"  MEKF's own 1σ: tilt {span('mekf_sigma_tilt')}°, heading "
          f"{span('mekf_sigma_heading')}°")  # fmt: skip
    ratio = col("pointing_rms") / col("estimation_rms")
    print(f"  pointing / estimation     {ratio.mean():.2f} [{ratio.min():.2f}, {ratio.max():.2f}]")
    thruster_slews()
    momentum_management(a.hold)
    # speed: compiled against the Python reference on the same run
    ts = a.python_seconds
    tw.run(duration=ts)
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        tw.run(duration=ts)
        best = min(best, time.perf_counter() - t0)
    t0 = time.perf_counter()
    tw.run(duration=ts, engine="python")
    tp = time.perf_counter() - t0
    n = int(round(ts * tw.config.imu.rate_hz))
    print(f"speed ({ts:g} s slew, {n} control periods, MEKF + PD): compiled {best * 1e3:.1f} ms "
          f"({ts / best:.0f}x real time), Python reference {tp:.2f} s ({ts / tp:.1f}x real time):"
          f" compiled {tp / best:.0f}x faster")  # fmt: skip
    t0 = time.perf_counter()
    tw.run_batch(np.arange(a.seeds), duration=a.duration)
    tb = time.perf_counter() - t0
    print(
        f"batch: {a.seeds} runs of {a.duration:g} s in {tb:.2f} s "
        f"({a.seeds * a.duration / tb:.0f} simulated s per s)"
    )


if __name__ == "__main__":
    main()
