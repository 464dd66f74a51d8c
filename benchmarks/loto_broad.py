"""Leave-one-trial-out (LOTO) figures of poise's MEKF on BROAD, beside VQF measured in the same run.

Run:  python benchmarks/loto_broad.py [DIR] [--grid KEY=v1,v2 ...] [--factors 0.5,1,2]
      [--filters mekf mekf-smooth] [--dims 9 6] [--metric-9d total] [--metric-6d inclination]
      [--workers 0] [--tables] [--json FILE]

``DIR`` holds BROAD trials (``.mat``/``.hdf5``); default ``$POISE_BROAD_DIR`` or
``../shared/data/broad`` next to the repository. For each filter (``mekf`` online,
``mekf-smooth`` offline) and each of 9-D and 6-D, every grid candidate is scored once on every
trial; for each trial, the candidate with the lowest mean total RMSE over the *other* trials is
scored on that trial (:func:`poise.fusion.crossval.run_loto`). The selection metric is the total
RMSE in 9-D and the inclination RMSE in 6-D (``--metric-9d``, ``--metric-6d``): without a
magnetometer the heading is not observed, and its drift would decide the pick. Printed per
configuration:

* held-out (LOTO) mean total / heading / inclination RMSE — the figure to report;
* the in-sample figure (the candidate best on all trials, scored on the same trials:
  optimistic) and the defaults (chosen from physics, nothing selected);
* the matching VQF (online ``vqf`` for ``mekf``, ``vqf-offline`` for ``mekf-smooth``) on the
  same trials, the ratio of the means (< 1: poise better) and the worst per-trial ratio;
* the candidate LOTO picked for each held-out trial.

The default grid is physically motivated and small (≤ 81 sets): each of the noise levels that
set how much the filter trusts each sensor — ``acc_noise`` (gravity direction), ``mag_noise``
(heading), ``bias_rw`` (how fast the gyro bias may drift) and ``gyr_rate_noise`` (scale-factor
error, trust in the gyro while turning) — at ``--factors`` (default ½, 1 and 2) times its
current default, so it follows the defaults when they change and holds them (with ½ and 2 alone
the defaults were not a candidate, and a fold could only pick a corner); ``mag_noise`` is left
out in 6-D, where it has no effect. A parameter the filter does not have is skipped with a
note. ``--grid`` replaces the grid (repeatable, the same for every filter). ``--workers N``
runs the tasks on a local Dask cluster of N processes (default 0: here, one after the other —
the machine may be shared).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from poise.fusion.crossval import METRICS, LotoResult, reference_scores, run_loto, score_fixed
from poise.fusion.estimators import available_peers, peer_estimators
from poise.fusion.params import grid_from_strings, param_info
from poise.fusion.registry import get_filter
from poise.io.broad import list_broad_trials

DEFAULT_DIR = Path(
    os.environ.get(
        "POISE_BROAD_DIR", Path(__file__).resolve().parents[1].parent / "shared" / "data" / "broad"
    )
)
#: Parameters of the default grid (those absent from a filter are skipped).
GRID_PARAMS = ("acc_noise", "mag_noise", "bias_rw", "gyr_rate_noise")
#: The reference each filter is compared with (online vs online, offline vs offline).
MATCHING_PEER = {"mekf": "vqf", "mekf-smooth": "vqf-offline"}


def physical_grid(
    filter_name: str, factors: tuple[float, ...], use_mag: bool
) -> tuple[dict[str, list[float]], list[str]]:
    """The default grid of ``filter_name`` and notes on the parameters skipped."""
    infos = {p.name: p for p in param_info(get_filter(filter_name).params_type)}
    grid: dict[str, list[float]] = {}
    notes = []
    for k in GRID_PARAMS:
        if k == "mag_noise" and not use_mag:
            continue
        d = infos[k].default if k in infos else None
        if not (isinstance(d, float) and math.isfinite(d) and d > 0):
            notes.append(f"{filter_name}: no positive float parameter {k!r} (default {d!r})")
            continue
        grid[k] = [float(f"{d * f:.6g}") for f in factors]
    return grid, notes


def _stats(per_trial: dict[str, dict[str, float]], ref: dict[str, dict[str, float]] | None):
    """Means of the three metrics, and vs ``ref``: ratios and worst per-trial ratio (total)."""
    trials = list(per_trial)
    means = [float(np.mean([per_trial[t][m] for t in trials])) for m in METRICS]
    if ref is None:
        return means, None
    rmeans = [float(np.mean([ref[t][m] for t in trials])) for m in METRICS]
    ratios = [a / b for a, b in zip(means, rmeans, strict=True)]
    worst = {}
    for m in (METRICS[0], METRICS[2]):
        r = {t: per_trial[t][m] / ref[t][m] for t in trials}
        w = max(r, key=lambda k: math.inf if math.isnan(r[k]) else r[k])
        worst[m] = (w.split("_", 1)[0], r[w])
    return means, (ratios, worst)


def _report(dims: str, name: str, loto: LotoResult, defaults: LotoResult, peer: str | None) -> None:
    ref = loto.references.get(peer) if peer else None
    print(f"\n== {dims} {name}" + (f" vs {peer} (same trials, same run)" if ref else ""))
    print(
        f"{'':<18}{'total':>8}{'heading':>9}{'inclin.':>9}"
        + (f"{'ratio tot':>11}{'ratio inc':>11}{'worst tot':>14}{'worst inc':>14}" if ref else "")
    )
    rows = [
        ("LOTO held-out", {f.trial: f.held_out for f in loto.folds}),
        ("in-sample best", {f.trial: f.in_sample for f in loto.folds}),
        ("defaults", {f.trial: f.held_out for f in defaults.folds}),
    ]
    if ref:
        rows.append((peer, ref))
    for label, per in rows:
        means, vs = _stats(per, ref if label != peer else None)
        cells = zip(means, (8, 9, 9), strict=True)
        line = f"{label:<18}" + "".join(f"{x:>{w}.3f}" for x, w in cells)
        if vs is not None:
            ratios, worst = vs
            wt, wi = worst[METRICS[0]], worst[METRICS[2]]
            line += f"{ratios[0]:>11.3f}{ratios[2]:>11.3f}"
            line += f"{wt[1]:>9.3f} ({wt[0]})" + f"{wi[1]:>9.3f} ({wi[0]})"
        print(line)
    short = loto.metric.removesuffix("_rmse_deg")
    print(f"picks ({loto.n_candidates} candidates; lowest mean {short} RMSE on the other trials):")
    for f in loto.folds:
        vals = " ".join(f"{k}={v}" for k, v in (f.values or {}).items()) or "(none)"
        print(f"  {f.trial:<36} {vals}")
    best = " ".join(f"{k}={v}" for k, v in (loto.in_sample_values or {}).items())
    print(f"  {'in-sample best (all trials)':<36} {best}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", nargs="?", type=Path, default=DEFAULT_DIR, help="BROAD trial dir")
    ap.add_argument("--grid", action="append", default=[], metavar="KEY=v1,v2",
                    help="replace the default grid (repeatable)")  # fmt: skip
    ap.add_argument("--factors", default="0.5,1,2", help="default grid: factors of each default")
    ap.add_argument("--filters", nargs="+", default=["mekf", "mekf-smooth"])
    ap.add_argument("--dims", nargs="+", type=int, choices=(9, 6), default=[9, 6])
    ap.add_argument("--metric-9d", default="total", help="9-D selection metric")
    ap.add_argument("--metric-6d", default="inclination", help="6-D selection metric")
    ap.add_argument("--workers", type=int, default=0, help="local Dask processes (0: here)")
    ap.add_argument("--tables", action="store_true", help="also print the per-trial tables")
    ap.add_argument("--json", type=Path, help="write every result as JSON")
    args = ap.parse_args()

    paths = list_broad_trials(args.dir)
    factors = tuple(float(x) for x in args.factors.split(",") if x.strip())
    peers = [p for p in ("vqf", "vqf-offline") if p in available_peers()]
    if not peers:
        print("note: vqf is not installed; no reference figures")
    print(f"BROAD leave-one-trial-out: {len(paths)} trials in {args.dir}")
    client = cluster = None
    if args.workers > 0:
        from distributed import Client, LocalCluster

        cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None,
                               silence_logs=logging.ERROR)  # fmt: skip
        client = Client(cluster)
    out: dict[str, Any] = {"trials": [p.stem for p in paths], "configs": []}
    t0 = time.perf_counter()
    try:
        for d in args.dims:
            use_mag = d == 9
            refs = reference_scores(paths, peer_estimators(peers, use_mag=use_mag)) if peers else {}
            for name in args.filters:
                cls = get_filter(name)
                if args.grid:
                    grid = grid_from_strings(cls.params_type, args.grid)
                else:
                    grid, notes = physical_grid(name, factors, use_mag)
                    for n in notes:
                        print(f"note: {n}")
                shown = "; ".join(f"{k}={','.join(map(str, v))}" for k, v in grid.items())
                print(f"\n[{time.perf_counter() - t0:6.1f} s] {d}-D {name}: grid {shown}")
                metric = args.metric_9d if use_mag else args.metric_6d
                loto = run_loto(paths, name, grid, client, use_mag=use_mag, metric=metric,
                                references=refs)  # fmt: skip
                defaults = score_fixed(paths, name, None, client, use_mag=use_mag,
                                       metric=metric, references=refs)  # fmt: skip
                if args.tables:
                    print(loto.table() + "\n\n" + defaults.table())
                peer = MATCHING_PEER.get(name, "") + ("" if use_mag else "-6d")
                _report(f"{d}-D", name, loto, defaults, peer if peer in refs else None)
                out["configs"].append({"dims": d, "filter": name, "loto": loto.as_dict(),
                                       "defaults": defaults.as_dict()})  # fmt: skip
    finally:
        if client is not None:
            client.close()
            cluster.close()
    print(f"\n({time.perf_counter() - t0:.1f} s; ratio = poise / reference, < 1 is better;"
          " worst = largest per-trial ratio, (trial number))")  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(out, indent=2, default=str))
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
