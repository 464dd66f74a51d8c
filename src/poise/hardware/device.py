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
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from poise.errors import InputShapeError, PoiseError
from poise.hardware.build import FirmwareBuild, build_firmware, firmware_dir, read_lqr_header
from poise.hardware.protocol import (
    DeviceErrorReport,
    DeviceParams,
    DeviceState,
    Frame,
    FrameDecoder,
    FrameError,
    Mode,
    MsgType,
    SensorSample,
    encode_frame,
)
from poise.hardware.virtual import FirmwareModel

__all__ = [
    "DeviceError",
    "DeviceTimeout",
    "Device",
    "LinkTap",
    "SimulatedDevice",
    "VirtualDevice",
]


#: ``fn(direction, t, data)``: a tap on a device's traffic (:meth:`Device.add_tap`).
LinkTap = Callable[[str, float, bytes], None]


class DeviceError(PoiseError):
    """The device answered with an ERROR frame (``report``), or stopped answering sensibly.

    Parameters
    ----------
    message : str
        What went wrong.
    report : DeviceErrorReport, optional
        The ERROR frame's content, when the device sent one.
    """

    def __init__(self, message: str, report: DeviceErrorReport | None = None) -> None:
        super().__init__(message)
        self.report = report


class DeviceTimeout(DeviceError):
    """No reply within the timeout."""


