"""SerialDevice over a pseudo-terminal (no board): round trips, timeouts, corruption on the
line, close and reopen, open errors, start-up sync, and that the link never arms by itself.

The pty's other end is served by :class:`poise.hardware.PtyFirmwareServer` (the firmware's
Python model, or the AVR firmware on simavr bridged to the pty).
"""

from __future__ import annotations

import errno
import math
import time

import numpy as np
import pytest

pytest.importorskip("serial")
pytest.importorskip("pty")

import serial  # noqa: E402

from poise.hardware import (  # noqa: E402
    DeviceError,
    DeviceParams,
    DeviceState,
    DeviceTimeout,
    ErrorCode,
    FrameDecoder,
    FrameError,
    Mode,
    MsgType,
    PtyFirmwareServer,
    SensorSample,
    SerialDevice,
    SimulatedDevice,
    VirtualDevice,
    encode_frame,
)
from poise.hardware.sil import run_sil  # noqa: E402

from .conftest import needs_toolchain  # noqa: E402

G = 9.81


class FrameSpy:
    """Wraps a server's model: records the type of every frame the host sends."""

    def __init__(self, srv: PtyFirmwareServer) -> None:
        self.types: list[int] = []
        self._dec = FrameDecoder()
        self._feed = srv.model.feed
        srv.model.feed = self.feed  # type: ignore[method-assign]

    def feed(self, data: bytes) -> bytes:
        self.types += [ev.type for ev in self._dec.feed(data) if not isinstance(ev, FrameError)]
        return self._feed(data)


@pytest.fixture
def server():
    with PtyFirmwareServer() as srv:
        yield srv


def _open(srv: PtyFirmwareServer, **kw) -> SerialDevice:
    kw.setdefault("timeout", 1.0)
    return SerialDevice(srv.path, reset_delay=0.0, **kw)


def test_round_trip_equals_virtual_device(server, twin_run) -> None:
    samples = twin_run[0][:150]
    spy = FrameSpy(server)
    with _open(server) as dev, VirtualDevice() as ref:
        assert dev.get_state() == ref.get_state()
        assert dev.get_params() == ref.get_params()
        for d in (dev, ref):
            d.set_mode("complementary")
            d.sensor(samples[0])
            d.arm()
        via_serial = dev.run(samples[1:])
        direct = ref.run(samples[1:])
        assert via_serial == direct  # same bytes in, same bytes out
        assert via_serial[-1].armed and via_serial[-1].mode == Mode.COMPLEMENTARY
        new = DeviceParams(0.005, 1e-8, 1e-9, 1e-4, 0.9, 3.0, 0.3).as_float32()
        dev.disarm()
        assert dev.set_params(new) == new == server.model.params
        with pytest.raises(DeviceError, match="ARM_REFUSED"):
            dev.arm()  # the estimator was reset by SET_PARAMS
    # lock step: the host never had two frames in flight, so the spy saw them one by one
    assert spy.types.count(MsgType.SENSOR) == len(samples)


def test_timeout_names_port_and_awaited_frame(server) -> None:
    with _open(server, timeout=0.2) as dev:
        before = dev.get_state()
        server.paused.set()
        t0 = time.monotonic()
        with pytest.raises(DeviceTimeout) as ei:
            dev.get_state()
        assert time.monotonic() - t0 >= 0.2
        msg = str(ei.value)
        assert server.path in msg and "STATE reply to GET_STATE" in msg
        with pytest.raises(DeviceTimeout, match="STATE reply to SENSOR"):
            dev.run([SensorSample(0.0, 0.0, G, 0.0, G, 0.0)])
        with pytest.raises(DeviceTimeout, match="PARAMS reply to GET_PARAMS"):
            dev.get_params()
        assert server.dropped > 0
        server.paused.clear()
        # a reply that arrives after its timeout is not taken for the next one
        forged = DeviceState(999, 1.0, 0.0, 0.0, 0.0, 0.0, False, Mode.KALMAN, 0, 0, 0, 0)
        server.inject(encode_frame(MsgType.STATE, forged.payload()))
        time.sleep(0.1)
        assert dev.get_state() == before


def test_corrupt_frame_from_host_gets_error_frame(server) -> None:
    with _open(server) as dev:
        dev.sensor(SensorSample(0.0, 0.0, G, 0.0, G, 0.0))
        before = dev.get_state()
        bad = bytearray(SensorSample(0.3, -1.0, G, -1.0, G, 0.0).encode())
        bad[7] ^= 0x10
        dev.write_raw(bytes(bad))
        ev = dev.read_event()
        assert ev.type == MsgType.ERROR and tuple(ev.payload) == (ErrorCode.BAD_CRC, MsgType.SENSOR)
        assert dev.get_state() == before


def test_corrupt_reply_and_line_noise(server) -> None:
    def flip(data: bytes) -> bytes:
        b = bytearray(data)
        b[10] ^= 0x01  # inside the STATE payload
        return bytes(b)

    with _open(server) as dev:
        good = dev.get_state()
        assert dev.armed is False
        server.mangle = flip
        # the corrupt reply may have been this request's: not confirmed, so the state is unknown
        with pytest.raises(DeviceTimeout, match="1 corrupt frame.*state is unknown"):
            dev.get_state()
        assert dev.armed is None and dev.stats.corrupt == 1 and dev.stats.timeouts == 1
        server.mangle = None
        assert dev.get_state() == good and dev.armed is False
        # noise between frames (no start byte) is skipped by the decoder
        server.inject(b"\x00\x13\x37\xff" * 4)
        time.sleep(0.05)
        assert dev.get_state() == good
        assert dev._decoder.skipped >= 16


