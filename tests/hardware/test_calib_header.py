"""poise calibrate's JSON into the firmware: calib.h, applied by the IMU driver to the raw
samples (checked on simulated hardware), and ``poise firmware build --calib``."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from click.testing import CliRunner

from poise.calibrate.calibfile import ImuCalibration, TriadCalibration
from poise.cli import main as cli_main
from poise.hardware import CalibTriad, DeviceError, MsgType, Telemetry, default_params
from poise.hardware.calib_header import (
    CalibHeaderError,
    calib_header,
    calibration_triads,
    twin_calibration,
    upload_calibration,
)
from poise.hardware.fil_device import FilDevice, mpu_decode, mpu_registers
from poise.sim.twin import DigitalTwin

from .conftest import REPO_FIRMWARE, needs_toolchain


def _arrays(text: str) -> dict[str, np.ndarray]:
    out = {}
    for name, body in re.findall(r"POISE_CAL_(\w+?)(?:\[3\])+ = (\{.*?\});", text):
        nums = [float(v.rstrip("f")) for v in re.findall(r"-?[0-9.]+(?:e-?\d+)?f", body)]
        out[name] = np.array(nums).reshape((3, 3) if name.endswith("MATRIX") else (3,))
    return out


def test_identity_without_calibration_and_the_committed_header() -> None:
    a = _arrays(calib_header(ImuCalibration()))
    for k in ("ACC1", "ACC2", "GYR"):
        np.testing.assert_array_equal(a[f"{k}_BIAS"], np.zeros(3))
        np.testing.assert_array_equal(a[f"{k}_MATRIX"], np.eye(3))
    committed = _arrays((REPO_FIRMWARE / "generated" / "calib.h").read_text())
    assert committed.keys() == a.keys()
    for k, v in a.items():
        np.testing.assert_array_equal(committed[k], v)


def test_values_and_the_alignment_fold_into_imu2() -> None:
    m1 = np.array([[1.02, 0.01, 0.0], [0.0, 0.98, 0.0], [0.0, -0.02, 1.01]])
    acc1 = TriadCalibration(np.array([0.1, -0.2, 0.3]), m1)
    gyr = TriadCalibration(np.array([0.0, -0.0307876, 0.0]), np.diag([1.0, 1 / 1.0167, 1.0]))
    s = math.sqrt(0.5)  # q_ab: 90 deg about y
    c1 = ImuCalibration(gyr=gyr, acc=acc1, alignment={"q_ab": [s, 0.0, s, 0.0]})
    c2 = ImuCalibration(acc=TriadCalibration(np.array([0.05, 0.0, -0.1]), np.eye(3) * 0.99))
    a = _arrays(calib_header(c1, c2, source="unit test"))
    np.testing.assert_allclose(a["ACC1_MATRIX"], m1, rtol=1e-7)
    np.testing.assert_allclose(a["ACC1_BIAS"], [0.1, -0.2, 0.3], rtol=1e-7)
    np.testing.assert_allclose(a["GYR_BIAS"], gyr.bias, rtol=1e-7)
    np.testing.assert_allclose(a["GYR_MATRIX"][1, 1], 1 / 1.0167, rtol=1e-7)
    r_y = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # R(q_ab)
    np.testing.assert_allclose(a["ACC2_MATRIX"], r_y @ (np.eye(3) * 0.99), atol=1e-7)
    np.testing.assert_allclose(a["ACC2_BIAS"], [0.05, 0.0, -0.1], rtol=1e-7)


def test_bad_calibrations_are_refused() -> None:
    sing = ImuCalibration(acc=TriadCalibration(np.zeros(3), np.diag([1.0, 1.0, 0.0])))
    with pytest.raises(CalibHeaderError, match="singular"):
        calib_header(sing)
    huge = ImuCalibration(acc=TriadCalibration(np.zeros(3), np.eye(3) * 50))
    with pytest.raises(CalibHeaderError, match="absurd"):
        calib_header(huge)
    with pytest.raises(CalibHeaderError, match="q_ab"):
        calib_header(ImuCalibration(alignment={"q_ab": [1.0, 0.0]}))


RAW1, RAW2, GYR = np.array([-1.2, 0.1, 9.5]), np.array([-0.9, 0.0, 9.8]), [0.0, 0.2, 0.0]


def _standalone_reading(dev: FilDevice) -> Telemetry:
    """Standalone mode on the raw readings RAW1, RAW2, GYR; the telemetry after 3 steps."""
    for i in (0, 1):
        dev.set_imu(i, [0.0, 0.0, 9.8], [0.0, 0.0, 0.0])
    dev.set_source("standalone", telemetry_div=1)
    dev.set_imu(0, RAW1, GYR)
    dev.set_imu(1, RAW2, GYR)
    dev.advance(3 * 160_000)
    frames = [f for f in dev.drain() if f.type == MsgType.TELEMETRY]
    dev.set_source("host")
    return Telemetry.from_payload(frames[-1].payload)


def _check_calibrated(tel: Telemetry, c1: ImuCalibration | None, c2: ImuCalibration | None):
    """The firmware's (5.5) angle and rate are those of calibrated = M (raw - b)."""
    mu = default_params().mu
    q1, g1 = mpu_decode(mpu_registers(RAW1, GYR))
    q2, _ = mpu_decode(mpu_registers(RAW2, GYR))
    if c1 is not None and c2 is not None:
        q1, q2, g1 = c1.acc.apply(q1), c2.acc.apply(q2), c1.gyr.apply(g1)
    g = (q1 - mu * q2) / (1 - mu)
    assert tel.theta_acc == pytest.approx(math.atan2(-g[0], g[2]), abs=3e-6)
    assert tel.rate + tel.bias == pytest.approx(g1[1], abs=1e-6)  # the gyro, calibrated


