r"""Run files (``.poiserun``): a crash-safe, append-only recording of a device link.

A run file holds every byte a host sent to and received from a poise firmware (a board, the
simavr firmware or the Python model), with host times, plus notes and, when the host has
them, full IMU samples. :class:`Recorder` writes one; :func:`read_run` (in
:mod:`poise.io.run_timeline`) decodes it into a timeline; :func:`poise.io.read_imu` reads its
sensor samples for ``poise fuse``, ``poise calibrate`` and ``poise noise``.

File layout (all numbers little endian)::

    header   b"POISERUN"  u16 format version  u16 protocol version  u32 n  meta[n]  u32 crc
    record   u32 n  u8 kind  f64 t  payload[n - 9]  u32 crc          (repeated to the end)

``meta`` is UTF-8 JSON (poise version, source device, start wall-clock time, monotonic start,
host, device parameters if known, anything the host adds). A record's ``n`` counts kind, time
and payload; its CRC-32 (:func:`zlib.crc32`) covers ``n`` through the payload, and the
header's covers everything before it. ``t`` is :func:`time.monotonic` in s minus the
recorder's start (``meta["start_monotonic"]``). Record kinds (:class:`RecordKind`): raw bytes
sent (``TX``, host → device) and received (``RX``) exactly as they went over the link — line
noise and corrupt frames included; the reader decodes them with
:class:`poise.hardware.protocol.FrameDecoder`; ``NOTE``, UTF-8 JSON ``{"kind": ..., ...}``;
``IMU``, one IMU sample (:func:`pack_imu`).

Crash safety: records are written to the OS (``write(2)``) at most ``flush_interval`` s
(default 0.05) after they were made — by the writing thread, or by a background flusher when
no further record comes — so a ``kill -9`` loses at most that much (the page cache survives a
killed process; only a power cut needs :meth:`Recorder.close`'s ``fsync``). A reader stops
at the first record that is cut short or fails its CRC and reports the bytes it dropped.
"""

from __future__ import annotations

import json
import math
import os
import socket
import struct
import threading
import time
import zlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from poise.errors import PoiseError

__all__ = [
    "MAGIC",
    "FORMAT_VERSION",
    "SUFFIX",
    "RecordKind",
    "RunFileError",
    "Recorder",
    "RawRecord",
    "RunHeader",
    "read_header",
    "iter_records",
    "pack_imu",
    "unpack_imu",
    "IMU_SENSORS",
    "read_run",
    "is_run_file",
]

#: First bytes of every run file.
MAGIC = b"POISERUN"
#: Version of the file layout described in the module docstring.
FORMAT_VERSION = 1
#: Suggested file suffix.
SUFFIX = ".poiserun"
#: Largest record (kind + time + payload) a reader accepts, bytes; longer means corruption.
MAX_RECORD = 16 * 1024 * 1024
#: Largest metadata block a reader accepts, bytes.
MAX_META = 1024 * 1024

_HEAD = struct.Struct("<8sHHI")  # magic, format version, protocol version, meta length
_REC = struct.Struct("<IBd")  # length, kind, host time
_CRC = struct.Struct("<I")
#: Sensors an IMU record can hold, in the order of its presence mask's bits.
IMU_SENSORS = ("gyr", "acc", "mag", "gyr2", "acc2", "mag2")
_IMU_HEAD = struct.Struct("<ddB")  # sample time, wheel speed, presence mask


class RecordKind(IntEnum):
    """Kinds of record in a run file."""

    TX = 1  # raw bytes host → device
    RX = 2  # raw bytes device → host
    NOTE = 3  # UTF-8 JSON object with a "kind" key
    IMU = 4  # one IMU sample (pack_imu)


class RunFileError(PoiseError):
    """A run file that cannot be read or written; the message names the file."""


def protocol_version() -> int:
    """The frame protocol version of :mod:`poise.hardware.protocol` (1 before it had one)."""
    from poise.hardware import protocol

    return int(getattr(protocol, "PROTOCOL_VERSION", 1))


