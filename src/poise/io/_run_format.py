"""The byte layout of a run file (private): header, records, IMU sample payloads.

See :mod:`poise.io.run_file` for the layout and the writer (:class:`~poise.io.run_file.Recorder`);
this module encodes and parses it (:func:`read_header`, :func:`iter_records`).
"""

from __future__ import annotations

import json
import math
import struct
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
    "MAX_RECORD",
    "MAX_META",
    "IMU_SENSORS",
    "RecordKind",
    "RunFileError",
    "RunHeader",
    "RawRecord",
    "protocol_version",
    "pack_header",
    "pack_record",
    "pack_imu",
    "unpack_imu",
    "read_header",
    "iter_records",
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


def pack_header(meta: Mapping[str, Any], protocol: int) -> bytes:
    """The header bytes for ``meta`` (JSON) and frame protocol version ``protocol``.

    Parameters
    ----------
    meta : mapping
        JSON-serialisable metadata (numpy values converted, NaN as null).
    protocol : int
        The frame protocol version of the recorded link.
    """
    body = json_bytes(meta)
    head = _HEAD.pack(MAGIC, FORMAT_VERSION, int(protocol), len(body)) + body
    return head + _CRC.pack(zlib.crc32(head))


def pack_record(kind: int, t: float, payload: bytes) -> bytes:
    """One record's bytes: ``u32 n, u8 kind, f64 t, payload, u32 crc``.

    Parameters
    ----------
    kind : int
        A :class:`RecordKind`.
    t : float
        Host time in s since the recording started.
    payload : bytes
        The record's content.
    """
    rec = _REC.pack(len(payload) + 9, int(kind), t) + payload
    return rec + _CRC.pack(zlib.crc32(rec))


def json_bytes(obj: Mapping[str, Any]) -> bytes:
    """``obj`` as compact strict UTF-8 JSON (:func:`poise._jsonio.json_text` rules)."""
    from poise._jsonio import json_text

    return json_text(dict(obj), indent=None).rstrip("\n").encode("utf-8")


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
    """True when ``path`` is a file that starts with :data:`MAGIC`.

    Parameters
    ----------
    path : str or Path
        Any path (a missing or unreadable one gives False).
    """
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
