"""The report's platform section: its figures, table and commands, in the HTML and in Chromium."""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest

from poise.report.html import write_html
from poise.report.thesis import NOT_IN_QUICK, SECTIONS, build_report
from poise.report.thesis_platform import PLATFORM_COMMAND


@pytest.fixture(scope="module")
def platform_report():  # noqa: ANN201
    return build_report(sections=["platform"], command="pytest")


def test_section_figures_table_and_commands(platform_report) -> None:
    (sec,) = platform_report.sections
    assert sec.key == "platform" and len(sec.figures) == 5
    for f in sec.figures:
        assert f.image.startswith("data:image/png;base64,")
        assert f.command.startswith("poise simulate platform --slew 90deg --axis 0,0,1")
    assert "--actuator thrusters" in sec.figures[-1].command
    table, thr = sec.tables
    ts = sec.data["thruster_slew"]
    assert 1.0 <= ts["fuel_ratio"] < 1.2 and ts["impulsive_time"] == pytest.approx(18.0)
    assert thr.rows[0][4] == f"{ts['fuel_ratio']:.3f}"
    assert [r[0] for r in table.rows] == ["MEKF", "truth"]
    m, mt = sec.data["mekf"], sec.data["truth"]
    # the slew meets its bound within 30 %, and the estimate's error is the pointing floor
    assert mt["t_torque_momentum"] <= mt["settling_time"] <= 1.3 * mt["t_torque_momentum"]
    assert 0 < m["estimation_rms"] < math.radians(0.5)
    assert m["pointing_rms"] > mt["pointing_rms"] * 0.5


def test_quick_report_leaves_the_platform_out_unless_named() -> None:
    assert "platform" in SECTIONS and "platform" in NOT_IN_QUICK
    rep = build_report(quick=True, sections=["theory"], command="pytest")
    assert [s.key for s in rep.sections] == ["theory"]


def test_html_holds_the_section(platform_report, tmp_path: Path) -> None:
    html = write_html(platform_report, tmp_path / "r.html").read_text(encoding="utf-8")
    assert 'id="platform"' in html and PLATFORM_COMMAND in html
    assert html.count("data:image/png;base64,") == 5


def test_section_renders_in_chromium(platform_report, tmp_path: Path) -> None:
    sync_api = pytest.importorskip("playwright.sync_api")
    chromium = Path(os.environ.get("POISE_CHROMIUM", "/usr/bin/chromium"))
    if not chromium.is_file():
        pytest.skip(f"no Chromium at {chromium}")
    from tests.report.test_report_browser import ARGS

    url = write_html(platform_report, tmp_path / "r.html").resolve().as_uri()
    with sync_api.sync_playwright() as p:
        try:
            browser = p.chromium.launch(executable_path=str(chromium), args=ARGS, timeout=30_000)
        except Exception as exc:  # a Chromium that cannot start here is not a report bug
            pytest.skip(f"Chromium does not start: {exc}")
        try:
            page = browser.new_page(viewport={"width": 1200, "height": 900})
            errors: list[str] = []
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(url, wait_until="load")
            page.wait_for_function(
                "Array.from(document.images).every(i => i.complete)", timeout=20_000
            )
            widths = page.evaluate("Array.from(document.images).map(i => i.naturalWidth)")
            heads = page.evaluate(
                "Array.from(document.querySelectorAll('h2')).map(h => h.textContent)"
            )
        finally:
            browser.close()
    assert errors == []
    assert len(widths) == 5 and all(w > 100 for w in widths)
    assert any("air-bearing platform" in h for h in heads)
