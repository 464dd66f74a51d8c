"""The device base class: frames over a byte transport, replies matched to requests by tag.

:class:`Device` sends request frames with a tag (1 … 255, protocol version 2) and takes as the
reply only a frame carrying that tag: a reply that arrives after its request timed out, line
noise that the device answers with an ERROR, or a duplicate is counted (:attr:`Device.stats`)
and dropped, so one fault never shifts the replies of later requests. A request whose reply
does not come raises :class:`DeviceTimeout` and leaves :attr:`Device.armed` unknown (None):
a state the link cannot confirm is never reported as the previous one.

Subclasses provide the byte transport (:meth:`Device._write`, :meth:`Device._read`):
:class:`~poise.hardware.SimulatedDevice`, :class:`~poise.hardware.VirtualDevice`,
:class:`~poise.hardware.SerialDevice`.
"""

from __future__ import annotations

import contextlib
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable

import numpy as np
from numpy.typing import ArrayLike

from poise.errors import InputShapeError
from poise.hardware.commands import DeviceCommands, decode_reply
from poise.hardware.errors import DeviceError, DeviceTimeout
from poise.hardware.linkstats import LatencyHistogram, LinkStats
from poise.hardware.protocol import (
    DeviceErrorReport,
    DeviceState,
    ErrorCode,
    Frame,
    FrameDecoder,
    FrameError,
    MsgType,
    SensorSample,
    decode_frame,
    encode_frame,
    type_name,
)

# DeviceError and DeviceTimeout (poise.hardware.errors) are importable from here too
__all__ = ["LinkTap", "Device"]

#: ``fn(direction, t, data)``: a tap on a device's traffic (:meth:`Device.add_tap`).
LinkTap = Callable[[str, float, bytes], None]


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


