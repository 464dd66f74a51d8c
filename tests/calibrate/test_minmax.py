"""Accelerometer min/max: recovery, and the thesis's Tables 1 and 2 from the preset."""

from __future__ import annotations

import numpy as np
import pytest

from poise.calibrate import accel_minmax
from poise.conventions import GRAVITY
from poise.errors import DegenerateInputError
from poise.sensors import (
    THESIS_ACCEL_TABLES,
    constant_rate_turn,
    consumer_mems_imu,
    simulate_imu,
    six_face_rotation,
    thesis_accel_table,
    thesis_prototype_imu,
)

SLOW = np.deg2rad(5.0)  # "rotating slowly": 5 °/s, a 144 s tumble at 100 Hz


@pytest.mark.parametrize("which", [1, 2])
def test_thesis_preset_reproduces_tables(which: int) -> None:
    r = simulate_imu(six_face_rotation(100.0, SLOW), thesis_prototype_imu(which), seed=20 + which)
    res = accel_minmax(r.acc)
    table = THESIS_ACCEL_TABLES[which]
    scale_true, bias_true = thesis_accel_table(which)
    # the procedure's own uncertainty at this speed and noise (σ_acc = 0.065 m/s²)
    assert np.all(res.zero_state_error_std < 0.004)
    for i, ax in enumerate("xyz"):
        pos, neg, zse, scale = table[ax]
        assert abs(res.positive[i] - pos) < 0.02
        assert abs(res.negative[i] - neg) < 0.02
        err = abs(res.zero_state_error[i] - bias_true[i])
        assert err < 0.01 and err < 4 * res.zero_state_error_std[i]
        assert abs(res.scale[i] - scale_true[i]) < 0.001
        if not (which == 2 and ax in "xz"):  # the table's inconsistent cells (see presets)
            assert abs(res.zero_state_error[i] - zse) < 0.015  # printed to 2 decimals
            assert abs(res.scale[i] - scale) < 0.006
    assert res.passes[2, 0] >= 2 and res.passes[2, 1] == 2  # z: up 3×, down 2× in the tumble
    text = res.format_table(f"Acc {which}")
    lines = text.splitlines()
    assert "Zero state error (m/s^2)" in lines[0] and lines[3].startswith("Z axis")
    assert f"{res.zero_state_error[1]:.2f}" in lines[2]


def test_consumer_preset_recovery_and_honest_uncertainty() -> None:
    imu = consumer_mems_imu()
    r = simulate_imu(six_face_rotation(100.0, np.deg2rad(10.0)), imu, seed=3)
    res = accel_minmax(r.acc)
    # misalignment moves the extremes by g(1 − cos α) ≈ 2e-4 m/s²: negligible here
    np.testing.assert_allclose(res.zero_state_error, imu.acc.bias, atol=0.01)
    np.testing.assert_allclose(res.scale, imu.acc.scale, rtol=0.002)
    z = (res.zero_state_error - imu.acc.bias) / res.zero_state_error_std
    assert np.all(np.abs(z) < 4)


def test_plain_maximum_is_biased_by_noise() -> None:
    r = simulate_imu(six_face_rotation(), thesis_prototype_imu(1), seed=4)
    plain = accel_minmax(r.acc, smooth=1, refine=False)
    fitted = accel_minmax(r.acc)
    scale_true, _ = thesis_accel_table(1)
    # raw extremes (the thesis's own procedure) spread outwards by ≈ 3σ of the noise
    assert np.all(plain.scale - scale_true > 0.01)
    assert np.all(np.abs(fitted.scale - scale_true) < 0.003)


def test_minmax_needs_every_axis_up_and_down() -> None:
    m = constant_rate_turn([1.0, 0, 0, 0], [1, 0, 0], np.deg2rad(20), 18.0, 100.0)
    r = simulate_imu(m, thesis_prototype_imu(1), seed=0)
    with pytest.raises(DegenerateInputError, match="axis x never pointed straight up"):
        accel_minmax(r.acc)
    with pytest.raises(DegenerateInputError, match="too few poses"):
        accel_minmax(np.zeros((3, 3)))


def test_six_static_pose_means() -> None:
    s, b = np.array([1.02, 0.99, 1.01]), np.array([0.1, -0.2, 0.05])
    means = np.vstack([np.diag(s * GRAVITY), -np.diag(s * GRAVITY)]) + b
    res = accel_minmax(means, smooth=1)
    np.testing.assert_allclose(res.scale, s, atol=1e-12)
    np.testing.assert_allclose(res.zero_state_error, b, atol=1e-12)
    np.testing.assert_allclose(res.steady, b / s, atol=1e-12)
    assert np.isnan(res.positive_std).all()
    with pytest.raises(DegenerateInputError, match="axis z never pointed straight down"):
        accel_minmax(np.vstack([means[:5], means[:2]]), smooth=1)
