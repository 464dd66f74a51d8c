"""Talk to the poise firmware: on a simulated ATmega328P, or a pure-Python stand-in.

:class:`SimulatedDevice` builds the firmware and the libsimavr harness (``firmware/``, with
``make``) if needed, starts ``poise-simavr firmware.elf`` as a subprocess and exchanges frames
over its stdin/stdout. :class:`VirtualDevice` has the same API on
:class:`~poise.hardware.virtual.FirmwareModel` (no toolchain needed). Both start disarmed:
the motor command is 0 until :meth:`Device.arm`.

Example
-------
>>> with VirtualDevice() as dev:                       # doctest: +SKIP
...     st = dev.sensor(SensorSample(0.0, 0.0, 9.81, 0.0, 9.81, 0.0))
...     st.theta, st.u, st.armed
(0.0, 0.0, False)
"""

from __future__ import annotations

import contextlib
import os
import select
import subprocess
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from poise.hardware.base import Device, DeviceError, DeviceTimeout, LinkTap  # noqa: F401
from poise.hardware.build import FirmwareBuild, build_firmware, firmware_dir, read_lqr_header
from poise.hardware.protocol import DeviceParams
from poise.hardware.virtual import FirmwareModel

# Device, LinkTap (poise.hardware.base) and the errors are importable from here too
__all__ = ["SimulatedDevice", "VirtualDevice"]


class SimulatedDevice(Device):
    """The firmware on a simulated ATmega328P (16 MHz), through the libsimavr harness.

    Parameters
    ----------
    build : FirmwareBuild, optional
        A finished build; default :func:`build_firmware` into ``build_dir``.
    build_dir : str or Path, optional
        Where to build (default ``firmware/build``).
    timeout : float, default 10.0
        Seconds to wait for a reply.
    idle_realtime : bool, default False
        Let simulated time pass while the firmware waits for input, one millisecond per
        millisecond of wall time (as on a real board), so its link watchdog can fire. The default
        freezes simulated time while idle: runs are deterministic, whatever the host's speed.

    Raises
    ------
    ToolchainMissingError
        If the firmware must be built and cannot be.
    """

    def __init__(
        self,
        build: FirmwareBuild | None = None,
        build_dir: str | Path | None = None,
        timeout: float = 10.0,
        idle_realtime: bool = False,
    ) -> None:
        super().__init__(timeout)
        self.build = build_firmware(build_dir) if build is None else build
        args = [str(self.build.harness), "--quiet"]
        if idle_realtime:
            args.append("--idle-realtime")
        self._proc: subprocess.Popen[bytes] | None = subprocess.Popen(
            [*args, str(self.build.elf)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, bufsize=0,
        )  # fmt: skip

    def _proc_or_fail(self) -> subprocess.Popen[bytes]:
        if self._proc is None:
            raise DeviceError("the simulated device is closed")
        return self._proc

    def _write(self, data: bytes) -> None:
        p = self._proc_or_fail()
        assert p.stdin is not None
        try:
            p.stdin.write(data)
        except BrokenPipeError as exc:
            raise DeviceError(f"the simulator exited: {self._stderr()}") from exc

    def _read(self, timeout: float) -> bytes:
        p = self._proc_or_fail()
        assert p.stdout is not None
        fd = p.stdout.fileno()
        ready, _, _ = select.select([fd], [], [], timeout)
        if not ready:
            raise DeviceTimeout(f"no reply from the simulated device within {timeout} s")
        data = os.read(fd, 65536)
        if not data:
            raise DeviceError(f"the simulator exited: {self._stderr()}")
        return data

    def _stderr(self) -> str:
        p = self._proc
        if p is None or p.poll() is None or p.stderr is None:
            return "(still running)"
        return p.stderr.read().decode(errors="replace").strip() or f"exit code {p.returncode}"

    def close(self) -> None:
        """Close the harness's stdin (it exits on end of input) and wait for it."""
        p, self._proc = self._proc, None
        if p is None:
            return
        try:
            if p.stdin:
                p.stdin.close()
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
        finally:
            for f in (p.stdout, p.stderr):
                if f:
                    f.close()

    def __del__(self) -> None:  # pragma: no cover - best effort
        with contextlib.suppress(Exception):
            self.close()


class VirtualDevice(Device):
    """The same API on :class:`~poise.hardware.virtual.FirmwareModel` (pure Python).

    The model has no clock, so it has no link watchdog (the AVR firmware's disarm after about
    64 ms without a SENSOR frame; see ``firmware/README.md``).

    Parameters
    ----------
    K : array_like, shape (1, 3), optional
        LQR gain; default the firmware's header (``firmware/generated/gains.h``), else
        ``poise design lqr --plant thesis``.
    u_max : float, optional
        Input limit in V (default the header's, else the thesis plant's).
    params : DeviceParams, optional
        Start-up parameters (default :func:`~poise.hardware.virtual.default_params`).
    """

    def __init__(
        self,
        K: ArrayLike | None = None,
        u_max: float | None = None,
        params: DeviceParams | None = None,
    ) -> None:
        super().__init__(timeout=0.0)
        if K is None or u_max is None:
            dk, du = _default_gains()
            K = dk if K is None else K
            u_max = du if u_max is None else u_max
        self.model = FirmwareModel(K, float(u_max), params)
        self._out = b""

    def _write(self, data: bytes) -> None:
        self._out += self.model.feed(data)

    def _read(self, timeout: float) -> bytes:
        data, self._out = self._out, b""
        if not data:
            raise DeviceTimeout("the virtual device has no reply pending")
        return data


def _default_gains() -> tuple[np.ndarray, float]:
    header = firmware_dir() / "generated" / "gains.h"
    if header.is_file():
        h = read_lqr_header(header)
        return h["K"], h["u_max"]
    from poise.plants.presets import get_preset
    from poise.sim.twin_control import lqr_gain

    preset = get_preset("thesis")
    return np.asarray(lqr_gain(preset, preset.sample_time)), float(preset.plant().input_limit)
