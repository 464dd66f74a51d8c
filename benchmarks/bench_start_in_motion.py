"""The MEKF started mid-swing: synthetic pendulum trials cut to begin at the first moving sample.

Run:  python benchmarks/bench_start_in_motion.py [--seeds 6]

For ``pendulum`` and ``pendulum_stale`` (:mod:`poise.fusion.synthetic`, seeds 0 … N−1, exact
truth) the initial rest is cut off, so the first sample is taken in a swing (IMU 0.3–1 m from
the pivot). Printed per trial, and as the mean over trials: the total RMSE over the movement
samples (BROAD's definition, degrees) of ``mekf`` with its initial averaging phase
(``acc_init_average``, the default), without it, and of VQF measured in the same run, and
the largest gyro-bias error of each MEKF (°/s).
"""

from __future__ import annotations

import argparse

import numpy as np

from poise.fusion.mekf import Mekf, MekfParams
from poise.fusion.metrics import broad_rmse
from poise.fusion.synthetic import make_trial


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=6, help="seeds 0 … N−1 per category")
    args = ap.parse_args()
    try:
        import vqf
    except ImportError:  # pragma: no cover - peers extra
        vqf = None
    rows = []
    print(f"{'trial':<20}{'mekf':>8}{'no-avg':>8}{'vqf':>8}{'bias err °/s (mekf, no-avg)':>30}")
    for cat in ("pendulum", "pendulum_stale"):
        for seed in range(args.seeds):
            t = make_trial(cat, seed)
            k0 = int(np.argmax(t.movement))
            g, a, m = t.gyr[k0:], t.acc[k0:], t.mag[k0:]
            ref, mov = t.quat_ref[k0:], t.movement[k0:]
            bias = np.array(t.meta["sensor"]["gyr"]["bias"])
            out, berr = [], []
            for on in (True, False):
                r = Mekf(MekfParams(acc_init_average=on), dt=t.dt).run(g, a, m)
                out.append(broad_rmse(r.quat, ref, mov).total_rmse_deg)
                berr.append(float(np.degrees(np.abs(r.bias - bias).max())))
            if vqf is not None:
                o = vqf.VQF(t.dt).updateBatch(*(np.ascontiguousarray(x) for x in (g, a, m)))
                out.append(broad_rmse(o["quat9D"], ref, mov).total_rmse_deg)
            else:
                out.append(float("nan"))
            rows.append(out)
            print(
                f"{cat + ' ' + str(seed):<20}{out[0]:8.2f}{out[1]:8.2f}{out[2]:8.2f}"
                f"{berr[0]:15.2f}{berr[1]:15.2f}"
            )
    mean = np.mean(rows, axis=0)
    print(f"{'mean':<20}{mean[0]:8.2f}{mean[1]:8.2f}{mean[2]:8.2f}")


if __name__ == "__main__":
    main()
