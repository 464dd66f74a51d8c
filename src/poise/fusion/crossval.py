"""Leave-one-trial-out (LOTO) evaluation of a filter's parameters on BROAD trials.

The project's rule for any constant chosen by looking at data: choose it on all trials but
one, score it on the trial left out, and report that held-out score — never the in-sample
one. :func:`leave_one_trial_out` does this on a table of per-(candidate, trial) scores, such
as :func:`poise.fusion.tune.tune` computes (each pair once, serially or on Dask): for each
trial, the candidate with the lowest mean of the chosen metric over the *other* trials is
picked and scored on that trial. Beside it, for comparison:

- the in-sample figure: the candidate best over *all* trials, scored on the same trials (what a
  plain grid search reports, optimistic by construction);
- reference estimators (e.g. VQF online and offline) scored on the same trials, with the ratio
  of the means and the worst per-trial ratio (held-out / reference, > 1 is worse);
- :func:`score_fixed`: a fixed parameter set (e.g. the defaults chosen from physics) in the
  same table — nothing is selected, so its held-out and in-sample figures are the same.

Scores are BROAD's RMSE in degrees over the movement samples
(:func:`poise.fusion.metrics.broad_rmse`). Ties go to the first candidate in grid order; a
candidate that failed on any training trial cannot be picked.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from poise.fusion._loto_result import METRICS, Fold, LotoResult, metric_key, metrics_of

__all__ = [
    "METRICS",
    "metric_key",
    "Fold",
    "LotoResult",
    "leave_one_trial_out",
    "reference_scores",
    "run_loto",
    "score_fixed",
]


def reference_scores(
    trials: Sequence[Any], estimators: Sequence[Any]
) -> dict[str, dict[str, dict[str, float]]]:
    """Score reference estimators on trials, as :func:`leave_one_trial_out` takes them.

    Parameters
    ----------
    trials : sequence of BroadTrial, str or Path
        BROAD trials or trial files.
    estimators : sequence of Estimator
        E.g. :func:`poise.fusion.estimators.peer_estimators` (``vqf``, ``vqf-offline``).

    Returns
    -------
    dict
        Estimator label → trial name → scores (keys :data:`METRICS`, degrees; NaN where the
        estimator failed).
    """
    from poise.fusion.bench import run_bench

    res = run_bench(trials, estimators)
    out: dict[str, dict[str, dict[str, float]]] = {lab: {} for lab in res.labels}
    for s in res.scores:
        out[s.estimator][s.trial] = {m: float(getattr(s, m)) for m in METRICS}
    return out


def _rows_and_meta(scores: Any) -> tuple[list[Any], list[str] | None, dict[str, Any]]:
    """Rows, trial order and metadata of a TuneResult or a sequence of TuneRow-like rows."""
    rows = getattr(scores, "rows", None)
    if rows is None:
        return list(scores), None, {}
    meta = {
        "label": scores.filter,
        "grid": {k: list(v) for k, v in scores.grid.items()},
        "use_mag": scores.use_mag,
        "base": dict(scores.base),
    }
    return list(rows), list(scores.trials), meta


def leave_one_trial_out(
    scores: Any,
    *,
    metric: str = "total",
    references: Mapping[str, Mapping[str, Mapping[str, Any]]] | None = None,
    label: str | None = None,
) -> LotoResult:
    """For each trial, pick the candidate best on the other trials and score it on that one.

    Parameters
    ----------
    scores : TuneResult or sequence of TuneRow
        Per-(candidate, trial) scores: :func:`poise.fusion.tune.tune`'s result, or rows with
        ``values`` (dict) and ``per_trial`` (trial → dict with the :data:`METRICS` keys;
        missing or None entries count as failures). Every row must cover the same trials.
    metric : str, default "total"
        Selection metric: ``"total"``, ``"heading"``, ``"inclination"`` (or a key).
    references : mapping, optional
        Reference label → trial → scores (e.g. :func:`reference_scores`), covering every
        trial.
    label : str, optional
        Name in tables; default the filter name of a TuneResult, else ``"candidates"``.

    Returns
    -------
    LotoResult

    Raises
    ------
    ValueError
        Unknown metric, no candidates (empty grid), fewer than 2 trials, rows over different
        trials, or a reference missing a trial.
    """
    m = metric_key(metric)
    rows, trials, meta = _rows_and_meta(scores)
    if not rows:
        raise ValueError("empty grid: no candidate scores to choose from")
    if trials is None:
        trials = list(rows[0].per_trial)
    for r in rows:
        if set(r.per_trial) != set(trials):
            raise ValueError(
                f"candidate {r.values} is scored on {sorted(r.per_trial)}, expected {trials}"
            )
    if len(trials) < 2:
        raise ValueError(
            f"leave-one-trial-out needs at least 2 trials; got {len(trials)} ({', '.join(trials)})"
        )
    refs: dict[str, dict[str, dict[str, float]]] = {}
    for lab, per in (references or {}).items():
        missing = [t for t in trials if t not in per]
        if missing:
            raise ValueError(f"reference {lab!r} has no score for {', '.join(missing)}")
        refs[lab] = {t: metrics_of(per[t]) for t in trials}

    full = [[metrics_of(r.per_trial[t]) for t in trials] for r in rows]  # [cand][trial]
    sel = np.array([[s[m] for s in cand] for cand in full])  # (C, T)
    sel = np.where(np.isfinite(sel), sel, np.inf)  # a failure can never be picked

    def pick(cols: np.ndarray) -> tuple[int | None, float]:
        means = sel[:, cols].mean(axis=1)
        i = int(np.argmin(means))  # first of ties, in grid order
        return (i, float(means[i])) if np.isfinite(means[i]) else (None, math.nan)

    nan3 = dict.fromkeys(METRICS, math.nan)
    best_all, _ = pick(np.arange(len(trials)))
    folds = []
    for j, t in enumerate(trials):
        i, train = pick(np.array([k for k in range(len(trials)) if k != j]))
        folds.append(
            Fold(
                trial=t,
                values=None if i is None else dict(rows[i].values),
                train_score=train,
                held_out=nan3 if i is None else full[i][j],
                in_sample=nan3 if best_all is None else full[best_all][j],
            )
        )
    grid = meta.get("grid")
    if grid is None:
        grid = {}
        for r in rows:
            for k, v in r.values.items():
                if v not in grid.setdefault(k, []):
                    grid[k].append(v)
    return LotoResult(
        label=label or meta.get("label") or "candidates",
        metric=m,
        trials=list(trials),
        grid=grid,
        n_candidates=len(rows),
        folds=folds,
        in_sample_values=None if best_all is None else dict(rows[best_all].values),
        references=refs,
        use_mag=meta.get("use_mag"),
        base=meta.get("base", {}),
    )


def _check_paths(trial_paths: Sequence[str | Path]) -> list[str]:
    paths = [str(p) for p in trial_paths]
    if len(paths) < 2:
        raise ValueError(f"leave-one-trial-out needs at least 2 trials; got {len(paths)}")
    return paths


def run_loto(
    trial_paths: Sequence[str | Path],
    filter_name: str,
    grid: Mapping[str, Sequence[Any]] | None = None,
    client: Any = None,
    *,
    use_mag: bool = True,
    base_params: Any = None,
    metric: str = "total",
    references: Mapping[str, Mapping[str, Mapping[str, Any]]] | None = None,
    progress: Callable[[int, int, dict[str, Any], dict[str, Any]], None] | None = None,
) -> LotoResult:
    """Score a grid on every trial (:func:`poise.fusion.tune.tune`), then leave one trial out.

    Each (candidate, trial) pair is run once; every fold reuses the same table.

    Parameters
    ----------
    trial_paths : sequence of str or Path
        At least 2 BROAD trial files, readable wherever the tasks run.
    filter_name : str
        Registered filter name.
    grid : mapping of str to sequence, optional
        Parameter → values; :func:`poise.fusion.tune.default_grid` if None.
    client : distributed.Client, optional
        Run the tasks on its cluster; None runs them here, one after the other.
    use_mag : bool, default True
        9-D; False runs 6-D.
    base_params : params dataclass, optional
        Values of the parameters outside the grid (the filter's defaults if None).
    metric : str, default "total"
        Selection metric (:func:`metric_key`).
    references : mapping, optional
        Reference label → trial → scores (:func:`reference_scores`).
    progress : callable(done, total, values, result), optional
        Called as each task completes.

    Returns
    -------
    LotoResult

    Raises
    ------
    ValueError
        Fewer than 2 trials, an unknown metric, an empty grid (``{}`` or a key without
        values), or a grid the filter's parameters reject (checked before any task runs).
    """
    from poise.fusion.tune import tune

    m = metric_key(metric)
    paths = _check_paths(trial_paths)
    if grid is not None and not grid:
        raise ValueError("empty grid: nothing to choose; use score_fixed for one parameter set")
    res = tune(paths, filter_name, grid, client, use_mag=use_mag, base_params=base_params,
               progress=progress)  # fmt: skip
    return leave_one_trial_out(res, metric=m, references=references)


def score_fixed(
    trial_paths: Sequence[str | Path],
    filter_name: str,
    values: Mapping[str, Any] | None = None,
    client: Any = None,
    *,
    use_mag: bool = True,
    base_params: Any = None,
    metric: str = "total",
    references: Mapping[str, Mapping[str, Mapping[str, Any]]] | None = None,
    label: str | None = None,
    progress: Callable[[int, int, dict[str, Any], dict[str, Any]], None] | None = None,
) -> LotoResult:
    """Score one fixed parameter set (e.g. the defaults) in the LOTO table, nothing selected.

    Parameters
    ----------
    trial_paths : sequence of str or Path
        At least 2 BROAD trial files.
    filter_name : str
        Registered filter name.
    values : mapping of str to Any, optional
        Parameter values set on ``base_params`` (or the defaults); None: the base itself.
    client : distributed.Client, optional
        Run the tasks on its cluster; None runs them here.
    use_mag : bool, default True
        9-D; False runs 6-D.
    base_params : params dataclass, optional
        Values of the other parameters (the filter's defaults if None).
    metric : str, default "total"
        Metric of the per-trial table (:func:`metric_key`).
    references : mapping, optional
        Reference label → trial → scores (:func:`reference_scores`).
    label : str, optional
        Name in tables; default ``"<filter> defaults"`` (no values, no base) or
        ``"<filter> fixed"``.
    progress : callable(done, total, values, result), optional
        Called as each task completes.

    Returns
    -------
    LotoResult
        With ``fixed=True``: every fold's values are ``values`` and held-out = in-sample.

    Raises
    ------
    ValueError
        Fewer than 2 trials, an unknown metric, or values the filter's parameters reject.
    """
    from poise.fusion.tune import tune

    m = metric_key(metric)
    paths = _check_paths(trial_paths)
    v = dict(values or {})
    res = tune(paths, filter_name, {k: [x] for k, x in v.items()}, client, use_mag=use_mag,
               base_params=base_params, progress=progress)  # fmt: skip
    plain = not v and base_params is None
    name = label or f"{filter_name} {'defaults' if plain else 'fixed'}"
    out = leave_one_trial_out(res, metric=m, references=references, label=name)
    out.fixed = True
    return out
