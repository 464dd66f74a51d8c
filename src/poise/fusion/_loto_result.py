"""Result types of leave-one-trial-out evaluation (:mod:`poise.fusion.crossval`).

:class:`Fold` is one held-out trial; :class:`LotoResult` holds every fold, the reference
estimators' scores on the same trials, the summaries (means, ratios, worst per-trial ratio),
the JSON and the text table.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from poise._jsonio import json_safe, write_json

__all__ = ["METRICS", "metric_key", "Fold", "LotoResult"]

#: Metric keys of a score (degrees), as :func:`poise.fusion.tune.evaluate` returns them.
METRICS = ("total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg")
_SHORT = {"total": METRICS[0], "heading": METRICS[1], "inclination": METRICS[2]}


def metric_key(metric: str) -> str:
    """The full key of a metric given by its short name or its key.

    Parameters
    ----------
    metric : str
        ``"total"``, ``"heading"``, ``"inclination"`` or one of :data:`METRICS`.

    Returns
    -------
    str
        One of :data:`METRICS`.

    Raises
    ------
    ValueError
        An unknown metric.
    """
    if metric in METRICS:
        return metric
    if metric in _SHORT:
        return _SHORT[metric]
    raise ValueError(
        f"unknown metric {metric!r}; use one of {', '.join(_SHORT)} (or {', '.join(METRICS)})"
    )


def metrics_of(score: Mapping[str, Any]) -> dict[str, float]:
    """The three metrics of a score dict (missing or None → NaN)."""
    out = {}
    for m in METRICS:
        v = score.get(m)
        out[m] = math.nan if v is None else float(v)
    return out


@dataclass(frozen=True)
class Fold:
    """One held-out trial.

    Attributes
    ----------
    trial : str
        The held-out trial.
    values : dict or None
        The candidate picked on the other trials (None: every candidate failed on them).
    train_score : float
        The pick's mean of the selection metric over the other trials, degrees.
    held_out : dict of str to float
        The pick's scores on the held-out trial (keys :data:`METRICS`), degrees.
    in_sample : dict of str to float
        Scores on this trial of the candidate best over all trials, degrees.
    """

    trial: str
    values: dict[str, Any] | None
    train_score: float
    held_out: dict[str, float]
    in_sample: dict[str, float]


@dataclass
class LotoResult:
    """Result of :func:`leave_one_trial_out` (or :func:`score_fixed`).

    Attributes
    ----------
    label : str
        Name in tables (the filter name, or e.g. ``"mekf defaults"``).
    metric : str
        The selection metric (one of :data:`METRICS`).
    trials : list of str
        Trial names, in order.
    grid : dict of str to list
        The grid the candidates came from.
    n_candidates : int
        Number of candidates.
    folds : list of Fold
        One per trial, in trial order.
    in_sample_values : dict or None
        The candidate best over all trials.
    references : dict
        Reference label → trial → scores (keys :data:`METRICS`), degrees.
    fixed : bool
        True for :func:`score_fixed` (nothing selected).
    use_mag : bool or None
        9-D (True), 6-D (False), or unknown.
    base : dict
        Values of the parameters outside the grid, if known.
    """

    label: str
    metric: str
    trials: list[str]
    grid: dict[str, list[Any]]
    n_candidates: int
    folds: list[Fold]
    in_sample_values: dict[str, Any] | None
    references: dict[str, dict[str, dict[str, float]]] = field(default_factory=dict)
    fixed: bool = False
    use_mag: bool | None = None
    base: dict[str, Any] = field(default_factory=dict)

    def held_out_scores(self, metric: str | None = None) -> dict[str, float]:
        """Trial → held-out score of the fold's pick (degrees).

        Parameters
        ----------
        metric : str, optional
            Metric to report (short name or key); default the selection metric.
        """
        m = metric_key(metric or self.metric)
        return {f.trial: f.held_out[m] for f in self.folds}

    def held_out_mean(self, metric: str | None = None) -> float:
        """Mean over the trials of the held-out score: the LOTO figure (degrees).

        Parameters
        ----------
        metric : str, optional
            Metric to report; default the selection metric.
        """
        return float(np.mean(list(self.held_out_scores(metric).values())))

    def in_sample_mean(self, metric: str | None = None) -> float:
        """Mean over the trials of the all-trials best's scores (optimistic; degrees).

        Parameters
        ----------
        metric : str, optional
            Metric to report; default the selection metric.
        """
        m = metric_key(metric or self.metric)
        return float(np.mean([f.in_sample[m] for f in self.folds]))

    def reference_mean(self, label: str, metric: str | None = None) -> float:
        """Mean over the trials of a reference estimator's score (degrees).

        Parameters
        ----------
        label : str
            Reference label (a key of :attr:`references`).
        metric : str, optional
            Metric to report; default the selection metric.
        """
        m = metric_key(metric or self.metric)
        return float(np.mean([self.references[label][t][m] for t in self.trials]))

    def ratio(self, label: str, metric: str | None = None) -> float:
        """Held-out mean / reference mean (< 1: better than the reference).

        Parameters
        ----------
        label : str
            Reference label.
        metric : str, optional
            Metric to report; default the selection metric.
        """
        return self.held_out_mean(metric) / self.reference_mean(label, metric)

    def trial_ratios(self, label: str, metric: str | None = None) -> dict[str, float]:
        """Trial → held-out score / reference score on that trial.

        Parameters
        ----------
        label : str
            Reference label.
        metric : str, optional
            Metric to report; default the selection metric.
        """
        m = metric_key(metric or self.metric)
        ref = self.references[label]
        return {f.trial: f.held_out[m] / ref[f.trial][m] for f in self.folds}

    def worst_ratio(self, label: str, metric: str | None = None) -> tuple[str, float]:
        """The trial with the largest held-out / reference ratio, and that ratio.

        Parameters
        ----------
        label : str
            Reference label.
        metric : str, optional
            Metric to report; default the selection metric.

        Returns
        -------
        tuple of (str, float)
            Trial name and ratio (NaN ratios rank worst).
        """
        r = self.trial_ratios(label, metric)
        t = max(r, key=lambda k: math.inf if math.isnan(r[k]) else r[k])
        return t, r[t]

    def summary(self) -> dict[str, Any]:
        """Means per metric: held-out, in-sample, and per reference its mean, ratio and worst.

        Returns
        -------
        dict
            ``{metric: {"held_out": ..., "in_sample": ..., "references": {label: {"mean",
            "ratio", "worst_trial", "worst_ratio"}}}}``, degrees.
        """
        out: dict[str, Any] = {}
        for m in METRICS:
            refs = {}
            for lab in self.references:
                wt, wr = self.worst_ratio(lab, m)
                refs[lab] = {
                    "mean": self.reference_mean(lab, m),
                    "ratio": self.ratio(lab, m),
                    "worst_trial": wt,
                    "worst_ratio": wr,
                }
            out[m] = {
                "held_out": self.held_out_mean(m),
                "in_sample": self.in_sample_mean(m),
                "references": refs,
            }
        return out

    def as_dict(self) -> dict[str, Any]:
        """Everything, JSON-ready (NaN → null)."""
        return json_safe(
            {
                "method": "fixed parameters" if self.fixed else "leave-one-trial-out",
                "selection": f"lowest mean {self.metric} over the other trials (movement samples)",
                "label": self.label,
                "use_mag": self.use_mag,
                "metric": self.metric,
                "trials": self.trials,
                "grid": self.grid,
                "n_candidates": self.n_candidates,
                "base_params": self.base,
                "in_sample_values": self.in_sample_values,
                "folds": [asdict(f) for f in self.folds],
                "references": self.references,
                "summary": self.summary(),
            }
        )

    def to_json(self, indent: int | None = 2) -> str:
        """:meth:`as_dict` as JSON text.

        Parameters
        ----------
        indent : int or None, default 2
            As :func:`json.dumps`.
        """
        return json.dumps(self.as_dict(), indent=indent, default=str)

    def write_json(self, path: str | Path) -> Path:
        """Write :meth:`to_json` to ``path``.

        Parameters
        ----------
        path : str or Path
            Output JSON file (replaced; its directory must exist).

        Returns
        -------
        Path
        """
        return write_json(path, self.as_dict())

    def table(self) -> str:
        """Per held-out trial: pick, scores and reference ratios; then the means.

        Returns
        -------
        str
            The text table (degrees).
        """
        m = self.metric
        short = m.removesuffix("_rmse_deg")
        keys = list(self.grid)
        kw = [max(len(k), 8) + 2 for k in keys]
        tw = max([12, *(len(t) + 2 for t in self.trials)])
        refs = list(self.references)
        rw = [max(len(r), 6) + 2 for r in refs]
        dims = "" if self.use_mag is None else (" (9-D)" if self.use_mag else " (6-D)")
        how = (
            "fixed parameters, nothing selected (held-out = in-sample)"
            if self.fixed
            else f"{self.n_candidates} candidates, pick = lowest mean {short} RMSE"
            " over the other trials"
        )
        ins = "" if self.fixed else f"{'in-sample':>11}"
        lines = [
            f"{self.label}{dims}: leave-one-trial-out over {len(self.trials)} trials, {how}",
            f"{short} RMSE (degrees); train = mean over the other trials;"
            " ratio = held-out / reference",
            f"{'held-out trial':<{tw}}"
            + "".join(f"{k:>{w}}" for k, w in zip(keys, kw, strict=True))
            + f"{'train':>9}{'held-out':>10}{ins}"
            + "".join(f"{r:>{w}}{'ratio':>7}" for r, w in zip(refs, rw, strict=True)),
        ]
        for f in self.folds:
            vals = f.values or {}
            cells = "".join(f"{vals.get(k, '-')!s:>{w}}" for k, w in zip(keys, kw, strict=True))
            ho = f.held_out[m]
            refc = "".join(
                f"{self.references[r][f.trial][m]:>{w}.3f}"
                f"{ho / self.references[r][f.trial][m]:>7.2f}"
                for r, w in zip(refs, rw, strict=True)
            )
            insc = "" if self.fixed else f"{f.in_sample[m]:>11.3f}"
            lines.append(f"{f.trial:<{tw}}{cells}{f.train_score:>9.3f}{ho:>10.3f}{insc}{refc}")
        lines += ["", f"Mean over trials (degrees){'' if self.fixed else ', held-out picks'}"]
        lines.append(f"{'':<16}{'total':>9}{'heading':>9}{'inclin.':>9}")

        def row(name: str, xs: Sequence[float]) -> str:
            return f"{name:<16}" + "".join(f"{x:>9.3f}" for x in xs)

        held = [self.held_out_mean(x) for x in METRICS]
        lines.append(row("score" if self.fixed else "held-out", held))
        if not self.fixed:
            lines.append(row("in-sample", [self.in_sample_mean(x) for x in METRICS]))
        for r in refs:
            lines.append(row(r, [self.reference_mean(r, x) for x in METRICS]))
            lines.append(row("  ratio", [self.ratio(r, x) for x in METRICS]))
            worst = [self.worst_ratio(r, x) for x in METRICS]
            names = ", ".join(w[0].split("_", 1)[0] for w in worst)
            lines.append(row("  worst trial", [w[1] for w in worst]) + f"   (trials {names})")
        if not self.fixed and self.in_sample_values is not None:
            lines.append("")
            lines.append(f"in-sample best (all trials): {_fmt_values(self.in_sample_values)}")
        return "\n".join(lines)


def _fmt_values(values: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in values.items()) or "(base parameters)"
