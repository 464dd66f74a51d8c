"""The binary frame protocol between a host and the poise firmware (``firmware/PROTOCOL.md``).

A frame (protocol version 2) is ``0xA5, type, length, tag, payload[length], crc_lo, crc_hi``:
the CRC is CRC-16/CCITT-FALSE (polynomial 0x1021, initial value 0xFFFF, no reflection, no
final xor; check value 0x29B1 for ``b"123456789"``) over ``type, length, tag, payload``, sent
little endian. Numbers in payloads are little endian: IEEE-754 float32 in SI units, uint16
counters.

The tag pairs replies with requests: the host puts a tag 1 … 255 in each request, the device
echoes it in the one reply; tag 0 marks a frame that answers no request (the device's ERROR
for a frame it could not parse, whose tag it cannot trust). A reply whose tag belongs to no
request in flight is stale (it answers one that timed out, or noise) and is dropped.

This module encodes and decodes frames and their payloads; :class:`FrameDecoder` parses a
byte stream as the firmware does (after a bad frame it hunts for the next start byte).
"""

from __future__ import annotations

import binascii
import math
import struct
from dataclasses import astuple, dataclass
from enum import IntEnum, IntFlag
from typing import Any

from poise.errors import PoiseError

__all__ = [
    "PROTOCOL_VERSION",
    "START",
    "HEADER_SIZE",
    "FRAME_OVERHEAD",
    "MAX_PAYLOAD",
    "MsgType",
    "ErrorCode",
    "Mode",
    "StateFlag",
    "FrameError",
    "Frame",
    "SensorSample",
    "DeviceParams",
    "DeviceGains",
    "DeviceState",
    "DeviceErrorReport",
    "crc16",
    "encode_frame",
    "decode_frame",
    "FrameDecoder",
]

#: Version of the frame format: 2 added the tag byte to the header.
PROTOCOL_VERSION = 2
#: Start byte of every frame.
START = 0xA5
#: Largest payload in bytes (the firmware's buffer).
MAX_PAYLOAD = 64
#: Bytes before the payload: start, type, length, tag.
HEADER_SIZE = 4
#: Bytes of a frame besides its payload (header and CRC).
FRAME_OVERHEAD = HEADER_SIZE + 2


class MsgType(IntEnum):
    """Frame types: host → device below 0x80, device → host from 0x81."""

    SENSOR = 0x01
    ARM = 0x02
    DISARM = 0x03
    SET_MODE = 0x04
    SET_PARAMS = 0x05
    GET_STATE = 0x06
    RESET = 0x07
    GET_PARAMS = 0x08
    SET_GAINS = 0x09
    GET_GAINS = 0x0A
    STATE = 0x81
    ERROR = 0x82
    PARAMS = 0x83
    GAINS = 0x84


class ErrorCode(IntEnum):
    """Codes of an ERROR frame (its second byte names the frame type concerned)."""

    BAD_CRC = 1
    BAD_LENGTH = 2
    UNKNOWN_TYPE = 3
    ARM_REFUSED = 4
    ARMED = 5
    BAD_VALUE = 6


class Mode(IntEnum):
    """Estimator the firmware runs."""

    KALMAN = 0
    COMPLEMENTARY = 1


class StateFlag(IntFlag):
    """Bits of a STATE frame's ``flags`` byte."""

    INITIALIZED = 0x01  # the estimator has seen its first accelerometer angle
    FELL = 0x02  # disarmed because |θ| passed the fall limit
    SATURATED = 0x04  # the control law was clipped at ±u_max
    ACC_INVALID = 0x08  # the gravity estimate was zero: no accelerometer correction
    TIMEOUT = 0x10  # disarmed by the link watchdog: no SENSOR frame for ~64 ms while armed


class FrameError(PoiseError):
    """A frame that cannot be decoded; ``kind`` names the problem.

    Parameters
    ----------
    kind : str
        One of ``"bad start byte"``, ``"bad length"``, ``"bad CRC"``, ``"truncated"``
        (``"bad type"`` when encoding a type that is not one byte).
    message : str
        Details (bytes seen, lengths, CRCs).
    """

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(f"{kind}: {message}")
        self.kind = kind


