"""``poise dashboard DEVICE``: the live dashboard in the browser, the twin with a device in
the loop.

DEVICE is ``virtual`` (the firmware's Python model), ``simavr`` (the firmware on a simulated
ATmega328P) or a serial port of a board running it (hardware in the loop: the twin simulates
the plant, the board estimates; its motor runs only if you arm it from the page).
"""

from __future__ import annotations

import contextlib
import math
import sys
import webbrowser
from pathlib import Path

import click

from poise.cli._common import Number, PoiseCommand, echo_result, note
from poise.cli.firmware import _SIM_DEVICES, _open_device, _serial_options

__all__ = ["dashboard"]


@click.command("dashboard", cls=PoiseCommand)
@click.argument("device")
@click.option(
    "--host", default="127.0.0.1", show_default=True,
    help="Interface to serve on. Another than loopback lets other machines reach the page "
    "(with the token).",
)  # fmt: skip
@click.option(
    "--port", type=click.IntRange(0, 65535), default=8765, show_default=True,
    help="TCP port; 0 picks a free one.",
)  # fmt: skip
@click.option("--no-browser", is_flag=True, help="Do not open a browser; only print the URL.")
@click.option(
    "--filter", "filter_name", type=click.Choice(["kalman", "complementary"]),
    default="kalman", show_default=True, help="The firmware's estimator at the start.",
)  # fmt: skip
@click.option(
    "--tilt-deg", type=Number(gt=-80, lt=80, what="a finite angle in degrees"), default=3.0,
    show_default=True, help="Tilt at which the twin's body is held at the start.",
)  # fmt: skip
@click.option("--seed", type=int, default=0, show_default=True, help="Sensor-noise seed.")
@click.option(
    "--record-dir", type=click.Path(file_okay=False, path_type=Path), default=None,
    help="Where the page's recordings go [default: the current directory].",
)  # fmt: skip
@click.option(
    "--build-dir", type=click.Path(file_okay=False, path_type=Path), default=None,
    help="Firmware build directory for simavr [default: firmware/build].",
)  # fmt: skip
@_serial_options
def dashboard(
    device: str, host: str, port: int, no_browser: bool, filter_name: str, tilt_deg: float,
    seed: int, record_dir: Path | None, build_dir: Path | None, baud: int, reset_delay: float,
    timeout: float,
) -> None:  # fmt: skip
    """Live plots of the twin with DEVICE in the loop, in the browser, at 25 updates/s.

    DEVICE: 'virtual', 'simavr' or a serial PORT. The twin's plant runs in real time at the
    sensor rate (100 Hz); every sample goes to the device as a SENSOR frame, and its motor
    command drives the twin while it is armed. The page (on 127.0.0.1 by default, behind a
    random token in the URL printed) plots tilt (estimate against the twin's truth), rate,
    wheel speed, voltage and loop timing, shows the link's counters, records runs, uploads
    parameters and arms or disarms.

    Safety: the device starts disarmed; the page arms it only after you confirm in a dialog;
    it disarms when the last page closes (within 0.5 s), when the link fails, and on Ctrl-C.
    """
    from poise.dashboard.server import DashboardServer, is_loopback
    from poise.hardware.live import LiveRig

    real = device not in _SIM_DEVICES
    # the loop thread waits at most 1 ms for the interpreter lock (default 5 ms) while the
    # web server's thread encodes JSON
    sys.setswitchinterval(0.001)
    if record_dir is not None and not record_dir.is_dir():
        raise click.BadParameter(f"{record_dir} is not a directory", param_hint="--record-dir")
    if not math.isfinite(tilt_deg):
        raise click.BadParameter("must be finite", param_hint="--tilt-deg")
    with _open_device(device, build_dir, baud, timeout, reset_delay) as dev:
        rig = LiveRig(dev, seed=seed, mode=filter_name, tilt_deg=tilt_deg,
                      record_dir=record_dir, name=device)  # fmt: skip
        rig.start()
        try:
            server = DashboardServer(rig, host=host, port=port)
            if real:
                note(f"WARNING: {device} is a real board: arming it from the page drives its "
                     "motor. Keep clear of the wheel.")  # fmt: skip
            if not is_loopback(host):
                note(f"WARNING: serving on {host}: anyone who can reach it and has the token "
                     "can arm the device.")  # fmt: skip
            echo_result(f"poise dashboard for {device}: {server.url}")
            note("Ctrl-C stops the dashboard and disarms the device.")
            if not no_browser:
                webbrowser.open(server.url)
            with contextlib.suppress(KeyboardInterrupt):  # uvicorn re-raises its SIGINT
                server.serve()
        finally:
            rig.stop()
            armed = rig.armed
    if armed is None:
        note("WARNING: the device's disarm was not confirmed: its state is unknown.")
    else:
        note("stopped; the device is disarmed")
