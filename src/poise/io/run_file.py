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

import math
import os
import socket
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from numpy.typing import ArrayLike

from poise.io._run_format import (
    FORMAT_VERSION,
    IMU_SENSORS,
    MAGIC,
    SUFFIX,
    RawRecord,
    RecordKind,
    RunFileError,
    RunHeader,
    is_run_file,
    iter_records,
    json_bytes,
    pack_header,
    pack_imu,
    pack_record,
    protocol_version,
    read_header,
    unpack_imu,
)

__all__ = [
    "MAGIC",
    "FORMAT_VERSION",
    "SUFFIX",
    "IMU_SENSORS",
    "RecordKind",
    "RunFileError",
    "Recorder",
    "RawRecord",
    "RunHeader",
    "read_header",
    "iter_records",
    "pack_imu",
    "unpack_imu",
    "read_run",
    "is_run_file",
]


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
        self._lock = threading.RLock()
        self._buf = bytearray(pack_header(self.meta, self.meta["protocol_version"]))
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
        self._buf += pack_record(kind, t, payload)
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
        payload = json_bytes({"kind": kind, **dict(data or {})})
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


def read_run(path: str | Path):
    """Decode the run file at ``path`` (see :func:`poise.io.run_timeline.read_run`).

    Parameters
    ----------
    path : str or Path
        A ``.poiserun`` file.

    Returns
    -------
    Run
    """
    from poise.io.run_timeline import read_run as _read_run

    return _read_run(path)
