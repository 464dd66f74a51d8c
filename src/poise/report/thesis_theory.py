"""The report's theory section: the thesis's ch. 4 figures (Figs 11–19) redrawn from poise.

Figs 11–13 (impulse superposition), 17–18 (phase portraits) and 19 (the K_d sweep) come from
:mod:`poise.control.demonstrations`; Figs 14–16 are diagrams (a block, the closed loop, the
pendulum), drawn here from their definitions.
"""

from __future__ import annotations

import math
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from poise.report.model import Figure, Section, Table, png_data_uri  # noqa: E402

__all__ = ["theory_section", "KP_SADDLE", "KP_CENTRE", "KD_CONVERGENT", "KD_SWEEP"]

#: Gains of the phase portraits on the normalised pendulum (m l² = 1, g/l = 9.81 1/s²),
#: N·m/rad and N·m·s/rad: P below g/l (saddle), P above (centre), PD (convergent).
KP_SADDLE, KP_CENTRE, KD_CONVERGENT = 5.0, 20.0, 3.0
#: K_d values of Fig 19 (K_p = KP_CENTRE), N·m·s/rad.
KD_SWEEP = (0.5, 2.0, 4.0, 6.39, 12.0)

_API = "python -c 'from poise.control.demonstrations import {0}; print({0}({1}))'"


def _superposition_figures() -> list[Figure]:
    from poise.control.demonstrations import impulse_superposition

    figs = []
    d = impulse_superposition(5)
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.4), constrained_layout=True)
    ax[0].plot(d.t, d.impulse_response, "C0")
    ax[0].set(title="impulse response h(t) (4.2)", xlabel="t (s)", ylabel="h (m per N·s)")
    ax[1].plot(d.t, d.force, "C1")
    ax[1].set(title="input f(t) = sin(10 t), t ∈ [0, π/ω′]", xlabel="t (s)", ylabel="f (N)")
    for a in ax:
        a.grid(True, alpha=0.3)
    figs.append(
        Figure(
            "Fig. 11",
            "Impulse response of the mass–spring–damper and the input force",
            png_data_uri(fig),
            "m = 1 kg, b = 2 N·s/m, k = 101 N/m (ω′ = 10 rad/s; the thesis gives no values).",
            _API.format("impulse_superposition", "1"),
        )
    )
    for n, label in ((5, "Fig. 12"), (14, "Fig. 13")):
        d = impulse_superposition(n)
        fig, ax = plt.subplots(figsize=(10, 3.4), constrained_layout=True)
        for k in range(n):
            ax.plot(d.t, d.partial_responses[k], color="0.65", lw=0.7)
        ax.plot(d.t, d.superposition, "C3", lw=1.6, label=f"sum of the {n} impulse responses")
        ax.plot(d.t, d.exact, "k--", lw=1.2, label="exact response (convolution 4.1)")
        ax.set(title=f"{n} impulses: superposition against the convolution", xlabel="t (s)",
               ylabel="y (m)")  # fmt: skip
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        figs.append(
            Figure(
                label,
                f"Delta-impulse approximation for n = {n}",
                png_data_uri(fig),
                f"Grey: each impulse's response c_k h(t − t_k); max |sum − exact| = "
                f"{d.max_error:.3g} m.",
                _API.format("impulse_superposition", str(n)),
            )
        )
    return figs


def _box(ax: plt.Axes, x: float, y: float, text: str, w: float = 1.6, h: float = 0.8) -> None:
    ax.add_patch(plt.Rectangle((x - w / 2, y - h / 2), w, h, fill=False, lw=1.4))
    ax.text(x, y, text, ha="center", va="center", fontsize=12)


def _arrow(ax: plt.Axes, a: tuple[float, float], b: tuple[float, float], text: str = "") -> None:
    ax.annotate("", b, a, arrowprops={"arrowstyle": "->", "lw": 1.3})
    if text:
        ax.text((a[0] + b[0]) / 2, (a[1] + b[1]) / 2 + 0.18, text, ha="center", fontsize=11)


