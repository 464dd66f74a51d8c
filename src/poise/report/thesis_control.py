"""The report's control section: PID against LQR on the twin, a Monte Carlo with model mismatch.

The thesis's future work (ch. 6): "finish the inverted pendulum prototype and test the control
algorithms … by measuring features like the settling time or the overshoot". poise does it on
the digital twin with :func:`poise.sim.studies.pid_vs_lqr`: both controllers on the same draws
of the true plant (±20 % on mass, inertia, motor constant, friction and IMU placement) and of
the sensor noise, from a tilt and after a tap; success rates with Wilson 95 % intervals and
paired tests give the verdict.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from poise.report.model import Figure, Section, Table, png_data_uri  # noqa: E402

__all__ = ["control_section", "FULL_STUDY_SEEDS"]

#: Draws of the full study the report points to (issue 10: ≥ 10,000 seeds).
FULL_STUDY_SEEDS = 10_000


def _cell(d: dict, key: str, nd: int = 3) -> str:
    v = d.get(key, math.nan)
    return f"{v:.{nd}f}" if isinstance(v, int | float) and math.isfinite(v) else "—"


def control_section(
    n_seeds: int = 500,
    *,
    mismatch: float = 0.2,
    seed: int = 0,
    client: object = None,
    progress: Callable[[int, int], None] | None = None,
) -> Section:
    """PID vs LQR over ``n_seeds`` paired draws of the twin with ±``mismatch`` model mismatch.

    Parameters
    ----------
    n_seeds : int, default 500
        Draws (each runs both controllers in both scenarios).
    mismatch : float, default 0.2
        ±fraction (uniform) on every mismatch factor of :mod:`poise.sim.studies`.
    seed : int, default 0
        Study seed.
    client : distributed.Client, optional
        Run the chunks on a Dask cluster (None: in this process).
    progress : callable(done, total), optional
        Called after each chunk of runs.

    Returns
    -------
    Section
        Key ``"control"``; ``data["study"]`` is :meth:`StudyResult.as_dict`.
    """
    from poise.sim.studies import pid_vs_lqr

    t0 = time.perf_counter()
    res = pid_vs_lqr(n_seeds, mismatch=mismatch, seed=seed, client=client, progress=progress)
    rows, hist = [], {}
    for s, scen in enumerate(res.scenario_names):
        for a, arm in enumerate(res.arm_labels):
            g = res.group(a, s)
            st, w = g["settling_s"], g["worst"]
            lo, hi = g["ci95"]
            rows.append((
                scen, arm, f"{g['successes']}/{g['n']}",
                f"{100 * g['rate']:.2f} [{100 * lo:.2f}, {100 * hi:.2f}]",
                _cell(st, "mean"), _cell(st, "std"), _cell(st, "p50"), _cell(st, "p95"),
                _cell(g["peak_u_V"], "mean", 2), _cell(g["u_energy_V2s"], "mean", 2),
                _cell(g["peak_tilt_deg"], "p95", 2),
                f"#{w['draw']} ({'ok' if w['success'] else 'failed'})",
            ))  # fmt: skip
            ok = res.success[a, s]
            hist[(scen, arm)] = res.column(a, s, "settling_time")[ok]
    fig, ax = plt.subplots(1, len(res.scenario_names), figsize=(10, 3.4),
                           constrained_layout=True, squeeze=False)  # fmt: skip
    for s, scen in enumerate(res.scenario_names):
        a_ = ax[0, s]
        vals = [hist[(scen, arm)] for arm in res.arm_labels]
        finite = np.concatenate([v[np.isfinite(v)] for v in vals] + [np.zeros(1)])
        bins = np.linspace(0.0, max(float(finite.max()), 0.1) * 1.02, 40)
        for i, (arm, v) in enumerate(zip(res.arm_labels, vals, strict=True)):
            a_.hist(v[np.isfinite(v)], bins=bins, alpha=0.6, color=f"C{i}",
                    label=f"{arm} ({v.size} recovered)")  # fmt: skip
        a_.set(title=scen, xlabel="settling time to ±1° (s)", ylabel="draws")
        a_.grid(True, alpha=0.3)
        a_.legend(fontsize=8)
    mm = res.spec.mismatch
    cmd = f"poise study pid-vs-lqr --seeds {FULL_STUDY_SEEDS}"
    how = (
        f"This run: {n_seeds} paired draws (±{100 * mm.fraction:g} % {mm.distribution} mismatch "
        f"of {len(mm.factors)} factors: {', '.join(mm.factors)}), {res.metrics[..., 0].size} "
        f"twin runs in {res.wall_time:.1f} s. The full study of {FULL_STUDY_SEEDS:,} draws: "
        f"'{cmd}' (a local Dask cluster; --scheduler ADDRESS for a cluster), or "
        f"'poise report --seeds {FULL_STUDY_SEEDS}'."
    )
    return Section(
        "control",
        "PID against LQR on the twin (thesis ch. 6, future work): the Monte Carlo verdict",
        "The thesis ends by proposing to compare PID and LQR on the finished prototype by "
        "settling time and overshoot. poise runs that comparison on the digital twin of the "
        "prototype (nonlinear reaction-wheel pendulum, DC motor, friction, saturation, the two "
        "noisy IMUs at their lever arms, encoder, 8-bit PWM, the Kalman filter in the loop): "
        "the cascaded PID and the LQR, each designed for the nominal twin, run on the same "
        "draws of a true twin that differs from it. " + how,
        figures=[
            Figure(
                "poise: PID vs LQR",
                "Settling time of the recovered runs, per controller and scenario",
                png_data_uri(fig),
                "Success: not fallen, and at the end |θ| ≤ 1°, |θ̇| ≤ 0.1 rad/s, wheel below "
                "its speed limit. Settling: the first time after which |θ| stays within 1°.",
                cmd,
            )
        ],
        tables=[
            Table(
                "PID vs LQR",
                "Monte Carlo of the two controllers on the twin with model mismatch",
                (
                    "scenario",
                    "controller",
                    "recovered",
                    "success % [95 % CI]",
                    "settle s mean",
                    "± std",
                    "p50",
                    "p95",
                    "peak |u| V",
                    "∫u²dt V²s",
                    "tilt ° p95",
                    "worst draw",
                ),  # fmt: skip
                tuple(rows),
                "Settling, voltage and energy over the recovered runs; tilt over all runs. "
                "Wilson 95 % intervals on the success rates.",
                cmd,
            )
        ],
        notes=["Verdict: " + res.verdict],
        data={"study": res.as_dict()},
        seconds=time.perf_counter() - t0,
    )
