"""Mass-property recovery on the simulated air-bearing platform (issue 13's must-show).

Run:  python benchmarks/mass_properties_recovery.py [--seeds 10] [--duration 60]
      [--method momentum|differential] [--uncalibrated] [--window 4] [--json FILE]

For each seed: a 60 s multisine excitation of the CubeSat-class preset
(:func:`poise.plants.cubesat_platform_params`) simulated with the consumer-MEMS IMU preset
(calibrated: noise, bias drift, quantisation and range; ``--uncalibrated`` keeps its fixed
bias, scale and misalignment errors, with only the rest bias removed), 4096-count encoders and
the MEKF attitude; then :func:`poise.calibrate.identify_mass_properties`. Printed per seed:

* the inertia error, each tensor entry relative to the largest principal moment (%), and the
  principal moments' errors relative to each moment (%);
* the centre-of-mass offset error (µm);
* whether the truth lies in the 95 % interval, per parameter.

Then the worst errors over the seeds against the targets (inertia 1 %, offset 0.1 mm) and the
CI coverage: the fraction of (seed, parameter) pairs with the truth inside its 95 % interval,
per group (the six inertia entries, the three unbalance components, the three principal
moments).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from poise.calibrate.mass_properties import identify_from_run, simulate_excitation
from poise.plants.platform_presets import cubesat_platform_params
from poise.sensors.presets import consumer_mems_imu

_IJ = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--method", default="momentum", choices=["momentum", "differential"])
    ap.add_argument("--window", type=float, default=4.0, help="momentum window (s)")
    ap.add_argument("--lag", type=int, default=4)
    ap.add_argument("--uncalibrated", action="store_true")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()

    params = cubesat_platform_params()
    truth_j = np.array([params.inertia[a, b] for a, b in _IJ])
    truth = np.r_[truth_j, params.unbalance]
    lam_true = np.linalg.eigvalsh(params.inertia)
    lmax = lam_true[-1]
    imu = consumer_mems_imu(with_errors=args.uncalibrated, lever_arm=np.array([0.05, 0.03, 0.08]))
    rows = []
    print(
        f"preset: M = {params.mass} kg, principal moments {np.round(lam_true, 5)} kg·m², "
        f"r = {np.round(params.com_offset * 1e6, 1)} µm; IMU {imu.name}"
        f"{' (uncalibrated)' if args.uncalibrated else ' (calibrated)'}; method {args.method}"
    )
    print(
        f"{'seed':>4} {'tilt°':>6} {'J err/λmax % (xx yy zz xy xz yz)':>42} "
        f"{'λ err %':>22} {'r err µm':>22} {'in CI':>6} {'cond':>6} {'s':>5}"
    )
    for seed in range(args.seeds):
        t0 = time.perf_counter()
        run = simulate_excitation(params, imu=imu, seed=seed, duration=args.duration)
        kw = {"method": args.method, "lag": args.lag}
        if args.method == "momentum":
            kw["window_s"] = args.window
        est = identify_from_run(run, **kw)
        el = time.perf_counter() - t0
        lo, hi = est.interval(0.95)
        inside = (truth >= lo[:9]) & (truth <= hi[:9])
        j_err = (est.theta[:6] - truth_j) / lmax * 100
        lam_err = (est.principal_moments - lam_true) / lam_true * 100
        k = est.quantile(0.95)
        lam_in = np.abs(est.principal_moments - lam_true) <= k * est.principal_moments_std
        r_err = (est.com_offset - params.com_offset) * 1e6
        rows.append(
            {
                "seed": seed,
                "max_tilt_deg": float(np.degrees(run.max_tilt)),
                "inertia_err_pct_of_lmax": j_err.tolist(),
                "principal_err_pct": lam_err.tolist(),
                "com_err_um": r_err.tolist(),
                "inside": inside.tolist(),
                "principal_inside": lam_in.tolist(),
                "condition": est.condition,
                "seconds": el,
            }
        )
        print(
            f"{seed:>4} {np.degrees(run.max_tilt):>6.1f} "
            f"{np.array2string(j_err, precision=3, suppress_small=True):>42} "
            f"{np.array2string(lam_err, precision=3, suppress_small=True):>22} "
            f"{np.array2string(r_err, precision=2, suppress_small=True):>22} "
            f"{int(inside.sum()):>3}/9 {est.condition:>6.1f} {el:>5.1f}"
        )
    j_all = np.array([r["inertia_err_pct_of_lmax"] for r in rows])
    l_all = np.array([r["principal_err_pct"] for r in rows])
    r_all = np.array([r["com_err_um"] for r in rows])
    ins = np.array([r["inside"] for r in rows])
    lin = np.array([r["principal_inside"] for r in rows])
    summary = {
        "seeds": args.seeds,
        "max_abs_inertia_err_pct_of_lmax": float(np.abs(j_all).max()),
        "max_abs_principal_err_pct": float(np.abs(l_all).max()),
        "max_abs_com_err_um": float(np.abs(r_all).max()),
        "max_com_err_norm_um": float(np.linalg.norm(r_all, axis=1).max()),
        "coverage_inertia": float(ins[:, :6].mean()),
        "coverage_unbalance": float(ins[:, 6:9].mean()),
        "coverage_principal": float(lin.mean()),
    }
    print()
    print(
        f"worst inertia entry error {summary['max_abs_inertia_err_pct_of_lmax']:.3f} % of λmax "
        f"(target 1 %); worst principal-moment error {summary['max_abs_principal_err_pct']:.3f} %"
    )
    print(
        f"worst centre-of-mass error {summary['max_com_err_norm_um']:.3f} µm (norm; target 100 µm)"
    )
    print(
        f"95 % CI coverage over {args.seeds} seeds: inertia entries "
        f"{summary['coverage_inertia']:.2f}, unbalance {summary['coverage_unbalance']:.2f}, "
        f"principal moments {summary['coverage_principal']:.2f}"
    )
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"summary": summary, "seeds": rows, "args": vars(args)}, f, indent=1)


if __name__ == "__main__":
    main()
