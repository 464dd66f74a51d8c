"""Accuracy and speed of poise's MEKF (and its RTS smoother) on BROAD, beside VQF and Fusion.

Run:  python benchmarks/bench_broad.py [DIR] [--others] [--peers vqf vqf-offline fusion]
      [--repeat 3] [--json FILE]

``DIR`` holds BROAD trials (``.mat``/``.hdf5``); default ``$POISE_BROAD_DIR`` or
``../shared/data/broad`` next to the repository. Every estimator runs on every trial from the
start with its default parameters (one parameter set for all trials) and is scored with
BROAD's definitions (:func:`poise.fusion.metrics.broad_rmse`: total, heading and inclination
RMSE over the movement samples, degrees; the mean over trials is BROAD's TAGP). Printed:

* per trial and estimator: total / heading / inclination RMSE;
* per estimator: the means, samples/s of the estimation call (numba compiled beforehand) and
  the ratios to ``vqf`` measured in the same run (RMSE ratio < 1 is better than VQF, speed
  ratio > 1 is faster);
* a speed duel, best of ``--repeat`` passes over all trials, of 9-D ``mekf`` against VQF's
  C++ ``updateBatch`` (the issue's target: ratio ≥ 1), less noisy than single timings on a
  shared machine. Both are warmed up first, mekf into its steady state (compiled, and on
  numba's dispatch: see ``_speed_duel``); what is timed is ``Mekf(None, dt).run(gyr, acc,
  mag)`` (a fresh filter per trial: input checks, the °/s check, outputs) against
  ``vqf.VQF(dt).updateBatch(gyr, acc, mag)``.

``--others`` adds poise's complementary, Mahony and Madgwick filters; ``--peers`` chooses the
peers (default vqf, vqf-offline, fusion; missing packages are skipped).
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np

from poise._jit import NATIVE_CALLS_MAX
from poise.fusion.bench import (
    FilterEstimator,
    available_peers,
    load_trials,
    peer_estimators,
    run_bench,
)
from poise.fusion.registry import get_filter

DEFAULT_DIR = Path(
    os.environ.get(
        "POISE_BROAD_DIR", Path(__file__).resolve().parents[1].parent / "shared" / "data" / "broad"
    )
)
OTHERS = ("complementary", "mahony", "madgwick")


def _trial_files(d: Path) -> list[Path]:
    files = sorted([*d.glob("*.mat"), *d.glob("*.hdf5")])
    if not files:
        raise SystemExit(f"no BROAD trials (.mat/.hdf5) in {d}")
    return files


def _speed_duel(trials, repeat: int) -> tuple[float, float]:  # noqa: ANN001
    """Best-of-``repeat`` samples/s of 9-D mekf and of VQF's updateBatch over all trials."""
    import vqf

    mekf = get_filter("mekf")
    n = sum(len(t) for t in trials)

    def mekf_pass() -> None:
        for t in trials:
            mekf(None, t.dt).run(t.gyr, t.acc, t.mag)

    def vqf_pass() -> None:
        for t in trials:
            vqf.VQF(t.dt).updateBatch(t.gyr, t.acc, t.mag)

    # warm up into the steady state: numba compiled, and past the first NATIVE_CALLS_MAX calls
    # of each kernel, which poise._jit may run from saved object code without numba; the
    # first call after them starts numba (~0.7 s), which would otherwise fall into a timed
    # pass of mekf (one of --repeat lost to it; VQF's passes are unchanged)
    for _ in range(NATIVE_CALLS_MAX // len(trials) + 1):
        mekf_pass()
    vqf_pass()
    best = {"mekf": np.inf, "vqf": np.inf}
    for _ in range(repeat):  # interleaved, so load changes hit both
        for name, fn in (("mekf", mekf_pass), ("vqf", vqf_pass)):
            t0 = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - t0)
    return n / best["mekf"], n / best["vqf"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", nargs="?", type=Path, default=DEFAULT_DIR, help="BROAD trial dir")
    ap.add_argument("--others", action="store_true", help="also complementary/mahony/madgwick")
    ap.add_argument("--peers", nargs="*", default=["vqf", "vqf-offline", "fusion"])
    ap.add_argument("--repeat", type=int, default=3, help="passes of the speed duel")
    ap.add_argument("--json", type=Path, help="write all scores as JSON")
    args = ap.parse_args()

    files = _trial_files(args.dir)
    trials = load_trials(files)
    ests = [FilterEstimator("mekf"), FilterEstimator("mekf-smooth")]
    if args.others:
        ests += [FilterEstimator(n) for n in OTHERS]
    peers = [p for p in args.peers if p in available_peers()]
    ests += peer_estimators(peers)
    res = run_bench(trials, ests)

    print(f"BROAD benchmark: {len(trials)} trials in {args.dir}")
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"python {platform.python_version()}"
    )
    print()
    by = {(s.estimator, s.trial): s for s in res.scores}
    labs = res.labels
    print("RMSE per trial (degrees): total / heading / inclination")
    w = max(len(x) for x in labs) + 2
    for t in res.trials:
        print(t)
        for lab in labs:
            s = by[(lab, t)]
            if s.error:
                print(f"  {lab:<{w}} failed: {s.error}")
                continue
            print(
                f"  {lab:<{w}}{s.total_rmse_deg:8.3f}{s.heading_rmse_deg:8.3f}"
                f"{s.inclination_rmse_deg:8.3f}"
            )
    means = res.means()
    ref = means.get("vqf")
    print()
    print("Mean over trials (TAGP)")
    print(
        f"{'estimator':<{w}}{'total':>8}{'heading':>9}{'inclin.':>9}{'samples/s':>12}"
        + (f"{'RMSE/vqf':>10}{'speed/vqf':>11}" if ref else "")
    )
    for lab in labs:
        m = means[lab]
        line = (
            f"{lab:<{w}}{m['total_rmse_deg']:8.3f}{m['heading_rmse_deg']:9.3f}"
            f"{m['inclination_rmse_deg']:9.3f}{m['samples_per_s']:12.4g}"
        )
        if ref:
            line += (
                f"{m['total_rmse_deg'] / ref['total_rmse_deg']:10.3f}"
                f"{m['samples_per_s'] / ref['samples_per_s']:11.3f}"
            )
        print(line)
    if "vqf" in peers and args.repeat > 0:
        sm, sv = _speed_duel(trials, args.repeat)
        print()
        print(
            f"speed duel (best of {args.repeat}): mekf 9-D {sm:.4g} samples/s, "
            f"vqf {sv:.4g} samples/s, ratio {sm / sv:.2f}"
        )
    if args.json:
        res.write_json(args.json)
        print(f"\nwrote {args.json}")


if __name__ == "__main__":
    main()
