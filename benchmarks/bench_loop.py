"""Real-time factor of the digital twin's closed loop: object loop against the compiled loop.

Run:  python benchmarks/bench_loop.py [--repeat 15] [--batch 64] [--quick] [--cold]

For the thesis twin recovering from 3° (LQR, Kalman filter, two noisy IMUs, encoder, 8-bit
PWM), prints the real-time factor (simulated s of the scenario per wall s; the 1 s hold
before the release is simulated too and not counted) of

* the object loop (``DigitalTwin.run(engine="object")``, the reference) and the compiled
  loop (``engine="compiled"``) measured in the same run, at 100 Hz IMUs and control (a 60 s
  recovery) and at 1 kHz IMUs and 1 kHz control (a 20 s recovery; 4 RK4 substeps per sample
  as the twin's default, and 1 substep — a 1 ms step, finer than the 2.5 ms of the 100 Hz
  twin), with the compiled run's split into packing, drawing the noise stream and kernel;
* a batch of ``--batch`` seeds in one ``run_batch`` call (parallel kernel over the runs,
  metrics only) on one numba thread and on all of them: the aggregate real-time factor
  (simulated seconds of all runs per wall second), per thread, and against the object loop
  of the table above — and the same runs one ``run_compiled`` call at a time;
* the compiled loop's first call in this process (numba cache loaded; with ``--cold``, also
  the compilation of both kernels in a fresh process with an empty cache).

Timings are the best of ``--repeat`` after a warm-up call (the object loop: one call, it takes
seconds). ``--quick`` shortens the object-loop runs (the real-time factor is per simulated
second). Equality of the two loops is the test ``tests/sim/test_compiled_loop.py``.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable

import numba
import numpy as np

from poise.sim import _loop_pack, compiled
from poise.sim.twin import DigitalTwin, TwinConfig, recovery

COLD = """
import time
t0 = time.perf_counter()
from poise.sim.twin import DigitalTwin, recovery
from poise.sim.compiled import run_compiled, run_batch
tw = DigitalTwin()
t1 = time.perf_counter()
run_compiled(tw, recovery(3.0, 0.1))
t2 = time.perf_counter()
run_batch(tw, recovery(3.0, 0.1), [0, 1])
t3 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2)
"""


def best_time(fn: Callable[[], object], repeat: int) -> float:
    """Best wall time of ``repeat`` calls (after one warm-up call), in s."""
    fn()
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def once(fn: Callable[[], object]) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def split(twin: DigitalTwin, sc: object, repeat: int) -> tuple[float, float, float]:
    """Best times of packing, drawing the noise and the recorded kernel call, s."""
    ctrl, est = twin.config.controller, twin.config.estimator
    pk = _loop_pack._pack(twin, sc, ctrl, est)  # type: ignore[arg-type]
    noise = _loop_pack._noise_for(pk, 1)
    t_pack = best_time(lambda: _loop_pack._pack(twin, sc, ctrl, est), repeat)  # type: ignore[arg-type]
    t_noise = best_time(lambda: _loop_pack._noise_for(pk, 1), repeat)
    t_kernel = best_time(lambda: compiled._record(pk, 1, noise, pk.events, twin), repeat)
    return t_pack, t_noise, t_kernel


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15, help="timed repeats (best of)")
    ap.add_argument("--batch", type=int, default=64, help="seeds in the batch")
    ap.add_argument("--quick", action="store_true", help="10 s / 4 s object-loop runs")
    ap.add_argument("--cold", action="store_true", help="also time a cold-cache compilation")
    args = ap.parse_args()
    print(f"poise bench_loop — {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs, numba {numba.__version__} ({numba.get_num_threads()} threads), "
          f"numpy {np.__version__}")  # fmt: skip

    twin100 = DigitalTwin()
    t0 = time.perf_counter()
    compiled.run_compiled(twin100, recovery(3.0, 0.1))
    first = time.perf_counter() - t0
    print(f"\ncompiled loop, first call in this process (numba cache load): {first:.2f} s")
    if args.cold:
        with tempfile.TemporaryDirectory() as tmp:
            env = {**os.environ, "NUMBA_CACHE_DIR": tmp}
            out = subprocess.run([sys.executable, "-c", COLD], env=env, check=True,
                                 capture_output=True, text=True).stdout.split()  # fmt: skip
        imp, c1, c2 = map(float, out)
        print(f"cold cache: imports {imp:.1f} s, compile run_loop {c1:.1f} s, "
              f"compile run_batch_metrics {c2:.1f} s")  # fmt: skip

    cases = [
        ("100 Hz IMUs + control", twin100, 60.0, 10.0),
        ("1 kHz IMUs + 1 kHz control", DigitalTwin(TwinConfig(imu_rate_hz=1000.0,
                                                             control_dt=1e-3)), 20.0, 4.0),
        ("1 kHz, 1 substep (1 ms RK4)", DigitalTwin(TwinConfig(imu_rate_hz=1000.0,
                                                              control_dt=1e-3, substeps=1)),
         20.0, None),
    ]  # fmt: skip
    rtf_object: list[float] = []  # the object loop's, per case measured
    print("\nreal-time factor (simulated s / wall s), same scenario and seed:")
    print(f"{'case':30s} {'object':>9s} {'compiled':>10s} {'ratio':>8s}   "
          "compiled split: pack / noise / kernel (ms)")  # fmt: skip
    for name, twin, dur, quick in cases:
        sc = recovery(3.0, dur)
        t_c = best_time(lambda tw=twin, s=sc: tw.run(s, 1, engine="compiled"), args.repeat)
        rtf_c = dur / t_c
        obj = "—"
        ratio = ""
        if quick is not None or name.startswith("100"):
            d_o = quick if args.quick and quick is not None else dur
            t_o = once(lambda tw=twin, d=d_o: tw.run(recovery(3.0, d), 1, engine="object"))
            rtf_o = d_o / t_o
            obj, ratio = f"{rtf_o:8.1f}×", f"{rtf_c / rtf_o:7.0f}×"
            rtf_object.append(rtf_o)
        tp, tn, tk = split(twin, sc, args.repeat)
        print(f"{name:30s} {obj:>9s} {rtf_c:9.0f}× {ratio:>8s}   "
              f"{tp * 1e3:.1f} / {tn * 1e3:.1f} / {tk * 1e3:.1f}")  # fmt: skip

    print(
        f"\nbatch of {args.batch} seeds in one run_batch call (metrics only), aggregate real-time "
        "factor (simulated s of all runs / wall s), and the same runs one run_compiled call at a "
        "time (all threads):"
    )
    n_threads = numba.get_num_threads()
    batches = [("100 Hz, 10 s recovery", twin100, 10.0, rtf_object[0]),
               ("1 kHz, 10 s recovery", cases[1][1], 10.0, rtf_object[1])]  # fmt: skip
    for name, twin, dur, rtf_obj in batches:
        sc = recovery(3.0, dur)
        seeds = np.arange(args.batch)
        res = compiled.run_batch(twin, sc, seeds)
        fell = int(res.column("fallen").sum())
        rtf = {}
        for th in sorted({1, n_threads}):
            numba.set_num_threads(th)
            t_b = best_time(lambda tw=twin, s=sc, ss=seeds: compiled.run_batch(tw, s, ss), 2)
            rtf[th] = args.batch * dur / t_b
        numba.set_num_threads(n_threads)
        t_s = once(
            lambda tw=twin, s=sc, ss=seeds: [compiled.run_compiled(tw, s, int(k)) for k in ss]
        )
        rtf_one = args.batch * dur / t_s
        cols = "  ".join(
            f"{th} thread{'s' if th > 1 else ''} {r:6.0f}× ({r / th:5.0f}× per thread, "
            f"{r / rtf_obj:6.0f}× the object loop)"
            for th, r in rtf.items()
        )
        print(
            f"  {name:24s} batch: {cols}; one at a time {rtf_one:6.0f}×; fallen {fell}/{args.batch}"
        )


if __name__ == "__main__":
    main()
