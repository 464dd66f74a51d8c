"""``poise bench broad``: tables, JSON, peers, trial selection and errors."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from poise.cli import main
from poise.fusion.bench import available_peers
from tests.fusion.synthetic_broad import write_trial_dir


@pytest.fixture(scope="module")
def trial_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("broad")
    write_trial_dir(d, 2, duration=8.0)
    return d


def _run(*args: object) -> object:
    return CliRunner().invoke(main, ["bench", "broad", *map(str, args)], catch_exceptions=False)


def test_tables_json_and_progress(trial_dir: Path, tmp_path: Path) -> None:
    js = tmp_path / "b.json"
    r = _run(trial_dir, "--filters", "mahony,madgwick", "--json", js)
    assert r.exit_code == 0, r.output
    for title in ("Total RMSE", "Heading RMSE", "Inclination RMSE", "Mean over trials"):
        assert title in r.stdout
    assert "01_synthetic_a" in r.stdout and "02_synthetic_b" in r.stdout
    # progress with the time left, one line per (trial, estimator) when stderr is no terminal
    assert "bench: 1/4 (25 %, " in r.stderr and "ETA" in r.stderr
    assert "01_synthetic_a mahony: total" in r.stderr and "bench: 4/4 (100 %" in r.stderr
    png = js.with_suffix(".png")  # the bar chart beside the JSON
    assert f"wrote {png}" in r.stderr and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    d = json.loads(js.read_text())
    assert d["trials"] == ["01_synthetic_a", "02_synthetic_b"]
    assert [e["label"] for e in d["estimators"]] == ["mahony", "madgwick"]
    for lab in ("mahony", "madgwick"):
        rows = [s for s in d["scores"] if s["estimator"] == lab]
        assert len(rows) == 2 and all(s["error"] is None for s in rows)
        for m in ("total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg"):
            assert d["mean"][lab][m] == pytest.approx(np.mean([s[m] for s in rows]))
        assert d["mean"][lab]["total_rmse_deg"] < 5.0
        assert f"{d['mean'][lab]['total_rmse_deg']:.3f}" in r.stdout


def test_params_no_mag_and_trial_selection(trial_dir: Path, tmp_path: Path) -> None:
    a, b, c = (tmp_path / f"{x}.json" for x in "abc")
    assert _run(trial_dir, "--filters", "mahony", "--trials", "02", "--json", a).exit_code == 0
    assert _run(trial_dir, "--filters", "mahony", "--trials", "02", "-p", "mahony:kp=4",
                "--json", b).exit_code == 0  # fmt: skip
    assert _run(trial_dir, "--filters", "mahony", "--trials", "02", "--no-mag",
                "--json", c).exit_code == 0  # fmt: skip
    da, db, dc = (json.loads(p.read_text()) for p in (a, b, c))
    assert da["trials"] == ["02_synthetic_b"]
    assert db["estimators"][0]["params"]["kp"] == 4.0
    assert dc["estimators"][0]["label"] == "mahony-6d"
    ta, tb = (x["mean"]["mahony"]["total_rmse_deg"] for x in (da, db))
    assert ta != tb


@pytest.mark.skipif(not available_peers(), reason="no peer package installed")
def test_peers_side_by_side(trial_dir: Path, tmp_path: Path) -> None:
    js = tmp_path / "p.json"
    r = _run(trial_dir, "--filters", "none", "--peers", "--peer-limit", "700", "--json", js)
    assert r.exit_code == 0, r.output
    d = json.loads(js.read_text())
    assert [e["label"] for e in d["estimators"]] == available_peers()
    for lab, m in d["mean"].items():
        # frames converted right: every peer tracks the synthetic truth
        assert m["total_rmse_deg"] < 6.0, (lab, m)
    slow = [e for e in d["estimators"] if e["label"].startswith("ahrs")]
    assert all(e["sample_limit"] == 700 for e in slow)


def test_errors(trial_dir: Path, tmp_path: Path) -> None:
    r = _run(tmp_path / "nowhere")
    assert r.exit_code == 1 and "BROAD directory not found" in r.output
    r = _run(tmp_path)
    assert r.exit_code == 1 and "no BROAD trials" in r.output
    r = _run(trial_dir, "--trials", "99_")
    assert r.exit_code == 2 and "no trial of" in r.output
    r = _run(trial_dir, "--filters", "nope")
    assert r.exit_code == 2 and "unknown filter 'nope'" in r.output
    r = _run(trial_dir, "--filters", "mahony", "-p", "kp=1")
    assert r.exit_code == 2 and "FILTER:KEY=VALUE" in r.output
    r = _run(trial_dir, "--filters", "mahony", "-p", "madgwick:beta=1")
    assert r.exit_code == 2 and "not benchmarked" in r.output
    r = _run(trial_dir, "--filters", "mahony", "-p", "mahony:beta=1")
    assert r.exit_code == 2 and "unknown parameter 'beta'" in r.output
    r = _run(trial_dir, "--filters", "none")
    assert r.exit_code == 2 and "nothing to benchmark" in r.output


def test_figures_dir_no_figures_and_json_to_stdout(trial_dir: Path, tmp_path: Path) -> None:
    figs = tmp_path / "figs"
    r = _run(trial_dir, "--filters", "mahony", "--figures", figs, "-q")
    assert r.exit_code == 0, r.output
    png = figs / "bench-broad.png"
    data = png.read_bytes()
    w, h = struct.unpack(">II", data[16:24])
    assert len(data) > 15_000 and w >= 800 and h >= 600 and r.stderr == ""
    r = _run(trial_dir, "--filters", "mahony", "--json", tmp_path / "n.json", "--no-figures")
    assert r.exit_code == 0 and not (tmp_path / "n.png").exists()
    r = _run(trial_dir, "--filters", "mahony", "--trials", "02", "--json")  # alone: stdout
    assert r.exit_code == 0 and json.loads(r.stdout)["trials"] == ["02_synthetic_b"]


def test_json_may_not_be_a_trial(trial_dir: Path) -> None:
    trial = sorted(trial_dir.iterdir())[0]
    before = trial.read_bytes()
    r = _run(trial_dir, "--filters", "mahony", "--json", trial)
    assert r.exit_code == 2 and "refusing to overwrite an input" in r.output
    assert trial.read_bytes() == before
