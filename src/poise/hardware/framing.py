"""Frames of the poise firmware's protocol (version 2): start byte, type, length, tag,
payload, CRC-16; the enums of its fields and a stream decoder (:mod:`poise.hardware.protocol`
re-exports all of it).
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass
from enum import IntEnum, IntFlag

from poise.errors import PoiseError

__all__ = [
    "PROTOCOL_VERSION", "START", "HEADER_SIZE", "FRAME_OVERHEAD", "MAX_PAYLOAD", "MsgType",
    "ErrorCode", "Mode", "Source", "StateFlag", "FrameError", "Frame", "crc16", "encode_frame",
    "decode_frame", "FrameDecoder", "type_name",
]  # fmt: skip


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
    SET_KF_GAIN = 0x0B
    GET_KF_GAIN = 0x0C
    SET_SOURCE = 0x0D
    SET_CALIB = 0x0E  # one IMU calibration triad into RAM and the EEPROM (host mode)
    GET_CALIB = 0x0F
    CLEAR_CALIB = 0x10  # erase the EEPROM record: back to the build's calib.h
    STATE = 0x81
    ERROR = 0x82
    PARAMS = 0x83
    GAINS = 0x84
    KF_GAIN = 0x85
    TELEMETRY = 0x86  # unsolicited (tag 0): the standalone loop's state
    CALIB = 0x87


class ErrorCode(IntEnum):
    """Codes of an ERROR frame (its second byte names the frame type concerned)."""

    BAD_CRC = 1
    BAD_LENGTH = 2
    UNKNOWN_TYPE = 3
    ARM_REFUSED = 4
    ARMED = 5
    BAD_VALUE = 6
    # standalone mode (unsolicited, tag 0; the detail byte is the IMU's I2C address)
    I2C_NACK = 7  # an IMU did not acknowledge its address or a byte
    I2C_TIMEOUT = 8  # a TWI transfer did not complete within 0.5 ms
    I2C_BUS = 9  # an unexpected TWI status (bus error, arbitration lost)
    I2C_STUCK = 10  # SDA held low after 9 SCL clocks: the bus cannot be freed
    IMU_MISSING = 11  # WHO_AM_I not an MPU-6050/9250, or a range did not stick
    LOOP_OVERRUN = 12  # a loop period ended while the step still ran (armed: disarms)
    WRONG_SOURCE = 13  # a SENSOR frame in standalone mode


class Mode(IntEnum):
    """Estimator the firmware runs."""

    KALMAN = 0
    COMPLEMENTARY = 1
    KALMAN_SS = 2  # the Kalman filter with its steady-state gain (SET_KF_GAIN)


class Source(IntEnum):
    """Where the firmware's sensor samples come from (SET_SOURCE)."""

    HOST = 0  # SENSOR frames from the host, one cycle per frame
    STANDALONE = 1  # its own IMUs (TWI) and encoder, on its timer-driven loop


class StateFlag(IntFlag):
    """Bits of a STATE frame's ``flags`` byte."""

    INITIALIZED = 0x01  # the estimator has seen its first accelerometer angle
    FELL = 0x02  # disarmed because |θ| passed the fall limit
    SATURATED = 0x04  # the control law was clipped at ±u_max
    ACC_INVALID = 0x08  # the gravity estimate was zero: no accelerometer correction
    TIMEOUT = 0x10  # disarmed by the link watchdog: no SENSOR frame for ~64 ms while armed
    SENSOR_FAULT = 0x20  # standalone: an IMU transfer failed (kept until the next ARM)
    STANDALONE = 0x40  # standalone mode: own sensors, timer-driven loop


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


def type_name(t: int) -> str:
    """The name of frame type ``t`` (``"SENSOR"``), or its hex value when unknown (``"0x42"``).

    Parameters
    ----------
    t : int
        A frame type byte.
    """
    try:
        return MsgType(t).name
    except ValueError:
        return f"0x{t:02X}"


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
