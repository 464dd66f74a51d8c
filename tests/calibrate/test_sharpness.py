"""Accelerometer noise against motion sharpness: the regression of thesis 5.2–5.3."""

from __future__ import annotations

import numpy as np
import pytest

from poise.calibrate import (
    fit_sharpness_model,
    gyro_bias_from_rest,
    motion_sharpness,
    sharpness_regression,
)
from poise.conventions import GRAVITY
from poise.errors import DegenerateInputError
from poise.sensors import (
    THESIS_SHARPNESS_INTERCEPT,
    THESIS_SHARPNESS_SLOPE,
    RigidBodyMotion,
    oscillation,
    simulate_imu,
    thesis_prototype_imu,
)

FS = 100.0
DEG2_PER_SI = 1.0 / (GRAVITY * np.pi / 180.0) ** 2  # (m/s²)² of acceleration → deg² of angle


def _recordings() -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
    imu = thesis_prototype_imu(1)
    # the gyro is calibrated first: its 1.0167 scale would inflate ᾱ² by 3.4 %
    gcal = np.linalg.inv(imu.gyr.matrix)
    rest = simulate_imu(RigidBodyMotion.static([1.0, 0, 0, 0], 20.0, FS), imu, seed=99)
    noise_var = gyro_bias_from_rest(rest.gyr @ gcal.T).variance
    errors, gyrs = [], []
    for k, f in enumerate((0.15, 0.3, 0.45, 0.6, 0.75, 0.9)):
        m = oscillation([1.0, 0, 0, 0], [0, 1, 0], 0.5, f, 40.0, FS)
        r = simulate_imu(m, imu, seed=k)
        # error = reading minus the noise-free reading (the sensor's deterministic model)
        errors.append(r.acc - (r.acc_true @ imu.acc.matrix.T + imu.acc.bias))
        gyrs.append(r.gyr @ gcal.T)
    return errors, gyrs, noise_var


def test_regression_recovers_the_thesis_5_3_coefficients() -> None:
    errors, gyrs, noise_var = _recordings()
    sm = sharpness_regression(errors, gyrs, 1 / FS, gyro_noise_var=noise_var)
    slope, intercept = sm.slope * DEG2_PER_SI, sm.intercept * DEG2_PER_SI
    assert abs(slope / THESIS_SHARPNESS_SLOPE - 1) < 0.1
    assert abs(intercept / THESIS_SHARPNESS_INTERCEPT - 1) < 0.1
    assert sm.r2 > 0.98 and len(sm.alpha2) == 6
    # the gyro's noise inflates ᾱ² by 2Σσ²/Δt² (3 axes × 0.71 (rad/s)²): the intercept then
    # comes out far too low
    raw = sharpness_regression(errors, gyrs, 1 / FS)
    offset = 2 * noise_var.sum() * FS**2
    np.testing.assert_allclose(raw.alpha2 - sm.alpha2, offset, rtol=1e-12)
    assert abs(raw.slope / sm.slope - 1) < 1e-9
    assert raw.intercept * DEG2_PER_SI < 0.8 * THESIS_SHARPNESS_INTERCEPT


def test_sharpness_of_a_sinusoid_and_the_thesis_normalisation() -> None:
    a, f = 0.5, 0.5
    m = oscillation([1.0, 0, 0, 0], [0, 1, 0], a, f, 20.0, 1000.0)
    w4 = (2 * np.pi * f) ** 4
    assert abs(motion_sharpness(m.gyr, 1e-3) / (a * a * w4 / 2) - 1) < 1e-3  # mean of A²ω⁴sin²
    short = motion_sharpness(m.gyr[:10000], 1e-3, normalization="thesis")
    long = motion_sharpness(m.gyr, 1e-3, normalization="thesis")
    assert abs(long / short - 0.5) < 0.01  # 1/n²: halves when the recording doubles
    with pytest.raises(ValueError, match="normalization"):
        motion_sharpness(m.gyr, 1e-3, normalization="other")


def test_degenerate_regressions() -> None:
    with pytest.raises(DegenerateInputError, match="too few recordings"):
        fit_sharpness_model([1.0], [0.1])
    with pytest.raises(DegenerateInputError, match="same motion sharpness"):
        fit_sharpness_model([2.0, 2.0, 2.0], [0.1, 0.2, 0.3])
    with pytest.raises(DegenerateInputError, match="same recordings"):
        sharpness_regression([np.zeros(10)], [], 0.01)
    fit = fit_sharpness_model([0.0, 1.0, 2.0], [1.0, 3.0, 5.0])
    assert (fit.slope, fit.intercept) == pytest.approx((2.0, 1.0))
    np.testing.assert_allclose(fit.predict([3.0]), [7.0])
