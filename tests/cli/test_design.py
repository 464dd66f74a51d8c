"""``poise design lqr|pid`` end to end through click."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import control
from poise.cli import main


def run(*args: str) -> tuple[int, str]:
    res = CliRunner().invoke(main, ["design", *args])
    return res.exit_code, res.output


@pytest.mark.parametrize("cmd", [[], ["lqr"], ["pid"]])
def test_help_on_every_command(cmd: list[str]) -> None:
    code, out = run(*cmd, "--help")
    assert code == 0 and "Usage:" in out
    if cmd:
        assert "--plant" in out and "--json" in out and "--header" in out


def test_lqr_text_report_with_capture() -> None:
    code, out = run("lqr", "--plant", "cubli")
    assert code == 0, out
    for text in ("K = [", "closed-loop poles", "controllability 3/3", "capture region", "%"):
        assert text in out
    assert "of the physical limit 15.07" in out


def test_lqr_json_is_consistent_with_python_control() -> None:
    code, out = run("lqr", "--plant", "thesis", "--json", "--no-capture", "--dt", "0.01")
    assert code == 0, out
    rep = json.loads(out)
    A, B, Q, R = (np.array(rep[k]) for k in ("A", "B", "Q", "R"))
    assert A.shape == (3, 3) and B.shape == (3, 1) and Q.shape == (3, 3) and R.shape == (1, 1)
    sysd = control.c2d(control.ss(A, B, np.eye(3), 0), 0.01)
    K, _, E = control.dlqr(sysd.A, sysd.B, Q, R)
    np.testing.assert_allclose(rep["K"], K, rtol=1e-9)
    poles = np.array([complex(p["re"], p["im"]) for p in rep["closed_loop_poles_z"]])
    np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(E), rtol=1e-9)
    assert rep["closed_loop_stability"] == "asymptotic"
    assert rep["ranks"]["controllability_rank"] == 3
    assert set(rep["step_metrics"]) >= {"rise_time", "settling_time_2pct", "overshoot", "u_energy"}
    assert rep["plant"]["preset"] == "thesis" and "capture" not in rep


def test_lqr_custom_weights_and_header(tmp_path: Path) -> None:
    h = tmp_path / "lqr.h"
    code, out = run("lqr", "--q", "100,1,1e-5", "--r", "0.01", "--no-capture", "--header", str(h))
    assert code == 0, out
    text = h.read_text()
    assert "#ifndef POISE_LQR_GAINS_H" in text and "static const float POISE_LQR_K[1][3]" in text
    assert "plant preset 'cubli'" in text and "sample time: 0.005 s" in text
    code, out_json = run("lqr", "--q", "100,1,1e-5", "--r", "0.01", "--no-capture", "--json")
    k = json.loads(out_json)["K"][0]
    assert f"{k[0]:.9g}f" in text
    assert json.loads(out_json)["Q"][0][0] == 100.0


def test_pid_report_and_header(tmp_path: Path) -> None:
    h = tmp_path / "pid.h"
    code, out = run("pid", "--plant", "cubli", "--no-capture", "--header", str(h), "--kp", "-40",
                    "--kd", "-4", "--tf", "0.002")  # fmt: skip
    assert code == 0, out
    assert "Kp = -40" in out and "Kd = -4" in out and "closed-loop poles" in out
    assert "static const float POISE_PID_GAINS[3] = {-40.0f, 0.0f, -4.0f};" in h.read_text()


def test_pid_json_reports_internal_instability_of_tilt_only_pd() -> None:
    code, out = run("pid", "--json", "--no-capture")
    rep = json.loads(out)
    assert code == 0 and rep["gains"]["kp"] < 0 and rep["gains"]["kd"] < 0
    # The tilt loop is fast and stable, but the uncontrolled wheel-speed mode drifts away.
    rates = [p["re"] for p in rep["closed_loop_poles_s"] if p["re"] is not None]
    assert max(rates) > 0 and sorted(rates)[-2] < 0
    assert rep["closed_loop_stability"] == "unstable"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["lqr", "--q", "1,2"], "needs 3 values"),
        (["lqr", "--q", "1,-1,1"], "Q must be positive semidefinite"),
        (["lqr", "--q", "a,b,c"], "comma-separated numbers"),
        (["lqr", "--r", "0"], "R must be positive definite"),
        (["lqr", "--dt", "-1"], "dt must be a positive"),
        (["lqr", "--plant", "segway"], "Invalid value for '--plant'"),
        (["pid", "--pole", "-3"], "pole must be a positive"),
    ],
)
def test_bad_input_gives_clear_error(args: list[str], message: str) -> None:
    code, out = run(*args, "--no-capture")
    assert code != 0
    assert message in out
