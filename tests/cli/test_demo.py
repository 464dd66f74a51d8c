"""``poise demo`` end to end through click."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner

from poise.cli import main


def test_demo_prints_table_and_writes_files(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    res = CliRunner().invoke(main, ["demo", "--quick", "--duration", "4", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "quaternion exact" in res.output
    assert "naive Euler increments" in res.output
    assert (out / "demo.png").stat().st_size > 10_000
    summary = json.loads((out / "demo.json").read_text())
    assert summary["spec"]["duration"] == 4.0
    assert len(summary["gyro_ideal"]) == 5


def test_help_on_every_command() -> None:
    runner = CliRunner()
    res = runner.invoke(main, ["--help"])
    assert res.exit_code == 0
    for name in main.commands:
        sub = runner.invoke(main, [name, "--help"])
        assert sub.exit_code == 0, (name, sub.output)
        assert "Usage" in sub.output


def test_bad_option_is_a_clear_error(tmp_path: Path) -> None:
    res = CliRunner().invoke(main, ["demo", "--rate", "1", "--out", str(tmp_path)])
    assert res.exit_code != 0
    assert "rate" in res.output.lower()
