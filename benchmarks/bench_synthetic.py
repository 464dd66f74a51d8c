"""poise's filters beside VQF and imufusion on the synthetic disturbance suite (exact truth).

Run:  python benchmarks/bench_synthetic.py [--seeds 5] [--duration 60] [--variant consumer]
      [--filters mekf complementary] [--peers vqf fusion] [--no-magcal] [--json FILE]

``--no-magcal`` adds ``mekf-nocal`` (and ``mekf-smooth-nocal`` when ``mekf-smooth`` is among
the filters): the MEKF with its online hard-iron calibration switched off
(``MekfParams(mag_calibration=False)``; on by default), 9-D, beside the defaults — the suite
with and without the calibration.

Builds every category of :mod:`poise.fusion.synthetic` (attached and room magnets, office
field gradient, taps, vibration, fast rotation, rests, pendulum, stale pendulum) for seeds
0 … N−1, runs each estimator 9-D and 6-D with its default parameters (one parameter set for
every trial) and scores it with BROAD's definitions (total, heading and inclination RMSE over
the movement samples, degrees; 6-D estimates heading-aligned first). Printed:

* per category and estimator: the three RMSEs, mean over the seeds, and the total-RMSE ratios
  to ``vqf`` and to ``fusion`` (imufusion) measured in the same run (6-D to their 6-D runs;
  < 1 is better than the peer);
* per estimator: the mean over the categories and the geometric mean of the ratios.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from poise.fusion.synthetic import CATEGORIES, default_estimators, run_synthetic


def _ratio(means: dict, category: str, label: str, peer: str) -> float:
    """Total-RMSE ratio of ``label`` to ``peer`` (its 6-D run for a 6-D label)."""
    ref = f"{peer}-6d" if label.endswith("-6d") else peer
    return means[category][label]["total_rmse_deg"] / means[category][ref]["total_rmse_deg"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5, help="seeds 0 … N−1")
    ap.add_argument("--duration", type=float, default=60.0, help="trial length, s")
    ap.add_argument("--variant", choices=("consumer", "matched"), default="consumer")
    ap.add_argument("--categories", nargs="*", default=list(CATEGORIES))
    ap.add_argument("--filters", nargs="*", default=["mekf", "complementary"])
    ap.add_argument("--peers", nargs="*", default=["vqf", "fusion"])
    ap.add_argument("--no-magcal", action="store_true", help="add mekf with mag_calibration off")
    ap.add_argument("--json", help="write all scores as JSON")
    args = ap.parse_args()

    ests = default_estimators(args.filters, args.peers, dims=(9, 6))
    if args.no_magcal:
        from poise.fusion.estimators import FilterEstimator
        from poise.fusion.mekf import MekfParams

        off = MekfParams(mag_calibration=False)
        for f in [f for f in args.filters if f in ("mekf", "mekf-smooth")] or ["mekf"]:
            ests.append(FilterEstimator(f, off, label=f"{f}-nocal"))
    t0 = time.perf_counter()
    res = run_synthetic(
        ests,
        seeds=range(args.seeds),
        categories=args.categories,
        duration_s=args.duration,
        variant=args.variant,
    )
    secs = time.perf_counter() - t0
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"python {platform.python_version()}; suite built and scored in {secs:.1f} s"
    )
    fails = [s for s in res.bench.scores if s.error]
    for s in fails:
        print(f"FAILED {s.estimator} on {s.trial}: {s.error}")
    means = res.category_means()
    labs = res.labels
    peers = [p for p in ("vqf", "fusion") if p in labs]
    w = max(len(x) for x in labs) + 2
    print(res.table().splitlines()[0])
    for c in res.categories:
        print(f"\n{c}")
        print(
            f"{'estimator':<{w}}{'total':>8}{'heading':>9}{'inclin.':>9}"
            + "".join(f"{'/' + p:>9}" for p in peers)
        )
        for lab in labs:
            m = means[c][lab]
            cells = "".join(f"{_ratio(means, c, lab, p):>9.2f}" for p in peers)
            print(
                f"{lab:<{w}}{m['total_rmse_deg']:8.3f}{m['heading_rmse_deg']:9.3f}"
                f"{m['inclination_rmse_deg']:9.3f}{cells}"
            )
    print("\nMean over categories (total / heading / inclination RMSE, degrees) and the")
    print("geometric mean over categories of the total-RMSE ratio to each peer")
    print(
        f"{'estimator':<{w}}{'total':>8}{'heading':>9}{'inclin.':>9}"
        + "".join(f"{'/' + p:>9}" for p in peers)
    )
    for lab in labs:
        row = [means[c][lab] for c in res.categories]
        avg = {k: float(np.mean([r[k] for r in row])) for k in row[0]}
        gm = "".join(
            f"{np.exp(np.mean([np.log(_ratio(means, c, lab, p)) for c in res.categories])):>9.2f}"
            for p in peers
        )
        print(
            f"{lab:<{w}}{avg['total_rmse_deg']:8.3f}{avg['heading_rmse_deg']:9.3f}"
            f"{avg['inclination_rmse_deg']:9.3f}{gm}"
        )
    if args.json:
        res.write_json(args.json)
        print(f"\nwrote {args.json}")


if __name__ == "__main__":
    main()
