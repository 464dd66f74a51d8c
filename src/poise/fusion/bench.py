"""Benchmark 3-D estimators on BROAD trials, poise's filters and the peers side by side.

Each estimator runs on each trial from the start; it is scored with BROAD's definitions
(:func:`poise.fusion.metrics.broad_rmse`: total, heading and inclination RMSE over the
``movement`` samples) and timed (samples/s of the estimation call alone, after a short warm-up
so numba compilation is not counted). The estimators — poise's filters and the peers (vqf,
imufusion, ahrs) with their frames converted — are in :mod:`poise.fusion.estimators` and
re-exported here.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from poise._jsonio import json_safe, write_json
from poise.fusion.estimators import (
    PEER_NAMES,
    Estimator,
    FilterEstimator,
    PeerEstimator,
    available_peers,
    peer_estimators,
)
from poise.fusion.metrics import broad_rmse
from poise.io.broad import BroadTrial, load_broad_trial

__all__ = [
    "Estimator",
    "FilterEstimator",
    "PeerEstimator",
    "PEER_NAMES",
    "available_peers",
    "peer_estimators",
    "TrialScore",
    "BenchResult",
    "run_bench",
    "load_trials",
]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class TrialScore:
    """One estimator on one trial (RMSE in degrees over the movement samples)."""

    estimator: str
    trial: str
    total_rmse_deg: float
    heading_rmse_deg: float
    inclination_rmse_deg: float
    samples: int
    seconds: float
    samples_per_s: float
    error: str | None = None


_METRICS = ("total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg")


@dataclass
class BenchResult:
    """All scores of a benchmark run.

    Attributes
    ----------
    scores : list of TrialScore
        One per (estimator, trial).
    trials : list of str
        Trial names, in order.
    estimators : list of dict
        Each estimator's :meth:`Estimator.describe`.
    """

    scores: list[TrialScore]
    trials: list[str]
    estimators: list[dict[str, Any]] = field(default_factory=list)

    @property
    def labels(self) -> list[str]:
        """Estimator labels, in order."""
        return [e["label"] for e in self.estimators]

    def means(self) -> dict[str, dict[str, float]]:
        """Per estimator: mean of each RMSE over the trials (TAGP) and overall samples/s."""
        out = {}
        for lab in self.labels:
            rows = [s for s in self.scores if s.estimator == lab]
            d = {
                m: float(np.mean([getattr(s, m) for s in rows])) if rows else math.nan
                for m in _METRICS
            }
            secs = sum(s.seconds for s in rows)
            d["samples_per_s"] = sum(s.samples for s in rows) / secs if secs > 0 else math.nan
            d["failed_trials"] = sum(s.error is not None for s in rows)
            out[lab] = d
        return out

    def as_dict(self) -> dict[str, Any]:
        """Everything, JSON-ready (NaN → null)."""
        return json_safe(
            {
                "metric": "BROAD RMSE over movement samples, degrees; mean over trials",
                "trials": self.trials,
                "estimators": self.estimators,
                "mean": self.means(),
                "scores": [asdict(s) for s in self.scores],
            }
        )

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

    def table(self, per_trial: Sequence[str] = ("total",)) -> str:
        """Text table: per trial RMSE for each estimator, then the means.

        Parameters
        ----------
        per_trial : sequence of str, default ("total",)
            Which per-trial tables to print, among ``"total"``, ``"heading"``,
            ``"inclination"`` (the means of all three always follow).
        """
        labs = self.labels
        w = max([12, *(len(x) + 2 for x in labs)])
        tw = max([10, *(len(t) + 2 for t in self.trials)])
        by = {(s.estimator, s.trial): s for s in self.scores}
        lines: list[str] = []
        for metric in per_trial:
            if metric not in ("total", "heading", "inclination"):
                raise ValueError(f"unknown metric {metric!r}; use total, heading, inclination")
            attr = f"{metric}_rmse_deg"
            lines += [
                f"{metric.capitalize()} RMSE (degrees) per trial",
                f"{'trial':<{tw}}" + "".join(f"{x:>{w}}" for x in labs),
            ]
            for t in self.trials:
                cells = []
                for lab in labs:
                    s = by.get((lab, t))
                    cells.append(
                        f"{'fail':>{w}}" if s is None or s.error else f"{getattr(s, attr):>{w}.3f}"
                    )
                lines.append(f"{t:<{tw}}" + "".join(cells))
            lines.append("")
        means = self.means()
        lines += [
            "Mean over trials",
            f"{'estimator':<{w}}{'total':>10}{'heading':>10}{'inclin.':>10}{'samples/s':>13}",
        ]
        for lab in labs:
            m = means[lab]
            lines.append(
                f"{lab:<{w}}{m['total_rmse_deg']:>10.3f}{m['heading_rmse_deg']:>10.3f}"
                f"{m['inclination_rmse_deg']:>10.3f}{m['samples_per_s']:>13.4g}"
                + (f"  ({m['failed_trials']} failed)" if m["failed_trials"] else "")
            )
        return "\n".join(lines)


def load_trials(trials: Sequence[BroadTrial | str | Path]) -> list[BroadTrial]:
    """BROAD trials from paths (loaded) or already loaded trials.

    Parameters
    ----------
    trials : sequence of BroadTrial, str or Path
        Trials, or trial files for :func:`~poise.io.broad.load_broad_trial`.

    Returns
    -------
    list of BroadTrial
        In the given order.
    """
    return [t if isinstance(t, BroadTrial) else load_broad_trial(t) for t in trials]


def _score(est: Estimator, trial: BroadTrial) -> TrialScore:
    n = len(trial) if est.sample_limit is None else min(len(trial), int(est.sample_limit))
    gyr, acc, mag = trial.gyr[:n], trial.acc[:n], trial.mag[:n]
    try:
        warm = getattr(est, "warm_up", None)
        if warm is not None:
            warm(gyr, acc, mag, trial.dt)
        t0 = time.perf_counter()
        q = est.estimate(gyr, acc, mag, trial.dt)
        secs = time.perf_counter() - t0
        err = broad_rmse(q, trial.quat_ref[:n], trial.movement[:n])
    except Exception as exc:  # noqa: BLE001 - one failing estimator must not stop the bench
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


def run_bench(
    trials: Sequence[BroadTrial | str | Path],
    estimators: Sequence[Estimator],
    *,
    progress: Callable[[int, int, str], None] | None = None,
    on_score: Callable[[TrialScore], None] | None = None,
) -> BenchResult:
    """Run every estimator on every trial and score it.

    Parameters
    ----------
    trials : sequence of BroadTrial or path
        BROAD trials (paths are loaded one at a time).
    estimators : sequence of Estimator
        E.g. :class:`FilterEstimator` and :func:`peer_estimators`; labels must be unique.
    progress : callable(i, n, trial_name), optional
        Called before each trial (i from 1).
    on_score : callable(TrialScore), optional
        Called after each (estimator, trial) score.

    Returns
    -------
    BenchResult
        An estimator that raises on a trial gets NaN scores and the error text (it does not
        stop the run).
    """
    labels = [e.label for e in estimators]
    if len(set(labels)) != len(labels):
        raise ValueError(f"estimator labels must be unique; got {labels}")
    if not estimators:
        raise ValueError("no estimators to benchmark")
    scores: list[TrialScore] = []
    names: list[str] = []
    for i, tr in enumerate(trials, start=1):
        trial = tr if isinstance(tr, BroadTrial) else load_broad_trial(tr)
        names.append(trial.name)
        if progress is not None:
            progress(i, len(trials), trial.name)
        for e in estimators:
            sc = _score(e, trial)
            scores.append(sc)
            if on_score is not None:
                on_score(sc)
    return BenchResult(scores, names, [e.describe() for e in estimators])
