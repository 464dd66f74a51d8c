"""Speed of the 1-D estimators (thesis 3.37–3.40 and 5.6–5.9), against peers in the same run.

Run:  python benchmarks/bench_fusion1d.py [--n 10000000] [--repeat 5] [--peer-n 20000]

Prints throughput in samples/s of

* the complementary filter (target ≥ 50 M samples/s) and scipy's ``lfilter`` computing the
  same first-order recursion (a C loop; the complementary filter is one IIR section);
* the [θ, bias] Kalman filter (target ≥ 25 M samples/s), filterpy's ``KalmanFilter``
  predict/update loop and a plain NumPy matrix loop (both on ``--peer-n`` samples, scaled per
  sample);
* the motion-adaptive Kalman filter (5.2–5.3);

and the Kalman/complementary cost ratio (the thesis measured 3.24 on an Arduino, Fig. 29).
Each poise figure is the full public ``run()`` (input checks, result arrays) and, separately,
the numba kernel alone on preallocated buffers. numba compilation is excluded (a warm-up call
precedes the timing); best of ``--repeat``.
"""

from __future__ import annotations

import argparse
import math
import platform
import time
from collections.abc import Callable

import numpy as np
from scipy import signal

from poise.fusion.adaptive import AdaptiveKFParams, AdaptiveThetaBiasKF, _adaptive_kf_impl
from poise.fusion.complementary1d import Complementary1D, Complementary1DParams
from poise.fusion.complementary1d import _complementary_impl as comp_impl
from poise.fusion.kalman1d import ThetaBiasKF, ThetaBiasKFParams, _theta_bias_kf_impl

DT = 0.01


