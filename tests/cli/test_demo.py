"""``poise demo`` end to end through click."""

from __future__ import annotations

import json
from pathlib import Path

import click
from click.testing import CliRunner

from poise.cli import main


def test_demo_runs_the_twin_and_writes_files(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    res = CliRunner().invoke(
        main,
        ["demo", "--quick", "--seeds", "1", "--duration", "2", "--motion-duration", "3",
         "--out", str(out)],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    text = res.output
    assert "digital twin of the thesis prototype" in text
    assert "unstable pole 10.0060" in text
    assert "PID vs LQR on the twin" in text and "LQR" in text and "PID cascade" in text
    assert "Estimators in the loop" in text and "complementary c = 0.97" in text
    assert "quaternion exact" in text and "naive Euler increments" in text
    assert (out / "demo.png").stat().st_size > 10_000
    assert (out / "demo-measurement.png").stat().st_size > 10_000
    summary = json.loads((out / "demo.json").read_text())
    assert summary["seeds"] == [0]
    assert summary["twin"]["sensors"]["mu"] == 4.17
    rows = {(r["label"], r["scenario"]) for r in summary["controllers"]}
    assert {lab for lab, _ in rows} == {"pid", "lqr"} and len(rows) == 4
    assert [r["label"] for r in summary["estimators"]] == ["kalman", "complementary", "adaptive"]
    lqr = next(r for r in summary["controllers"] if r["label"] == "lqr")
    assert 3.0 < lqr["capture_deg"] <= summary["twin"]["physical_limit_deg"] + 1e-9
    assert summary["measurement"]["spec"]["duration"] == 3.0
    assert len(summary["measurement"]["gyro_ideal"]) == 5


def test_demo_without_measurement_or_figure(tmp_path: Path) -> None:
    res = CliRunner().invoke(
        main,
        ["demo", "--quick", "--seeds", "1", "--duration", "1.5", "--no-measurement",
         "--no-figure", "--out", str(tmp_path)],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "quaternion exact" not in res.output
    assert not (tmp_path / "demo.png").exists()
    assert "measurement" not in json.loads((tmp_path / "demo.json").read_text())


def test_help_on_every_command() -> None:
    runner = CliRunner()
    res = runner.invoke(main, ["--help"])
    assert res.exit_code == 0
    names = main.list_commands(click.Context(main))
    assert set(names) >= {"demo", "design", "calibrate", "noise", "fuse", "bench", "tune"}
    for name in names:
        assert name in res.output
        sub = runner.invoke(main, [name, "--help"])
        assert sub.exit_code == 0, (name, sub.output)
        assert "Usage" in sub.output


def test_bad_option_is_a_clear_error(tmp_path: Path) -> None:
    runner = CliRunner()
    res = runner.invoke(main, ["demo", "--rate", "1", "--out", str(tmp_path)])
    assert res.exit_code != 0
    assert "rate" in res.output.lower()
    res = runner.invoke(main, ["demo", "--rate", "150", "--out", str(tmp_path)])
    assert res.exit_code != 0
    assert "multiple of the 100 Hz control rate" in res.output
    res = runner.invoke(main, ["demo", "--tilt-deg", "0", "--out", str(tmp_path)])
    assert res.exit_code != 0 and "tilt" in res.output.lower()


def test_json_file_quiet_and_unwritable_out(tmp_path: Path) -> None:
    quick = ["demo", "--quick", "--seeds", "1", "--duration", "1.5", "--no-measurement"]
    js = tmp_path / "elsewhere.json"
    res = CliRunner().invoke(main, [*quick, "--no-figures", "--out", str(tmp_path / "o"),
                                    "--json", str(js), "-q"])  # fmt: skip
    assert res.exit_code == 0, res.output
    assert res.stderr == "" and "PID vs LQR on the twin" in res.stdout
    assert json.loads(js.read_text())["seeds"] == [0] and not (tmp_path / "o").exists()
    res = CliRunner().invoke(main, [*quick, "--no-figures", "--json"])  # alone: to stdout
    assert res.exit_code == 0 and json.loads(res.stdout)["seeds"] == [0]
    blocker = tmp_path / "file"
    blocker.write_text("")
    res = CliRunner().invoke(main, [*quick, "--out", str(blocker / "d")])
    assert res.exit_code == 1 and res.output.startswith("error: cannot write")  # before the runs
    res = CliRunner().invoke(main, [*quick, "--tilt-deg", "nan"])
    assert res.exit_code == 2 and "Invalid value for '--tilt-deg'" in res.output


def test_the_demo_leaves_the_platform_section_to_poise_report() -> None:
    from poise.cli.demo import demo_report_sections
    from poise.report.thesis import SECTIONS

    got = demo_report_sections()
    assert "platform" in SECTIONS and "platform" not in got
    assert got == tuple(k for k in SECTIONS if k != "platform")
