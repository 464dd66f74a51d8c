"""The firmware's drivers on simulated hardware (libpoise-fil): the MPU-6050 start-up and burst
read over TWI, the encoder on pin-change interrupts, the H-bridge PWM, the timer-driven loop,
and the standalone / host-sensor modes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from poise.hardware import (
    DeviceError,
    ErrorCode,
    MsgType,
    SensorSample,
    StateFlag,
    Telemetry,
    default_params,
)
from poise.hardware.fil_device import TWI_CYCLES_PER_BIT, FilDevice, mpu_decode, mpu_registers

from .conftest import needs_toolchain

pytestmark = needs_toolchain

G = 9.80665
PERIOD = 160_000  # cycles of the default 10 ms loop


def _level(dev: FilDevice, theta: float = 0.0) -> None:
    """Both IMUs at rest at tilt theta (rad): specific force (-g sin, 0, g cos)."""
    for i in (0, 1):
        dev.set_imu(i, [-G * math.sin(theta), 0.0, G * math.cos(theta)], [0.0, 0.0, 0.0])


def _telemetry(dev: FilDevice) -> list[Telemetry]:
    return [Telemetry.from_payload(f.payload) for f in dev.drain() if f.type == MsgType.TELEMETRY]


def _errors(frames) -> list[tuple[ErrorCode, int]]:
    out = []
    for f in frames:
        if f.type == MsgType.ERROR:
            out.append((ErrorCode(f.payload[0]), f.payload[1]))
    return out


def test_mpu_registers_round_trip() -> None:
    acc, gyr = np.array([0.5, -3.0, 9.7]), np.array([0.1, -1.2, 3.0])
    regs = mpu_registers(acc, gyr)
    assert len(regs) == 14 and regs[6:8] == b"\x00\x00"  # temperature word
    a, g = mpu_decode(regs)
    np.testing.assert_allclose(a, acc, atol=G / 8192 / 2 + 1e-12)  # half an LSB at +-4 g
    np.testing.assert_allclose(g, gyr, atol=math.radians(1 / 65.5) / 2 + 1e-12)
    big = mpu_registers([1e3, -1e3, 0], [0, 0, 0])
    assert mpu_decode(big)[0][:2].tolist() == pytest.approx([32767 / 8192 * G, -4 * G])


def test_standalone_start_configures_both_imus(firmware_build) -> None:
    with FilDevice(firmware_build) as dev:
        _level(dev)
        assert dev.imu_register(0, 0x6B) == 0x40  # asleep at power-up
        st = dev.set_source("standalone", telemetry_div=1)
        assert st.flags & StateFlag.STANDALONE and not st.armed
        for i in (0, 1):  # awake (PLL X gyro), DLPF 3, +-500 deg/s, +-4 g
            regs = [dev.imu_register(i, r) for r in (0x6B, 0x1A, 0x19, 0x1B, 0x1C)]
            assert regs == [0x01, 3, 0, 0x08, 0x08], i
        assert dev.ranges(0) == (1, 1)
        dev.advance(5 * PERIOD)
        tel = _telemetry(dev)
        assert 4 <= len(tel) <= 6 and tel[-1].tick == len(tel)
        # one burst per IMU per step (the last step's may still be on the bus)
        assert len(tel) <= dev.imu_reads(1) <= dev.imu_reads(0) <= len(tel) + 1
        dev.set_source("host")
        assert not dev.get_state().flags & StateFlag.STANDALONE


@pytest.mark.parametrize(("who", "ok"), [(0x68, True), (0x71, True), (0x73, True), (0x70, False)])
def test_who_am_i_check(firmware_build, who: int, ok: bool) -> None:
    with FilDevice(firmware_build) as dev:
        _level(dev)
        dev.set_imu_register(1, 0x75, who)
        if ok:
            assert dev.set_source("standalone").flags & StateFlag.STANDALONE
        else:
            with pytest.raises(DeviceError, match="IMU_MISSING") as exc:
                dev.set_source("standalone")
            assert exc.value.report.detail == 0x69  # the IMU concerned
            assert not dev.get_state().flags & StateFlag.STANDALONE


def test_missing_imu_and_stuck_bus_at_start(firmware_build) -> None:
    with FilDevice(firmware_build) as dev:
        dev.imu_fault(0, present=False)
        with pytest.raises(DeviceError, match="I2C_NACK") as exc:
            dev.set_source("standalone")
        assert exc.value.report.detail == 0x68
    with FilDevice(firmware_build) as dev:
        dev.sda_stuck(True)  # never released: 9 clocks, then give up
        with pytest.raises(DeviceError, match="I2C_STUCK"):
            dev.set_source("standalone")
        assert dev.scl_clocks == 9
    with FilDevice(firmware_build) as dev:
        _level(dev)
        dev.sda_stuck(True, release_after=4)  # the bus clear frees it at the 4th clock
        assert dev.set_source("standalone").flags & StateFlag.STANDALONE
        assert dev.scl_clocks == 4


def test_burst_read_gives_the_dual_accelerometer_angle(firmware_build) -> None:
    """Raw registers in, the firmware's (5.5) angle out: the identity calib.h, mu = 4.17."""
    mu = default_params().mu
    a1 = np.array([-1.3, 0.2, 9.6])  # IMU 1, with a tangential term
    a2 = np.array([-1.0, 0.1, 9.75])
    with FilDevice(firmware_build) as dev:
        _level(dev)
        dev.set_source("standalone", telemetry_div=1)
        dev.set_imu(0, a1, [0.0, 0.05, 0.0])  # encoded at the ranges it configured
        dev.set_imu(1, a2, [0.0, 0.05, 0.0])
        dev.advance(3 * PERIOD)
        tel = _telemetry(dev)[-1]
        q1, _ = mpu_decode(mpu_registers(a1, [0, 0, 0]))
        q2, _ = mpu_decode(mpu_registers(a2, [0, 0, 0]))
    g = (q1 - mu * q2) / (1 - mu)
    assert tel.theta_acc == pytest.approx(math.atan2(-g[0], g[2]), abs=2e-6)
    assert tel.rate == pytest.approx(
        mpu_decode(mpu_registers([0, 0, 0], [0, 0.05, 0]))[1][1] - tel.bias, abs=1e-6
    )


