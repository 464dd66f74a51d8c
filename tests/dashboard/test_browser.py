"""The dashboard in a real browser: headless Chromium (Debian's) driven by playwright.

Against the virtual device: the page loads, its plots update, arming needs the confirmation
(dismissing the dialog does not arm; accepting it does), closing the page disarms, a request
without the token is refused. A screenshot goes to ``$TMPDIR/poise-dashboard.png``.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import pytest

CHROMIUM = Path(os.environ.get("POISE_CHROMIUM", "/usr/bin/chromium"))
#: This machine's closed network refuses Chromium's background connections: keep it quiet.
ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]  # fmt: skip
SCREENSHOT = Path(tempfile.gettempdir()) / "poise-dashboard.png"

sync_api = pytest.importorskip(
    "playwright.sync_api", reason="playwright is not installed (pip install .[dev])"
)
if not CHROMIUM.is_file():
    pytest.skip(f"no Chromium at {CHROMIUM} (apt-get install chromium)", allow_module_level=True)

from poise.dashboard.server import DashboardServer  # noqa: E402
from poise.hardware import VirtualDevice  # noqa: E402
from poise.hardware.live import LiveRig  # noqa: E402


@pytest.fixture(scope="module")
def rig():
    r = LiveRig(VirtualDevice(), name="virtual", grace=0.3).start()
    yield r
    r.stop()


@pytest.fixture(scope="module")
def server(rig):
    with DashboardServer(rig, port=0) as s:
        yield s


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as p:
        try:
            b = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS, timeout=30_000)
        except Exception as exc:  # a Chromium that cannot start here is not a dashboard bug
            pytest.skip(f"Chromium does not start: {exc}")
        yield b
        b.close()


def poll(page, expr, timeout=10.0):
    """Evaluate ``expr`` in the page until it is truthy (the page's CSP forbids
    ``wait_for_function``'s eval); return its last value."""
    t_end = time.monotonic() + timeout
    while True:
        v = page.evaluate(expr)
        if v or time.monotonic() > t_end:
            return v
        time.sleep(0.05)


def wait_for(cond, timeout=5.0):
    t_end = time.monotonic() + timeout
    while not cond() and time.monotonic() < t_end:
        time.sleep(0.02)
    return cond()


@pytest.fixture
def page(browser, server):
    ctx = browser.new_context(viewport={"width": 1400, "height": 1000})
    pg = ctx.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    pg.goto(server.url)
    assert poll(pg, "window.poiseDashboard && window.poiseDashboard.connected")
    pg.errors = errors
    yield pg
    ctx.close()


def test_the_page_loads_and_its_plots_update(page, rig):
    assert page.title() == "poise dashboard"
    assert "token=" not in page.url  # taken off the address bar
    f1 = poll(page, "window.poiseDashboard.frames > 3 && window.poiseDashboard.frames")
    r1 = page.evaluate("window.poiseDashboard.rows")
    time.sleep(0.6)
    f2, r2 = page.evaluate("[window.poiseDashboard.frames, window.poiseDashboard.rows]")
    assert f2 >= f1 + 5 and r2 >= r1 + 30  # >= ~10 messages/s and 60 rows/s came in
    assert page.locator("#p-tilt canvas").count() == 1
    assert page.locator("#armed").inner_text() == "disarmed"
    assert poll(page, "document.querySelector('#stats').rows.length > 5")
    page.reload()  # the cookie lets a reload in without the token
    assert poll(page, "window.poiseDashboard && window.poiseDashboard.frames > 2")
    assert not page.errors, page.errors


def test_arm_needs_the_confirmation(page, rig):
    page.click("#arm")
    assert page.locator("#arm-dialog").is_visible()
    page.click("#arm-cancel")
    assert poll(page, "document.querySelector('#message').textContent.includes('cancelled')")
    time.sleep(0.2)
    assert rig.armed is False
    page.click("#arm")
    page.click("#arm-confirm")
    assert wait_for(lambda: rig.armed is True)
    assert poll(page, "document.querySelector('#armed').textContent === 'ARMED'")
    page.click("#release")
    time.sleep(1.5)
    assert abs(rig.plant.x[0]) < 0.05  # balancing
    page.screenshot(path=str(SCREENSHOT))
    page.click("#disarm")  # one click
    assert wait_for(lambda: rig.armed is False)
    assert not page.errors, page.errors


def test_closing_the_page_disarms(page, rig):
    rig.call("place", tilt_deg=2.0)  # it fell after the last test's disarm: put it back,
    page.click("#reset-device")  # and start the estimator afresh at the held tilt
    assert poll(page, "document.querySelector('#message').textContent === 'reset_device: done'")
    page.click("#arm")
    page.click("#arm-confirm")
    assert wait_for(lambda: rig.armed is True)
    page.close()
    t0 = time.monotonic()
    assert wait_for(lambda: rig.armed is False, 3.0)
    assert time.monotonic() - t0 < 1.5
    assert rig.clients == 0


def test_a_request_without_the_token_is_refused(browser, server):
    ctx = browser.new_context()
    pg = ctx.new_page()
    try:
        assert pg.goto(server.base_url + "/").status == 403
        assert "token" in pg.content()
        assert pg.goto(server.base_url + "/static/dashboard.js").status == 403
        assert pg.goto(server.base_url + "/?token=wrong").status == 403
    finally:
        ctx.close()


def test_gains_upload_from_the_page(page, rig):
    rig.call("disarm")
    assert poll(page, "document.querySelector('#gains-form [name=k_theta]').value !== ''")
    k_rate = float(page.input_value("#gains-form [name=k_rate]"))
    page.fill("#gains-form [name=k_theta]", "-45")
    page.fill("#gains-form [name=u_max]", "8")
    page.click("#upload-gains")
    assert poll(page, "document.querySelector('#message').textContent === 'set_gains: done'")
    g = rig.device.get_gains()
    assert g.k_theta == -45.0 and g.u_max == 8.0 and abs(g.k_rate - k_rate) < 1e-3 * abs(k_rate)
    assert poll(page, "document.querySelector('#umax').textContent === '8.0'")
    page.fill("#gains-form [name=u_max]", "1000")  # above the supply: refused, nothing changed
    page.click("#upload-gains")
    assert poll(page, "document.querySelector('#message').textContent.includes('refused')")
    assert rig.device.get_gains() == g
    page.screenshot(path=str(SCREENSHOT.with_name("poise-dashboard-gains.png")), full_page=True)
    assert not page.errors, page.errors