def _as_samples(samples: ArrayLike | Iterable[SensorSample]) -> list[SensorSample]:
    if isinstance(samples, np.ndarray) or not isinstance(samples, Iterable):
        arr = np.asarray(samples, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != 6:
            raise InputShapeError(
                "samples must have shape (N, 6): gyro, acc1_x, acc1_z, acc2_x, acc2_z, wheel "
                f"speed; got {arr.shape}"
            )
        return [SensorSample(*map(float, row)) for row in arr]
    out = []
    for s in samples:
        out.append(s if isinstance(s, SensorSample) else SensorSample(*map(float, s)))
    return out


class Device(ABC):
    """Frame-level access to a poise firmware; one reply frame per request.

    Subclasses provide the byte transport (:meth:`_write`, :meth:`_read`); every byte goes
    through :meth:`_send` / :meth:`_recv`, which hand it to the taps (:meth:`add_tap`: a
    recorder sees all traffic, line noise and corrupt frames included, with host times).

    Parameters
    ----------
    timeout : float, default 10.0
        Seconds to wait for a reply.
    """

    #: Frames sent before their replies are read in :meth:`run`.
    chunk = 256

    def __init__(self, timeout: float = 10.0) -> None:
        self.timeout = float(timeout)
        self._decoder = FrameDecoder()
        self._pending: list[Frame | FrameError] = []
        self._taps: list[LinkTap] = []

    # ------------------------------------------------------------------ transport
    @abstractmethod
    def _write(self, data: bytes) -> None:
        """Put ``data`` on the transport."""

    @abstractmethod
    def _read(self, timeout: float) -> bytes:
        """Bytes received within ``timeout`` s (b"" or :class:`DeviceTimeout` if none)."""

    def _send(self, data: bytes) -> None:
        self._write(data)
        if self._taps:
            self._tap("tx", data)

    def _recv(self, timeout: float) -> bytes:
        data = self._read(timeout)
        if data and self._taps:
            self._tap("rx", data)
        return data

    def _tap(self, direction: str, data: bytes) -> None:
        t = time.monotonic()
        for fn in tuple(self._taps):
            fn(direction, t, bytes(data))

    def add_tap(self, fn: LinkTap) -> None:
        """Call ``fn(direction, t, data)`` for every byte string sent or received.

        Parameters
        ----------
        fn : callable
            ``direction`` is ``"tx"`` (host → device) or ``"rx"``; ``t`` is
            :func:`time.monotonic` in s when the bytes were written or read; ``data`` the raw
            bytes (several frames, part of one, or line noise). Called in the thread that
            talks to the device; it must not block.
        """
        if not callable(fn):
            raise TypeError(f"a tap must be callable; got {type(fn).__name__}")
        self._taps.append(fn)

    def remove_tap(self, fn: LinkTap) -> None:
        """Stop calling ``fn`` (no error if it was not added)."""
        with contextlib.suppress(ValueError):
            self._taps.remove(fn)

    def close(self) -> None:
        """Release the transport (idempotent)."""
        self._pending.clear()

    def __enter__(self) -> Device:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ frames
    def read_event(self) -> Frame | FrameError:
        """The next received frame (or :class:`FrameError` of a corrupted one).

        Raises
        ------
        DeviceTimeout
            If nothing arrives within ``timeout`` s.
        """
        while not self._pending:
            data = self._recv(self.timeout)
            self._pending.extend(self._decoder.feed(data))
        return self._pending.pop(0)

    def write_raw(self, data: bytes) -> None:
        """Send raw bytes (e.g. a deliberately corrupted frame).

        Parameters
        ----------
        data : bytes
            Sent as they are; read the replies with :meth:`read_event`.
        """
        self._send(bytes(data))

    def request(self, frame: bytes, expect: MsgType) -> Frame:
        """Send ``frame`` and return its reply of type ``expect``.

        Parameters
        ----------
        frame : bytes
            An encoded frame (:func:`~poise.hardware.protocol.encode_frame`).
        expect : MsgType
            The reply type that means success.

        Returns
        -------
        Frame

        Raises
        ------
        DeviceError
            If the reply is an ERROR frame (``report`` holds it), another type, or corrupt.
        """
        self._send(frame)
        return self._check(self.read_event(), expect)

    @staticmethod
    def _check(ev: Frame | FrameError, expect: MsgType) -> Frame:
        if isinstance(ev, FrameError):
            raise DeviceError(f"corrupt reply from the device: {ev}")
        if ev.type == MsgType.ERROR:
            try:
                rep = DeviceErrorReport.from_payload(ev.payload)
            except FrameError as exc:
                raise DeviceError(f"malformed ERROR reply from the device: {exc}") from None
            raise DeviceError(f"device refused frame type 0x{rep.detail:02X}: {rep.code.name}", rep)
        if ev.type != expect:
            raise DeviceError(f"expected a {expect.name} frame, got type 0x{ev.type:02X}")
        return ev

    # ------------------------------------------------------------------ commands
    def sensor(self, sample: SensorSample | ArrayLike) -> DeviceState:
        """Send one sensor sample; the firmware runs one cycle and returns its state.

        Parameters
        ----------
        sample : SensorSample or array_like, shape (6,)
            ``gyro`` (rad/s), ``acc1_x, acc1_z, acc2_x, acc2_z`` (m/s²), ``wheel_speed``
            (rad/s).
        """
        s = sample if isinstance(sample, SensorSample) else _as_samples([sample])[0]
        return self._state(self.request(s.encode(), MsgType.STATE))

    def run(self, samples: ArrayLike | Iterable[SensorSample]) -> list[DeviceState]:
        """Send many samples (pipelined in chunks of :attr:`chunk`); one state per sample.

        Parameters
        ----------
        samples : array_like, shape (N, 6), or iterable of SensorSample
            Columns as in :meth:`sensor`.

        Returns
        -------
        list of DeviceState

        Raises
        ------
        DeviceError
            At the first sample the device refuses (e.g. a non-finite value).
        """
        items = _as_samples(samples)
        out: list[DeviceState] = []
        for i in range(0, len(items), self.chunk):
            part = items[i : i + self.chunk]
            self._send(b"".join(s.encode() for s in part))
            for _ in part:
                out.append(self._state(self._check(self.read_event(), MsgType.STATE)))
        return out

    @staticmethod
    def _state(frame: Frame) -> DeviceState:
        try:
            return DeviceState.from_payload(frame.payload)
        except FrameError as exc:  # CRC-valid but malformed: the link's documented error
            raise DeviceError(f"malformed STATE reply from the device: {exc}") from None

    @staticmethod
    def _params(frame: Frame) -> DeviceParams:
        try:
            return DeviceParams.from_payload(frame.payload)
        except FrameError as exc:
            raise DeviceError(f"malformed PARAMS reply from the device: {exc}") from None

    def get_state(self) -> DeviceState:
        """The current state (no cycle is run)."""
        return self._state(self.request(encode_frame(MsgType.GET_STATE), MsgType.STATE))

    def arm(self) -> DeviceState:
        """Enable the motor output; refused (DeviceError ARM_REFUSED) before the estimator has
        an angle or beyond the fall limit."""
        return self._state(self.request(encode_frame(MsgType.ARM), MsgType.STATE))

    def disarm(self) -> DeviceState:
        """Motor output to 0."""
        return self._state(self.request(encode_frame(MsgType.DISARM), MsgType.STATE))

    def set_mode(self, mode: Mode | str) -> DeviceState:
        """Select the estimator (``"kalman"`` or ``"complementary"``) and reset it; disarmed only.

        Parameters
        ----------
        mode : Mode or {"kalman", "complementary"}
            The estimator.

        Returns
        -------
        DeviceState

        Raises
        ------
        DeviceError
            ARMED if the device is armed.
        """
        m = Mode[mode.upper()] if isinstance(mode, str) else Mode(mode)
        return self._state(self.request(encode_frame(MsgType.SET_MODE, bytes([m])), MsgType.STATE))

    def set_params(self, params: DeviceParams) -> DeviceParams:
        """Replace the run-time parameters (disarmed only; resets the estimator).

        Parameters
        ----------
        params : DeviceParams
            The new values (sent as float32).

        Returns
        -------
        DeviceParams
            As stored (float32).

        Raises
        ------
        DeviceError
            ARMED, or BAD_VALUE for out-of-range values.
        """
        f = self.request(encode_frame(MsgType.SET_PARAMS, params.payload()), MsgType.PARAMS)
        return self._params(f)

    def get_params(self) -> DeviceParams:
        """The run-time parameters."""
        f = self.request(encode_frame(MsgType.GET_PARAMS), MsgType.PARAMS)
        return self._params(f)

    def reset(self) -> DeviceState:
        """Disarm, reset the estimator, the flags and the sample counter."""
        return self._state(self.request(encode_frame(MsgType.RESET), MsgType.STATE))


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