def best_time(fn: Callable[[], object], repeat: int) -> float:
    """Best wall time of ``repeat`` calls (after one warm-up call), in s."""
    fn()
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def signals(n: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(7)
    t = np.arange(n) * DT
    omega = 0.8 * np.cos(1.3 * t) + 0.02 + rng.normal(0, 0.006, n)
    z = 0.6 * np.sin(1.3 * t) + rng.normal(0, 0.01, n)
    return omega, z


def filterpy_loop(omega: np.ndarray, z: np.ndarray, p: ThetaBiasKFParams) -> np.ndarray:
    from filterpy.kalman import KalmanFilter

    kf = KalmanFilter(dim_x=2, dim_z=1, dim_u=1)
    kf.F = np.array([[1.0, -DT], [0.0, 1.0]])
    kf.B = np.array([[DT], [0.0]])
    kf.H = np.array([[1.0, 0.0]])
    kf.Q = p.process_noise(DT)
    kf.R = np.array([[p.accel_angle_std**2]])
    out = np.empty(len(z))
    for k in range(len(z)):
        kf.predict(u=omega[k])
        kf.update(z[k])
        out[k] = kf.x[0, 0]
    return out


def numpy_loop(omega: np.ndarray, z: np.ndarray, p: ThetaBiasKFParams) -> np.ndarray:
    A = np.array([[1.0, -DT], [0.0, 1.0]])
    B = np.array([DT, 0.0])
    H = np.array([[1.0, 0.0]])
    Q = p.process_noise(DT)
    R = p.accel_angle_std**2
    x, P = np.zeros(2), np.eye(2)
    eye = np.eye(2)
    out = np.empty(len(z))
    for k in range(len(z)):
        x = A @ x + B * omega[k]
        P = A @ P @ A.T + Q
        K = P @ H.T / (H @ P @ H.T + R)
        x = x + K[:, 0] * (z[k] - x[0])
        M = eye - K @ H
        P = M @ P @ M.T + R * (K @ K.T)
        out[k] = x[0]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000_000, help="samples for poise and lfilter")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--peer-n", type=int, default=20_000, help="samples for the Python loops")
    args = ap.parse_args()
    n, rep = args.n, args.repeat
    omega, z = signals(n)
    print(f"poise 1-D estimators, N = {n:,} samples, best of {rep}")
    print(f"machine: {platform.machine()}, {platform.processor() or 'cpu'}, "
          f"python {platform.python_version()}, numpy {np.__version__}")  # fmt: skip

    comp = Complementary1D(Complementary1DParams(gain=0.97), DT)
    kf = ThetaBiasKF(ThetaBiasKFParams(), DT)
    akf = AdaptiveThetaBiasKF(AdaptiveKFParams(), DT)
    kp = kf.params
    ap_ = akf.params

    def fresh(f: object) -> Callable[[], object]:
        def run() -> object:
            f.reset()  # type: ignore[attr-defined]
            return f.run(omega, z)  # type: ignore[attr-defined]

        return run

    out1 = np.empty(n)
    fl = np.empty(n, dtype=np.uint8)
    dt_arr = np.array([DT])
    out4 = np.empty((4, n))
    out6 = np.empty((6, n))

    def comp_kernel() -> object:
        return comp_impl(omega, z, dt_arr, comp.tau, False, 0.0, False, out1, fl)

    def kf_kernel() -> object:
        st = np.array([0.0, 0.0, 1.0, 0.0, 1.0])
        return _theta_bias_kf_impl(omega, z, dt_arr, kp.gyro_noise_std, kp.bias_rw_std,
                                   kp.accel_angle_std**2, False, st, False, out4, fl)  # fmt: skip

    def akf_kernel() -> object:
        st = np.array([0.0, 0.0, 1.0, 0.0, 1.0, 0.0, math.nan])
        return _adaptive_kf_impl(omega, z, dt_arr, ap_.gyro_noise_std, ap_.bias_rw_std,
                                 ap_.accel_angle_std**2, ap_.sharpness_gain, ap_.sharpness_tau,
                                 True, False, st, False, out6, fl)  # fmt: skip

    c = 0.97
    x_in = c * DT * omega + (1 - c) * z

    def lfilter() -> object:
        return signal.lfilter([1.0], [1.0, -c], x_in)

    t = {
        "complementary run()": best_time(fresh(comp), rep),
        "complementary kernel": best_time(comp_kernel, rep),
        "scipy lfilter (same recursion)": best_time(lfilter, rep),
        "kalman run()": best_time(fresh(kf), rep),
        "kalman kernel": best_time(kf_kernel, rep),
        "adaptive kalman run()": best_time(fresh(akf), rep),
        "adaptive kalman kernel": best_time(akf_kernel, rep),
    }
    m = min(args.peer_n, n)
    peers = {
        "filterpy KalmanFilter loop": best_time(lambda: filterpy_loop(omega[:m], z[:m], kp), 1)
        * n
        / m,
        "plain NumPy matrix loop": best_time(lambda: numpy_loop(omega[:m], z[:m], kp), 1) * n / m,
    }
    # the references agree with the kernel (sanity: same filter)
    kf.reset()
    ref = kf.run(omega[:m], z[:m]).angle
    assert np.allclose(ref[100:], numpy_loop(omega[:m], z[:m], kp)[100:], atol=1e-3)

    print(f"\n{'estimator':34s} {'samples/s':>12s}  {'target':>8s}")
    targets = {"complementary run()": 50e6, "kalman run()": 25e6}
    for k, v in {**t, **peers}.items():
        tgt = targets.get(k)
        flag = "" if tgt is None else (f"{tgt / 1e6:.0f} M " + ("ok" if n / v >= tgt else "MISS"))
        print(f"{k:34s} {n / v:12.4g}  {flag:>8s}")
    print("\nratios (same run)")
    ratio = t["kalman kernel"] / t["complementary kernel"]
    print(f"  Kalman / complementary cost (kernels):  {ratio:.2f}  (thesis, Arduino: 3.24)")
    print(f"  Kalman / complementary cost (run()):    "
          f"{t['kalman run()'] / t['complementary run()']:.2f}")  # fmt: skip
    print(f"  adaptive / fixed Kalman cost (kernels): "
          f"{t['adaptive kalman kernel'] / t['kalman kernel']:.2f}")  # fmt: skip
    lf = t["scipy lfilter (same recursion)"]
    print(
        f"  complementary speed / scipy lfilter:    run() {lf / t['complementary run()']:.2f}x, "
        f"kernel {lf / t['complementary kernel']:.2f}x"
    )
    for k, v in peers.items():
        print(f"  Kalman vs {k + ':':31s} {v / t['kalman run()']:.0f}x faster")


if __name__ == "__main__":
    main()
