"""Figures of the Monte Carlo studies (matplotlib Agg, PNG): rates, distributions, sweeps.

- :func:`rates_figure` — success rate of every arm on every scenario, Wilson 95 % bars;
- :func:`settling_figure` — distribution of the settling time (successful runs) per arm;
- :func:`mismatch_figure` — success rate against each mismatch factor (draws binned), per arm;
- :func:`capture_figure` — capture angle against each swept setting, per controller.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from poise.sim import study_stats as S  # noqa: E402
from poise.sim.study_capture import BASELINE, CaptureResult  # noqa: E402
from poise.sim.study_result import StudyResult  # noqa: E402

__all__ = ["rates_figure", "settling_figure", "mismatch_figure", "capture_figure"]


def _save(fig: Any, path: str | Path) -> Path:
    from poise.io._atomic import atomic_savefig

    try:
        return atomic_savefig(fig, path, dpi=110)
    finally:
        plt.close(fig)


def rates_figure(res: StudyResult, path: str | Path) -> Path:
    """Success rate (%) per arm and scenario with Wilson 95 % intervals; returns ``path``.

    Parameters
    ----------
    res : StudyResult
        The study (:func:`~poise.sim.studies.run_study`): one bar group per scenario, one bar
        per arm.
    path : str or Path
        Output image file (parent directories created); its suffix gives the format (``.png``
        if none), 110 dpi.

    Returns
    -------
    Path
        ``path`` as a :class:`~pathlib.Path`.
    """
    fig, ax = plt.subplots(figsize=(7, 3.6))
    n_a = len(res.arm_labels)
    width = 0.8 / n_a
    for a, lab in enumerate(res.arm_labels):
        gs = [res.group(a, s) for s in range(len(res.scenario_names))]
        x = np.arange(len(gs)) + (a - (n_a - 1) / 2) * width
        r = np.array([g["rate"] for g in gs]) * 100
        lo = r - np.array([g["ci95"][0] for g in gs]) * 100
        hi = np.array([g["ci95"][1] for g in gs]) * 100 - r
        ax.bar(x, r, width, label=lab, yerr=[lo, hi], capsize=3)
    ax.set_xticks(np.arange(len(res.scenario_names)), res.scenario_names)
    ax.set_ylabel("success rate (%)")
    ax.set_title(
        f"{res.spec.name}: {res.spec.n_draws} draws, ±{100 * res.spec.mismatch.fraction:g} %"
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def settling_figure(res: StudyResult, path: str | Path) -> Path:
    """Histograms of the settling time (s, successful runs) per arm, one panel per scenario.

    Parameters
    ----------
    res : StudyResult
        The study (:func:`~poise.sim.studies.run_study`); 40 bins from 0 to the longest finite
        settling time of the successful runs, s.
    path : str or Path
        Output image file (parent directories created); its suffix gives the format (``.png``
        if none), 110 dpi.

    Returns
    -------
    Path
        ``path`` as a :class:`~pathlib.Path`.
    """
    ns = len(res.scenario_names)
    fig, axes = plt.subplots(1, ns, figsize=(5 * ns, 3.4), squeeze=False)
    ok = res.success
    for s, ax in enumerate(axes[0]):
        vals = [res.column(a, s, "settling_time")[ok[a, s]] for a in range(len(res.arm_labels))]
        finite = np.concatenate([v[np.isfinite(v)] for v in vals]) if vals else np.zeros(0)
        bins = np.linspace(0, max(float(finite.max()) if finite.size else 1.0, 1e-3), 40)
        for lab, v in zip(res.arm_labels, vals, strict=True):
            ax.hist(v[np.isfinite(v)], bins=bins, histtype="step", label=lab)
        ax.set_xlabel("settling time to 1° (s)")
        ax.set_ylabel("runs")
        ax.set_title(res.scenario_names[s])
        ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def mismatch_figure(res: StudyResult, path: str | Path, scenario: int = 0, bins: int = 5) -> Path:
    """Success rate (%) against each mismatch factor (draws in ``bins`` bins), per arm.

    One panel per factor of :data:`~poise.sim.studies.MISMATCH_FACTORS` (2 × 4), the rate with
    Wilson 95 % bars at each bin's centre; a factor that does not vary is left empty.

    Parameters
    ----------
    res : StudyResult
        The study (:func:`~poise.sim.studies.run_study`), with its draws' factors.
    path : str or Path
        Output image file (parent directories created); its suffix gives the format (``.png``
        if none), 110 dpi.
    scenario : int, default 0
        Index of the scenario in :attr:`~poise.sim.study_result.StudyResult.scenario_names`.
    bins : int, default 5
        Equal-width bins of each factor (true / nominal, dimensionless) over its drawn range
        (>= 1).

    Returns
    -------
    Path
        ``path`` as a :class:`~pathlib.Path`.
    """
    from poise.sim.studies import MISMATCH_FACTORS

    fig, axes = plt.subplots(2, 4, figsize=(13, 5.4), sharey=True)
    ok = res.success[:, scenario]
    for j, (name, ax) in enumerate(zip(MISMATCH_FACTORS, axes.ravel(), strict=True)):
        f = res.factors[:, j]
        if np.ptp(f) == 0:
            ax.set_title(f"{name} (fixed)")
            continue
        edges = np.linspace(f.min(), f.max() + 1e-12, bins + 1)
        idx = np.clip(np.digitize(f, edges) - 1, 0, bins - 1)
        mid = 0.5 * (edges[:-1] + edges[1:])
        for a, lab in enumerate(res.arm_labels):
            k = np.array([ok[a, idx == b].sum() for b in range(bins)])
            n = np.array([(idx == b).sum() for b in range(bins)])
            r = np.where(n > 0, k / np.maximum(n, 1), np.nan) * 100
            ci = np.array(
                [S.wilson_interval(int(kk), int(nn)) for kk, nn in zip(k, n, strict=True)]
            )
            ax.errorbar(mid, r, yerr=[r - ci[:, 0] * 100, ci[:, 1] * 100 - r], marker="o",
                        capsize=2, label=lab)  # fmt: skip
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("factor (true / nominal)", fontsize=8)
    axes[0, 0].set_ylabel("success rate (%)")
    axes[1, 0].set_ylabel("success rate (%)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"{res.spec.name}: success against mismatch, {res.scenario_names[scenario]}")
    fig.tight_layout()
    return _save(fig, path)


def capture_figure(cap: CaptureResult, path: str | Path) -> Path:
    """Capture angle (°) against each swept setting, one line per controller.

    One panel per swept key of :data:`~poise.sim.study_capture.BASELINE`, the baseline among
    its points.

    Parameters
    ----------
    cap : CaptureResult
        The capture study (:func:`~poise.sim.study_capture.capture_region`).
    path : str or Path
        Output image file (parent directories created); its suffix gives the format (``.png``
        if none), 110 dpi.

    Returns
    -------
    Path
        ``path`` as a :class:`~pathlib.Path`.
    """
    caps = [cap.capture(a) for a in range(len(cap.arms))]
    keys = [k for k in BASELINE if any(c["label"].startswith(k + "=") for c in caps)]
    fig, axes = plt.subplots(1, max(len(keys), 1), figsize=(3.6 * max(len(keys), 1), 3.4),
                             squeeze=False, sharey=True)  # fmt: skip
    ctrls = list(dict.fromkeys(c["controller"] for c in caps))
    for key, ax in zip(keys, axes[0], strict=False):
        for c in ctrls:
            pts = [(c2["setting"][key], c2["capture_deg"]) for c2 in caps
                   if c2["controller"] == c and (c2["label"] == "baseline"
                                                 or c2["label"].startswith(key + "="))]  # fmt: skip
            pts.sort(key=lambda p: (isinstance(p[0], str), p[0]))
            xs = [str(p[0]) for p in pts]
            ax.plot(xs, [p[1] for p in pts], marker="o", label=c.upper())
        ax.set_title(key, fontsize=9)
        ax.set_xlabel(key)
    axes[0, 0].set_ylabel(f"capture angle (°, ≥ {100 * cap.threshold:g} % success)")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)
