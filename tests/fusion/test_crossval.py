"""Leave-one-trial-out: known answers on score tables, the pick never sees its trial, errors,
and one end-to-end run on synthetic BROAD-like trials."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from poise.fusion.bench import FilterEstimator, run_bench
from poise.fusion.crossval import (
    METRICS,
    leave_one_trial_out,
    metric_key,
    reference_scores,
    run_loto,
    score_fixed,
)
from poise.fusion.mahony import MahonyParams
from poise.fusion.tune import TuneRow, tune
from tests.fusion.synthetic_broad import write_trial_dir

TRIALS = ["t1", "t2", "t3"]


def _rows(table: dict[str, list[float]], heading: dict[str, list[float]] | None = None):
    """TuneRows from ``{candidate: [total per trial]}`` (heading = total / 2 unless given)."""
    rows = []
    for name, totals in table.items():
        hd = heading[name] if heading else [x / 2 for x in totals]
        per = {
            t: {
                "trial": t,
                "total_rmse_deg": x,
                "heading_rmse_deg": h,
                "inclination_rmse_deg": x / 4,
                "error": None,
            }
            for t, x, h in zip(TRIALS, totals, hd, strict=True)
        }
        rows.append(TuneRow({"c": name}, per))
    return rows


# A is superb on t1 only, so it wins in-sample; left out, t1 goes to B (best on t2, t3).
TABLE = {"A": [0.1, 3.0, 3.0], "B": [4.0, 2.0, 2.0], "C": [3.0, 2.5, 1.8]}


def test_known_answer_differs_per_fold() -> None:
    res = leave_one_trial_out(_rows(TABLE))
    assert [f.values for f in res.folds] == [{"c": "B"}, {"c": "A"}, {"c": "A"}]
    assert [f.held_out["total_rmse_deg"] for f in res.folds] == [4.0, 3.0, 3.0]
    assert [f.train_score for f in res.folds] == pytest.approx([2.0, 1.55, 1.55])
    assert res.in_sample_values == {"c": "A"}
    assert [f.in_sample["total_rmse_deg"] for f in res.folds] == [0.1, 3.0, 3.0]
    assert res.held_out_mean() == pytest.approx(10 / 3)
    assert res.in_sample_mean() == pytest.approx(6.1 / 3)  # optimistic
    assert res.held_out_mean("heading") == pytest.approx(5 / 3)  # the picks' other metrics
    assert res.grid == {"c": ["A", "B", "C"]} and res.n_candidates == 3 and not res.fixed


def test_pick_ignores_the_held_out_trial() -> None:
    rng = np.random.default_rng(7)
    base = rng.uniform(1.0, 5.0, (6, 3))
    res = leave_one_trial_out(_rows({str(i): list(r) for i, r in enumerate(base)}))
    for j, fold in enumerate(res.folds):
        others = [k for k in range(3) if k != j]
        assert fold.values == {"c": str(int(np.argmin(base[:, others].mean(axis=1))))}
        changed = base.copy()
        changed[:, j] = rng.uniform(0.0, 10.0, 6)  # anything on the held-out trial
        again = leave_one_trial_out(_rows({str(i): list(r) for i, r in enumerate(changed)}))
        assert again.folds[j].values == fold.values
        assert again.folds[j].held_out["total_rmse_deg"] == changed[int(fold.values["c"]), j]


def test_metric_ties_and_failures() -> None:
    heading = {"A": [3.0, 3.0, 3.0], "B": [1.0, 1.0, 1.0], "C": [2.0, 2.0, 2.0]}
    res = leave_one_trial_out(_rows(TABLE, heading), metric="heading")
    assert res.metric == "heading_rmse_deg" and all(f.values == {"c": "B"} for f in res.folds)
    tie = leave_one_trial_out(_rows({"X": [1.0, 1.0, 1.0], "Y": [1.0, 1.0, 1.0]}))
    assert all(f.values == {"c": "X"} for f in tie.folds)  # first in grid order
    # A failed on t2: never picked where t2 is a training trial; picked for t2 itself
    rows = _rows({"A": [0.5, math.nan, 0.5], "B": [1.0, 1.0, 1.0]})
    res = leave_one_trial_out(rows)
    assert [f.values for f in res.folds] == [{"c": "B"}, {"c": "A"}, {"c": "B"}]
    assert math.isnan(res.folds[1].held_out["total_rmse_deg"]) and math.isnan(res.held_out_mean())
    assert res.in_sample_values == {"c": "B"}
    dead = leave_one_trial_out(_rows({"A": [math.nan] * 3}))
    assert all(f.values is None for f in dead.folds) and dead.in_sample_values is None
    assert json.loads(dead.to_json())["folds"][0]["held_out"]["total_rmse_deg"] is None


def test_references_ratios_and_worst_trial(tmp_path: Path) -> None:
    ref = {t: {m: 2.0 for m in METRICS} for t in TRIALS}
    ref["t3"] = {m: 1.0 for m in METRICS}
    res = leave_one_trial_out(_rows(TABLE), references={"ref": ref})
    assert res.reference_mean("ref") == pytest.approx(5 / 3)
    assert res.ratio("ref") == pytest.approx((10 / 3) / (5 / 3))
    assert res.trial_ratios("ref") == pytest.approx({"t1": 2.0, "t2": 1.5, "t3": 3.0})
    assert res.worst_ratio("ref") == ("t3", pytest.approx(3.0))
    s = res.summary()["total_rmse_deg"]
    assert s["held_out"] == pytest.approx(10 / 3) and s["references"]["ref"]["worst_trial"] == "t3"
    d = json.loads(res.write_json(tmp_path / "l.json").read_text())
    assert d["method"] == "leave-one-trial-out" and d["folds"][0]["values"] == {"c": "B"}
    assert d["summary"]["total_rmse_deg"]["references"]["ref"]["ratio"] == pytest.approx(2.0)
    text = res.table()
    assert "held-out trial" in text and "in-sample best (all trials): c=A" in text
    assert sum(x.startswith(("t1 ", "t2 ", "t3 ")) for x in text.splitlines()) == 3
    assert "worst trial" in text and "(trials t3, t3, t3)" in text


def test_errors() -> None:
    with pytest.raises(ValueError, match="at least 2 trials"):
        leave_one_trial_out([TuneRow({"c": 1}, {"t1": {"total_rmse_deg": 1.0}})])
    with pytest.raises(ValueError, match="unknown metric 'rms'"):
        leave_one_trial_out(_rows(TABLE), metric="rms")
    with pytest.raises(ValueError, match="unknown metric"):
        metric_key("tot")
    with pytest.raises(ValueError, match="empty grid"):
        leave_one_trial_out([])
    rows = _rows(TABLE)
    del rows[1].per_trial["t2"]
    with pytest.raises(ValueError, match="scored on"):
        leave_one_trial_out(rows)
    with pytest.raises(ValueError, match="reference 'r' has no score for t3"):
        leave_one_trial_out(_rows(TABLE), references={"r": {"t1": {}, "t2": {}}})
    with pytest.raises(ValueError, match="at least 2 trials"):
        run_loto(["a.hdf5"], "mahony", {"kp": [1.0]})
    with pytest.raises(ValueError, match="empty grid"):
        run_loto(["a.hdf5", "b.hdf5"], "mahony", {})
    with pytest.raises(ValueError, match="no values"):
        run_loto(["a.hdf5", "b.hdf5"], "mahony", {"kp": []})
    with pytest.raises(ValueError, match="unknown metric"):
        run_loto(["a.hdf5", "b.hdf5"], "mahony", {"kp": [1.0]}, metric="x")
    with pytest.raises(ValueError, match="at least 2 trials"):
        score_fixed(["a.hdf5"], "mahony")


@pytest.fixture(scope="module")
def trials(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    return write_trial_dir(tmp_path_factory.mktemp("broad"), 3, duration=6.0)


def test_end_to_end_on_synthetic_trials(trials: list[Path]) -> None:
    grid = {"kp": [0.3, 1.2, 4.0]}
    refs = reference_scores(trials, [FilterEstimator("madgwick")])
    calls: list[tuple] = []
    res = run_loto(trials, "mahony", grid, references=refs, progress=lambda *a: calls.append(a))
    assert len(calls) == 9 and res.label == "mahony" and res.use_mag is True
    assert res.trials == ["01_synthetic_a", "02_synthetic_b", "03_synthetic_c"]
    # the same as the fold rule applied by hand to the grid search's table
    table = tune(trials, "mahony", grid)
    for j, fold in enumerate(res.folds):
        train = [t for k, t in enumerate(res.trials) if k != j]
        best = min(table.rows, key=lambda r: np.mean([r.per_trial[t]["total_rmse_deg"]
                                                      for t in train]))  # fmt: skip
        assert fold.values == best.values
        assert fold.held_out == {m: best.per_trial[fold.trial][m] for m in METRICS}
    assert res.in_sample_values == table.best.values
    assert res.in_sample_mean() == pytest.approx(table.best.mean(), rel=1e-12)
    assert res.held_out_mean() >= res.in_sample_mean()
    bench = run_bench(trials, [FilterEstimator("madgwick")]).means()["madgwick"]
    assert res.reference_mean("madgwick") == pytest.approx(bench["total_rmse_deg"], rel=1e-12)
    # a fixed set: the defaults, in the same table, nothing selected
    fixed = score_fixed(trials, "mahony", references=refs)
    assert fixed.fixed and fixed.label == "mahony defaults" and fixed.n_candidates == 1
    ref = run_bench(trials, [FilterEstimator("mahony", MahonyParams())]).means()["mahony"]
    assert fixed.held_out_mean() == pytest.approx(ref["total_rmse_deg"], rel=1e-12)
    assert fixed.held_out_mean() == fixed.in_sample_mean()
    head = fixed.table().splitlines()
    assert "nothing selected" in head[0] and "in-sample" not in head[2]
    six = score_fixed(trials[:2], "mahony", {"kp": 1.2}, use_mag=False, metric="inclination")
    assert six.use_mag is False and six.label == "mahony fixed" and "(6-D)" in six.table()
    assert all(f.values == {"kp": 1.2} for f in six.folds)
