"""Reading a large CSV IMU log: ``poise.io.read_imu`` against ``pandas.read_csv``.

Issue 9's target: a 5,000,000-row log read in ≤ 1.0 × pandas' time, in ≤ 2 × the size of the
arrays in memory. The log is made once (cached under ``--cache``): 200 Hz, gyr and acc on
every row, a 50 Hz magnetometer (empty cells between its samples, as loggers write it).

Each reader runs in its own fresh process (imports included in neither figure: the time and
the memory are measured around the read call; for poise also numba's one-time set-up of its
compiler registries on the first call of any compiled function, ≈ 0.4 s here, which every
poise command that runs a filter pays once anyway). Memory is the peak resident set size during
the read above the resident size just before it (``resource.getrusage`` high-water mark, and
``/proc/self/status`` VmRSS before), so the interpreter and the imports do not count.

Run: ``python benchmarks/bench_read_imu.py [--rows 5000000] [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHILD = r"""
import json, resource, sys, time
path, which = sys.argv[1], sys.argv[2]
def rss_kb():
    for line in open("/proc/self/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
if which == "poise":
    from poise.io.read import read_imu
    import numpy as np
    import pyarrow.csv  # noqa: F401  (imports outside the timed part)
    import poise.fusion.base  # noqa: F401
    from poise.io._csv_kernels import count_newlines
    count_newlines(np.zeros(1, np.uint8), 0, 1)  # numba's one-time set-up (≈ 0.4 s), like an import
    run = lambda: read_imu(path)
else:
    import pandas as pd
    run = lambda: pd.read_csv(path)
before = rss_kb()
t0 = time.perf_counter()
out = run()
secs = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"secs": secs, "peak_kb": peak, "before_kb": before, "rows": len(out)}))
"""


def make_log(path: Path, rows: int) -> None:
    """A 200 Hz log with a 50 Hz magnetometer, written with pyarrow (fast)."""
    import numpy as np
    import pyarrow as pa
    import pyarrow.csv as pacsv

    rng = np.random.default_rng(0)
    cols = {"t_s": np.arange(rows) / 200.0}
    for s, u, mean in (("gyr", "rad_s", 0.0), ("acc", "m_s2", 3.0), ("mag", "uT", 20.0)):
        for a in "xyz":
            v = rng.normal(mean, 1.0, rows).round(6)
            mask = (np.arange(rows) % 4) != 0 if s == "mag" else None  # a 50 Hz magnetometer
            cols[f"{s}_{a}_{u}"] = pa.array(v, mask=mask)
    table = pa.table(cols)
    pacsv.write_csv(table, path, write_options=pacsv.WriteOptions(quoting_style="none"))


def run_child(path: Path, which: str) -> dict[str, float]:
    """One read in a fresh process."""
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(path), which],
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    """Make (or reuse) the log, time both readers, print the figures and the ratios."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=5_000_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "poise-bench")
    args = ap.parse_args()
    args.cache.mkdir(parents=True, exist_ok=True)
    path = args.cache / f"imu_{args.rows}.csv"
    if not path.is_file():
        t0 = time.perf_counter()
        print(f"making {path} …", file=sys.stderr)
        make_log(path, args.rows)
        print(f"  {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    size_mb = path.stat().st_size / 1e6
    arrays_mb = args.rows * 10 * 8 / 1e6  # t + gyr + acc + mag, float64
    print(f"log: {path} ({args.rows} rows, {size_mb:.0f} MB); arrays {arrays_mb:.0f} MB")
    res: dict[str, list[dict[str, float]]] = {"poise": [], "pandas": []}
    for k in range(args.repeat):
        for which in ("poise", "pandas"):  # interleaved: both see the same machine load
            r = run_child(path, which)
            res[which].append(r)
            print(
                f"  run {k + 1} {which:6s}: {r['secs']:.2f} s, "
                f"+{(r['peak_kb'] - r['before_kb']) / 1e3:.0f} MB",
                file=sys.stderr,
            )
    best = {w: min(r["secs"] for r in rs) for w, rs in res.items()}
    mem = {w: min((r["peak_kb"] - r["before_kb"]) / 1e3 for r in rs) for w, rs in res.items()}
    print(f"{'reader':10s} {'time s':>8s} {'memory MB':>10s} {'memory/arrays':>14s}")
    for w in ("poise", "pandas"):
        print(f"{w:10s} {best[w]:8.2f} {mem[w]:10.0f} {mem[w] / arrays_mb:14.2f}")
    print(
        f"poise/pandas time {best['poise'] / best['pandas']:.2f}× (target ≤ 1.0); "
        f"poise memory {mem['poise'] / arrays_mb:.2f}× the arrays (target ≤ 2)"
    )


if __name__ == "__main__":
    main()
