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

This module is the protocol's one import: the frames (:mod:`poise.hardware.framing`: encoding,
decoding, :class:`FrameDecoder` for a byte stream) and their payloads
(:mod:`poise.hardware.payloads`, SI units).
"""

from __future__ import annotations

from poise.hardware.framing import (
    FRAME_OVERHEAD,
    HEADER_SIZE,
    MAX_PAYLOAD,
    PROTOCOL_VERSION,
    START,
    ErrorCode,
    Frame,
    FrameDecoder,
    FrameError,
    Mode,
    MsgType,
    Source,
    StateFlag,
    crc16,
    decode_frame,
    encode_frame,
    type_name,
)
from poise.hardware.payloads import (
    ERROR_FMT,
    GAINS_FMT,
    PARAMS_FMT,
    SENSOR_FMT,
    STATE_FMT,
    DeviceErrorReport,
    DeviceGains,
    DeviceParams,
    DeviceState,
    KalmanGain,
    SensorSample,
)
from poise.hardware.standalone_payloads import CalibTriad, Telemetry

__all__ = [
    "PROTOCOL_VERSION",
    "START",
    "HEADER_SIZE",
    "FRAME_OVERHEAD",
    "MAX_PAYLOAD",
    "MsgType",
    "ErrorCode",
    "Mode",
    "Source",
    "StateFlag",
    "FrameError",
    "Frame",
    "SENSOR_FMT",
    "PARAMS_FMT",
    "GAINS_FMT",
    "STATE_FMT",
    "ERROR_FMT",
    "SensorSample",
    "DeviceParams",
    "DeviceGains",
    "KalmanGain",
    "DeviceState",
    "DeviceErrorReport",
    "Telemetry",
    "CalibTriad",
    "crc16",
    "encode_frame",
    "type_name",
    "decode_frame",
    "FrameDecoder",
]