SENSOR_FMT = "<6f"
PARAMS_FMT = "<7f"
GAINS_FMT = "<4f"
STATE_FMT = "<H5fBBBHHH"
ERROR_FMT = "<BB"


def crc16(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (poly 0x1021, init ``crc``), as the firmware computes it.

    Parameters
    ----------
    data : bytes
        The bytes covered (a frame's type, length and payload).
    crc : int, default 0xFFFF
        Initial value (or the CRC so far, to continue).

    Returns
    -------
    int
        The CRC, 0 … 0xFFFF.
    """
    return binascii.crc_hqx(bytes(data), crc)


@dataclass(frozen=True)
class Frame:
    """One decoded frame: ``type`` (int, a :class:`MsgType` value when known), payload, tag.

    ``tag`` is the request tag the frame carries (1 … 255), 0 for none.
    """

    type: int
    payload: bytes = b""
    tag: int = 0

    def encode(self) -> bytes:
        """The frame's bytes on the wire."""
        return encode_frame(self.type, self.payload, self.tag)


def encode_frame(msg_type: int, payload: bytes = b"", tag: int = 0) -> bytes:
    """Bytes of a frame of ``msg_type`` with ``payload`` and request ``tag``.

    Parameters
    ----------
    msg_type : int
        Frame type, 0 … 255.
    payload : bytes
        At most :data:`MAX_PAYLOAD` bytes.
    tag : int, default 0
        Request tag, 0 … 255 (0: the frame answers or expects no particular reply).

    Returns
    -------
    bytes
        ``START, type, len, tag, payload, crc_lo, crc_hi``.

    Raises
    ------
    FrameError
        ``"bad length"`` for a payload over :data:`MAX_PAYLOAD` bytes; ``"bad type"`` /
        ``"bad tag"`` for a type or tag that is not one byte.
    """
    if not 0 <= int(msg_type) <= 0xFF:
        raise FrameError("bad type", f"frame type must be one byte; got {msg_type}")
    if not 0 <= int(tag) <= 0xFF:
        raise FrameError("bad tag", f"a frame tag must be one byte; got {tag}")
    payload = bytes(payload)
    if len(payload) > MAX_PAYLOAD:
        raise FrameError(
            "bad length", f"payload of {len(payload)} bytes exceeds the {MAX_PAYLOAD}-byte maximum"
        )
    body = bytes((int(msg_type), len(payload), int(tag))) + payload
    return bytes((START,)) + body + struct.pack("<H", crc16(body))


def decode_frame(data: bytes) -> tuple[Frame, int]:
    """Decode the frame at the start of ``data``.

    Parameters
    ----------
    data : bytes
        Bytes beginning with a start byte.

    Returns
    -------
    frame : Frame
    consumed : int
        Bytes the frame used (``len(payload) + 6``); the rest of ``data`` is not looked at.

    Raises
    ------
    FrameError
        ``"bad start byte"`` (first byte not 0xA5), ``"truncated"`` (fewer bytes than the
        header or its length announce), ``"bad length"`` (length over :data:`MAX_PAYLOAD`) or
        ``"bad CRC"`` (the CRC does not match: the frame was corrupted).
    """
    data = bytes(data)
    if not data:
        raise FrameError("truncated", "no bytes")
    if data[0] != START:
        raise FrameError("bad start byte", f"expected 0x{START:02X}, got 0x{data[0]:02X}")
    if len(data) < 3:
        raise FrameError("truncated", f"{len(data)} bytes, the length is the third")
    length = data[2]
    if length > MAX_PAYLOAD:
        raise FrameError("bad length", f"length {length} exceeds the {MAX_PAYLOAD}-byte maximum")
    need = length + FRAME_OVERHEAD
    if len(data) < need:
        raise FrameError("truncated", f"{len(data)} bytes, the frame announces {need}")
    end = HEADER_SIZE + length
    got = struct.unpack_from("<H", data, end)[0]
    want = crc16(data[1:end])
    if got != want:
        raise FrameError(
            "bad CRC",
            f"frame type 0x{data[1]:02X}: CRC 0x{got:04X} received, 0x{want:04X} computed",
        )
    return Frame(data[1], data[HEADER_SIZE:end], data[3]), need


class FrameDecoder:
    """Stream parser: the firmware's state machine, or a host's that rescans after an error.

    :meth:`feed` returns the complete frames and the :class:`FrameError` of every dropped one,
    in order. After a good frame it hunts for the next start byte; bytes outside a frame are
    skipped silently (counted in ``skipped``).

    Parameters
    ----------
    rescan : bool, default False
        What follows a bad CRC or a bad length. False: as the firmware (which keeps no
        buffer), the bad frame's announced bytes are dropped (a bad length ends it at the
        length byte). True (a host, which has the bytes): only its start byte is dropped and
        the rest is searched again, so a burst of noise that looked like a frame header does
        not swallow the real frame behind it.
    """

    def __init__(self, rescan: bool = False) -> None:
        self._buf = bytearray()
        self.skipped = 0
        self.rescan = bool(rescan)

    def feed(self, data: bytes) -> list[Frame | FrameError]:
        """Parse ``data`` (appended to what is pending).

        Parameters
        ----------
        data : bytes
            Received bytes.

        Returns
        -------
        list of Frame or FrameError
            Events in stream order (a truncated frame stays pending until more bytes come).
        """
        self._buf += data
        out: list[Frame | FrameError] = []
        buf = self._buf
        while buf:
            if buf[0] != START:
                i = buf.find(START)
                n = len(buf) if i < 0 else i
                self.skipped += n
                del buf[:n]
                continue
            try:
                frame, used = decode_frame(bytes(buf[: MAX_PAYLOAD + FRAME_OVERHEAD]))
            except FrameError as exc:
                if exc.kind == "truncated":
                    break
                out.append(exc)
                if self.rescan:
                    used = 1
                else:  # as the firmware: a bad length ends the frame at the length byte, a
                    # bad CRC after the announced payload and CRC
                    used = 3 if exc.kind == "bad length" else buf[2] + FRAME_OVERHEAD
                del buf[:used]
                continue
            out.append(frame)
            del buf[:used]
        return out

    @property
    def pending(self) -> int:
        """Bytes of an incomplete frame waiting for the rest."""
        return len(self._buf)

    def abandon(self) -> list[Frame | FrameError]:
        """Give up on the incomplete frame pending (no more bytes are coming for it).

        Its start byte is dropped as a ``"truncated"`` :class:`FrameError` and the bytes after
        it are parsed again: a frame that a false start (noise holding a start byte and a
        long length) had swallowed is found.

        Returns
        -------
        list of Frame or FrameError
            The truncated frame's error, then the events the rest gives (a frame still
            incomplete stays pending).
        """
        if not self._buf:
            return []
        n = len(self._buf)
        del self._buf[:1]
        err = FrameError("truncated", f"an incomplete frame of {n} bytes abandoned")
        return [err, *self.feed(b"")]


def _unpack(fmt: str, payload: bytes, what: str) -> tuple[Any, ...]:
    """``struct.unpack`` with a :class:`FrameError` ("bad payload") for the wrong length."""
    size = struct.calcsize(fmt)
    if len(payload) != size:
        raise FrameError(
            "bad payload", f"a {what} payload has {size} bytes; this one has {len(payload)}"
        )
    return struct.unpack(fmt, payload)


def _check_finite(values: tuple[float, ...], what: str) -> None:
    bad = [v for v in values if not math.isfinite(v)]
    if bad:
        raise PoiseError(f"{what} values must be finite; got {bad}")


@dataclass(frozen=True)
class SensorSample:
    """One SENSOR frame (SI): gyro rate about the pivot axis and the two accelerometers' x/z.

    Attributes
    ----------
    gyro : float
        Rate about the pivot axis (y) in rad/s.
    acc1_x, acc1_z, acc2_x, acc2_z : float
        Specific force (m/s²) of the IMUs at ``d1`` and ``d2``: x tangential, z from the pivot
        towards the sensor (the axes of :mod:`poise.measure.dual_accel`).
    wheel_speed : float
        Reaction-wheel speed relative to the body in rad/s.
    """

    gyro: float
    acc1_x: float
    acc1_z: float
    acc2_x: float
    acc2_z: float
    wheel_speed: float

    def payload(self) -> bytes:
        """The 24-byte SENSOR payload (float32 each)."""
        return struct.pack(SENSOR_FMT, *astuple(self))

    def encode(self, tag: int = 0) -> bytes:
        """The SENSOR frame's bytes.

        Parameters
        ----------
        tag : int, default 0
            Request tag, 0 … 255 (:class:`~poise.hardware.Device` picks one per request).
        """
        return encode_frame(MsgType.SENSOR, self.payload(), tag)

    @classmethod
    def from_payload(cls, payload: bytes) -> SensorSample:
        """Decode a SENSOR payload (24 bytes).

        Parameters
        ----------
        payload : bytes
            The frame's payload.
        """
        return cls(*_unpack(SENSOR_FMT, payload, "SENSOR"))


@dataclass(frozen=True)
class DeviceParams:
    """Run-time parameters (SET_PARAMS / PARAMS frames), SI units.

    Attributes
    ----------
    dt : float
        Sample period in s.
    q_theta, q_bias : float
        Kalman process noise per step: rad² and (rad/s)².
    r : float
        Kalman measurement noise (accelerometer angle) in rad².
    comp_gain : float
        Complementary-filter gain ``c`` in [0, 1).
    mu : float
        Lever-arm ratio ``d1/d2`` of the two IMUs (> 0, ≠ 1).
    fall_limit : float
        ``|θ|`` in rad beyond which the device disarms.
    """

    dt: float
    q_theta: float
    q_bias: float
    r: float
    comp_gain: float
    mu: float
    fall_limit: float

    def payload(self) -> bytes:
        """The 28-byte payload (float32 each)."""
        values = astuple(self)
        _check_finite(values, "DeviceParams")
        return struct.pack(PARAMS_FMT, *values)

    @classmethod
    def from_payload(cls, payload: bytes) -> DeviceParams:
        """Decode a PARAMS / SET_PARAMS payload.

        Parameters
        ----------
        payload : bytes
            The frame's payload.
        """
        return cls(*_unpack(PARAMS_FMT, payload, "PARAMS"))

    def as_float32(self) -> DeviceParams:
        """These values rounded to float32, as the device stores them."""
        return DeviceParams.from_payload(self.payload())


@dataclass(frozen=True)
class DeviceGains:
    """The LQR law's gains (SET_GAINS / GAINS frames): ``u = −K x`` clipped at ``±u_max``.

    Attributes
    ----------
    k_theta, k_rate, k_wheel : float
        ``K`` on ``[θ, θ̇, φ̇]`` in V/rad, V·s/rad, V·s/rad.
    u_max : float
        Saturation of ``u`` in V (0 < ``u_max`` ≤ the firmware's compile-time
        ``POISE_LQR_U_MAX``, the supply).
    """

    k_theta: float
    k_rate: float
    k_wheel: float
    u_max: float

    @classmethod
    def from_k(cls, K: Any, u_max: float) -> DeviceGains:
        """From a gain of shape (3,) or (1, 3) and the saturation in V.

        Parameters
        ----------
        K : array_like, shape (3,) or (1, 3)
            ``K`` on ``[θ, θ̇, φ̇]``.
        u_max : float
            Saturation in V.
        """
        import numpy as np

        k = np.asarray(K, dtype=np.float64).reshape(-1)
        if k.shape != (3,):
            raise PoiseError(f"K must hold 3 gains on [theta, rate, wheel]; got {np.shape(K)}")
        return cls(float(k[0]), float(k[1]), float(k[2]), float(u_max))

    @property
    def K(self) -> tuple[float, float, float]:
        """``(k_theta, k_rate, k_wheel)``."""
        return (self.k_theta, self.k_rate, self.k_wheel)

    def payload(self) -> bytes:
        """The 16-byte payload (float32 each)."""
        values = astuple(self)
        _check_finite(values, "DeviceGains")
        return struct.pack(GAINS_FMT, *values)

    @classmethod
    def from_payload(cls, payload: bytes) -> DeviceGains:
        """Decode a GAINS / SET_GAINS payload.

        Parameters
        ----------
        payload : bytes
            The frame's payload.
        """
        return cls(*_unpack(GAINS_FMT, payload, "GAINS"))

    def as_float32(self) -> DeviceGains:
        """These values rounded to float32, as the device stores them."""
        return DeviceGains.from_payload(self.payload())


@dataclass(frozen=True)
class DeviceState:
    """A STATE frame.

    Attributes
    ----------
    seq : int
        SENSOR frames processed (mod 2¹⁶).
    theta : float
        Tilt estimate from the upright in rad.
    bias : float
        Gyro-bias estimate in rad/s (0 for the complementary filter).
    rate : float
        Rate estimate θ̇ in rad/s (gyro minus bias).
    theta_acc : float
        Dual-accelerometer tilt (5.5) of the last sample in rad.
    u : float
        Motor command applied in V (0 when disarmed).
    armed : bool
    mode : Mode
    flags : StateFlag
    cycles_angle, cycles_filter, cycles_control : int
        CPU cycles of the last sample's dual-accelerometer angle, filter step and control
        step (Timer1; 0xFFFF: 65536 or more; 0 from a virtual device).
    """

    seq: int
    theta: float
    bias: float
    rate: float
    theta_acc: float
    u: float
    armed: bool
    mode: Mode
    flags: StateFlag
    cycles_angle: int
    cycles_filter: int
    cycles_control: int

    @classmethod
    def from_payload(cls, payload: bytes) -> DeviceState:
        """Decode a STATE payload (31 bytes).

        Parameters
        ----------
        payload : bytes
            The frame's payload.
        """
        v = _unpack(STATE_FMT, payload, "STATE")
        if v[7] not in Mode._value2member_map_:
            raise FrameError(
                "bad value",
                f"STATE mode byte {v[7]} is not an estimator mode "
                f"({', '.join(f'{m.value} {m.name.lower()}' for m in Mode)})",
            )
        return cls(
            v[0], v[1], v[2], v[3], v[4], v[5], bool(v[6]), Mode(v[7]), StateFlag(v[8]), *v[9:]
        )

    def payload(self) -> bytes:
        """The 31-byte payload."""
        return struct.pack(
            STATE_FMT, self.seq & 0xFFFF, self.theta, self.bias, self.rate, self.theta_acc,
            self.u, int(self.armed), int(self.mode), int(self.flags), self.cycles_angle,
            self.cycles_filter, self.cycles_control,
        )  # fmt: skip

    @property
    def initialized(self) -> bool:
        """The estimator has seen its first accelerometer angle."""
        return bool(self.flags & StateFlag.INITIALIZED)


@dataclass(frozen=True)
class DeviceErrorReport:
    """An ERROR frame: ``code`` and the frame type it concerns (``detail``)."""

    code: ErrorCode
    detail: int

    @classmethod
    def from_payload(cls, payload: bytes) -> DeviceErrorReport:
        """Decode an ERROR payload (2 bytes).

        Parameters
        ----------
        payload : bytes
            The frame's payload.
        """
        code, detail = _unpack(ERROR_FMT, payload, "ERROR")
        if code not in ErrorCode._value2member_map_:
            raise FrameError("bad value", f"ERROR code {code} is not one the protocol defines")
        return cls(ErrorCode(code), detail)

    def payload(self) -> bytes:
        """The 2-byte payload."""
        return struct.pack(ERROR_FMT, int(self.code), self.detail)