def pack_imu(
    *,
    t_sample: float = math.nan,
    wheel_speed: float = math.nan,
    **sensors: ArrayLike | None,
) -> bytes:
    """The payload of an IMU record.

    Parameters
    ----------
    t_sample : float, default NaN
        The sample's own time in s (e.g. the twin's simulated time); NaN if unknown.
    wheel_speed : float, default NaN
        Reaction-wheel speed relative to the body in rad/s; NaN if unknown.
    **sensors : array_like, shape (3,), or None
        Readings named after :data:`IMU_SENSORS` in SI units (rad/s, m/s², µT), as the host
        has them (raw or calibrated: say which in a note).

    Returns
    -------
    bytes
        ``f64 t_sample, f64 wheel_speed, u8 mask`` then 3 × f64 per sensor present.

    Raises
    ------
    ValueError
        An unknown sensor name, or a reading that is not 3 numbers.
    """
    mask = 0
    parts: list[bytes] = []
    unknown = sorted(set(sensors) - set(IMU_SENSORS))
    if unknown:
        raise ValueError(f"unknown IMU sensor(s) {unknown}; use {', '.join(IMU_SENSORS)}")
    for bit, name in enumerate(IMU_SENSORS):
        v = sensors.get(name)
        if v is None:
            continue
        a = np.asarray(v, dtype="<f8").reshape(-1)
        if a.shape != (3,):
            raise ValueError(f"IMU sample {name} must have 3 values; got shape {np.shape(v)}")
        mask |= 1 << bit
        parts.append(a.tobytes())
    return _IMU_HEAD.pack(float(t_sample), float(wheel_speed), mask) + b"".join(parts)


def unpack_imu(payload: bytes) -> tuple[float, float, dict[str, np.ndarray]]:
    """Decode :func:`pack_imu`'s payload: ``(t_sample, wheel_speed, {sensor: (3,) array})``.

    Parameters
    ----------
    payload : bytes
        The record's payload.

    Raises
    ------
    ValueError
        The payload's length does not match its presence mask.
    """
    t_s, wheel, mask = _IMU_HEAD.unpack_from(payload)
    names = [n for bit, n in enumerate(IMU_SENSORS) if mask >> bit & 1]
    if len(payload) != _IMU_HEAD.size + 24 * len(names) or mask >> len(IMU_SENSORS):
        raise ValueError(f"IMU record of {len(payload)} bytes does not match its mask {mask:#x}")
    vals = np.frombuffer(payload, dtype="<f8", offset=_IMU_HEAD.size).reshape(-1, 3)
    return t_s, wheel, {n: vals[i].astype(np.float64) for i, n in enumerate(names)}


def _json_bytes(obj: Mapping[str, Any]) -> bytes:
    from poise._jsonio import json_text

    return json_text(dict(obj), indent=None).rstrip("\n").encode("utf-8")


def _device_name(device: object) -> str:
    name = type(device).__name__
    return {"VirtualDevice": "virtual", "SimulatedDevice": "simavr"}.get(
        name, f"serial:{device.port}" if hasattr(device, "port") else name
    )


