"""The live dashboard: the digital twin with a device in the loop, in the browser.

- :mod:`~poise.dashboard.app`: the ASGI app (Starlette): the page, its websocket (telemetry at
  25 Hz, commands), the access-token gate (403 without it).
- :mod:`~poise.dashboard.server`: :class:`DashboardServer`, uvicorn on a socket bound to
  127.0.0.1 by default, the URL with the token.
- ``static/``: the page (HTML, JS, CSS) and the vendored plotting library, uPlot (MIT,
  ``static/vendor/LICENSE-uPlot.txt``): served from the package, no network needed.

The session itself (the twin in real time, the device, the safety rules) is
:class:`poise.hardware.live.LiveRig`. Command line: ``poise dashboard DEVICE``.
"""

from poise.dashboard.app import TokenGate, create_app
from poise.dashboard.server import DEFAULT_HOST, DEFAULT_PORT, DashboardServer

__all__ = ["DashboardServer", "TokenGate", "create_app", "DEFAULT_HOST", "DEFAULT_PORT"]
