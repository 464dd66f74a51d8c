"""Frame encoding and decoding: round trips, CRC, and every kind of corrupt frame."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from poise.hardware.protocol import (
    FRAME_OVERHEAD,
    MAX_PAYLOAD,
    START,
    DeviceErrorReport,
    DeviceParams,
    DeviceState,
    ErrorCode,
    Frame,
    FrameDecoder,
    FrameError,
    Mode,
    MsgType,
    SensorSample,
    StateFlag,
    crc16,
    decode_frame,
    encode_frame,
)


def _crc_bitwise(data: bytes) -> int:
    """CRC-16/CCITT-FALSE bit by bit (independent of binascii)."""
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


def test_crc_check_value_and_bitwise_reference(rng: np.random.Generator) -> None:
    assert crc16(b"123456789") == 0x29B1  # the catalogue check value of CRC-16/CCITT-FALSE
    for n in (0, 1, 7, 64):
        data = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        assert crc16(data) == _crc_bitwise(data)


def test_frame_layout() -> None:
    f = encode_frame(MsgType.ARM)
    assert f[:4] == bytes([START, 0x02, 0, 0])
    assert struct.unpack("<H", f[4:])[0] == _crc_bitwise(b"\x02\x00\x00")
    g = encode_frame(MsgType.SET_MODE, b"\x01", tag=0x9C)  # version 2: the tag after the length
    assert g[:5] == bytes([START, 0x04, 1, 0x9C, 1]) and len(g) == 1 + FRAME_OVERHEAD
    assert struct.unpack("<H", g[5:])[0] == _crc_bitwise(b"\x04\x01\x9c\x01")
    assert decode_frame(g)[0] == Frame(MsgType.SET_MODE, b"\x01", 0x9C)
    with pytest.raises(FrameError, match="bad tag"):
        encode_frame(MsgType.ARM, tag=256)


def test_round_trip_all_payloads(rng: np.random.Generator) -> None:
    s = SensorSample(*rng.normal(size=6).astype(np.float32).tolist())
    frame, used = decode_frame(s.encode() + b"trailing")
    assert used == FRAME_OVERHEAD + 24 and frame.type == MsgType.SENSOR and frame.tag == 0
    assert decode_frame(s.encode(tag=200))[0].tag == 200
    assert SensorSample.from_payload(frame.payload) == s
    p = DeviceParams(0.01, 1e-7, 2e-7, 4e-5, 0.97, 4.17, 0.5).as_float32()
    assert DeviceParams.from_payload(p.payload()) == p
    st = DeviceState(
        7, 0.5, -0.25, 1.5, 0.125, -3.0, True, Mode.COMPLEMENTARY,
        StateFlag.INITIALIZED | StateFlag.SATURATED, 100, 200, 300,
    )  # fmt: skip
    assert DeviceState.from_payload(st.payload()) == st
    e = DeviceErrorReport(ErrorCode.BAD_CRC, 0x01)
    assert DeviceErrorReport.from_payload(e.payload()) == e


def test_decode_rejects_bad_start_byte() -> None:
    f = bytearray(encode_frame(MsgType.GET_STATE))
    f[0] = 0x5A
    with pytest.raises(FrameError, match="bad start byte") as ei:
        decode_frame(bytes(f))
    assert ei.value.kind == "bad start byte"


@pytest.mark.parametrize("cut", [0, 1, 2, 3, 5, 29])
def test_decode_rejects_truncated(cut: int) -> None:
    f = SensorSample(0, 0, 9.8, 0, 9.8, 0).encode()
    with pytest.raises(FrameError, match="truncated"):
        decode_frame(f[:cut])


def test_decode_rejects_every_single_bit_flip() -> None:
    f = SensorSample(0.1, -0.2, 9.8, 0.3, 9.7, 5.0).encode()
    for i in range(1, len(f)):  # the start byte has its own test
        for bit in range(8):
            g = bytearray(f)
            g[i] ^= 1 << bit
            with pytest.raises(FrameError) as ei:
                decode_frame(bytes(g))
            assert ei.value.kind in ("bad CRC", "truncated", "bad length")


def test_decode_rejects_oversize_length() -> None:
    with pytest.raises(FrameError, match="bad length"):
        decode_frame(bytes([START, 1, MAX_PAYLOAD + 1]) + bytes(MAX_PAYLOAD + 4))
    with pytest.raises(FrameError, match="bad length"):
        encode_frame(1, bytes(MAX_PAYLOAD + 1))


def test_stream_decoder_resyncs_like_the_firmware() -> None:
    good = encode_frame(MsgType.GET_STATE)
    bad = bytearray(SensorSample(0, 0, 9.8, 0, 9.8, 0).encode())
    bad[10] ^= 0x40
    oversize = bytes([START, 0x01, 200])
    stream = b"\x00\x11" + good + bytes(bad) + oversize + good
    dec = FrameDecoder()
    events = []
    for i in range(0, len(stream), 3):  # arbitrary splits
        events += dec.feed(stream[i : i + 3])
    kinds = [e.kind if isinstance(e, FrameError) else e.type for e in events]
    assert kinds == [MsgType.GET_STATE, "bad CRC", "bad length", MsgType.GET_STATE]
    assert dec.skipped == 2 and dec.pending == 0
    assert events[0] == Frame(MsgType.GET_STATE, b"")


def test_the_firmware_and_the_host_share_the_limits() -> None:
    """config.h's SET_PARAMS / SENSOR limits are poise.hardware.payloads' (as float32)."""
    import re
    from pathlib import Path

    from poise.hardware.payloads import MU_GAP, PARAM_LIMITS, SENSOR_LIMITS

    text = (Path(__file__).parents[2] / "firmware" / "src" / "config.h").read_text()
    c = {m[1]: float(m[2]) for m in re.finditer(r"#define (POISE_\w+) ([-+0-9.eE]+)f\b", text)}
    f32 = np.float32
    assert f32(c["POISE_DT_MIN"]) == f32(PARAM_LIMITS["dt"][0])
    assert f32(c["POISE_DT_MAX"]) == f32(PARAM_LIMITS["dt"][1])
    assert c["POISE_Q_MAX"] == PARAM_LIMITS["q_theta"][1] == PARAM_LIMITS["q_bias"][1]
    assert c["POISE_R_MAX"] == PARAM_LIMITS["r"][1]
    assert (c["POISE_MU_MIN"], c["POISE_MU_MAX"]) == PARAM_LIMITS["mu"]
    assert c["POISE_MU_GAP"] == MU_GAP
    assert f32(c["POISE_FALL_LIMIT_MAX"]) == f32(PARAM_LIMITS["fall_limit"][1])
    assert (c["POISE_GYRO_MAX"], c["POISE_ACC_MAX"], c["POISE_WHEEL_MAX"]) == (
        SENSOR_LIMITS[0],
        SENSOR_LIMITS[1],
        SENSOR_LIMITS[5],
    )


def test_the_firmwares_steady_state_gain_is_the_riccati_solution_of_its_defaults() -> None:
    import re
    from pathlib import Path

    from poise.fusion.kalman1d import steady_state_gain
    from poise.hardware.virtual import DEFAULT_KF_GAIN, default_params

    text = (Path(__file__).parents[2] / "firmware" / "src" / "config.h").read_text()
    c = {m[1]: float(m[2]) for m in re.finditer(r"#define (POISE_\w+) ([-+0-9.eE]+)f\b", text)}
    p = default_params()
    k0, k1 = steady_state_gain(p.q_theta, p.q_bias, p.r, p.dt)
    assert c["POISE_DEFAULT_KSS_THETA"] == pytest.approx(k0, rel=1e-8)
    assert c["POISE_DEFAULT_KSS_BIAS"] == pytest.approx(k1, rel=1e-8)
    assert np.float32(DEFAULT_KF_GAIN.k_theta) == np.float32(c["POISE_DEFAULT_KSS_THETA"])
    assert np.float32(DEFAULT_KF_GAIN.k_bias) == np.float32(c["POISE_DEFAULT_KSS_BIAS"])