class Recorder:
    """Write a run file: attach it to a device, add notes and IMU samples, close it.

    Thread-safe: the device's taps run in the thread that talks to the device, notes may come
    from any other (a web request starting or stopping a recording).

    Parameters
    ----------
    path : str or Path
        The file to create (suffix :data:`SUFFIX` suggested).
    meta : mapping, optional
        Extra header metadata (JSON-serialisable): e.g. ``device``, ``params``, ``command``.
    flush_interval : float, default 0.05
        Longest time in s a record stays in memory before it is written to the OS (0: every
        record at once). A ``kill -9`` loses at most about this much.
    overwrite : bool, default False
        Replace an existing file (else :class:`FileExistsError`).

    Raises
    ------
    FileExistsError
        ``path`` exists and ``overwrite`` is False.
    OSError
        The file cannot be created.

    Examples
    --------
    >>> with Recorder("run.poiserun", meta={"device": "virtual"}) as rec:  # doctest: +SKIP
    ...     rec.attach(dev)
    ...     dev.sensor(sample)
    ...     rec.note("gains", {"K": [1.0, 2.0, 3.0]})
    """

    def __init__(
        self,
        path: str | Path,
        meta: Mapping[str, Any] | None = None,
        *,
        flush_interval: float = 0.05,
        overwrite: bool = False,
    ) -> None:
        from poise import __version__

        if not (math.isfinite(flush_interval) and flush_interval >= 0):
            raise ValueError(f"flush_interval must be a finite time >= 0 s; got {flush_interval}")
        self.path = Path(path)
        self.flush_interval = float(flush_interval)
        self.start_monotonic = time.monotonic()
        self.start_wall = time.time()
        self.meta: dict[str, Any] = {
            "poise_version": __version__,
            "format_version": FORMAT_VERSION,
            "protocol_version": protocol_version(),
            "start_wall_time": self.start_wall,
            "start_wall_iso": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(self.start_wall)),
            "start_monotonic": self.start_monotonic,
            "host": socket.gethostname(),
            "pid": os.getpid(),
            **dict(meta or {}),
        }
        body = _json_bytes(self.meta)
        head = _HEAD.pack(MAGIC, FORMAT_VERSION, self.meta["protocol_version"], len(body)) + body
        self._lock = threading.RLock()
        self._buf = bytearray(head + _CRC.pack(zlib.crc32(head)))
        self._file = open(self.path, "wb" if overwrite else "xb", buffering=0)  # noqa: SIM115
        self._device: Any = None
        self._last_flush = time.monotonic()
        self.records = 0
        self.bytes_written = 0
        self.counts = {k.name.lower(): 0 for k in RecordKind}
        self.link_bytes = {"tx": 0, "rx": 0}
        self.error: OSError | None = None
        self._stop = threading.Event()
        self._flush_locked()
        self._flusher: threading.Thread | None = None
        if self.flush_interval > 0:
            self._flusher = threading.Thread(
                target=self._flush_loop, name=f"poise-recorder-{self.path.name}", daemon=True
            )
            self._flusher.start()

    # ------------------------------------------------------------------ writing
    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called."""
        return self._file is None

    def now(self) -> float:
        """Seconds since the recorder started (:func:`time.monotonic`)."""
        return time.monotonic() - self.start_monotonic

    def _flush_loop(self) -> None:
        while not self._stop.wait(self.flush_interval / 2):
            with self._lock:
                if self._buf and self._file is not None:
                    self._flush_locked()

    def _flush_locked(self) -> None:
        if not self._buf or self._file is None or self.error is not None:
            return
        data = memoryview(bytes(self._buf))
        self._buf.clear()
        try:
            while data:
                n = self._file.write(data)
                data = data[n:]
                self.bytes_written += n
        except OSError as exc:
            self.error = exc
        self._last_flush = time.monotonic()

    def _append(self, kind: RecordKind, t: float, payload: bytes) -> None:
        if self._file is None:
            return
        rec = _REC.pack(len(payload) + 9, int(kind), t) + payload
        self._buf += rec
        self._buf += _CRC.pack(zlib.crc32(rec))
        self.records += 1
        self.counts[kind.name.lower()] += 1
        if (
            self.flush_interval == 0
            or time.monotonic() - self._last_flush >= self.flush_interval
            or len(self._buf) >= 1 << 20
        ):
            self._flush_locked()

    def _raise_error(self) -> None:
        if self.error is not None:
            raise RunFileError(f"{self.path}: writing the recording failed: {self.error}")

    def tap(self, direction: str, t: float, data: bytes) -> None:
        """The device tap: record ``data`` sent (``"tx"``) or received (``"rx"``) at ``t``.

        Parameters
        ----------
        direction : {"tx", "rx"}
            Host → device or device → host.
        t : float
            :func:`time.monotonic` in s when the bytes went over the link.
        data : bytes
            The raw bytes.

        Notes
        -----
        Never raises into the device's I/O (a write error is kept in :attr:`error` and raised
        by the next :meth:`note` or :meth:`close`); ignored once closed.
        """
        kind = RecordKind.TX if direction == "tx" else RecordKind.RX
        with self._lock:
            self.link_bytes["tx" if kind is RecordKind.TX else "rx"] += len(data)
            self._append(kind, t - self.start_monotonic, bytes(data))

    def attach(self, device: Any) -> None:
        """Record all traffic of ``device`` (its ``add_tap``) from now on, and note it.

        Parameters
        ----------
        device : Device
            A :class:`poise.hardware.Device` (virtual, simulated or serial).

        Raises
        ------
        RunFileError
            Already attached to another device, or closed.
        """
        with self._lock:
            if self._file is None:
                raise RunFileError(f"{self.path}: the recorder is closed")
            if self._device is not None and self._device is not device:
                raise RunFileError(f"{self.path}: the recorder is attached to another device")
            if self._device is None:
                device.add_tap(self.tap)
                self._device = device
        self.note("attach", {"device": _device_name(device), "class": type(device).__name__})

    def detach(self) -> None:
        """Stop recording the device's traffic (no error if not attached)."""
        with self._lock:
            dev, self._device = self._device, None
        if dev is not None:
            dev.remove_tap(self.tap)
            self.note("detach", {"device": _device_name(dev)})

    def note(self, kind: str, data: Mapping[str, Any] | None = None, *, t: float | None = None):
        """Record a JSON note (start/stop, gains uploaded, arm request, link counters, ...).

        Parameters
        ----------
        kind : str
            What the note is about (stored as its ``"kind"`` key).
        data : mapping, optional
            JSON-serialisable details (numpy numbers and arrays are converted).
        t : float, optional
            :func:`time.monotonic` in s of the event (default now).

        Raises
        ------
        RunFileError
            The recorder is closed, or an earlier write failed.
        """
        if not isinstance(kind, str) or not kind:
            raise ValueError(f"a note's kind must be a non-empty string; got {kind!r}")
        payload = _json_bytes({"kind": kind, **dict(data or {})})
        with self._lock:
            self._raise_error()
            if self._file is None:
                raise RunFileError(f"{self.path}: the recorder is closed")
            tt = time.monotonic() if t is None else float(t)
            self._append(RecordKind.NOTE, tt - self.start_monotonic, payload)

    def imu(
        self,
        *,
        t: float | None = None,
        t_sample: float = math.nan,
        wheel_speed: float = math.nan,
        **sensors: ArrayLike | None,
    ) -> None:
        """Record one IMU sample (e.g. the twin's raw 3-axis readings).

        Parameters
        ----------
        t : float, optional
            :func:`time.monotonic` in s when the host had the sample (default now).
        t_sample : float, default NaN
            The sample's own time in s (the twin's simulated time), NaN if unknown.
        wheel_speed : float, default NaN
            Wheel speed relative to the body in rad/s.
        **sensors : array_like, shape (3,)
            Readings named after :data:`IMU_SENSORS` (SI units).
        """
        payload = pack_imu(t_sample=t_sample, wheel_speed=wheel_speed, **sensors)
        with self._lock:
            self._raise_error()
            if self._file is None:
                raise RunFileError(f"{self.path}: the recorder is closed")
            tt = time.monotonic() if t is None else float(t)
            self._append(RecordKind.IMU, tt - self.start_monotonic, payload)

    def flush(self) -> None:
        """Write what is buffered to the OS now."""
        with self._lock:
            self._flush_locked()
            self._raise_error()

    def close(self, *, fsync: bool = True) -> None:
        """Detach, write the rest, optionally ``fsync``, close (idempotent).

        Parameters
        ----------
        fsync : bool, default True
            Also ask the OS to put the file on disk (survives a power cut).

        Raises
        ------
        RunFileError
            A write failed during the recording.
        """
        if self._file is None:
            return
        self.detach()
        self._stop.set()
        if self._flusher is not None:
            self._flusher.join()
        with self._lock:
            f = self._file
            self._flush_locked()
            self._file = None
            try:
                if fsync and self.error is None:
                    os.fsync(f.fileno())
            finally:
                f.close()
        self._raise_error()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self.closed else "open"
        return f"Recorder({str(self.path)!r}, {self.records} records, {state})"


