"""The air-bearing platform's twin: the 90° eigen-axis slew of the preset, and its speed.

Run:  python benchmarks/bench_platform.py [--seeds 8] [--duration 60] [--python-seconds 10]

Prints, for the CubeSat-class preset (balanced, three orthogonal wheels, the calibrated
consumer-MEMS IMU at 100 Hz, PD control with gyroscopic compensation):

* the 90° slew about body z with the true attitude in the loop: settling time (2 % band),
  overshoot, peak wheel speed, and the time against the time-optimal bounds for the torque
  limit (bang–bang) and for the torque and momentum limits (trapezoid) — the PD and the LQR;
* with the MEKF in the loop over ``--seeds`` noise seeds (one parallel ``run_batch``): the
  steady-state pointing error (true attitude against the reference) against the estimator's
  own error (estimate against truth) and the MEKF's own 1σ, mean and range over the seeds;
* the compiled loop's speed as a ratio against the Python reference loop
  (``engine="python"``), both on the same ``--python-seconds`` s slew in this run (best of 3
  compiled, one Python run; the numba cache warmed first).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from poise.sim.platform_twin import PlatformConfig, PlatformTwin


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--python-seconds", type=float, default=10.0)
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