class Device(DeviceCommands, ABC):
    """Frame-level access to a poise firmware; one reply frame per request, matched by tag.

    A device may be shared between threads: requests are serialised (one in flight).
    Subclasses provide the byte transport (:meth:`_write`, :meth:`_read`); every byte goes
    through :meth:`_send` / :meth:`_recv`, which hand it to the taps (:meth:`add_tap`: a
    recorder sees all traffic, line noise and corrupt frames included, with host times).

    Parameters
    ----------
    timeout : float, default 10.0
        Seconds to wait for a reply.

    Attributes
    ----------
    stats : LinkStats
        The link's counters (sent, received, matched, corrupt, stale, out of order, lost, …).
    latency : LatencyHistogram
        Round-trip times of the requests answered, s (a pipelined batch: the time from
        sending the batch to each reply).
    """

    #: Frames sent before their replies are read in :meth:`run` (fewer than the 255 tags).
    chunk = 128

    def __init__(self, timeout: float = 10.0) -> None:
        self.timeout = float(timeout)
        self._decoder = FrameDecoder(rescan=True)
        self._pending: list[Frame | FrameError] = []
        self._taps: list[LinkTap] = []
        self._tag = 0
        self._lock = threading.RLock()
        self._awaiting = "a reply"
        self._armed: bool | None = None
        self.stats = LinkStats()
        self.latency = LatencyHistogram()
        #: The last STATE matched to a request (None before the first).
        self.last_state: DeviceState | None = None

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
        """Stop calling a tap (no error if it was not added).

        Parameters
        ----------
        fn : callable
            A tap given to :meth:`add_tap`.
        """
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
    @property
    def armed(self) -> bool | None:
        """Whether the device is armed, as its last matched reply said; None when unknown.

        Unknown before the first STATE and after any request whose reply did not come (a
        lost reply may have armed, disarmed or run a cycle that tripped the fall limit).
        """
        return self._armed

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

    def _next_tag(self) -> int:
        self._tag = self._tag % 255 + 1  # 1 … 255; 0 means "no request"
        return self._tag

    def _faults(self) -> tuple[int, int, int]:
        return self.stats.corrupt, self.stats.stale, self.stats.unsolicited

    def _lost(self, what: str, exc: DeviceTimeout, before: tuple[int, int, int]) -> DeviceTimeout:
        self.stats.timeouts += 1
        self._armed = None
        why = str(exc) if str(exc) != _DEADLINE else f"no reply within {self.timeout:g} s"
        seen = [
            f"{n} {name}"
            for n, name in zip(
                (a - b for a, b in zip(self._faults(), before, strict=True)),
                ("corrupt frame(s)", "stale reply(ies)", "device report(s) of a frame it "
                 "could not parse"),
                strict=True,
            )
            if n
        ]  # fmt: skip
        also = f"; meanwhile received {', '.join(seen)}" if seen else ""
        return DeviceTimeout(f"{what}: {why}{also}; the device's state is unknown")

    def _await(self, tags: tuple[int, ...], deadline: float) -> Frame:
        """The first frame carrying ``tags[0]``; frames with a later tag of ``tags`` mean the
        awaited reply was lost (DeviceError); any other frame is counted and dropped."""
        skipped = self._decoder.skipped
        try:
            while True:
                try:
                    ev = self.read_event()
                except DeviceTimeout:
                    if not self._decoder.pending:
                        raise
                    # no more bytes: the incomplete frame was a false start; look behind it
                    self._pending.extend(self._decoder.abandon())
                    if not any(isinstance(e, Frame) and e.tag in tags for e in self._pending):
                        raise
                    continue
                if isinstance(ev, FrameError):
                    self.stats.corrupt += 1
                    continue
                self.stats.received += 1
                if ev.tag == tags[0]:
                    self.stats.matched += 1
                    return ev
                if ev.tag == 0:
                    self.stats.unsolicited += 1
                elif ev.tag in tags:
                    self.stats.out_of_order += 1
                    self._pending.insert(0, ev)  # the next request's reply: keep it
                    self.stats.received -= 1
                    raise _Overtaken()
                else:
                    self.stats.stale += 1
                if time.monotonic() > deadline and not self._pending:
                    # a stream of other frames: give up in time, after what is already here
                    data = self._recv(0.0)
                    if not data:
                        raise DeviceTimeout(_DEADLINE)
                    self._pending.extend(self._decoder.feed(data))
        finally:
            self.stats.noise_bytes += self._decoder.skipped - skipped

    def request(self, frame: bytes, expect: MsgType) -> Frame:
        """Send ``frame`` and return its reply of type ``expect``.

        A frame with tag 0 gets the next request tag (it is re-encoded); the reply must carry
        the same tag.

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
        DeviceTimeout
            No reply carrying the request's tag within ``timeout`` s (state unknown).
        DeviceError
            If the reply is an ERROR frame (``report`` holds it), another type, or malformed.
        """
        try:
            f, _ = decode_frame(frame)
        except FrameError as exc:
            raise DeviceError(f"not a frame to send: {exc}") from None
        return self._ask(f.type, f.payload, expect, f.tag)

    def _ask(self, msg_type: int, payload: bytes, expect: MsgType, tag: int = 0) -> Frame:
        with self._lock:  # one request in flight per thread-shared device
            return self._ask_locked(msg_type, payload, expect, tag)

    def _ask_locked(self, msg_type: int, payload: bytes, expect: MsgType, tag: int) -> Frame:
        tag = tag or self._next_tag()
        self._awaiting = f"{expect.name} reply to {type_name(msg_type)} (tag {tag})"
        t0, before = time.monotonic(), self._faults()
        self._send(encode_frame(msg_type, payload, tag))
        self.stats.sent += 1
        try:
            reply = self._await((tag,), t0 + self.timeout)
        except DeviceTimeout as exc:
            raise self._lost(type_name(msg_type), exc, before) from None
        self.latency.add(time.monotonic() - t0)
        return self._check(reply, expect, msg_type)

    def _check(self, ev: Frame | FrameError, expect: MsgType, sent: int = -1) -> Frame:
        if isinstance(ev, FrameError):
            raise DeviceError(f"corrupt reply from the device: {ev}")
        if ev.type == MsgType.ERROR:
            try:
                rep = DeviceErrorReport.from_payload(ev.payload)
            except FrameError as exc:
                raise DeviceError(f"malformed ERROR reply from the device: {exc}") from None
            self.stats.device_errors += 1
            if rep.code == ErrorCode.BAD_VALUE and sent == MsgType.SENSOR:
                self._armed = False  # a non-finite sample disarms the device
            raise DeviceError(f"device refused frame type 0x{rep.detail:02X}: {rep.code.name}", rep)
        if ev.type != expect:
            self._armed = None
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
        return self._state_of(self._ask(MsgType.SENSOR, s.payload(), MsgType.STATE))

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
            At the first sample the device refuses (e.g. a non-finite value), or whose reply
            was lost (a later sample's reply came first).
        DeviceTimeout
            A reply did not come (the state from that sample on is unknown).
        """
        items = _as_samples(samples)
        with self._lock:
            return self._run_locked(items)

    def _run_locked(self, items: list[SensorSample]) -> list[DeviceState]:
        out: list[DeviceState] = []
        for i in range(0, len(items), self.chunk):
            part = items[i : i + self.chunk]
            tags = tuple(self._next_tag() for _ in part)
            t0, before = time.monotonic(), self._faults()
            self._send(b"".join(s.encode(tag) for s, tag in zip(part, tags, strict=True)))
            self.stats.sent += len(part)
            for k, tag in enumerate(tags):
                self._awaiting = f"STATE reply to SENSOR sample {i + k} (tag {tag})"
                try:
                    reply = self._await(tags[k:], t0 + self.timeout * (k + 1))
                except DeviceTimeout as exc:
                    raise self._lost(f"SENSOR sample {i + k}", exc, before) from None
                except _Overtaken:
                    self._armed = None
                    raise DeviceError(
                        f"the reply to SENSOR sample {i + k} (tag {tag}) was lost: a later "
                        "sample's reply came first; state unknown"
                    ) from None
                self.latency.add(time.monotonic() - t0)
                out.append(self._state_of(self._check(reply, MsgType.STATE, MsgType.SENSOR)))
        return out

    def _state_of(self, frame: Frame) -> DeviceState:
        """Decode a matched STATE reply and record what it says (:attr:`armed`)."""
        st = self._state(frame)
        self._armed = st.armed
        self.last_state = st
        return st

    @staticmethod
    def _state(frame: Frame) -> DeviceState:
        # CRC-valid but malformed: the link's documented error
        return decode_reply(DeviceState, frame)


_DEADLINE = "deadline passed"


class _Overtaken(Exception):
    """A reply to a later request of a pipelined batch came before the awaited one."""