# ---------------------------------------------------------------------------------- reading
@dataclass(frozen=True)
class RunHeader:
    """A run file's header: versions, metadata, and where the records start (byte offset)."""

    format_version: int
    protocol_version: int
    meta: dict[str, Any]
    size: int


@dataclass(frozen=True)
class RawRecord:
    """One record: ``kind``, host time ``t`` (s since the recorder's start), ``payload``."""

    kind: int
    t: float
    payload: bytes


def is_run_file(path: str | Path) -> bool:
    """True when ``path`` is a file that starts with :data:`MAGIC`."""
    try:
        with open(path, "rb") as f:
            return f.read(len(MAGIC)) == MAGIC
    except OSError:
        return False


def read_header(data: bytes, path: str | Path = "run file") -> RunHeader:
    """Parse the header at the start of ``data`` (a run file's bytes).

    Parameters
    ----------
    data : bytes
        The file's bytes (at least the header).
    path : str or Path
        Named in the error messages.

    Returns
    -------
    RunHeader

    Raises
    ------
    RunFileError
        Not a run file (wrong magic), a format version this poise cannot read, or a header
        that is cut short or corrupt.
    """
    if len(data) < len(MAGIC) or data[: len(MAGIC)] != MAGIC:
        raise RunFileError(
            f"{path}: not a poise run file (it does not start with {MAGIC.decode()!r}; "
            f"{len(data)} bytes)"
        )
    if len(data) < _HEAD.size:
        raise RunFileError(f"{path}: the run file's header is cut short ({len(data)} bytes)")
    _, fmt, proto, n = _HEAD.unpack_from(data)
    if fmt > FORMAT_VERSION:
        raise RunFileError(
            f"{path}: run file format version {fmt}; this poise reads up to {FORMAT_VERSION}"
        )
    if n > MAX_META:
        raise RunFileError(f"{path}: corrupt run file header (metadata length {n})")
    end = _HEAD.size + n
    if len(data) < end + _CRC.size:
        raise RunFileError(
            f"{path}: the run file's header is cut short ({len(data)} of {end + 4} bytes)"
        )
    (crc,) = _CRC.unpack_from(data, end)
    if crc != zlib.crc32(data[:end]):
        raise RunFileError(f"{path}: corrupt run file header (CRC mismatch)")
    try:
        meta = json.loads(data[_HEAD.size : end].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RunFileError(f"{path}: corrupt run file header metadata ({exc})") from None
    if not isinstance(meta, dict):
        raise RunFileError(f"{path}: the run file's metadata is not a JSON object")
    return RunHeader(fmt, proto, meta, end + _CRC.size)


@dataclass
class _Tail:
    offset: int = 0
    dropped: int = 0
    problem: str = ""


def iter_records(data: bytes, start: int, tail: _Tail | None = None) -> Iterator[RawRecord]:
    """The records of a run file's bytes from offset ``start``, up to the first bad one.

    Parameters
    ----------
    data : bytes
        The whole file.
    start : int
        Offset of the first record (:attr:`RunHeader.size`).
    tail : _Tail, optional
        Filled in at the end: offset reached, bytes dropped after it, and why
        (``"cut short"``, ``"bad length"``, ``"bad CRC"``; ``""`` for a clean end).

    Yields
    ------
    RawRecord
    """
    tail = _Tail() if tail is None else tail
    pos, size = start, len(data)
    rec_unpack, crc_unpack = _REC.unpack_from, _CRC.unpack_from
    crc32 = zlib.crc32
    mv = memoryview(data)
    while pos < size:
        if size - pos < _REC.size:
            tail.problem = "cut short"
            break
        n, kind, t = rec_unpack(data, pos)
        if n < 9 or n > MAX_RECORD:
            tail.problem = "bad length"
            break
        end = pos + 4 + n
        if end + 4 > size:
            tail.problem = "cut short"
            break
        if crc_unpack(data, end)[0] != crc32(mv[pos:end]):
            tail.problem = "bad CRC"
            break
        yield RawRecord(kind, t, bytes(mv[pos + _REC.size : end]))
        pos = end + 4
    tail.offset, tail.dropped = pos, size - pos


def read_run(path: str | Path):
    """Decode the run file at ``path`` (see :func:`poise.io.run_timeline.read_run`)."""
    from poise.io.run_timeline import read_run as _read_run

    return _read_run(path)
