"""Tests for poise.sensors.presets: the thesis figures and the datasheet figures."""

from __future__ import annotations

import numpy as np
import pytest

from poise.conventions import GRAVITY
from poise.sensors import (
    THESIS_ACCEL_TABLES,
    RigidBodyMotion,
    consumer_mems_imu,
    simulate_imu,
    thesis_accel_table,
    thesis_prototype_imu,
)


@pytest.mark.parametrize("which", [1, 2])
def test_table_rows_follow_pos_neg_formulas(which: int) -> None:
    """The tables' derived columns are (pos+neg)/2 and (pos−neg)/(2g) to the printed two
    decimals (±0.005; the thesis rounds halves inconsistently) — except three cells."""
    mismatches = []
    for ax, (pos, neg, zse, scale) in THESIS_ACCEL_TABLES[which].items():
        if abs((pos + neg) / 2 - zse) > 0.005 + 1e-9:
            mismatches.append((ax, "zero"))
        if abs((pos - neg) / (2 * GRAVITY) - scale) > 0.005 + 1e-9:
            mismatches.append((ax, "scale"))
    expected = [] if which == 1 else [("x", "zero"), ("x", "scale"), ("z", "scale")]
    assert mismatches == expected


def test_table2_z_scale_decision() -> None:
    scale, bias = thesis_accel_table(2)
    assert abs(scale[2] - 0.9978) < 1e-4  # the "9.99" slip, from the table's own columns
    np.testing.assert_allclose(bias, [-0.145, -0.13, -0.135], atol=1e-12)
    with pytest.raises(ValueError, match="1 or 2"):
        thesis_accel_table(3)


def test_thesis_gyro_at_rest_statistics() -> None:
    imu = thesis_prototype_imu(1)
    r = simulate_imu(RigidBodyMotion.static([1.0, 0, 0, 0], 200.0, 100.0), imu, seed=2)
    g = np.rad2deg(r.gyr)
    assert abs(g[:, 1].mean() - (-1.764)) < 0.005
    assert abs(g.var(axis=0, ddof=1)[1] / 0.1166 - 1) < 0.02
    np.testing.assert_allclose(imu.gyr.scale, [1.0, 91.5 / 90, 1.0])


def test_thesis_accel_noise_at_rest_is_5_3_intercept() -> None:
    imu = thesis_prototype_imu(1)
    r = simulate_imu(RigidBodyMotion.static([1.0, 0, 0, 0], 200.0, 100.0), imu, seed=3)
    var = r.acc.var(axis=0).mean()
    np.testing.assert_allclose(var, 0.1442 * (GRAVITY * np.pi / 180) ** 2, rtol=0.03)


def test_consumer_preset_datasheet_figures() -> None:
    imu = consumer_mems_imu(gyro_range_deg_s=250, accel_range_g=2)
    assert np.isclose(imu.gyr.noise_density[0], np.deg2rad(0.005))
    assert np.isclose(imu.acc.noise_density[0], 400e-6 * GRAVITY)
    assert np.isclose(imu.gyr.quantization, np.deg2rad(500) / 65536)
    assert np.isclose(imu.acc.range, 2 * GRAVITY)
    # saturation: a 300 °/s spin reads ±250 °/s
    m = RigidBodyMotion.constant_rate([1.0, 0, 0, 0], [0, 0, np.deg2rad(300)], 0.2, 100.0)
    r = simulate_imu(m, imu, seed=0)
    assert np.isclose(np.rad2deg(r.gyr[:, 2]).max(), 250.0)
    with pytest.raises(ValueError, match="gyro_range"):
        consumer_mems_imu(gyro_range_deg_s=300)
