"""The versioned calibration file: round trip, units, versions, and applying it to raw data."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from poise.calibrate import (
    FORMAT,
    VERSION,
    ImuCalibration,
    TriadCalibration,
    calibrate_accel_ellipsoid,
    calibrate_mag_ellipsoid,
    gyro_bias_from_rest,
)
from poise.errors import InputShapeError
from poise.sensors import RigidBodyMotion, consumer_mems_imu, simulate_imu, sphere_tumble

FS = 100.0


def _calibration() -> tuple[ImuCalibration, object]:
    imu = consumer_mems_imu()
    r = simulate_imu(sphere_tumble(90.0, FS), imu, seed=1)
    rest = simulate_imu(RigidBodyMotion.static([1.0, 0, 0, 0], 20.0, FS), imu, seed=2)
    gb = gyro_bias_from_rest(rest.gyr)
    acc = calibrate_accel_ellipsoid(r.acc)
    mag = calibrate_mag_ellipsoid(r.mag, field_strength=imu.field_strength)
    cal = ImuCalibration(
        gyr=TriadCalibration(gb.bias, np.linalg.inv(imu.gyr.matrix), "static + known scale"),
        acc=TriadCalibration(acc.bias, acc.correction, "ellipsoid", {"rms": acc.fit.rms}),
        mag=TriadCalibration(mag.hard_iron, mag.soft_iron, "ellipsoid", {"rms": mag.rms}),
        alignment={"q_ab": np.array([1.0, 0, 0, 0]), "method": "gravity", "residual_rad": 0.0},
        metadata={"device": "simulated MPU-9250", "temperature_C": np.float64(24.5)},
    )
    return cal, r


def test_round_trip_is_exact(tmp_path: Path) -> None:
    cal, r = _calibration()
    path = cal.save(tmp_path / "sub" / "calib.json")
    back = ImuCalibration.load(path)
    for name in ("gyr", "acc", "mag"):
        a, b = getattr(cal, name), getattr(back, name)
        np.testing.assert_array_equal(a.bias, b.bias)  # JSON floats round-trip exactly
        np.testing.assert_array_equal(a.matrix, b.matrix)
        assert a.method == b.method
    out_a, out_b = cal.apply(r.gyr, r.acc, r.mag), back.apply(r.gyr, r.acc, r.mag)
    for k in out_a:
        np.testing.assert_array_equal(out_a[k], out_b[k])
    assert back.metadata["device"] == "simulated MPU-9250"
    assert back.metadata["temperature_C"] == 24.5 and "poise_version" in back.metadata
    assert back.created == cal.created
    d = json.loads(path.read_text())
    assert d["format"] == FORMAT and d["version"] == VERSION
    assert {k: v["unit"] for k, v in d["sensors"].items()} == {
        "gyr": "rad/s",
        "acc": "m/s^2",
        "mag": "uT",
    }


def test_applying_it_recovers_the_truth() -> None:
    cal, r = _calibration()
    out = cal.apply(r.gyr, r.acc, r.mag)
    assert np.abs(out["acc"] - r.acc_true).max() < 0.2  # noise 0.04 m/s² per sample
    assert np.sqrt(np.mean((out["acc"] - r.acc_true) ** 2)) < 0.05
    # magnetometer: the correction is fixed up to a rotation, so compare magnitudes
    dev = np.linalg.norm(out["mag"], axis=1) - 49.0
    assert abs(dev.mean()) < 0.05 and dev.std() < 0.7  # per-sample noise 0.6 µT
    # a single sample and a missing sensor
    one = cal.acc.apply(r.acc[0])
    assert one.shape == (3,)
    partial = ImuCalibration(acc=cal.acc).apply(gyr=r.gyr, acc=r.acc)
    np.testing.assert_array_equal(partial["gyr"], r.gyr)


def test_bad_files_are_refused(tmp_path: Path) -> None:
    cal, _ = _calibration()
    d = cal.to_dict()
    with pytest.raises(ValueError, match="not a poise calibration file"):
        ImuCalibration.from_dict({**d, "format": "other"})
    with pytest.raises(ValueError, match="unsupported calibration file version 2"):
        ImuCalibration.from_dict({**d, "version": 2})
    bad = json.loads(json.dumps(d))
    bad["sensors"]["acc"]["unit"] = "g"
    with pytest.raises(ValueError, match="unit 'g'; expected 'm/s\\^2'"):
        ImuCalibration.from_dict(bad)
    bad = json.loads(json.dumps(d))
    bad["sensors"]["baro"] = bad["sensors"]["acc"]
    with pytest.raises(ValueError, match="unknown sensor 'baro'"):
        ImuCalibration.from_dict(bad)
    with pytest.raises(InputShapeError, match="bias must be"):
        TriadCalibration(np.zeros(2))
    with pytest.raises(InputShapeError, match="finite"):
        TriadCalibration(np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="sensor must be"):
        cal.with_sensor("baro", cal.acc)