def test_close_disarms_and_reopen(server) -> None:
    dev = _open(server)
    dev.sensor(SensorSample(0.0, 0.0, G, 0.0, G, 0.0))
    assert dev.arm().armed and server.model.armed
    dev.close()
    assert not dev.is_open and not server.model.armed  # DISARM sent on close
    dev.close()  # idempotent
    with pytest.raises(DeviceError, match="closed"):
        dev.get_state()
    with _open(server) as again:  # the same port opens again; the board kept its state
        st = again.get_state()
        assert st.seq == 1 and not st.armed and st.initialized


def test_never_arms_by_itself(server, twin_run) -> None:
    spy = FrameSpy(server)
    with _open(server) as dev:
        dev.run(twin_run[0][:50])
        dev.resync()
        run_sil(dev, tilt_deg=3.0, duration=0.5, seed=0, arm=False)
    assert MsgType.ARM not in spy.types
    assert MsgType.SENSOR in spy.types and spy.types[-1] == MsgType.DISARM


def test_sil_estimation_only_over_serial_equals_virtual(server) -> None:
    with _open(server) as dev:
        a = run_sil(dev, tilt_deg=3.0, duration=1.0, seed=2, arm=False)
    with VirtualDevice() as ref:
        b = run_sil(ref, tilt_deg=3.0, duration=1.0, seed=2, arm=False)
    states = a.info["device_states"]
    assert states == b.info["device_states"]
    assert all(not s.armed and s.u == 0.0 for s in states)
    np.testing.assert_array_equal(a.x, b.x)
    assert not a.info["fallen"] and np.abs(a.u).max() > 0  # the host law balanced the twin


def test_sync_fails_on_a_silent_port(server) -> None:
    server.paused.set()
    t0 = time.monotonic()
    with pytest.raises(DeviceTimeout, match="2 GET_STATE probes") as ei:
        SerialDevice(server.path, reset_delay=0.0, timeout=0.1, sync_attempts=2)
    assert server.path in str(ei.value)
    assert time.monotonic() - t0 >= 0.2
    server.paused.clear()
    # a half frame left on the line delays the sync but does not break it
    server.model.feed(bytes([0xA5, MsgType.SENSOR, 24]) + bytes(10))
    with _open(server, timeout=0.2) as dev:
        assert dev.get_state().seq == 0


def test_open_errors_are_clear(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(DeviceError, match=r"no serial port '/dev/poise-no-such-port'"):
        SerialDevice("/dev/poise-no-such-port", reset_delay=0.0)

    def denied(*args, **kw):
        raise serial.SerialException(errno.EACCES, "could not open port: Permission denied")

    monkeypatch.setattr(serial, "serial_for_url", denied)
    with pytest.raises(DeviceError, match="permission denied.*dialout"):
        SerialDevice("/dev/ttyACM0", reset_delay=0.0)
    with pytest.raises(DeviceError, match="no serial port given"):
        SerialDevice("", reset_delay=0.0)


@needs_toolchain
def test_simavr_firmware_behind_a_pty(firmware_build, twin_run) -> None:
    """The AVR firmware on simavr, bridged to a pty: the serial host sees the real firmware."""
    samples = twin_run[0][:80]
    with SimulatedDevice(firmware_build) as sim, SimulatedDevice(firmware_build) as direct:
        with (
            PtyFirmwareServer(simulated=sim) as srv,
            SerialDevice(srv.path, reset_delay=0.0, timeout=5.0) as dev,
        ):
            via_serial = dev.run(samples)
            params = dev.get_params()
        ref = direct.run(samples)
    assert via_serial == ref  # bit for bit, cycle counts included
    assert all(s.cycles_filter > 0 for s in via_serial)
    assert math.isclose(params.comp_gain, 0.97, rel_tol=1e-7)


def test_garbage_collected_without_close_disarms(server) -> None:
    """Issue 11: a SerialDevice dropped without close() left the board armed."""
    import gc
    import warnings

    dev = _open(server)
    dev.sensor(SensorSample(0.0, 0.0, G, 0.0, G, 0.0))
    assert dev.arm().armed and server.model.armed
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        del dev
        gc.collect()
    assert not server.model.armed
    assert any(issubclass(w.category, ResourceWarning) and "without close()" in str(w.message)
               for w in seen)  # fmt: skip


def test_close_says_when_disarm_is_not_confirmed(server) -> None:
    from poise.hardware import DisarmUnconfirmedWarning

    dev = _open(server)
    dev.sensor(SensorSample(0.0, 0.0, G, 0.0, G, 0.0))
    assert dev.arm().armed
    server.paused.set()  # the peer stops answering
    with pytest.warns(DisarmUnconfirmedWarning, match="could not confirm.*may still be on"):
        dev.close()
    assert not dev.is_open and dev.disarm_confirmed is False
    server.paused.clear()
    with _open(server) as again:
        again.close()
        assert again.disarm_confirmed is True