def _diagram_figures() -> list[Figure]:
    fig, ax = plt.subplots(1, 2, figsize=(10, 2.6), constrained_layout=True,
                           gridspec_kw={"width_ratios": (1, 2.2)})  # fmt: skip
    a = ax[0]
    _box(a, 0, 0, "H(s)")
    _arrow(a, (-2, 0), (-0.8, 0), "U(s)")
    _arrow(a, (0.8, 0), (2, 0), "Y(s)")
    a.set(xlim=(-2.2, 2.2), ylim=(-1.2, 1.2), title="Fig. 14: a block, Y = H U")
    a = ax[1]
    a.add_patch(plt.Circle((-2.2, 0), 0.25, fill=False, lw=1.3))
    a.text(-2.2, 0, "Σ", ha="center", va="center", fontsize=10)
    _arrow(a, (-3.6, 0), (-2.45, 0), "R(s)")
    _box(a, -0.6, 0, "C(s)")
    _box(a, 1.8, 0, "P(s)")
    _arrow(a, (-1.95, 0), (-1.4, 0), "E")
    _arrow(a, (0.2, 0), (1.0, 0), "U")
    _arrow(a, (2.6, 0), (3.8, 0), "Y(s)")
    a.plot([3.2, 3.2, -2.2], [0, -1.0, -1.0], "k", lw=1.3)
    _arrow(a, (-2.2, -1.0), (-2.2, -0.25))
    a.text(-2.0, -0.55, "−", fontsize=13)
    a.set(xlim=(-3.8, 4.0), ylim=(-1.4, 1.0),
          title="Fig. 15: closed loop, Y/R = C P / (1 + C P) (4.6)")  # fmt: skip
    for x in ax:
        x.set_aspect("equal")
        x.axis("off")
    blocks = Figure(
        "Figs 14–15",
        "A system block and the closed-loop block diagram",
        png_data_uri(fig),
        "Diagrams; the closed-loop formula is poise.control.lti's feedback (python-control).",
        "python -c 'import control; print(control.feedback(control.tf(1, [1, 0, -9.81]), 1))'",
    )
    fig, a = plt.subplots(figsize=(4.2, 3.6), constrained_layout=True)
    th = math.radians(20)
    tip = (math.sin(th), math.cos(th))
    a.plot([0, tip[0]], [0, tip[1]], "k", lw=2.5)
    a.plot(*tip, "o", color="C0", ms=18)
    a.plot(0, 0, "ko", ms=6)
    a.plot([0, 0], [0, 1.1], "0.5", ls="--", lw=1)
    arc = np.linspace(0, th, 30)
    a.plot(0.45 * np.sin(arc), 0.45 * np.cos(arc), "C3")
    a.text(0.12, 0.5, "θ", fontsize=14, color="C3")
    a.annotate("", (tip[0], tip[1] - 0.45), tip, arrowprops={"arrowstyle": "->", "color": "C2"})
    a.text(tip[0] + 0.05, tip[1] - 0.35, "m g", color="C2", fontsize=12)
    a.text(0.08, -0.12, "pivot", fontsize=10)
    a.text(tip[0] / 2 + 0.05, tip[1] / 2 - 0.05, "l", fontsize=13)
    a.set(xlim=(-0.6, 1.0), ylim=(-0.25, 1.2), aspect="equal",
          title="θ̈ = (g/l) sin θ + τ/(m l²)")  # fmt: skip
    a.axis("off")
    pend = Figure(
        "Fig. 16",
        "The inverted pendulum",
        png_data_uri(fig),
        "Linearised (4.22): θ̈ = (g/l) θ, eigenvalues ±√(g/l) (the thesis prints √g/l).",
        "python -c 'from poise.plants.inverted_pendulum import InvertedPendulum; "
        "print(InvertedPendulum().linearize())'",
    )
    return [blocks, pend]


def _portrait(ax: plt.Axes, kp: float, kd: float) -> str:
    from poise.control.demonstrations import phase_portrait

    p = phase_portrait(kp, kd, t_end=2.0 if kd == 0 else 4.0)
    ax.quiver(p.grid_theta, p.grid_rate, p.field_theta, p.field_rate, color="0.7", width=0.003,
              angles="xy")  # fmt: skip
    for tr in p.trajectories:
        ax.plot(tr[:, 0], tr[:, 1], lw=1.1)
        ax.plot(tr[0, 0], tr[0, 1], "k.", ms=4)
    ax.set(xlim=(-0.35, 0.35), ylim=(-1.7, 1.7), xlabel="θ (rad)", ylabel="θ̇ (rad/s)",
           title=f"K_p = {kp:g}, K_d = {kd:g}: {p.equilibrium.value}")  # fmt: skip
    ax.grid(True, alpha=0.3)
    eig = ", ".join(f"{complex(v).real:.3g}{complex(v).imag:+.3g}j" for v in p.eigenvalues)
    return f"K_p = {kp:g}, K_d = {kd:g}: eigenvalues {eig} ({p.equilibrium.value})"


