"""``poise report`` through click (one section, to stay fast)."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner

from poise.cli import main


def test_report_command_writes_html_and_json(tmp_path: Path) -> None:
    out, js = tmp_path / "r" / "report.html", tmp_path / "r.json"
    res = CliRunner().invoke(
        main, ["report", "--quick", "--section", "calibration", "-o", str(out), "--json", str(js)]
    )
    assert res.exit_code == 0, res.output
    assert "gyro bias on y" in res.output and "Table 1" in res.output
    page = out.read_text()
    assert "Table 2" in page and page.count("<img ") == 6
    d = json.loads(js.read_text())
    assert list(d["sections"]) == ["calibration"]
