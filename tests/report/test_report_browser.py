"""The thesis report as a reader sees it: opened in Debian's headless Chromium via playwright.

Checks: no console errors, no request but the file itself, every figure decoded, the section
headings present; a full-page screenshot goes to ``$TMPDIR/poise-report.png`` (look at it).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

from poise.report.html import write_html

CHROMIUM = Path(os.environ.get("POISE_CHROMIUM", "/usr/bin/chromium"))
#: This machine's closed network refuses Chromium's background connections: keep it quiet.
ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]  # fmt: skip
SCREENSHOT = Path(tempfile.gettempdir()) / "poise-report.png"

sync_api = pytest.importorskip(
    "playwright.sync_api", reason="playwright is not installed (pip install .[dev])"
)
if not CHROMIUM.is_file():
    pytest.skip(f"no Chromium at {CHROMIUM} (apt-get install chromium)", allow_module_level=True)


def test_report_renders_offline_in_chromium(quick_report, tmp_path: Path) -> None:
    path = write_html(quick_report, tmp_path / "report.html")
    url = path.resolve().as_uri()
    with sync_api.sync_playwright() as p:
        try:
            browser = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS, timeout=30_000)
        except Exception as exc:  # a Chromium that cannot start here is not a report bug
            pytest.skip(f"Chromium does not start: {exc}")
        try:
            page = browser.new_page(viewport={"width": 1200, "height": 900})
            errors: list[str] = []
            requests: list[str] = []
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("request", lambda r: requests.append(r.url))
            page.goto(url, wait_until="load")
            page.wait_for_function(
                "Array.from(document.images).every(i => i.complete)", timeout=20_000
            )
            images = page.evaluate(
                "Array.from(document.images).map(i => [i.alt, i.naturalWidth, i.naturalHeight,"
                " i.getBoundingClientRect().width])"
            )
            headings = page.evaluate("Array.from(document.querySelectorAll('h2')).map(h => "
                                     "h.textContent)")  # fmt: skip
            text = page.inner_text("body")
            page.screenshot(path=str(SCREENSHOT), full_page=True)
        finally:
            browser.close()
    assert errors == []
    others = [u for u in requests if not u.startswith("data:") and u != url]
    assert others == [], others
    assert len(images) == sum(len(s.figures) for s in quick_report.sections) >= 17
    for alt, w, h, shown in images:
        assert w > 0 and h > 0 and shown > 100, alt
    for want in ("The thesis's numbers beside poise's", "LTI systems", "Sensor calibration",
                 "Kalman against complementary", "Running times", "PID against LQR"):  # fmt: skip
        assert any(h.startswith(want) for h in headings), (want, headings)
    assert "-1.764" in text and "0.1166" in text and "3.24" in text
    assert "Reproduce:" in text and "Verdict:" in text
    assert SCREENSHOT.stat().st_size > 100_000
