"""``poise tune broad``: in-process, local Dask cluster, an existing scheduler, errors."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import pytest
from click.testing import CliRunner

import poise.cli.tune as tune_mod
from poise.cli import main
from poise.fusion.tune import tune
from tests.fusion.synthetic_broad import write_trial_dir

GRID = ("--grid", "kp=0.3,1.2", "--grid", "ki=0,0.01")


@pytest.fixture(scope="module")
def trial_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("broad")
    write_trial_dir(d, 2, duration=6.0)
    return d


def _run(*args: object) -> object:
    return CliRunner().invoke(main, ["tune", "broad", *map(str, args)], catch_exceptions=False)


def _check(r: object, js: Path, trial_dir: Path) -> dict:
    assert r.exit_code == 0, r.output
    d = json.loads(js.read_text())
    assert len(d["candidates"]) == 4
    best = min(d["candidates"], key=lambda c: c["mean_total_rmse_deg"])
    assert d["best"]["values"] == best["values"]
    kp, ki = best["values"]["kp"], best["values"]["ki"]
    assert f"-p kp={kp} -p ki={ki}" in r.stdout
    # 4 candidates × 2 trials, progress (with the time left) as they complete
    assert "tune: 8/8 tasks (100 %" in r.stderr and "ETA" in r.stderr
    # same numbers as the library call in this process
    ref = tune(sorted(trial_dir.glob("*.hdf5")), "mahony", {"kp": [kp], "ki": [ki]})
    assert ref.rows[0].mean() == pytest.approx(best["mean_total_rmse_deg"], rel=1e-12)
    return d


def test_in_process(trial_dir: Path, tmp_path: Path) -> None:
    js = tmp_path / "t.json"
    r = _run(trial_dir, "--filter", "mahony", *GRID, "--workers", "0", "--json", js)
    d = _check(r, js, trial_dir)
    assert "rank" in r.stdout and d["grid"] == {"kp": [0.3, 1.2], "ki": [0.0, 0.01]}


def test_local_cluster(trial_dir: Path, tmp_path: Path) -> None:
    js = tmp_path / "t.json"
    r = _run(trial_dir, "--filter", "mahony", *GRID, "--workers", "1", "--json", js)
    assert "starting a local Dask cluster: 1 worker" in r.stderr
    _check(r, js, trial_dir)


def test_existing_scheduler(trial_dir: Path, tmp_path: Path) -> None:
    from distributed import LocalCluster

    js = tmp_path / "t.json"
    with LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=False,  # threads in this process, but reached over TCP like a remote one
        protocol="tcp",
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=logging.ERROR,
    ) as cluster:
        r = _run(trial_dir, "--filter", "mahony", *GRID, "--scheduler",
                 cluster.scheduler_address, "--json", js)  # fmt: skip
        assert len(cluster.scheduler.workers) == 1  # the cluster outlives the command
    assert "starting a local" not in r.stderr
    _check(r, js, trial_dir)


def test_default_grid_is_announced(trial_dir: Path) -> None:
    r = _run(trial_dir, "--filter", "madgwick", "--workers", "0", "--trials", "01", "--top", "3")
    assert r.exit_code == 0, r.output
    assert "grid (default): beta=" in r.stderr
    assert r.stdout.count("\n   ") >= 3 and "best: mean total RMSE" in r.stdout


def test_errors(trial_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    r = _run(trial_dir, "--filter", "mahony", "--grid", "kq=1,2", "--workers", "0")
    assert r.exit_code == 2 and "unknown parameter 'kq'" in r.output
    r = _run(trial_dir, "--filter", "mahony", "--grid", "kp=", "--workers", "0")
    assert r.exit_code == 2 and "no values" in r.output
    r = _run(trial_dir, "--filter", "mahony", "--grid", "kp=1,2", "-p", "kp=3", "--workers", "0")
    assert r.exit_code == 2 and "both fixed" in r.output
    r = _run(trial_dir, "--filter", "mahony", "--grid", "kp=-1", "--workers", "0")
    assert r.exit_code == 1 and "kp" in r.output
    r = _run(trial_dir, "--filter", "nope")
    assert r.exit_code == 2 and "unknown filter" in r.output
    monkeypatch.setattr(tune_mod, "CONNECT_TIMEOUT", "0.5s")
    r = _run(trial_dir, "--filter", "mahony", *GRID, "--scheduler", "tcp://127.0.0.1:9")
    assert r.exit_code == 1 and "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in r.output


def _loto(*args: object) -> object:
    return CliRunner().invoke(main, ["tune", "loto", *map(str, args)], catch_exceptions=False)


def test_loto(trial_dir: Path, tmp_path: Path) -> None:
    from poise.fusion.crossval import leave_one_trial_out

    pytest.importorskip("vqf")
    js = tmp_path / "l.json"
    r = _loto(trial_dir, "--filter", "mahony", *GRID, "--workers", "0", "--peers", "vqf",
              "--json", js)  # fmt: skip
    assert r.exit_code == 0, r.output
    d = json.loads(js.read_text())
    ref = leave_one_trial_out(tune(sorted(trial_dir.glob("*.hdf5")), "mahony",
                                   {"kp": [0.3, 1.2], "ki": [0.0, 0.01]}))  # fmt: skip
    assert [f["values"] for f in d["loto"]["folds"]] == [f.values for f in ref.folds]
    held = d["loto"]["summary"]["total_rmse_deg"]["held_out"]
    assert held == pytest.approx(ref.held_out_mean(), rel=1e-12)
    assert d["fixed"]["label"] == "mahony defaults" and "vqf" in d["loto"]["references"]
    assert f"held-out mean total RMSE {held:.3f}°" in r.stdout and "vs vqf " in r.stdout
    # 4 candidates × 2 trials, then the defaults on 2: progress with the time left
    assert "loto: 8/8 tasks (100 %" in r.stderr and "loto: 2/2 tasks (100 %" in r.stderr


def test_loto_errors(trial_dir: Path) -> None:
    r = _loto(trial_dir, "--filter", "mahony", *GRID, "--workers", "0", "--trials", "01")
    assert r.exit_code == 2 and "at least 2 trials" in r.output
    r = _loto(trial_dir, "--filter", "mahony", *GRID, "--workers", "0", "--peers", "vqq")
    assert r.exit_code == 2 and "unknown peer(s) vqq" in r.output
    r = _loto(trial_dir, "--filter", "mahony", *GRID, "--metric", "rms")
    assert r.exit_code == 2
    r = _loto(trial_dir, "--filter", "mahony", "--grid", "kp=1", "-p", "kp=2", "--workers", "0")
    assert r.exit_code == 2 and "both fixed" in r.output
    r = _loto(trial_dir, "--filter", "mahony", "--grid", "kp=0.5,1", "--workers", "0",
              "--peers", "none", "--no-defaults", "--metric", "heading")  # fmt: skip
    assert r.exit_code == 0 and "heading RMSE (degrees)" in r.stdout and "vs " not in r.stdout
    assert "mahony defaults" not in r.stdout


def test_json_alone_goes_to_stdout_and_may_not_be_a_trial(trial_dir: Path) -> None:
    r = _run(trial_dir, "--filter", "mahony", "--grid", "kp=0.5", "--workers", "0", "--json")
    assert r.exit_code == 0 and json.loads(r.stdout)["grid"] == {"kp": [0.5]}
    assert "best:" not in r.stdout  # the JSON replaces the text results on stdout
    trial = sorted(trial_dir.glob("*.hdf5"))[0]
    r = _loto(trial_dir, "--filter", "mahony", *GRID, "--workers", "0", "--json", trial)
    assert r.exit_code == 2 and "refusing to overwrite an input" in r.output
