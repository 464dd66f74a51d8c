"""CRC-valid but malformed frames give the link's documented errors (issue 11's fuzzing finds).

Wrong payload lengths, an unknown mode byte or error code used to raise ``struct.error`` or a
bare ``ValueError`` from deep in the decoders.
"""

from __future__ import annotations

import struct

import pytest

from poise.hardware.commands import decode_reply
from poise.hardware.device import Device, DeviceError, VirtualDevice
from poise.hardware.protocol import (
    STATE_FMT,
    DeviceErrorReport,
    DeviceParams,
    DeviceState,
    Frame,
    FrameError,
    MsgType,
    SensorSample,
)


def _state_payload(mode: int) -> bytes:
    return struct.pack(STATE_FMT, 1, 0.1, 0.0, 0.0, 0.1, 0.0, 0, mode, 0, 1, 2, 3)


@pytest.mark.parametrize(
    ("decode", "payload"),
    [
        (SensorSample.from_payload, b"\x00" * 23),
        (DeviceParams.from_payload, b""),
        (DeviceState.from_payload, b"\x00" * 30),
        (DeviceState.from_payload, b"\x00" * 32),
        (DeviceErrorReport.from_payload, b"\x01"),
    ],
)
def test_wrong_payload_length_is_a_frame_error(decode, payload: bytes) -> None:  # noqa: ANN001
    with pytest.raises(FrameError, match="payload has .* bytes; this one has"):
        decode(payload)


def test_unknown_mode_and_error_code_are_frame_errors() -> None:
    DeviceState.from_payload(_state_payload(1))  # a known mode decodes
    with pytest.raises(FrameError, match="mode byte 7 is not an estimator mode"):
        DeviceState.from_payload(_state_payload(7))
    with pytest.raises(FrameError, match="ERROR code 200"):
        DeviceErrorReport.from_payload(bytes((200, 1)))


def test_the_device_layer_raises_device_error() -> None:
    with pytest.raises(DeviceError, match="malformed STATE reply"):
        Device._state(Frame(MsgType.STATE, _state_payload(9)))
    with pytest.raises(DeviceError, match="malformed ERROR reply"):
        VirtualDevice()._check(Frame(MsgType.ERROR, bytes((250, 6))), MsgType.STATE)
    with pytest.raises(DeviceError, match="malformed PARAMS reply"):
        decode_reply(DeviceParams, Frame(MsgType.PARAMS, b"\x00" * 3))