def _portrait_figures() -> list[Figure]:
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    e1 = _portrait(ax[0], KP_SADDLE, 0.0)
    e2 = _portrait(ax[1], KP_CENTRE, 0.0)
    f17 = Figure(
        "Fig. 17",
        "Phase portraits under P control: divergent and constant-amplitude responses",
        png_data_uri(fig),
        f"Normalised pendulum (m l² = 1, g/l = 9.81 1/s²), τ = −K_p θ. {e1}; {e2}.",
        _API.format("phase_portrait", str(KP_SADDLE)) + " # and " + str(KP_CENTRE),
    )
    fig, ax = plt.subplots(figsize=(5.5, 3.8), constrained_layout=True)
    e3 = _portrait(ax, KP_CENTRE, KD_CONVERGENT)
    f18 = Figure(
        "Fig. 18",
        "Phase portrait under PD control: convergent response",
        png_data_uri(fig),
        f"τ = −K_p θ − K_d θ̇ (4.27). {e3}.",
        _API.format("phase_portrait", f"{KP_CENTRE}, {KD_CONVERGENT}"),
    )
    return [f17, f18]


def _sweep() -> tuple[Figure, Table]:
    from poise.control.demonstrations import kd_sweep

    s = kd_sweep(KP_CENTRE, KD_SWEEP)
    fig, ax = plt.subplots(figsize=(10, 3.6), constrained_layout=True)
    for i, kd in enumerate(s.kds):
        ax.plot(s.t, np.degrees(s.theta[i]), lw=1.2, label=f"K_d = {kd:g} (ζ = {s.zeta[i]:.2f})")
    ax.axhline(0, color="0.5", lw=0.6)
    ax.set(title=f"θ(t) from θ(0) = 0.1 rad, K_p = {s.kp:g} N·m/rad", xlabel="t (s)",
           ylabel="θ (°)")  # fmt: skip
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig19 = Figure(
        "Fig. 19",
        "Evolution of the angle for a fixed K_p and several K_d",
        png_data_uri(fig),
        "Linearised pendulum under PD control; ζ and ω_n from the corrected (4.36): "
        "ω_n² = K_p − g/l, ζ = K_d / (2 √(K_p − g/l)) (m l² = 1).",
        _API.format("kd_sweep", f"{KP_CENTRE}, {list(KD_SWEEP)}"),
    )
    rows = []
    for i, kd in enumerate(s.kds):
        m = s.metrics[i]
        rows.append((f"{kd:g}", f"{s.zeta[i]:.3f}", f"{s.omega_n[i]:.3f}",
                     f"{m.settling_time_2pct:.2f}" if math.isfinite(m.settling_time_2pct) else "—",
                     f"{m.overshoot:.1f}"))  # fmt: skip
    table = Table(
        "Fig. 19 loops",
        "Damping, natural frequency, settling time (2 %) and overshoot of each loop",
        ("K_d (N·m·s/rad)", "ζ", "ω_n (rad/s)", "settling 2 % (s)", "overshoot (%)"),
        tuple(rows),
        "ζ = 1 at K_d = 2√(K_p − g/l) = 6.39: critical damping, the fastest loop without "
        "overshoot.",
        _API.format("kd_sweep", f"{KP_CENTRE}, {list(KD_SWEEP)}"),
    )
    return fig19, table


def theory_section() -> Section:
    """Figs 11–19 of thesis ch. 4: superposition, diagrams, phase portraits, the K_d sweep.

    Returns
    -------
    Section
        Key ``"theory"``.
    """
    t0 = time.perf_counter()
    figs = _superposition_figures() + _diagram_figures() + _portrait_figures()
    f19, table = _sweep()
    figs.append(f19)
    return Section(
        "theory",
        "LTI systems and the inverted pendulum (thesis ch. 4, Figs 11–19)",
        "The superposition of impulse responses converging to the convolution, the closed "
        "loop, and the inverted pendulum under P and PD control, computed by "
        "poise.control.demonstrations (python-control for the convolution). The thesis's "
        "(4.35)–(4.36) came from a slipped plant s/(s² + l/g); poise uses 1/(s² − g/l) and the "
        "corrected damping ratio and natural frequency.",
        figures=figs,
        tables=[table],
        data={
            "kp_saddle": KP_SADDLE,
            "kp_centre": KP_CENTRE,
            "kd_convergent": KD_CONVERGENT,
            "kd_sweep": list(KD_SWEEP),
        },  # fmt: skip
        seconds=time.perf_counter() - t0,
    )
