"""The dashboard app (Starlette TestClient): the token gate, the page, the websocket."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

try:
    from starlette.testclient import TestClient
except RuntimeError as exc:  # neither httpx2 nor httpx
    pytest.skip(f"starlette's TestClient is unavailable: {exc}", allow_module_level=True)
from starlette.websockets import WebSocketDisconnect

from poise.dashboard.app import PAGE_COLUMNS, TokenGate, create_app, page_rows
from poise.hardware import VirtualDevice
from poise.hardware.live import LiveRig

TOKEN = "test-token-123"


@pytest.fixture
def rig():
    r = LiveRig(VirtualDevice(), name="virtual", grace=0.2).start()
    yield r
    r.stop()


@pytest.fixture
def client(rig):
    with TestClient(create_app(rig, TOKEN, cookie="poise_test")) as c:
        yield c


def test_every_request_without_the_token_is_refused(client):
    for path in ("/", "/static/dashboard.js", "/static/vendor/uPlot.iife.min.js", "/api/status"):
        r = client.get(path)
        assert r.status_code == 403, path
        assert "token" in r.text
        assert client.get(path, params={"token": "wrong"}).status_code == 403
        assert client.get(path, params={"token": TOKEN + "x"}).status_code == 403
        assert client.get(path, params={"token": "é"}).status_code == 403  # not ASCII: no crash


def test_the_page_with_the_token_sets_a_cookie_that_lets_reloads_in(client):
    r = client.get("/", params={"token": TOKEN})
    assert r.status_code == 200 and "poise dashboard" in r.text
    cookie = r.headers["set-cookie"]
    assert cookie.startswith(f"poise_test={TOKEN}") and "HttpOnly" in cookie
    assert "SameSite=Strict" in cookie
    assert "default-src 'self'" in r.headers["content-security-policy"]
    client.cookies.clear()
    client.cookies.set("poise_test", TOKEN)
    assert client.get("/static/dashboard.js").status_code == 200
    assert client.get("/static/vendor/uPlot.iife.min.js").status_code == 200
    client.cookies.clear()
    assert client.get("/static/dashboard.js").status_code == 403
    client.cookies.set("poise_test", "forged")
    assert client.get("/").status_code == 403


def test_status_is_json_in_the_page_units(client):
    s = client.get("/api/status", params={"token": TOKEN}).json()
    assert s["armed"] is False and s["device"] == "virtual"
    assert s["params"]["fall_limit_deg"] == pytest.approx(30.0, abs=1e-4)
    assert "fall_limit" not in s["params"] and s["fall_angle_deg"] == pytest.approx(90.0)


def test_a_websocket_without_the_token_or_from_another_origin_is_refused(client):
    with pytest.raises(WebSocketDisconnect) as exc, client.websocket_connect("/ws"):
        pass
    assert exc.value.code == 1008
    with pytest.raises(WebSocketDisconnect), client.websocket_connect(f"/ws?token={TOKEN}x"):
        pass
    with (
        pytest.raises(WebSocketDisconnect),
        client.websocket_connect(f"/ws?token={TOKEN}", headers={"origin": "http://evil.example"}),
    ):
        pass


def test_the_websocket_streams_rows_and_status_and_takes_commands(client, rig):
    with client.websocket_connect(f"/ws?token={TOKEN}") as ws:
        first = ws.receive_json()
        assert first["type"] == "data" and "status" in first
        assert set(first["rows"]) == set(PAGE_COLUMNS)
        assert rig.clients == 1
        n = 0
        t0 = time.monotonic()
        while n < 10:
            msg = ws.receive_json()
            n += msg["type"] == "data"
        assert time.monotonic() - t0 < 1.5  # 25 a second
        ws.send_json({"id": 1, "cmd": "arm", "args": {}})
        reply = _reply(ws, 1)
        assert reply["ok"] is False and "confirm" in reply["error"]
        assert rig.armed is False
        ws.send_json({"id": 2, "cmd": "arm", "args": {"confirm": True}})
        assert _reply(ws, 2)["ok"] is True and rig.armed is True
        ws.send_json({"id": 3, "cmd": "set_params", "args": {"r": 1e-3}})
        assert "disarmed" in _reply(ws, 3)["error"]
        ws.send_json({"id": 4, "cmd": "tap", "args": {"impulse_mNms": 1.0}})
        assert _reply(ws, 4)["result"]["impulse"] == pytest.approx(1e-3)
        ws.send_text("not json")
        assert _reply(ws, None)["ok"] is False
        ws.send_json({"id": 5, "cmd": "self_destruct"})
        assert "unknown command" in _reply(ws, 5)["error"]
    # the page closed: the rig disarms once the grace period is over
    t_end = time.monotonic() + 2.0
    while rig.armed is not False and time.monotonic() < t_end:
        time.sleep(0.02)
    assert rig.armed is False and rig.clients == 0


def test_parameters_from_the_page_in_degrees(client, rig):
    with client.websocket_connect(f"/ws?token={TOKEN}") as ws:
        ws.send_json({"id": 7, "cmd": "set_params", "args": {"fall_limit_deg": 20, "mu": 4.0}})
        reply = _reply(ws, 7)
    assert reply["ok"], reply
    assert rig.device.get_params().fall_limit == pytest.approx(math.radians(20), rel=1e-6)


def _reply(ws, mid):
    for _ in range(200):
        msg = ws.receive_json()
        if msg["type"] == "reply" and msg["id"] == mid:
            return msg
    raise AssertionError(f"no reply {mid}")


def test_page_rows_send_nan_as_null(rig):
    rows = np.zeros((3, len(rig.telemetry.columns)))
    rows[:, 3] = np.nan
    out = page_rows(rig, rows)
    assert out["theta_hat_deg"] == [None] * 3
    assert len(out["t"]) == 3


def test_the_gate_needs_a_token():
    with pytest.raises(ValueError, match="token"):
        TokenGate(lambda *a: None, "", "c")
