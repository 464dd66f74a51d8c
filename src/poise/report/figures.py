"""Figures for the demo and the reports, drawn with matplotlib's Agg backend (no screen)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import ArrayLike  # noqa: E402

from poise.io._atomic import atomic_savefig  # noqa: E402

if TYPE_CHECKING:  # the twin loads only for the demo's figures
    from poise.sim.experiments import DemoResult, TwinDemoResult

__all__ = [
    "demo_figure",
    "twin_figure",
    "orientation_figure",
    "bench_figure",
    "design_figure",
]


def _save(fig: plt.Figure, path: str | Path, dpi: float) -> Path:
    """Save ``fig`` atomically (parent directories created) and close it."""
    try:
        return atomic_savefig(fig, path, dpi=dpi)
    finally:
        plt.close(fig)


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
    return _save(fig, path, 100)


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
    from poise.sim.experiments import METHOD_LABELS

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
    return _save(fig, path, 110)


#: Most points drawn per line: longer series are thinned evenly (the figure cannot show more).
_MAX_POINTS = 20_000
#: Time bins of the flag raster.
_FLAG_BINS = 1_000


def _thin(n: int) -> slice:
    return slice(None, None, max(1, -(-n // _MAX_POINTS)))


def _flag_raster(flags: Mapping[str, ArrayLike], n: int) -> tuple[list[str], np.ndarray]:
    """Names of the flags that occur and, per name, the flagged fraction in each time bin."""
    names = [k for k, v in flags.items() if np.any(v)]
    edges = np.linspace(0, n, min(n, _FLAG_BINS) + 1).astype(int)
    img = np.zeros((len(names), len(edges) - 1))
    for i, k in enumerate(names):
        c = np.concatenate([[0], np.cumsum(np.asarray(flags[k], dtype=bool))])
        img[i] = (c[edges[1:]] - c[edges[:-1]]) / np.maximum(np.diff(edges), 1)
    return names, img


def orientation_figure(
    t: ArrayLike,
    rpy_deg: ArrayLike,
    path: str | Path,
    *,
    flags: Mapping[str, ArrayLike] | None = None,
    bias: ArrayLike | None = None,
    title: str = "",
) -> Path:
    """Roll, pitch and yaw over time, the flagged samples and the gyro bias, as a PNG.

    Panels: roll and pitch; yaw; a raster of the flags that occur (darker: a larger share of
    the time bin flagged); the gyro bias per axis in °/s when ``bias`` is given. Long series
    are thinned to at most 20,000 points per line (the flags are binned from every sample).

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times in s.
    rpy_deg : array_like, shape (N, 3)
        Roll, pitch, yaw in degrees (NaN: no estimate).
    path : str or Path
        PNG file (parent directories created; written atomically).
    flags : mapping of str to array_like of bool, shape (N,), optional
        Per-sample flags by name (e.g. ``FilterResult.flags``).
    bias : array_like, shape (N, 3), optional
        Gyro bias estimate in rad/s.
    title : str, default ""
        Figure title.

    Returns
    -------
    Path
        The written file.
    """
    tt = np.asarray(t, dtype=np.float64)
    a = np.asarray(rpy_deg, dtype=np.float64)
    n = len(tt)
    names, img = _flag_raster(flags or {}, n)
    rows = (
        [3.0, 2.0]
        + ([max(0.35 * len(names), 0.8)] if names else [])
        + ([2.0] if bias is not None else [])
    )
    fig, ax = plt.subplots(
        len(rows), 1, figsize=(12, 1.6 + 1.15 * sum(rows)), sharex=True,
        gridspec_kw={"height_ratios": rows}, constrained_layout=True, squeeze=False,
    )  # fmt: skip
    ax = ax[:, 0]
    k = _thin(n)
    ax[0].plot(tt[k], a[k, 0], "C0", lw=0.8, label="roll")
    ax[0].plot(tt[k], a[k, 1], "C1", lw=0.8, label="pitch")
    ax[0].set(ylabel="angle (°)", title=title or "Orientation")
    ax[0].legend(fontsize=8, loc="upper right")
    ax[1].plot(tt[k], a[k, 2], "C2.", ms=1.0, label="yaw")
    ax[1].set(ylabel="yaw (°)", ylim=(-185, 185), yticks=[-180, -90, 0, 90, 180])
    ax[1].legend(fontsize=8, loc="upper right")
    i = 2
    t0, t1 = (float(tt[0]), float(tt[-1])) if n else (0.0, 1.0)
    if names:
        ax[i].imshow(img, aspect="auto", interpolation="nearest", cmap="Reds", vmin=0, vmax=1,
                     extent=(t0, t1, len(names) - 0.5, -0.5))  # fmt: skip
        ax[i].set_yticks(range(len(names)), names, fontsize=8)
        ax[i].set_ylabel("flags")
        i += 1
    if bias is not None:
        b = np.degrees(np.asarray(bias, dtype=np.float64))
        for j, c in enumerate("xyz"):
            ax[i].plot(tt[k], b[k, j], f"C{j + 3}", lw=0.9, label=f"bias {c}")
        ax[i].set_ylabel("gyro bias (°/s)")
        ax[i].legend(fontsize=8, loc="upper right", ncol=3)
    for x in ax:
        x.grid(True, alpha=0.3)
    ax[-1].set_xlabel("t (s)")
    ax[-1].set_xlim(t0, t1 if t1 > t0 else t0 + 1.0)
    return _save(fig, path, 100)


def bench_figure(
    groups: Sequence[str],
    labels: Sequence[str],
    rmse: Mapping[str, Mapping[str, Mapping[str, float]]],
    path: str | Path,
    *,
    title: str = "",
    group_name: str = "trial",
) -> Path:
    """Grouped bars: each estimator's total, heading and inclination RMSE per trial (PNG).

    Parameters
    ----------
    groups : sequence of str
        Trials (or categories), in order along x.
    labels : sequence of str
        Estimators, one bar colour each.
    rmse : mapping
        ``{metric: {group: {label: degrees}}}`` for the metrics ``"total"``, ``"heading"``
        and ``"inclination"`` (a missing or NaN value draws no bar).
    path : str or Path
        PNG file (parent directories created; written atomically).
    title : str, default ""
        Figure title.
    group_name : str, default "trial"
        What the groups are (x label).

    Returns
    -------
    Path
        The written file.
    """
    metrics = [m for m in ("total", "heading", "inclination") if m in rmse]
    ng, nl = len(groups), max(len(labels), 1)
    width = min(max(8.0, 0.22 * ng * (nl + 1) + 2.0), 40.0)
    fig, ax = plt.subplots(len(metrics), 1, figsize=(width, 2.6 * len(metrics) + 1.2),
                           sharex=True, constrained_layout=True, squeeze=False)  # fmt: skip
    x = np.arange(ng)
    w = 0.8 / nl
    for a, m in zip(ax[:, 0], metrics, strict=True):
        for j, lab in enumerate(labels):
            v = np.array([rmse[m].get(g, {}).get(lab, np.nan) for g in groups], dtype=float)
            a.bar(x - 0.4 + w * (j + 0.5), np.nan_to_num(v, nan=0.0), w, color=f"C{j % 10}",
                  label=lab if m == metrics[0] else None)  # fmt: skip
        a.set_ylabel(f"{m} RMSE (°)")
        a.grid(True, axis="y", alpha=0.3)
    fig.legend(loc="outside right upper", fontsize=8, frameon=False)
    fig.suptitle(title or "Benchmark")
    ax[-1, 0].set_xticks(
        x,
        list(groups),
        rotation=60 if ng > 6 else 0,
        ha="right" if ng > 6 else "center",
        fontsize=8,
    )
    ax[-1, 0].set_xlabel(group_name)
    return _save(fig, path, 100)


def design_figure(
    t: ArrayLike,
    theta: ArrayLike,
    u: ArrayLike,
    poles_z: ArrayLike,
    path: str | Path,
    *,
    u_limit: float | None = None,
    u_label: str = "u",
    title: str = "",
) -> Path:
    """A controller design: the recovery from a tilt (tilt and input) and the closed-loop poles.

    Parameters
    ----------
    t : array_like, shape (N,)
        Times in s.
    theta : array_like, shape (N,)
        Tilt in rad.
    u : array_like, shape (N,) or (N - 1,)
        Input (A or V), held over each step.
    poles_z : array_like of complex
        Closed-loop poles of the sampled loop (z-plane).
    path : str or Path
        PNG file (parent directories created; written atomically).
    u_limit : float, optional
        Input limit, drawn as dashed lines.
    u_label : str, default "u"
        Input axis label (with its unit).
    title : str, default ""
        Figure title.

    Returns
    -------
    Path
        The written file.
    """
    tt = np.asarray(t, dtype=np.float64)
    uu = np.asarray(u, dtype=np.float64)
    z = np.asarray(poles_z, dtype=complex).ravel()
    fig = plt.figure(figsize=(13, 6), constrained_layout=True)
    gs = fig.add_gridspec(2, 2, width_ratios=(1.6, 1))
    a0 = fig.add_subplot(gs[0, 0])
    a0.plot(tt, np.degrees(np.asarray(theta, dtype=np.float64)), "C0", lw=1.2)
    a0.axhline(0.0, color="0.5", lw=0.6)
    a0.set(title="Recovery from a tilt (nonlinear plant, limits on)", ylabel="tilt (°)")
    a1 = fig.add_subplot(gs[1, 0], sharex=a0)
    a1.step(tt[: len(uu)], uu, "C1", lw=1.0, where="post")
    if u_limit is not None:
        for sgn in (1, -1):
            a1.axhline(sgn * u_limit, color="C3", lw=0.8, ls="--")
    a1.set(xlabel="t (s)", ylabel=u_label)
    a2 = fig.add_subplot(gs[:, 1])
    ang = np.linspace(0, 2 * np.pi, 361)
    a2.plot(np.cos(ang), np.sin(ang), "0.5", lw=0.8, label="unit circle")
    a2.plot(z.real, z.imag, "x", color="C3", ms=9, mew=2, label="closed-loop poles")
    a2.set(title="Closed-loop poles (z-plane)", xlabel="Re z", ylabel="Im z", aspect="equal")
    a2.legend(fontsize=8, loc="lower left")
    for a in (a0, a1, a2):
        a.grid(True, alpha=0.3)
    if title:
        fig.suptitle(title)
    return _save(fig, path, 100)
