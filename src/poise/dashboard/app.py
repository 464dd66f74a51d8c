"""The dashboard's ASGI app (Starlette): the page, its websocket, and the access token.

Routes: ``/`` the page (``static/index.html``), ``/static/…`` its script, style and the
vendored plotting library (uPlot), ``/api/status`` the rig's status as JSON, ``/ws`` the
websocket. Every request must carry the access token, as a ``token`` query parameter or the
cookie the first authenticated page load sets (``HttpOnly``, ``SameSite=Strict``): otherwise
403. The token is compared with :func:`secrets.compare_digest`; a websocket whose ``Origin`` is
not the page's own host is refused as well.

Websocket, server → page, :data:`SEND_RATE_HZ` times a second: ``{"type": "data", "rows":
{column: [values]}, "status": {...}}`` — the telemetry rows since the last message, in the
page's units (degrees, deg/s, ms: :data:`PAGE_COLUMNS`), the status every
:data:`STATUS_EVERY`-th message; ``{"type": "reply", "id", "ok", "result" | "error"}`` for
each command. Page → server: ``{"id": n, "cmd": name, "args": {...}}`` with the commands of
:data:`poise.hardware.live.COMMANDS` (``tilt_deg``, ``impulse_mNms`` and ``fall_limit_deg``
in the page's units). The page never arms by itself: ``arm`` is refused without
``"confirm": true``, which the page sends only from its confirmation dialog. A websocket that
closes detaches its client: the last one leaving disarms the rig (:class:`LiveRig`).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import secrets
from http.cookies import SimpleCookie
from importlib import resources
from typing import Any
from urllib.parse import parse_qs, urlsplit

import numpy as np

from poise.hardware.live import LiveRig, RigCommandError

__all__ = ["create_app", "PAGE_COLUMNS", "SEND_RATE_HZ", "STATUS_EVERY", "TokenGate"]

#: Data messages per second to each page.
SEND_RATE_HZ = 25.0
#: Every how many data messages the status goes along.
STATUS_EVERY = 5
#: Seconds of history sent to a page when it connects.
BACKLOG_S = 20.0

_DEG = math.degrees(1.0)
#: Page column ← (telemetry column, scale): degrees and milliseconds at this edge.
PAGE_COLUMNS = {
    "t": ("t", 1.0),
    "theta_deg": ("theta", _DEG),
    "theta_hat_deg": ("theta_hat", _DEG),
    "theta_acc_deg": ("theta_acc", _DEG),
    "rate_deg_s": ("rate", _DEG),
    "rate_hat_deg_s": ("rate_hat", _DEG),
    "wheel_rad_s": ("wheel", 1.0),
    "wheel_meas_rad_s": ("wheel_meas", 1.0),
    "u_V": ("u", 1.0),
    "armed": ("armed", 1.0),
    "held": ("held", 1.0),
    "late_ms": ("late", 1e3),
    "rtt_ms": ("rtt", 1e3),
}


def _clean(v: Any) -> Any:
    """JSON-safe: NaN and infinities → None (JSON has no NaN), numpy → Python."""
    if isinstance(v, dict):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_clean(x) for x in v]
    if isinstance(v, float | np.floating):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    return v


def page_rows(rig: LiveRig, rows: np.ndarray) -> dict[str, list[float | None]]:
    """Telemetry rows as page columns (:data:`PAGE_COLUMNS`), NaN → None, to 5 decimals.

    Parameters
    ----------
    rig : LiveRig
        Whose telemetry the rows are.
    rows : ndarray, shape (n, len(TELEMETRY_COLUMNS))
        From :meth:`TelemetryBuffer.since`.

    Returns
    -------
    dict
        Column name → list of n values.
    """
    out: dict[str, list[float | None]] = {}
    for name, (col, scale) in PAGE_COLUMNS.items():
        v = np.round(rig.telemetry.column(rows, col) * scale, 5)
        v[~np.isfinite(v)] = np.nan
        out[name] = [None if x != x else x for x in v.tolist()]  # NaN != NaN
    return out


def page_status(status: dict[str, Any]) -> dict[str, Any]:
    """The rig's status for the page: angles in degrees (``_deg``), the rest as it is.

    Parameters
    ----------
    status : dict
        :meth:`LiveRig.status`.

    Returns
    -------
    dict
        JSON-ready (NaN → None).
    """
    s = dict(status)
    if s.get("params"):
        p = dict(s["params"])
        p["fall_limit_deg"] = math.degrees(p.pop("fall_limit"))
        s["params"] = p
    if "fall_angle" in s:
        s["fall_angle_deg"] = math.degrees(s.pop("fall_angle"))
    return _clean(s)


def _command_args(cmd: str, args: dict[str, Any]) -> dict[str, Any]:
    """The page's arguments in the rig's units (SI; ``tilt_deg`` stays)."""
    a = dict(args)
    if cmd == "tap" and "impulse_mNms" in a:
        a["impulse"] = float(a.pop("impulse_mNms")) * 1e-3
    if cmd == "set_params" and "fall_limit_deg" in a:
        a["fall_limit"] = math.radians(float(a.pop("fall_limit_deg")))
    if cmd in ("set_params", "set_gains"):
        a = {k: float(v) for k, v in a.items()}
    return a


class TokenGate:
    """ASGI middleware: 403 for any HTTP request or websocket without the access token.

    Parameters
    ----------
    app : ASGI app
        What the authorised requests reach.
    token : str
        The access token (``secrets.token_urlsafe``).
    cookie : str
        Name of the cookie that carries it after the first page load.
    """

    def __init__(self, app: Any, token: str, cookie: str) -> None:
        if not token:
            raise ValueError("the dashboard needs a non-empty access token")
        self.app = app
        self._token = token.encode()
        self.cookie = cookie

    def _ok(self, value: str | None) -> bool:
        return value is not None and secrets.compare_digest(value.encode(), self._token)

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        """Pass ``scope`` on when it carries the token, else refuse (403)."""
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        by_query = self._ok(query.get("token", [None])[-1])
        jar = SimpleCookie()
        with contextlib.suppress(Exception):
            jar.load(headers.get("cookie", ""))
        morsel = jar.get(self.cookie)
        ok = by_query or self._ok(morsel.value if morsel else None)
        if ok and scope["type"] == "websocket":
            origin = headers.get("origin")
            ok = origin is None or urlsplit(origin).netloc == headers.get("host")
        if not ok:
            await self._refuse(scope, send)
            return
        if by_query and scope["type"] == "http":
            send = self._with_cookie(send)
        await self.app(scope, receive, send)

    def _with_cookie(self, send: Any) -> Any:
        value = f"{self.cookie}={self._token.decode()}; Path=/; HttpOnly; SameSite=Strict"

        async def wrapped(message: dict[str, Any]) -> None:
            if message["type"] == "http.response.start":
                message = dict(message)
                message["headers"] = [*message.get("headers", []),
                                      (b"set-cookie", value.encode())]  # fmt: skip
            await send(message)

        return wrapped

    @staticmethod
    async def _refuse(scope: dict[str, Any], send: Any) -> None:
        if scope["type"] == "websocket":  # closing before accepting: the server answers 403
            await send({"type": "websocket.close", "code": 1008})
            return
        body = (b"403 Forbidden: this dashboard needs its access token; open the URL that "
                b"'poise dashboard' printed (http://HOST:PORT/?token=...).\n")  # fmt: skip
        await send({"type": "http.response.start", "status": 403, "headers": [
            (b"content-type", b"text/plain; charset=utf-8"),
            (b"content-length", str(len(body)).encode()), (b"cache-control", b"no-store"),
        ]})  # fmt: skip
        await send({"type": "http.response.body", "body": body})


_SECURITY_HEADERS = {
    "Cache-Control": "no-store",
    "Referrer-Policy": "no-referrer",
    "X-Frame-Options": "DENY",
    "X-Content-Type-Options": "nosniff",
    "Content-Security-Policy": (
        "default-src 'self'; connect-src 'self'; img-src 'self' data:; "
        "style-src 'self' 'unsafe-inline'; frame-ancestors 'none'"
    ),
}


def create_app(rig: LiveRig, token: str, *, cookie: str = "poise_dashboard") -> Any:
    """The dashboard app for ``rig`` behind the access ``token``.

    Parameters
    ----------
    rig : LiveRig
        A started rig; the app attaches a client per open websocket.
    token : str
        The access token every request must carry (query ``token=`` or the cookie).
    cookie : str, default "poise_dashboard"
        Name of the cookie set after the first authenticated page load.

    Returns
    -------
    ASGI app
        A Starlette app wrapped in :class:`TokenGate`.
    """
    from starlette.applications import Starlette
    from starlette.responses import HTMLResponse, JSONResponse
    from starlette.routing import Mount, Route, WebSocketRoute
    from starlette.staticfiles import StaticFiles
    from starlette.websockets import WebSocket, WebSocketDisconnect

    static = resources.files("poise.dashboard") / "static"
    index = (static / "index.html").read_text(encoding="utf-8")

    async def page(request: Any) -> HTMLResponse:
        return HTMLResponse(index, headers=_SECURITY_HEADERS)

    async def status(request: Any) -> JSONResponse:
        return JSONResponse(page_status(rig.status()), headers={"Cache-Control": "no-store"})

    async def socket(ws: WebSocket) -> None:
        await ws.accept()
        rig.attach_client()
        lock = asyncio.Lock()
        tasks: set[asyncio.Task[None]] = set()

        async def send(msg: dict[str, Any]) -> None:
            text = json.dumps(msg, allow_nan=False, separators=(",", ":"))
            async with lock:
                await ws.send_text(text)

        async def stream() -> None:
            period = 1.0 / SEND_RATE_HZ
            index = max(0, rig.telemetry.count - int(BACKLOG_S / rig.dt))
            n = 0
            loop = asyncio.get_running_loop()
            next_t = loop.time()
            while ws.client_state.name == "CONNECTED":
                index, rows = rig.telemetry.since(index)
                msg: dict[str, Any] = {"type": "data", "rows": page_rows(rig, rows)}
                if n % STATUS_EVERY == 0:
                    msg["status"] = page_status(rig.status())
                await send(msg)
                n += 1
                next_t += period
                await asyncio.sleep(max(0.0, next_t - loop.time()))

        async def command(msg: Any) -> None:
            mid = msg.get("id") if isinstance(msg, dict) else None
            try:
                if not isinstance(msg, dict) or not isinstance(msg.get("cmd"), str):
                    raise RigCommandError('a command is {"id": n, "cmd": name, "args": {...}}')
                args = msg.get("args") or {}
                if not isinstance(args, dict):
                    raise RigCommandError("a command's args must be an object")
                fut = rig.submit(msg["cmd"], **_command_args(msg["cmd"], args))
                result = await asyncio.wait_for(asyncio.wrap_future(fut), 15.0)
                reply = {"type": "reply", "id": mid, "ok": True, "result": _clean(result)}
            except (RigCommandError, ValueError, TypeError, TimeoutError) as exc:
                reply = {"type": "reply", "id": mid, "ok": False, "error": str(exc) or "timeout"}
            with contextlib.suppress(Exception):
                await send(reply)

        streamer = asyncio.create_task(stream())
        try:
            while True:
                text = await ws.receive_text()
                try:
                    msg = json.loads(text)
                except ValueError:
                    msg = None
                task = asyncio.create_task(command(msg))
                tasks.add(task)
                task.add_done_callback(tasks.discard)
        except (WebSocketDisconnect, RuntimeError, KeyError):
            pass
        finally:
            rig.detach_client()
            streamer.cancel()
            with contextlib.suppress(BaseException):
                await streamer

    app = Starlette(routes=[
        Route("/", page),
        Route("/api/status", status),
        WebSocketRoute("/ws", socket),
        Mount("/static", StaticFiles(directory=str(static)), name="static"),
    ])  # fmt: skip
    return TokenGate(app, token, cookie)
