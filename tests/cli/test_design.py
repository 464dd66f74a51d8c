"""``poise design lqr|pid`` end to end through click."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import control
from poise.cli import main


def run(*args: str) -> tuple[int, str]:
    """Exit code and stdout (results only: notes go to stderr)."""
    res = CliRunner().invoke(main, ["design", *args])
    return res.exit_code, res.stdout


def run_all(*args: str) -> tuple[int, str]:
    """Exit code and stdout + stderr."""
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
        (["lqr", "--r", "0"], "Invalid value for '--r': must be a finite number > 0"),
        (["lqr", "--dt", "-1"], "Invalid value for '--dt': must be a finite number > 0"),
        (["lqr", "--plant", "segway"], "Invalid value for '--plant'"),
        (["pid", "--pole", "-3"], "Invalid value for '--pole': must be a finite number > 0"),
        (["lqr", "--dt", "nan"], "Invalid value for '--dt'"),
        (["lqr", "--r", "inf"], "Invalid value for '--r'"),
        (["lqr", "--q", "1,nan,1"], "finite numbers"),
        (["lqr", "--tilt-deg", "nan"], "Invalid value for '--tilt-deg'"),
        (["lqr", "--tilt-deg", "0"], "!= 0"),
        (["lqr", "--t-end", "0"], "Invalid value for '--t-end'"),
        (["pid", "--kp", "nan"], "Invalid value for '--kp'"),
        (["pid", "--tf", "-0.1"], "Invalid value for '--tf'"),
    ],
)
def test_bad_input_gives_clear_error(args: list[str], message: str) -> None:
    code, out = run_all(*args, "--no-capture")
    assert code != 0 and "Traceback" not in out
    assert message in out


def test_json_file_plot_and_header_in_one_run(tmp_path: Path) -> None:
    """--json FILE writes the report (as on every command); --plot draws the same run."""
    js, h, png = tmp_path / "lqr.json", tmp_path / "lqr.h", tmp_path / "lqr.png"
    args = ["--json", str(js), "--header", str(h), "--plot", str(png)]
    res = CliRunner().invoke(main, ["design", "lqr", "--plant", "thesis", "--no-capture", *args])
    assert res.exit_code == 0, res.output
    assert "K = [" in res.stdout  # the text report stays on stdout with --json FILE
    assert f"wrote {js}" in res.stderr and f"wrote {h}" in res.stderr and "wrote" not in res.stdout
    rep = json.loads(js.read_text())
    assert f"{rep['K'][0][0]:.9g}f" in h.read_text()
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    w, hgt = struct.unpack(">II", data[16:24])
    assert w >= 1000 and hgt >= 500


def test_plot_redraws_the_reported_recovery(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import poise.report.figures as figs

    seen = {}

    def capture(t, theta, u, poles, path, **kw):  # noqa: ANN001, ANN003, ANN202
        seen.update(t=t, theta=theta, poles=poles)
        return Path(path)

    monkeypatch.setattr(figs, "design_figure", capture)
    for kind in ("lqr", "pid"):
        code, out = run(kind, "--no-capture", "--json", "--plot", str(tmp_path / "x.png"))
        assert code == 0, out
        rep = json.loads(out)
        assert seen["theta"][0] == pytest.approx(np.radians(rep["recovery_from_tilt_deg"]))
        assert seen["theta"][-1] == pytest.approx(rep["final_state"][0], abs=1e-12)
        assert len(seen["poles"]) == len(rep["closed_loop_poles_z"])


def test_unwritable_outputs_are_one_line_errors(tmp_path: Path) -> None:
    """`design --header` on an unwritable path used to end in a traceback."""
    blocker = tmp_path / "file"
    blocker.write_text("")
    for opt in ("--header", "--json", "--plot"):
        code, out = run_all("lqr", "--no-capture", opt, str(blocker / "x"))
        assert code == 1 and out.startswith("error: cannot write") and "Traceback" not in out
        assert "not a directory" in out
    code, out = run_all("lqr", "--no-capture", "--header", str(tmp_path / "g.h"), "--json",
                        str(tmp_path / "g.h"))  # fmt: skip
    assert code == 2 and "give them different files" in out
