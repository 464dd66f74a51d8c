"""Grid search: grids, serial and Dask runs agree, the best is the minimum, failures."""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import pytest

import poise.fusion.tune as tune_mod
from poise.fusion.bench import FilterEstimator, run_bench
from poise.fusion.mahony import MahonyParams
from poise.fusion.params import ParameterError, params_with
from poise.fusion.registry import available_filters, get_filter
from poise.fusion.tune import default_grid, expand_grid, tune
from tests.fusion.synthetic_broad import write_trial_dir


@pytest.fixture(scope="module")
def trials(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    return write_trial_dir(tmp_path_factory.mktemp("broad"), 2, duration=6.0)


def test_expand_grid_order() -> None:
    g = expand_grid({"a": [1, 2], "b": ["x", "y", "z"]})
    assert len(g) == 6 and g[0] == {"a": 1, "b": "x"} and g[1] == {"a": 1, "b": "y"}
    assert expand_grid({}) == [{}]
    with pytest.raises(ValueError, match="no values"):
        expand_grid({"a": []})


@pytest.mark.parametrize("name", available_filters())
def test_default_grids_are_valid(name: str) -> None:
    grid = default_grid(name)
    cls = get_filter(name)
    assert grid and all(len(v) >= 2 for v in grid.values())
    defaults = cls.params_type()
    for k, vals in grid.items():
        assert min(vals) <= getattr(defaults, k) <= max(vals)  # brackets the default
    for c in expand_grid(grid):
        params_with(cls.params_type, c)


def test_fallback_grid(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(tune_mod, "DEFAULT_GRIDS", {})
    d = MahonyParams()
    assert default_grid("mahony") == {
        "kp": [d.kp / 2, d.kp, 2 * d.kp],
        "ki": [d.ki / 2, d.ki, 2 * d.ki],
    }


def test_serial_tune_matches_the_bench(trials: list[Path], tmp_path: Path) -> None:
    grid = {"kp": [0.3, 1.2], "ki": [0.0, 0.01]}
    calls = []
    res = tune(trials, "mahony", grid, progress=lambda *a: calls.append(a))
    assert len(res.rows) == 4 and len(calls) == 8 and calls[-1][:2] == (8, 8)
    assert res.trials == ["01_synthetic_a", "02_synthetic_b"]
    for row in res.rows:
        b = run_bench(trials, [FilterEstimator("mahony", MahonyParams(**row.values))])
        assert row.mean() == pytest.approx(b.means()["mahony"]["total_rmse_deg"], rel=1e-12)
    best = min(res.rows, key=lambda r: r.mean())
    assert res.best is best and res.ranked()[0] is best
    assert res.table().splitlines()[2].split()[1:3] == [
        str(best.values["kp"]),
        str(best.values["ki"]),
    ]
    d = json.loads(res.write_json(tmp_path / "t.json").read_text())
    assert d["best"]["values"] == best.values and len(d["candidates"]) == 4


def test_base_params_are_used(trials: list[Path]) -> None:
    a = tune(trials[:1], "mahony", {"kp": [0.6]})
    b = tune(trials[:1], "mahony", {"kp": [0.6]}, base_params=MahonyParams(mag_weight=0.1))
    assert a.rows[0].mean() != b.rows[0].mean()
    assert b.base["mag_weight"] == 0.1


def test_dask_client_gives_the_same_results(trials: list[Path]) -> None:
    from distributed import Client, LocalCluster

    grid = {"beta": [0.02, 0.08]}
    serial = tune(trials, "madgwick", grid)
    with (
        LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=False,
            dashboard_address=None,
            silence_logs=logging.ERROR,
        ) as cluster,
        Client(cluster) as client,
    ):
        par = tune(trials, "madgwick", grid, client)
    for r1, r2 in zip(serial.rows, par.rows, strict=True):
        assert r1.values == r2.values and r1.per_trial == r2.per_trial


def test_bad_grids_and_failing_trials(trials: list[Path], tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match="unknown parameter 'gain'"):
        tune(trials, "mahony", {"gain": [1.0]})
    with pytest.raises(ParameterError, match="kp"):
        tune(trials, "mahony", {"kp": [-1.0]})
    with pytest.raises(ValueError, match="no trials"):
        tune([], "mahony", {"kp": [1.0]})
    with pytest.raises(ValueError, match="unknown filter"):
        tune(trials, "nope", {"kp": [1.0]})
    res = tune([tmp_path / "01_missing.hdf5"], "mahony", {"kp": [0.5, 1.0]})
    assert all(math.isnan(r.mean()) and "FileNotFoundError" in r.errors[0] for r in res.rows)
    with pytest.raises(ValueError, match="every candidate failed"):
        res.best
    assert json.loads(json.dumps(res.as_dict()))["best"] is None
