"""Scoring of the synthetic suite (private; re-exported by :mod:`poise.fusion.synthetic`).

A 6-D estimate has no absolute heading, so before BROAD's scoring it is turned about the
vertical by the circular mean of its heading error over the movement samples
(:func:`align_heading`); its heading RMSE then measures the drift.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from poise._jsonio import json_safe, write_json
from poise.fusion.bench import BenchResult, TrialScore
from poise.fusion.estimators import Estimator, FilterEstimator, PeerEstimator, available_peers
from poise.fusion.metrics import broad_rmse
from poise.io.broad import BroadTrial
from poise.rotation.quaternion import quat_multiply

__all__ = ["align_heading", "score_trial", "default_estimators", "SyntheticResult"]

Array = NDArray[np.float64]
_METRICS = ("total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg")


def align_heading(q_est: Array, q_ref: Array, mask: NDArray[np.bool_]) -> Array:
    """Turn a 6-D estimate about the vertical by its mean heading error over ``mask``.

    Parameters
    ----------
    q_est, q_ref : ndarray, shape (N, 4)
        Estimated and true orientations, body → ENU.
    mask : ndarray of bool, shape (N,)
        Samples whose heading errors are averaged (circular mean).

    Returns
    -------
    ndarray, shape (N, 4)
        ``q_z(−δ) ⊗ q_est`` with δ the mean heading of ``q_est ⊗ q_ref*``.
    """
    a, b = np.asarray(q_est, float), np.asarray(q_ref, float)
    w = np.einsum("ij,ij->i", a, b)
    z = -a[:, 0] * b[:, 3] - a[:, 1] * b[:, 2] + a[:, 2] * b[:, 1] + a[:, 3] * b[:, 0]
    psi = 2.0 * np.arctan2(z, w)[mask]
    psi = psi[np.isfinite(psi)]
    if psi.size == 0:
        return a
    d = math.atan2(float(np.mean(np.sin(psi))), float(np.mean(np.cos(psi))))
    qz = np.array([math.cos(-d / 2), 0.0, 0.0, math.sin(-d / 2)])
    return quat_multiply(np.broadcast_to(qz, a.shape), a)


def score_trial(est: Estimator, trial: BroadTrial) -> TrialScore:
    """Run one estimator on one trial and score it (6-D estimates heading-aligned first).

    Parameters
    ----------
    est : Estimator
        A :class:`~poise.fusion.estimators.FilterEstimator` or ``PeerEstimator``; it is 6-D
        when its ``use_mag`` attribute is False.
    trial : BroadTrial
        The trial (e.g. a :class:`SyntheticTrial`).

    Returns
    -------
    TrialScore
        NaN scores and the error text if the estimator raised.
    """
    n = len(trial) if est.sample_limit is None else min(len(trial), int(est.sample_limit))
    gyr, acc, mag = trial.gyr[:n], trial.acc[:n], trial.mag[:n]
    try:
        warm = getattr(est, "warm_up", None)
        if warm is not None:
            warm(gyr, acc, mag, trial.dt)
        t0 = time.perf_counter()
        q = np.asarray(est.estimate(gyr, acc, mag, trial.dt), dtype=np.float64)
        secs = time.perf_counter() - t0
        ref, mv = trial.quat_ref[:n], trial.movement[:n]
        if not getattr(est, "use_mag", True):
            q = align_heading(q, ref, mv)
        err = broad_rmse(q, ref, mv)
    except Exception as exc:  # noqa: BLE001 - one failing estimator must not stop the suite
        nan = math.nan
        return TrialScore(
            est.label, trial.name, nan, nan, nan, n, 0.0, nan, f"{type(exc).__name__}: {exc}"
        )
    return TrialScore(
        est.label,
        trial.name,
        err.total_rmse_deg,
        err.heading_rmse_deg,
        err.inclination_rmse_deg,
        n,
        secs,
        n / secs if secs > 0 else math.inf,
    )


def default_estimators(
    filters: Sequence[str] = ("mekf", "complementary"),
    peers: Sequence[str] | None = ("vqf", "fusion"),
    *,
    dims: Sequence[int] = (9, 6),
) -> list[Estimator]:
    """poise filters and peers, 9-D and/or 6-D (peers whose package is missing are skipped).

    Parameters
    ----------
    filters : sequence of str, default ("mekf", "complementary")
        Registered poise filters (default parameters).
    peers : sequence of str or None, default ("vqf", "fusion")
        Peers of :data:`~poise.fusion.estimators.PEER_NAMES`; None for every installed one.
    dims : sequence of {9, 6}, default (9, 6)
        9-D (with magnetometer, labels as named) and/or 6-D (labels ending ``-6d``).

    Returns
    -------
    list of Estimator
    """
    if not dims or any(d not in (6, 9) for d in dims):
        raise ValueError(f"dims must be a non-empty subset of (9, 6); got {tuple(dims)}")
    installed = available_peers()
    chosen = installed if peers is None else [p for p in peers if p in installed]
    out: list[Estimator] = []
    for d in dims:
        out += [FilterEstimator(f, use_mag=d == 9) for f in filters]
        out += [PeerEstimator(p, use_mag=d == 9) for p in chosen]
    return out


@dataclass
class SyntheticResult:
    """Scores of a suite run, with per-category means over the seeds.

    Attributes
    ----------
    bench : BenchResult
        Every (estimator, trial) score; trial names are ``"<category>-s<seed>"``.
    categories : list of str
        Categories run, in order.
    seeds : list of int
        Seeds run.
    duration_s : float
        Approximate trial length in s.
    variant : str
        Sensor-error variant.
    """

    bench: BenchResult
    categories: list[str]
    seeds: list[int]
    duration_s: float
    variant: str

    @property
    def labels(self) -> list[str]:
        """Estimator labels, in order."""
        return self.bench.labels

    def category_means(self) -> dict[str, dict[str, dict[str, float]]]:
        """``{category: {label: {metric: mean over seeds}}}`` (NaN if every seed failed)."""
        cat_of = {f"{c}-s{s}": c for c in self.categories for s in self.seeds}
        out: dict[str, dict[str, dict[str, float]]] = {}
        for c in self.categories:
            out[c] = {}
            for lab in self.labels:
                rows = [
                    s
                    for s in self.bench.scores
                    if s.estimator == lab and cat_of.get(s.trial) == c and s.error is None
                ]
                out[c][lab] = {
                    m: float(np.mean([getattr(s, m) for s in rows])) if rows else math.nan
                    for m in _METRICS
                }
        return out

    def ratios(self, reference: str = "vqf") -> dict[str, dict[str, float]]:
        """Total-RMSE ratio of each estimator to ``reference`` per category (6-D to its 6-D).

        Parameters
        ----------
        reference : str, default "vqf"
            Label of the 9-D reference; 6-D labels (``…-6d``) are divided by
            ``reference + "-6d"``. Missing reference → no entry.
        """
        means = self.category_means()
        out: dict[str, dict[str, float]] = {}
        for c, by in means.items():
            out[c] = {}
            for lab, m in by.items():
                ref = f"{reference}-6d" if lab.endswith("-6d") else reference
                if ref in by and by[ref]["total_rmse_deg"] > 0:
                    out[c][lab] = m["total_rmse_deg"] / by[ref]["total_rmse_deg"]
        return out

    def table(self, reference: str = "vqf") -> str:
        """Text: per category, each estimator's total / heading / inclination RMSE and ratio.

        Parameters
        ----------
        reference : str, default "vqf"
            Estimator the ratio column divides by (see :meth:`ratios`).
        """
        means, rat = self.category_means(), self.ratios(reference)
        w = max([14, *(len(x) + 2 for x in self.labels)])
        lines = [
            f"Synthetic suite: {len(self.seeds)} seed(s) {self.seeds}, ~{self.duration_s:g} s "
            f"per trial, {self.variant} sensor model; RMSE in degrees, mean over seeds"
        ]
        for c in self.categories:
            lines += [
                "",
                c,
                f"{'estimator':<{w}}{'total':>9}{'heading':>9}{'inclin.':>9}{'/' + reference:>9}",
            ]
            for lab in self.labels:
                m = means[c][lab]
                r = rat[c].get(lab)
                lines.append(
                    f"{lab:<{w}}{m['total_rmse_deg']:>9.3f}{m['heading_rmse_deg']:>9.3f}"
                    f"{m['inclination_rmse_deg']:>9.3f}" + (f"{r:>9.2f}" if r is not None else "")
                )
        return "\n".join(lines)

    def as_dict(self) -> dict[str, Any]:
        """Everything, JSON-ready (NaN → null)."""
        d = self.bench.as_dict()
        d.update(
            metric="BROAD RMSE over movement samples, degrees; per category mean over seeds "
            "(6-D heading-aligned)",
            categories=self.categories,
            seeds=self.seeds,
            duration_s=self.duration_s,
            variant=self.variant,
            category_means=self.category_means(),
            ratios_to_vqf=self.ratios("vqf"),
        )
        return json_safe(d)

    def write_json(self, path: str | Path) -> Path:
        """Write :meth:`as_dict` to ``path``.

        Parameters
        ----------
        path : str or Path
            Output JSON file (replaced; its directory must exist).

        Returns
        -------
        Path
        """
        return write_json(path, self.as_dict())