@needs_toolchain
def test_driver_applies_the_header_to_raw_samples(firmware_build, fil_build) -> None:
    """The same raw registers give the identity build and the twin-calibrated build each the
    angle of its own calibration: calibrated = M (raw - b), then (5.5)."""
    cal1, cal2 = twin_calibration(DigitalTwin())
    for build, c1, c2 in ((firmware_build, None, None), (fil_build, cal1, cal2)):
        with FilDevice(build) as dev:
            tel = _standalone_reading(dev)
        _check_calibrated(tel, c1, c2)
        assert tel.theta_acc != pytest.approx(0.0)


@needs_toolchain
def test_calibration_over_the_link_is_kept_in_eeprom(firmware_build) -> None:
    """SET_CALIB on the identity build: applied, kept over a power cycle (EEPROM + CRC); a
    corrupted record falls back to calib.h; CLEAR_CALIB goes back too."""
    cal1, cal2 = twin_calibration(DigitalTwin())
    identity = (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    with FilDevice(firmware_build) as dev:
        dev.advance(16_000)
        assert not dev.get_calib(0).from_eeprom
        stored = upload_calibration(dev, cal1, cal2)
        assert all(t.from_eeprom for t in stored) and [t.triad for t in stored] == [0, 1, 2]
        np.testing.assert_allclose(stored[2].bias, cal1.gyr.bias, rtol=1e-6)
        np.testing.assert_allclose(np.reshape(stored[1].matrix, (3, 3)), cal2.acc.matrix, 1e-6)
        _check_calibrated(_standalone_reading(dev), cal1, cal2)
        dev.power_cycle()
        dev.advance(16_000)
        assert dev.get_calib(1) == stored[1]  # from the EEPROM record
        _check_calibrated(_standalone_reading(dev), cal1, cal2)
        dev.eeprom(40, dev.eeprom(40) ^ 0x01)  # one flipped bit in the record
        dev.power_cycle()
        dev.advance(16_000)
        back = dev.get_calib(2)
        assert not back.from_eeprom and (back.bias, back.matrix) == identity
        _check_calibrated(_standalone_reading(dev), None, None)
        upload_calibration(dev, cal1, cal2)
        dev.clear_calib()
        assert not dev.get_calib(0).from_eeprom
        dev.power_cycle()
        dev.advance(16_000)
        assert not dev.get_calib(0).from_eeprom
        # refusals: a value out of range, a bad index, standalone mode, armed
        with pytest.raises(DeviceError, match="BAD_VALUE"):
            dev.set_calib(CalibTriad(0, (0.0, 0.0, 0.0), (50.0,) + identity[1][1:]))
        with pytest.raises(DeviceError, match="BAD_VALUE"):
            dev.get_calib(3)
        for i in (0, 1):
            dev.set_imu(i, [0.0, 0.0, 9.8], [0.0, 0.0, 0.0])
        dev.set_source("standalone")
        with pytest.raises(DeviceError, match="WRONG_SOURCE"):
            dev.set_calib(stored[0])
        dev.advance(3 * 160_000)
        dev.arm()
        with pytest.raises(DeviceError, match="ARMED"):
            dev.set_calib(stored[0])


def test_calibration_triads_match_the_header() -> None:
    cal1, cal2 = twin_calibration(DigitalTwin())
    a = _arrays(calib_header(cal1, cal2))
    t = calibration_triads(cal1, cal2)
    for tri, name in zip(t, ("ACC1", "ACC2", "GYR"), strict=True):
        np.testing.assert_allclose(tri.bias, a[f"{name}_BIAS"], rtol=1e-6)
        np.testing.assert_allclose(np.reshape(tri.matrix, (3, 3)), a[f"{name}_MATRIX"], 1e-6)


@needs_toolchain
def test_cli_build_with_calib(tmp_path) -> None:
    cal1, cal2 = twin_calibration(DigitalTwin())
    f1, f2 = cal1.save(tmp_path / "imu1.json"), cal2.save(tmp_path / "imu2.json")
    out = tmp_path / "build"
    res = CliRunner().invoke(
        cli_main, ["firmware", "build", "--out", str(out), "--calib", str(f1), "--calib2", str(f2)]
    )
    assert res.exit_code == 0, res.output
    assert "calibration:" in res.output and "imu1.json" in res.output
    header = (out / "calib" / "calib.h").read_text()
    assert "imu1.json and imu2.json" in header
    np.testing.assert_allclose(_arrays(header)["GYR_BIAS"], cal1.gyr.bias, rtol=1e-6)
    assert (out / "poise.elf").is_file() and (out / "libpoise-fil.so").is_file()
    assert "CALIB_DIR=" + str((out / "calib").resolve()) in (out / "options").read_text()
    bad = CliRunner().invoke(cli_main, ["firmware", "build", "--calib2", str(f2)])
    assert bad.exit_code == 2 and "--calib2 needs --calib" in bad.output
