"""Serve the dashboard with uvicorn on a socket bound before the server starts.

:class:`DashboardServer` binds ``host:port`` itself (port 0: a free one, known at once, so the
URL with the token can be printed before serving), then runs uvicorn on that socket — in the
foreground (:meth:`DashboardServer.serve`: Ctrl-C stops it) or on a background thread
(:meth:`DashboardServer.start` / :meth:`DashboardServer.stop`, for tests and benchmarks).
uvicorn pings every websocket (:data:`PING_INTERVAL`), so a page that vanishes without closing
its socket is noticed within a few seconds, and the rig disarms.
"""

from __future__ import annotations

import asyncio
import ipaddress
import secrets
import socket
import threading
from typing import Any

from poise.dashboard.app import create_app
from poise.hardware.live import LiveRig

__all__ = ["DashboardServer", "DEFAULT_HOST", "DEFAULT_PORT", "PING_INTERVAL", "is_loopback"]

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
#: Seconds between websocket pings (and to wait for the pong).
PING_INTERVAL = 2.0


def is_loopback(host: str) -> bool:
    """Whether ``host`` names only this machine (``127.0.0.0/8``, ``::1``, ``localhost``).

    Parameters
    ----------
    host : str
        A host name or address.
    """
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _bind(host: str, port: int) -> socket.socket:
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        raise OSError(f"cannot resolve the host {host!r}: {exc}") from None
    family, kind, proto, _, addr = infos[0]
    sock = socket.socket(family, kind, proto)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(addr)
        sock.listen(16)
    except OSError as exc:
        sock.close()
        raise OSError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
    sock.set_inheritable(True)
    return sock


class DashboardServer:
    """The dashboard for ``rig`` on ``host:port`` with a random access token.

    Parameters
    ----------
    rig : LiveRig
        A started rig.
    host : str, default "127.0.0.1"
        Interface to bind (another than loopback lets other machines reach the page, token
        given).
    port : int, default 8765
        TCP port; 0 picks a free one (:attr:`port` says which).
    token : str, optional
        Access token (default ``secrets.token_urlsafe(24)``).

    Raises
    ------
    OSError
        If the address cannot be bound (in use, or not an interface of this machine).
    """

    def __init__(
        self, rig: LiveRig, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT,
        token: str | None = None,
    ) -> None:  # fmt: skip
        import uvicorn

        if not 0 <= int(port) <= 65535:
            raise ValueError(f"port must be 0 … 65535; got {port}")
        self.rig = rig
        self.host = host
        self.token = token or secrets.token_urlsafe(24)
        self._sock = _bind(host, int(port))
        self.port = int(self._sock.getsockname()[1])
        app = create_app(rig, self.token, cookie=f"poise_dashboard_{self.port}")
        config = uvicorn.Config(
            app, log_level="warning", ws="websockets-sansio", lifespan="off",
            ws_ping_interval=PING_INTERVAL, ws_ping_timeout=PING_INTERVAL,
            timeout_graceful_shutdown=1, access_log=False,
        )  # fmt: skip
        self._server = uvicorn.Server(config)
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        """The page's address with the token: ``http://HOST:PORT/?token=...``."""
        return f"{self.base_url}/?token={self.token}"

    @property
    def base_url(self) -> str:
        """``http://HOST:PORT`` (no token)."""
        host = self.host
        if host in ("0.0.0.0", "::", ""):
            host = "127.0.0.1"
        if ":" in host:
            host = f"[{host}]"
        return f"http://{host}:{self.port}"

    def serve(self) -> None:
        """Serve in this thread until Ctrl-C (SIGINT) or SIGTERM; then close the socket."""
        try:
            self._server.run(sockets=[self._sock])
        finally:
            self._sock.close()

    def start(self, timeout: float = 10.0) -> DashboardServer:
        """Serve on a background thread; return when it accepts connections.

        Parameters
        ----------
        timeout : float, default 10.0
            Seconds to wait for the server to start.

        Returns
        -------
        DashboardServer
            ``self``.
        """

        def run() -> None:
            asyncio.run(self._server.serve(sockets=[self._sock]))

        self._thread = threading.Thread(target=run, name="poise-dashboard", daemon=True)
        self._thread.start()
        waited = threading.Event()
        for _ in range(int(timeout / 0.01)):
            if self._server.started or not self._thread.is_alive():
                break
            waited.wait(0.01)
        if not self._server.started:
            raise RuntimeError("the dashboard server did not start")
        return self

    def stop(self, timeout: float = 5.0) -> None:
        """Stop a server started with :meth:`start` (its websockets close: the rig disarms).

        Parameters
        ----------
        timeout : float, default 5.0
            Seconds to wait for its thread.
        """
        self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout)
        self._sock.close()

    def __enter__(self) -> DashboardServer:
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()
