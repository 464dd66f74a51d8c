"""Figures of an air-bearing platform run (:class:`~poise.sim.platform_run.PlatformRun`).

Four figures, each a function returning a matplotlib figure (``poise simulate platform``
saves them as PNGs, the report embeds them): the attitude error (pointing against the
reference, the estimate's error and the MEKF's own 1σ), the wheel speeds against their
limit, the wheel and body torques, and the angular momentum about the bearing's centre (with
the wheels' capacity); a fifth for runs with thrusters (thruster slew or desaturation): the
fuel used (against the thesis's ``γ · 2 I ω_max`` for a slew) and the thruster torque.
Degrees and rpm are display units only.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from poise.io._atomic import atomic_savefig  # noqa: E402

__all__ = [
    "FIGURES",
    "attitude_error_figure",
    "wheel_speed_figure",
    "torque_figure",
    "momentum_figure",
    "thruster_figure",
    "save_platform_figures",
]

_RPM = 60.0 / (2.0 * math.pi)


def _slew_marks(ax: plt.Axes, run: object) -> None:
    info = run.info  # type: ignore[attr-defined]
    for t in (info["slew_start"], info["slew_end"]):
        ax.axvline(t, color="0.6", lw=0.8, ls=":")


def _title(run: object, what: str) -> str:
    i = run.info  # type: ignore[attr-defined]
    ax = ",".join(f"{v:g}" for v in np.round(i["axis"], 3))
    ctrl = "thrusters" if i.get("actuator") == "thrusters" else i["controller"]
    if i.get("unload", "none") != "none":
        ctrl += f", {i['unload']} unloading"
    turn = f"{math.degrees(i['angle']):g}° slew about ({ax})" if i["angle"] else "hold"
    return f"{what}: {turn}, {ctrl}, {i['estimator']}"


def attitude_error_figure(run: object) -> plt.Figure:
    """Pointing error (true against reference), estimation error and the MEKF's 1σ, in °.

    Parameters
    ----------
    run : PlatformRun
        The run to plot (:class:`~poise.sim.platform_run.PlatformRun`): its tick times
        ``t`` (s), ``attitude_error`` and, with the MEKF, ``estimation_error`` and
        ``att_sigma`` (rad; plotted in ° on a log scale, floored at 1e-4°).

    Returns
    -------
    matplotlib.figure.Figure
        One axes against time, the slew's start and end marked.
    """
    fig, ax = plt.subplots(figsize=(8, 4.2), layout="constrained")
    t = run.t  # type: ignore[attr-defined]
    floor = 1e-4
    ax.semilogy(t, np.maximum(np.degrees(run.attitude_error), floor), lw=1.0,  # type: ignore[attr-defined]
                label="pointing error |q_true vs q_ref|")  # fmt: skip
    if run.info["estimator"] == "mekf":  # type: ignore[attr-defined]
        ax.semilogy(t, np.maximum(np.degrees(run.estimation_error), floor), lw=1.0,  # type: ignore[attr-defined]
                    label="estimation error |q_est vs q_true|")  # fmt: skip
        sig = run.att_sigma  # type: ignore[attr-defined]
        ax.semilogy(t, np.degrees(np.hypot(sig[:, 0], sig[:, 1])), lw=0.9, ls="--",
                    label="MEKF's own 1σ, tilt")  # fmt: skip
        ax.semilogy(t, np.degrees(sig[:, 2]), lw=0.9, ls="--", label="MEKF's own 1σ, heading")
    _slew_marks(ax, run)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("angle (°)")
    ax.set_title(_title(run, "attitude error"), fontsize=10)
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(True, which="both", alpha=0.3)
    return fig


def wheel_speed_figure(run: object) -> plt.Figure:
    """True and encoder wheel speeds (rpm) with the speed limit.

    Parameters
    ----------
    run : PlatformRun
        The run to plot (:class:`~poise.sim.platform_run.PlatformRun`): its ``wheel_speed``
        and ``wheel_speed_meas`` (rad/s, shape (N, n)) and ``info["speed_limit"]`` (rad/s),
        shown in rpm.

    Returns
    -------
    matplotlib.figure.Figure
        One line per wheel (thin: the encoder's), the limits ``±Ω_max`` dashed.
    """
    fig, ax = plt.subplots(figsize=(8, 4.2), layout="constrained")
    t = run.t  # type: ignore[attr-defined]
    ws, wm = run.wheel_speed, run.wheel_speed_meas  # type: ignore[attr-defined]
    for i in range(ws.shape[1]):
        (line,) = ax.plot(t, ws[:, i] * _RPM, lw=1.1, label=f"wheel {i + 1}")
        ax.plot(t, wm[:, i] * _RPM, lw=0.5, alpha=0.5, color=line.get_color())
    lim = run.info["speed_limit"] * _RPM  # type: ignore[attr-defined]
    for s in (lim, -lim):
        ax.axhline(s, color="k", lw=0.8, ls="--")
    _slew_marks(ax, run)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("speed (rpm; thin: encoder)")
    ax.set_title(_title(run, "wheel speeds"), fontsize=10)
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(True, alpha=0.3)
    return fig


def torque_figure(run: object) -> plt.Figure:
    """Applied wheel motor torques and the body torque they make, mN·m.

    Parameters
    ----------
    run : PlatformRun
        The run to plot (:class:`~poise.sim.platform_run.PlatformRun`): its applied
        ``wheel_torque`` (N·m, shape (N, n)) and ``body_torque`` (N·m, shape (N, 3), body
        frame), drawn as steps held over each control period.

    Returns
    -------
    matplotlib.figure.Figure
        Two axes: the motor torques (top) and their torque on the body (bottom).
    """
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5.4), sharex=True, layout="constrained")
    t = run.t  # type: ignore[attr-defined]
    tau, tb = run.wheel_torque, run.body_torque  # type: ignore[attr-defined]
    for i in range(tau.shape[1]):
        a1.step(t, tau[:, i] * 1e3, where="post", lw=0.9, label=f"wheel {i + 1}")
    for i, name in enumerate("xyz"):
        a2.step(t, tb[:, i] * 1e3, where="post", lw=0.9, label=f"body {name}")
    for a in (a1, a2):
        _slew_marks(a, run)
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8, loc="upper right")
    a1.set_ylabel("motor torque (mN·m)")
    a2.set_ylabel("on the body (mN·m)")
    a2.set_xlabel("t (s)")
    a1.set_title(_title(run, "torques"), fontsize=10)
    return fig


def momentum_figure(run: object) -> plt.Figure:
    """Total angular momentum about the bearing's centre (Earth frame) and the wheels'.

    Parameters
    ----------
    run : PlatformRun
        The run to plot (:class:`~poise.sim.platform_run.PlatformRun`): its ``momentum``
        (N·m·s, Earth frame), the wheels' ``A I_w Ω`` from ``wheel_speed``,
        ``wheel_inertia`` and ``axes`` (body frame), and ``momentum_limits`` (N·m·s; one
        wheel's capacity is drawn when unloading is on or a wheel fills past 30 %).

    Returns
    -------
    matplotlib.figure.Figure
        Two axes in mN·m·s: the total momentum (top) and the wheels' (bottom).
    """
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5.4), sharex=True, layout="constrained")
    t = run.t  # type: ignore[attr-defined]
    h = run.momentum  # type: ignore[attr-defined]
    hw = (run.wheel_speed * run.wheel_inertia) @ run.axes.T  # type: ignore[attr-defined]
    for i, name in enumerate("ENU"):
        a1.plot(t, h[:, i] * 1e3, lw=1.0, label=f"H {name}")
    for i, name in enumerate("xyz"):
        a2.plot(t, hw[:, i] * 1e3, lw=1.0, label=f"wheels {name} (body)")
    cap = getattr(run, "momentum_limits", np.zeros(0))
    unload = run.info.get("unload", "none") != "none"  # type: ignore[attr-defined]
    if cap.size and (unload or float(np.max(run.wheel_fill)) > 0.3):  # type: ignore[attr-defined]
        for c in (cap.min(), -cap.min()):
            a2.axhline(c * 1e3, color="k", lw=0.8, ls="--")
        a2.text(t[0], cap.min() * 1e3, " one wheel's capacity", fontsize=7, va="bottom")
    for a in (a1, a2):
        _slew_marks(a, run)
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8, loc="upper right")
    a1.set_ylabel("total, Earth (mN·m·s)")
    a2.set_ylabel("wheels A I_w Ω (mN·m·s)")
    a2.set_xlabel("t (s)")
    a1.set_title(_title(run, "angular momentum about the bearing's centre"), fontsize=10)
    return fig


def thruster_figure(run: object) -> plt.Figure:
    """Fuel used (mg; the thesis's ``γ · 2 I ω_max`` dashed for a slew) and the thruster torque.

    The torque is the mean over each PWM period per body axis (mN·m): each period's pulses
    are exact in the plant, shown averaged so that a long run stays readable.

    Parameters
    ----------
    run : PlatformRun
        A run with thrusters (:class:`~poise.sim.platform_run.PlatformRun`, a thruster slew
        or a thruster desaturation): its ``fuel`` (kg), ``thruster_torque`` (N·m, body
        frame), ``info["thruster_period"]`` (s) and, for a slew, ``info["ideal_fuel"]``
        (kg).

    Returns
    -------
    matplotlib.figure.Figure
        Two axes: the fuel used in mg (top) and the mean thruster torque per PWM period in
        mN·m (bottom).
    """
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5.4), sharex=True, layout="constrained")
    t, info = run.t, run.info  # type: ignore[attr-defined]
    a1.plot(t, run.fuel * 1e6, lw=1.2, label="fuel used")  # type: ignore[attr-defined]
    if "ideal_fuel" in info:
        a1.axhline(info["ideal_fuel"] * 1e6, color="k", lw=0.8, ls="--",
                   label="γ · 2 I ω_max (thesis)")  # fmt: skip
    m = max(1, int(round(info["thruster_period"] / run.dt)))  # type: ignore[attr-defined]
    tq = run.thruster_torque  # type: ignore[attr-defined]
    n = (len(t) - 1) // m
    mean = tq[: n * m].reshape(n, m, 3).mean(axis=1) if n else np.zeros((0, 3))
    for i, name in enumerate("xyz"):
        a2.step(t[: n * m : m], mean[:, i] * 1e3, where="post", lw=0.9, label=f"body {name}")
    for a in (a1, a2):
        _slew_marks(a, run)
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8, loc="upper left")
    a1.set_ylabel("fuel (mg)")
    a2.set_ylabel("thrusters, mean per PWM period (mN·m)")
    a2.set_xlabel("t (s)")
    what = "thruster slew" if info.get("actuator") == "thrusters" else "thruster desaturation"
    a1.set_title(_title(run, f"{what}: fuel and thruster torque"), fontsize=10)
    return fig


#: File stem → figure function, in the order they are written and shown.
FIGURES = {
    "platform_attitude_error": attitude_error_figure,
    "platform_wheel_speeds": wheel_speed_figure,
    "platform_torques": torque_figure,
    "platform_momentum": momentum_figure,
}


def save_platform_figures(run: object, out_dir: str | Path, dpi: float = 100) -> list[Path]:
    """Write the four figures (five with thrusters) as PNGs into ``out_dir`` (atomically).

    Parameters
    ----------
    run : PlatformRun
    out_dir : str or Path
        Directory (created when missing).
    dpi : float, default 100

    Returns
    -------
    list of Path
        The files written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    figs = dict(FIGURES)
    if getattr(run, "thruster_on", np.zeros((0, 0))).size:
        figs["platform_thrusters"] = thruster_figure
    for stem, fn in figs.items():
        fig = fn(run)
        try:
            paths.append(atomic_savefig(fig, out / f"{stem}.png", dpi=dpi))
        finally:
            plt.close(fig)
    return paths
