"""Figures for the demo and the reports, drawn with matplotlib's Agg backend (no screen)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from poise.sim.experiments import METHOD_LABELS, DemoResult  # noqa: E402

__all__ = ["demo_figure"]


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
