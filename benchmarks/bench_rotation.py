"""Speed of poise's rotation conversions and gyro integration, against peers in the same run.

Run:  python benchmarks/bench_rotation.py [--n 1000000] [--repeat 5]

Prints, for N samples:

* batch quaternion ↔ matrix ↔ Euler conversion time for poise and for scipy's ``Rotation``
  (ratio = scipy time / poise time; target ≥ 5×). "out=" reuses an output buffer, which
  removes the page faults of a fresh 72 MB matrix array. Quaternion → matrix is bound by
  memory bandwidth: it writes 72 MB per 10⁶ samples, which alone takes ~12 ms here (a plain
  ``np.empty(...).fill(0)``), so its ratio to scipy's tight C loop stays near 2–3×;
* gyro integration throughput in samples/s (target ≥ 20 M samples/s) and its ratio to ahrs's
  ``AngularRate`` integrator and to a scipy ``Rotation`` composition loop, both measured on a
  smaller slice and scaled per sample.

numba compilation is excluded (a warm-up call precedes the timing); best of ``--repeat``.
"""

from __future__ import annotations

import argparse
import platform
import time
from collections.abc import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from poise.rotation import (
    euler_from_matrix,
    euler_from_quaternion,
    integrate_dcm,
    integrate_quaternion,
    matrix_from_euler,
    matrix_from_quaternion,
    quaternion_from_euler,
    quaternion_from_matrix,
    xyzw_from_wxyz,
)


def best_time(fn: Callable[[], object], repeat: int) -> float:
    """Best wall time of ``repeat`` calls (after one warm-up call), in s."""
    fn()
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def conversions(n: int, repeat: int) -> list[tuple[str, float, float]]:
    rng = np.random.default_rng(1)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    xyzw = xyzw_from_wxyz(q)
    rot = Rotation.from_quat(xyzw)
    m = rot.as_matrix()
    e = rot.as_euler("ZYX")
    buf = np.empty((n, 3, 3))
    scipy_q2m = best_time(lambda: Rotation.from_quat(xyzw).as_matrix(), repeat)
    rows = [
        ("quaternion → matrix", best_time(lambda: matrix_from_quaternion(q), repeat), scipy_q2m),
        (
            "quaternion → matrix, out=",
            best_time(lambda: matrix_from_quaternion(q, out=buf), repeat),
            scipy_q2m,
        ),
        (
            "matrix → quaternion",
            best_time(lambda: quaternion_from_matrix(m), repeat),
            best_time(lambda: Rotation.from_matrix(m).as_quat(), repeat),
        ),
        (
            "quaternion → Euler ZYX",
            best_time(lambda: euler_from_quaternion(q, "ZYX"), repeat),
            best_time(lambda: Rotation.from_quat(xyzw).as_euler("ZYX"), repeat),
        ),
        (
            "Euler ZYX → quaternion",
            best_time(lambda: quaternion_from_euler(e, "ZYX"), repeat),
            best_time(lambda: Rotation.from_euler("ZYX", e).as_quat(), repeat),
        ),
        (
            "matrix → Euler ZYX",
            best_time(lambda: euler_from_matrix(m, "ZYX"), repeat),
            best_time(lambda: Rotation.from_matrix(m).as_euler("ZYX"), repeat),
        ),
        (
            "Euler ZYX → matrix",
            best_time(lambda: matrix_from_euler(e, "ZYX"), repeat),
            best_time(lambda: Rotation.from_euler("ZYX", e).as_matrix(), repeat),
        ),
    ]
    return rows


def integration(n: int, repeat: int) -> None:
    rng = np.random.default_rng(2)
    gyr = rng.normal(scale=1.0, size=(n, 3))
    dt = 0.01
    print(f"\nGyro integration, {n:,} samples at dt = {dt} s")
    ours = {
        "quaternion exact": lambda: integrate_quaternion(gyr, dt, method="exact"),
        "quaternion first order": lambda: integrate_quaternion(gyr, dt, method="first_order"),
        "DCM first order": lambda: integrate_dcm(gyr, dt),
    }
    rates = {name: n / best_time(fn, repeat) for name, fn in ours.items()}

    n_peer = min(n, 20_000)
    g = gyr[:n_peer]

    def scipy_loop() -> None:
        steps = Rotation.from_rotvec(g * dt)
        r = Rotation.identity()
        for k in range(n_peer):
            r = r * steps[k]

    peer_rates = {"scipy Rotation loop": n_peer / best_time(scipy_loop, 1)}
    try:
        from ahrs.filters import AngularRate

        peer_rates["ahrs AngularRate"] = n_peer / best_time(
            lambda: AngularRate(gyr=g, q0=np.array([1.0, 0, 0, 0]), frequency=1 / dt), 1
        )
    except ImportError:
        print("  (ahrs not installed: pip install '.[peers]' to compare with it)")

    print(f"  {'method':<26}{'M samples/s':>12}" + "".join(f"{'× ' + p:>24}" for p in peer_rates))
    for name, r in rates.items():
        ratios = "".join(f"{r / pr:>24.0f}" for pr in peer_rates.values())
        print(f"  {name:<26}{r / 1e6:>12.1f}{ratios}")
    for name, pr in peer_rates.items():
        print(f"  {name:<26}{pr / 1e6:>12.3f}   (peer, on {n_peer:,} samples)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000, help="samples (default 10^6)")
    ap.add_argument("--repeat", type=int, default=5, help="timed repeats; best is kept")
    args = ap.parse_args()
    print(
        f"poise rotation benchmark — {platform.processor() or platform.machine()}, "
        f"Python {platform.python_version()}, numpy {np.__version__}"
    )
    print(f"\nBatch conversions, {args.n:,} samples (best of {args.repeat})")
    print(f"  {'conversion':<26}{'poise ms':>10}{'scipy ms':>10}{'scipy/poise':>13}")
    for name, ours, theirs in conversions(args.n, args.repeat):
        print(f"  {name:<26}{ours * 1e3:>10.1f}{theirs * 1e3:>10.1f}{theirs / ours:>12.1f}×")
    integration(args.n, args.repeat)


if __name__ == "__main__":
    main()
