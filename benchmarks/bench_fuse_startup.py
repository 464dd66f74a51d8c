"""``poise fuse`` on a 30 s log, start-up included, against a VQF script doing the same job.

Issue 9's target: ≤ 0.5 s wall for ``poise fuse`` on a 30 s log with a warm cache. Each run
is a fresh process (what a user waits for): ``poise fuse LOG --filter mekf -o OUT`` against
``python -c`` that imports vqf, reads the same CSV with numpy, runs VQF 9-D and writes the
quaternions. Rows:

* ``poise fuse``: the warm start, which calls the kernels' saved native object code without
  importing numba (:mod:`poise._native`; the cache is a fresh temporary folder, filled by
  the first, untimed run, whose time is printed as "first run");
* ``poise fuse, numba path``: the same with ``POISE_NATIVE=0`` (numba's own cache, warm);
* two floors measured in the same way: the interpreter with numpy, and numpy + numba + the
  first call of one cached trivial numba function (numba initialises its compiler then,
  whatever the function).

This machine's environment sets ``PYTHONDONTWRITEBYTECODE=1``, under which an editable
install recompiles every poise module from source in each process (a user's ``pip install``
has bytecode); the benchmark removes it for every command it times, peers included.

Run: ``python benchmarks/bench_fuse_startup.py [--repeat 7] [--rate 100]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

VQF_SCRIPT = r"""
import sys, numpy as np
from vqf import VQF
path, out = sys.argv[1], sys.argv[2]
d = np.loadtxt(path, delimiter=",", skiprows=1)
t, gyr, acc, mag = d[:, 0], d[:, 1:4], d[:, 4:7], d[:, 7:10]
dt = float(np.median(np.diff(t)))
res = VQF(dt).updateBatch(np.ascontiguousarray(gyr), np.ascontiguousarray(acc),
                          np.ascontiguousarray(mag))
np.savetxt(out, np.column_stack([t, res["quat9D"]]), delimiter=",", fmt="%.9f")
"""

NUMPY_FLOOR = "import numpy"

NUMBA_FLOOR = r"""
import sys
sys.path.insert(0, sys.argv[1])
import numpy, nbfloor
nbfloor.f(1.0)
"""


def make_log(path: Path, seconds: float, rate: float) -> None:
    """A 9-D log of slow hand-like motion (poise's CSV IMU log format)."""
    import numpy as np

    from poise.io.imu_csv import write_imu_csv

    n = int(seconds * rate)
    rng = np.random.default_rng(0)
    t = np.arange(n) / rate
    gyr = 0.5 * np.sin(np.outer(t, [0.7, 1.1, 0.3])) + rng.normal(0, 0.01, (n, 3))
    acc = np.tile([0.0, 0.0, 9.81], (n, 1)) + rng.normal(0, 0.05, (n, 3))
    mag = np.tile([20.0, 0.0, -40.0], (n, 1)) + rng.normal(0, 0.3, (n, 3))
    write_imu_csv(path, t, gyr=gyr, acc=acc, mag=mag)


def wall(cmd: list[str], repeat: int, env: dict[str, str]) -> tuple[float, float]:
    """Wall time in s of a first run of ``cmd``, and the median of ``repeat`` runs after it."""
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env=env)
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, env=env)
        times.append(time.perf_counter() - t0)
    return first, statistics.median(times)


def main() -> None:
    """Make the log, time each command, print the figures and the ratios."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--rate", type=float, default=100.0, help="sample rate of the log, Hz")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="poise-startup-"))
    log = tmp / "log30.csv"
    make_log(log, 30.0, args.rate)
    (tmp / "nbfloor.py").write_text(
        "import numba\n@numba.njit(cache=True)\ndef f(x):\n    return x + 1.0\n"
    )
    poise_exe = str(Path(sys.executable).with_name("poise"))
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["POISE_NATIVE_CACHE"] = str(tmp / "native")
    fuse = [poise_exe, "fuse", str(log), "--filter", "mekf", "-o", str(tmp / "o.csv"), "-q"]
    rows = {
        "poise fuse --filter mekf": (fuse, env),
        "poise fuse, numba path": (fuse, {**env, "POISE_NATIVE": "0"}),
        "vqf script (9-D)": ([sys.executable, "-c", VQF_SCRIPT, str(log), str(tmp / "v.csv")], env),
        "floor: python + numpy": ([sys.executable, "-c", NUMPY_FLOOR], env),
        "floor: + numba, one cached call": ([sys.executable, "-c", NUMBA_FLOOR, str(tmp)], env),
    }
    res, first = {}, {}
    for name, (cmd, e) in rows.items():
        try:
            first[name], res[name] = wall(cmd, args.repeat, e)
        except (subprocess.CalledProcessError, FileNotFoundError) as exc:
            print(f"{name}: failed ({exc})", file=sys.stderr)
    print(f"30 s log at {args.rate:g} Hz ({int(30 * args.rate)} rows), median of {args.repeat}")
    for name, secs in res.items():
        print(f"  {name:34s} {secs:6.3f} s   (first run {first[name]:6.3f} s)")
    p = res.get("poise fuse --filter mekf")
    nb = res.get("poise fuse, numba path")
    if p is not None and nb is not None:
        print(f"numba path / native start: {nb / p:.2f}×")
    v = res.get("vqf script (9-D)")
    f = res.get("floor: + numba, one cached call")
    if p is not None and v is not None:
        print(f"poise/vqf wall {p / v:.2f}×; target ≤ 0.5 s: {'met' if p <= 0.5 else 'not met'}")
    if p is not None and f is not None:
        print(f"poise above the numba floor: {p - f:.3f} s")


if __name__ == "__main__":
    main()
