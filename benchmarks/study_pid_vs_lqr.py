"""The PID-against-LQR Monte Carlo verdict on a local Dask cluster, with its wall time.

Run:  python benchmarks/study_pid_vs_lqr.py [--seeds 10000] [--workers 2] [--mismatch 0.2]
      (the same study as ``poise study pid-vs-lqr --seeds 10000 --workers 2``)

Starts a ``distributed.LocalCluster`` on 127.0.0.1 (``--workers`` processes, one thread
each), runs :func:`poise.sim.studies.pid_vs_lqr` (cascaded PID and LQR on the same draws of
±20 % uniform mismatch of body mass, inertias, motor constant, friction and IMU arms, and
sensor noise; recovery from 4° and a 2 mN·m·s tap, 4 s each) and prints the table, the
verdict and the wall times (cluster start, study, total).

Measured (2 cores, 10 000 draws × 2 controllers × 2 scenarios = 40 000 runs): see the
closing note of issue 10; the numbers printed by this script are the reference.
"""

from __future__ import annotations

import argparse
import logging
import os
import platform
import sys
import time

from distributed import Client, LocalCluster

from poise.sim.studies import pid_vs_lqr


def main(argv: list[str] | None = None) -> int:
    """Run the study and print the table and the wall time."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10_000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--mismatch", type=float, default=0.2)
    ap.add_argument("--chunk", type=int, default=250)
    ap.add_argument("--json", default=None, help="also write the study's JSON here")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    cluster = LocalCluster(
        n_workers=a.workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=logging.ERROR,
    )
    with cluster, Client(cluster) as client:
        t1 = time.perf_counter()
        res = pid_vs_lqr(a.seeds, mismatch=a.mismatch, client=client, chunk=a.chunk)
        t2 = time.perf_counter()
    print(res.table())
    print()
    print(f"python {platform.python_version()}, {os.cpu_count()} CPUs, {a.workers} workers")
    print(f"cluster start {t1 - t0:.1f} s, study {t2 - t1:.1f} s "
          f"({res.metrics[..., 0].size} runs, {res.metrics[..., 0].size / (t2 - t1):.0f} runs/s), "
          f"total {time.perf_counter() - t0:.1f} s")  # fmt: skip
    if a.json:
        from poise._jsonio import json_text

        with open(a.json, "w", encoding="utf-8") as f:
            f.write(json_text(res.as_dict()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