def test_encoder_counts_and_wheel_speed(firmware_build) -> None:
    with FilDevice(firmware_build) as dev:
        _level(dev)
        dev.set_source("standalone", telemetry_div=1)
        dev.advance(PERIOD, until_tick=True)
        seen = []
        for target in (37, 137, 100, -250, -250):
            dev.encoder_to(target, PERIOD // 2)
            dev.advance(PERIOD)
            seen.append(_telemetry(dev)[-1])
        # each period's step reads the count reached in the period before
        counts = [t.encoder_count for t in seen]
        assert counts == [0, 37, 137, 100, -250]
        speeds = [t.wheel_speed for t in seen]
        q = 2 * math.pi / 2048 / 0.01  # rad/s per count per 10 ms
        np.testing.assert_allclose(speeds, [0, 37 * q, 100 * q, -37 * q, -350 * q], rtol=1e-5)
        assert seen[-1].encoder_errors == 0


def test_pwm_output_and_its_frequency(firmware_build) -> None:
    with FilDevice(firmware_build) as dev:
        dev.advance(16_000)  # 1 ms: the firmware has set Timer2 up
        duty, direction, hz = dev.motor()
        assert duty == 0 and hz > 20_000  # disarmed at power-up, above hearing
        assert hz == pytest.approx(16e6 / 510)  # phase-correct 8-bit, no prescaler
        _level(dev, math.radians(2.0))
        dev.set_source("standalone", telemetry_div=1)
        dev.advance(20 * PERIOD)
        assert dev.motor()[0] == 0  # still disarmed
        st = dev.arm()
        assert st.armed
        dev.advance(2 * PERIOD)
        tel = _telemetry(dev)[-1]
        duty, direction, _ = dev.motor()
        assert tel.armed and tel.u != 0.0
        assert duty == min(255, int(abs(tel.u) / 12.0 * 255 + 0.5))
        assert direction == (tel.u < 0)
        assert dev.motor_voltage(12.0) == pytest.approx(tel.u, abs=12 / 255)
        dev.disarm()
        assert dev.motor()[0] == 0


@pytest.mark.parametrize("dt", [0.01, 0.004])
def test_loop_rate_follows_dt_and_counts_no_overrun(firmware_build, dt: float) -> None:
    with FilDevice(firmware_build) as dev:
        _level(dev)
        dev.set_source("standalone", telemetry_div=1)
        dev.set_params(default_params(dt=dt))  # restarts the loop at the new period
        dev.drain()
        dev.advance(16_000_000 // 4)  # 0.25 s
        tel = _telemetry(dev)
        assert abs(len(tel) - 0.25 / dt) <= 2  # the first and the last tick's frame
        assert tel[-1].overruns == 0
        assert 0 < tel[-1].cycles_loop_max < dt * 16e6


def test_overrun_while_armed_disarms(firmware_build) -> None:
    """At 1 kHz (16 000 cycles) the full Kalman loop (about 17 000 cycles, and the two IMU reads
    of 15 000 in the background) cannot keep up: counted, and once armed the first overrun
    disarms with LOOP_OVERRUN."""
    with FilDevice(firmware_build) as dev:
        _level(dev)
        dev.set_source("standalone", telemetry_div=1)
        dev.set_params(default_params(dt=1e-3))
        dev.advance(1_600_000)  # 0.1 s
        tel = _telemetry(dev)
        assert tel[-1].overruns > 10 and not tel[-1].armed
        assert dev.arm().armed  # the estimator is initialised, the IMUs answer
        dev.advance(160_000)
        assert not _telemetry(dev)[-1].armed
        assert not dev.get_state().armed
        assert (ErrorCode.LOOP_OVERRUN, 0) in _errors(dev.frames)


def test_modes_and_their_refusals(firmware_build) -> None:
    s = SensorSample(0.0, 0.0, 9.81, 0.0, 9.81, 0.0)
    with FilDevice(firmware_build) as dev:
        _level(dev)
        assert dev.sensor(s).seq == 1  # host-sensor mode at power-up
        with pytest.raises(DeviceError, match="BAD_VALUE"):  # the loop runs at 1 kHz at most
            dev.set_params(default_params(dt=5e-4))
            dev.set_source("standalone")
        dev.set_params(default_params())
        dev.set_source("standalone")
        with pytest.raises(DeviceError, match="WRONG_SOURCE"):
            dev.sensor(s)
        with pytest.raises(DeviceError, match="BAD_VALUE"):
            dev.set_params(default_params(dt=5e-4))
        dev.advance(3 * PERIOD)
        assert dev.arm().armed
        with pytest.raises(DeviceError, match="ARMED"):
            dev.set_source("host")
        dev.disarm()
        dev.set_source("host")
        assert dev.sensor(s).flags & StateFlag.INITIALIZED


def test_virtual_and_simulated_refuse_standalone_without_imus(device) -> None:
    """No IMU on the bus (the plain simavr harness, the Python model): I2C_NACK at 0x68."""
    with pytest.raises(DeviceError, match="I2C_NACK") as exc:
        device.set_source("standalone")
    assert exc.value.report.detail == 0x68
    assert device.set_source("host").flags == StateFlag(0)
    with pytest.raises(ValueError, match="telemetry_div"):
        device.set_source("host", telemetry_div=300)


def test_twi_transfers_take_the_400khz_bus_time(firmware_build) -> None:
    """Two 14-byte burst reads: 2 x (reg + SLA+R + 14 bytes) x 9 bits at 40 cycles a bit
    (simavr's own model: 16), plus the driver's work per byte."""
    cyc = {}
    for real in (True, False):
        with FilDevice(firmware_build) as dev:
            dev.twi_real_timing(real)
            _level(dev)
            dev.set_source("standalone", telemetry_div=1)
            dev.advance(3 * PERIOD)
            cyc[real] = _telemetry(dev)[-1].cycles_imu
    bits = 2 * (2 + 14) * 9
    slow, fast = TWI_CYCLES_PER_BIT[1], TWI_CYCLES_PER_BIT[0]
    assert cyc[True] - cyc[False] == pytest.approx(bits * (slow - fast), rel=0.05)
    assert bits * slow < cyc[True] < bits * slow * 1.5


def test_protocol_header_and_python_enums_agree() -> None:
    """protocol.h / config.h and poise.hardware's mirrors: frame types, error codes, lengths."""
    import re
    import struct

    from poise.hardware.framing import MsgType
    from poise.hardware.payloads import STANDALONE_DT_MIN
    from poise.hardware.standalone_payloads import TELEMETRY_FMT

    from .conftest import REPO_FIRMWARE

    text = (REPO_FIRMWARE / "src" / "protocol.h").read_text()
    defs = {k: int(v, 0) for k, v in re.findall(r"#define (\w+) (0x[0-9A-Fa-f]+|\d+)", text)}
    for m in MsgType:
        assert defs[f"MSG_{m.name}"] == m.value, m
    for e in ErrorCode:
        assert defs[f"ERR_{e.name}"] == e.value, e
    assert defs["TELEMETRY_LEN"] == struct.calcsize(TELEMETRY_FMT) == 50
    assert defs["SOURCE_LEN"] == 2
    config = (REPO_FIRMWARE / "src" / "config.h").read_text()
    dt_min = re.search(r"#define POISE_STANDALONE_DT_MIN ([0-9.e-]+)f", config)
    assert dt_min and float(dt_min.group(1)) == STANDALONE_DT_MIN
    arming_h = (REPO_FIRMWARE / "src" / "arming.h").read_text()
    for flag in StateFlag:
        assert re.search(rf"#define FLAG_{flag.name} 0x{flag.value:02X}", arming_h), flag


def test_boot_standalone_build_starts_its_loop(tmp_path) -> None:
    """make BOOT_STANDALONE=1 LOOP_HZ=250: standalone from power-up at 250 Hz (no SET_SOURCE),
    still disarmed until the host's ARM."""
    from poise.hardware import build_firmware

    from .conftest import REPO_FIRMWARE

    build = build_firmware(tmp_path, fw_dir=REPO_FIRMWARE, loop_hz=250, boot_standalone=True)
    assert "BOOT_STANDALONE=1" in (tmp_path / "options").read_text()
    with FilDevice(build) as dev:
        _level(dev)
        dev.advance(16_000_000 // 10)  # 0.1 s
        tel = _telemetry(dev)
        assert len(tel) == pytest.approx(25 / 10, abs=1)  # POISE_TELEMETRY_DIV 10 at 250 Hz
        assert tel[-1].flags & StateFlag.STANDALONE and not tel[-1].armed
        assert dev.get_params().dt == pytest.approx(1 / 250)
        assert dev.motor()[0] == 0
