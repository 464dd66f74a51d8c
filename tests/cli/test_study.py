"""``poise study``: tables, JSON, figures, progress, option errors (small n, in-process)."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner

from poise.cli import main


def test_pid_vs_lqr_table_json_and_figures(tmp_path: Path) -> None:
    out = tmp_path / "figs"
    r = CliRunner().invoke(main, [
        "study", "pid-vs-lqr", "--seeds", "8", "--workers", "0", "--chunk", "3", "-o", str(out),
        "--json", str(tmp_path / "s.json"),
    ])  # fmt: skip
    assert r.exit_code == 0, r.output
    assert "recovery from 4°" in r.stdout and "verdict:" in r.stdout and "LQR" in r.stdout
    assert "pid-vs-lqr: 8/32 runs" in r.stderr and "32/32 runs (100 %" in r.stderr  # progress
    d = json.loads((tmp_path / "s.json").read_text())
    assert d["study"] == "pid-vs-lqr" and d["n_draws"] == 8 and d["mismatch"]["fraction"] == 0.2
    assert {p.name for p in out.iterdir()} == {
        "pid-vs-lqr-success.png", "pid-vs-lqr-settling.png", "pid-vs-lqr-mismatch.png"
    }  # fmt: skip


def test_json_to_stdout_is_the_only_stdout() -> None:
    r = CliRunner().invoke(main, ["study", "estimators", "--seeds", "3", "--workers", "0",
                                  "--no-figures", "--json", "-", "-q"])  # fmt: skip
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert [a["label"] for a in d["arms"]] == ["kalman", "complementary", "adaptive", "truth"]
    assert r.stderr == ""


def test_capture_with_one_sweep(tmp_path: Path) -> None:
    r = CliRunner().invoke(main, [
        "study", "capture", "--seeds", "3", "--workers", "0", "--tilts", "2,5.9",
        "--sweep", "sensing_delay=0,4", "-o", str(tmp_path), "--json", str(tmp_path / "c.json"),
    ])  # fmt: skip
    assert r.exit_code == 0, r.output
    assert "baseline" in r.stdout and "sensing_delay=4" in r.stdout
    d = json.loads((tmp_path / "c.json").read_text())
    assert len(d["arms"]) == 4 and d["tilts_deg"] == [2.0, 5.9]
    base = next(a for a in d["arms"] if a["label"] == "baseline" and a["controller"] == "lqr")
    assert base["capture_deg"] == 2.0  # 5.9° is beyond the physical limit (5.57°)
    assert (tmp_path / "capture.png").stat().st_size > 0


def test_bad_options_are_one_clear_line() -> None:
    r = CliRunner().invoke(main, ["study", "pid-vs-lqr", "--seeds", "0"])
    assert r.exit_code == 2 and "--seeds" in r.stderr
    r = CliRunner().invoke(main, ["study", "pid-vs-lqr", "--mismatch", "2", "--workers", "0"])
    assert r.exit_code == 2 and "--mismatch" in r.stderr
    r = CliRunner().invoke(main, ["study", "capture", "--sweep", "speed=1", "--workers", "0"])
    assert r.exit_code == 2 and "--sweep" in r.stderr and "control_rate_hz" in r.stderr
    r = CliRunner().invoke(main, ["study", "capture", "--tilts", "a,b", "--workers", "0"])
    assert r.exit_code == 2 and "--tilts" in r.stderr
