"""Figures for the demo and the reports, drawn with matplotlib's Agg backend (no screen)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from poise.sim.experiments import METHOD_LABELS, DemoResult, TwinDemoResult  # noqa: E402

__all__ = ["demo_figure", "twin_figure"]

_CTRL_LABEL = {"pid": "PID (cascade)", "lqr": "LQR", "pid-tilt": "PD on tilt"}


def twin_figure(result: TwinDemoResult, path: str | Path) -> Path:
    """Draw the twin's six panels (first seed) and save them as a PNG.

    Panels: tilt after release from the initial tilt, PID and LQR; tilt around the tap;
    motor voltage; wheel speed; the Kalman filter's tilt against the truth and the
    dual-accelerometer angle it fuses; each estimator's error in the loop (LQR).

    Parameters
    ----------
    result : TwinDemoResult
        From :func:`poise.sim.experiments.run_twin_demo`.
    path : str or Path
        Output file (``.png``); parent directories are created.

    Returns
    -------
    Path
    """
    runs = result.runs
    rec, tp = result.scenarios[0].name, result.scenarios[1].name
    fig, ax = plt.subplots(2, 3, figsize=(16, 8.5), constrained_layout=True)
    for i, c in enumerate(("pid", "lqr")):
        col, lab = f"C{i}", _CTRL_LABEL[c]
        r, q = runs[f"{c}/{rec}"], runs[f"{c}/{tp}"]
        ax[0, 0].plot(r.t, np.degrees(r.x[:, 0]), col, lw=1.2, label=lab)
        ax[0, 1].plot(q.t, np.degrees(q.x[:, 0]), col, lw=1.2, label=lab)
        ax[0, 2].step(r.t, r.u, col, lw=0.9, where="post", label=f"{lab}, {rec}")
        ax[0, 2].step(q.t, q.u, col, lw=0.7, ls="--", where="post", alpha=0.7,
                      label=f"{lab}, {tp}")  # fmt: skip
        ax[1, 0].plot(r.t, r.x[:, 2], col, lw=1.0, label=f"{lab}, {rec}")
        ax[1, 0].plot(q.t, q.x[:, 2], col, lw=0.8, ls="--", label=f"{lab}, {tp}")
    ax[0, 0].set(title=f"Tilt, {rec} (seed {result.seeds[0]})", xlabel="t (s)", ylabel="tilt (°)")
    ax[0, 1].set(title=f"Tilt, {tp} at t = {result.scenarios[1].tap_time:g} s", xlabel="t (s)",
                 ylabel="tilt (°)")  # fmt: skip
    ax[0, 2].set(title="Motor voltage (8-bit PWM)", xlabel="t (s)", ylabel="u (V)")
    ax[1, 0].set(title="Wheel speed (relative to the body)", xlabel="t (s)",
                 ylabel="φ̇ (rad/s)")  # fmt: skip
    kf = runs["estimator:kalman"]
    ts = kf.t_sensor
    a = ax[1, 1]
    a.plot(ts, np.degrees(kf.estimated("theta_acc")), "0.6", lw=0.6,
           label="dual-accelerometer angle (5.5)")  # fmt: skip
    a.plot(ts, np.degrees(kf.x_sensor[:, 0]), "k", lw=1.4, label="truth")
    a.plot(ts, np.degrees(kf.estimated("theta")), "C3", lw=1.0, label="Kalman filter (5.6–5.9)")
    a.set(title="Tilt estimate in the loop (LQR)", xlabel="t (s)", ylabel="tilt (°)",
          xlim=(0, min(2.0, float(ts[-1]))))  # fmt: skip
    a = ax[1, 2]
    labels = (("kalman", "Kalman"), ("complementary", "complementary c = 0.97"),
              ("adaptive", "adaptive Kalman (5.3)"))  # fmt: skip
    for i, (key, lab) in enumerate(labels):
        r = runs[f"estimator:{key}"]
        a.plot(r.t_sensor, np.degrees(r.estimated("theta") - r.x_sensor[:, 0]), f"C{i + 3}",
               lw=0.8, label=lab)  # fmt: skip
    a.set(title="Estimation error in the loop (LQR)", xlabel="t (s)", ylabel="estimate − truth (°)")
    for a in ax.flat:
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7, loc="best")
    fig.suptitle(
        "poise demo — digital twin of the thesis prototype: PID vs LQR, estimators in the loop"
    )
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def demo_figure(result: DemoResult, path: str | Path) -> Path:
    """Draw the demo's four panels and save them as a PNG.

    Panels: roll and pitch from the accelerometer against the truth; yaw from the
    magnetometer against the truth; the total attitude error of each gyro integrator with an
    ideal gyro; the same with the noisy, biased gyro.

    Parameters
    ----------
    result : DemoResult
        From :func:`poise.sim.experiments.run_measurement_experiment`.
    path : str or Path
        Output file (``.png``); parent directories are created.

    Returns
    -------
    Path
        The file written.
    """
    s = result.series
    t = s["t"]
    fig, ax = plt.subplots(2, 2, figsize=(13, 8), constrained_layout=True)
    a = ax[0, 0]
    a.plot(t, s["roll_true_deg"], "k", lw=1.2, label="roll, truth")
    a.plot(t, s["roll_acc_deg"], "C0", lw=0.6, alpha=0.8, label="roll, accelerometer (3.4)")
    a.plot(t, s["pitch_true_deg"], "k--", lw=1.2, label="pitch, truth")
    a.plot(t, s["pitch_acc_deg"], "C1", lw=0.6, alpha=0.8, label="pitch, accelerometer (3.5)")
    a.set(title="Tilt from the accelerometer", xlabel="t (s)", ylabel="angle (°)")
    a.legend(fontsize=8, loc="upper right")

    a = ax[0, 1]
    a.plot(t, s["yaw_true_deg"], "k.", ms=1.5, label="yaw, truth")
    a.plot(t, s["yaw_mag_deg"], "C2.", ms=1.0, alpha=0.6, label="yaw, magnetometer (3.10)")
    a.set(title="Tilt-compensated yaw (ENU)", xlabel="t (s)", ylabel="yaw (°)", ylim=(-185, 185))
    a.legend(fontsize=8, loc="upper right")

    tt = t[1:]
    for a, key, title in (
        (ax[1, 0], "ideal", "Gyro integration, ideal gyro (mid-step rate)"),
        (ax[1, 1], "noisy", "Gyro integration, noisy and biased gyro"),
    ):
        for i, (method, label) in enumerate(METHOD_LABELS.items()):
            err = s[f"{key}/{method.value}"]
            a.semilogy(tt, err.clip(1e-12), f"C{i}", lw=0.9, label=label)
        a.set(title=title, xlabel="t (s)", ylabel="total attitude error (°)")
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8, loc="lower right")
    fig.suptitle(
        f"poise demo — synthetic motion, seed {result.seed}, "
        f"{result.motion.spec.duration:g} s at {result.motion.spec.rate_hz:g} Hz"
    )
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
