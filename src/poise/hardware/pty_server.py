"""A firmware on a pseudo-terminal: test a serial host (:class:`~poise.hardware.SerialDevice`,
``poise firmware monitor``) without a board (POSIX only).

:class:`PtyFirmwareServer` opens a pty pair (``pty.openpty``), serves a firmware on the master
end in a background thread and gives the slave end's path (:attr:`~PtyFirmwareServer.path`,
e.g. ``/dev/pts/5``) to open as a serial port. The firmware is a
:class:`~poise.hardware.virtual.FirmwareModel` (default: :class:`~poise.hardware.VirtualDevice`'s,
the header's gains) or a running :class:`~poise.hardware.SimulatedDevice` (the AVR code on
simavr, its harness's pipes bridged to the pty). For fault injection it can stop answering
(:attr:`~PtyFirmwareServer.paused`), send raw bytes (:meth:`~PtyFirmwareServer.inject`) and
rewrite its replies (:attr:`~PtyFirmwareServer.mangle`).

Example
-------
>>> with PtyFirmwareServer() as srv, SerialDevice(srv.path, reset_delay=0) as dev:  # doctest: +SKIP
...     dev.get_state().armed
False
"""

from __future__ import annotations

import contextlib
import os
import select
import threading
from collections.abc import Callable

from poise.hardware.device import DeviceError, DeviceTimeout, SimulatedDevice, VirtualDevice
from poise.hardware.virtual import FirmwareModel

__all__ = ["PtyFirmwareServer"]


class PtyFirmwareServer:
    """Serve a firmware on the master end of a pty; open :attr:`path` as its serial port.

    Parameters
    ----------
    model : FirmwareModel, optional
        The firmware to serve (default ``VirtualDevice().model``). Ignored with ``simulated``.
    simulated : SimulatedDevice, optional
        Serve this running simulator instead (bytes bridged both ways; the server does not
        close it).

    Attributes
    ----------
    path : str
        The slave end's device path.
    paused : threading.Event
        While set, received bytes are discarded unanswered (a board that stopped answering).
    mangle : callable, optional
        ``bytes -> bytes`` applied to every reply before it is written (corruption on the line;
        e.g. :meth:`poise.hardware.faults.FaultyLink.to_host`).
    garble : callable, optional
        ``bytes -> bytes`` applied to what the host sent before the firmware reads it (e.g.
        :meth:`poise.hardware.faults.FaultyLink.to_device`).
    received : int
        Bytes received from the host.
    dropped : int
        Bytes discarded while paused.
    """

    def __init__(
        self, model: FirmwareModel | None = None, *, simulated: SimulatedDevice | None = None
    ) -> None:
        import pty
        import tty

        self.simulated = simulated
        self.model = None if simulated is not None else (model or VirtualDevice().model)
        self._master, self._slave = pty.openpty()
        tty.setraw(self._slave)  # no echo or line editing before the host configures the port
        self.path = os.ttyname(self._slave)
        self.paused = threading.Event()
        self.mangle: Callable[[bytes], bytes] | None = None
        self.garble: Callable[[bytes], bytes] | None = None
        self.received = 0
        self.dropped = 0
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._threads: list[threading.Thread] = []

    # ------------------------------------------------------------------ life cycle
    def start(self) -> PtyFirmwareServer:
        """Start serving (idempotent).

        Returns
        -------
        PtyFirmwareServer
            ``self``.
        """
        if self._threads:
            return self
        targets = [self._serve]
        if self.simulated is not None:
            targets.append(self._pump_simulated)
        for fn in targets:
            th = threading.Thread(target=fn, name=f"pty-firmware-{fn.__name__}", daemon=True)
            th.start()
            self._threads.append(th)
        return self

    def stop(self) -> None:
        """Stop the threads and close both pty ends (idempotent)."""
        self._stop.set()
        for th in self._threads:
            th.join(timeout=2.0)
        self._threads.clear()
        for fd in (self._master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)
        self._master = self._slave = -1

    def __enter__(self) -> PtyFirmwareServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ------------------------------------------------------------------ fault injection
    def inject(self, data: bytes) -> None:
        """Write raw bytes to the host (noise, a forged frame), outside any reply.

        Parameters
        ----------
        data : bytes
            Written as they are.
        """
        self._write(bytes(data))

    # ------------------------------------------------------------------ threads
    def _write(self, data: bytes) -> None:
        with self._lock:
            view = memoryview(data)
            while view and not self._stop.is_set():
                _, w, _ = select.select([], [self._master], [], 0.1)
                if w:
                    n = os.write(self._master, view)
                    view = view[n:]

    def _reply(self, data: bytes) -> None:
        if data:
            self._write(self.mangle(data) if self.mangle is not None else data)

    def _serve(self) -> None:
        while not self._stop.is_set():
            r, _, _ = select.select([self._master], [], [], 0.05)
            if not r:
                continue
            try:
                data = os.read(self._master, 4096)
            except OSError:  # no slave open (EIO on Linux): wait for the next one
                self._stop.wait(0.01)
                continue
            if not data:
                continue
            self.received += len(data)
            if self.paused.is_set():
                self.dropped += len(data)
                continue
            if self.garble is not None:
                data = self.garble(data)
            if self.model is not None:
                self._reply(self.model.feed(data))
            else:
                assert self.simulated is not None
                with contextlib.suppress(DeviceError):
                    self.simulated.write_raw(data)

    def _pump_simulated(self) -> None:
        sim = self.simulated
        assert sim is not None
        while not self._stop.is_set():
            try:
                data = sim._recv(0.05)
            except DeviceTimeout:
                continue
            except DeviceError:
                return
            self._reply(data)
