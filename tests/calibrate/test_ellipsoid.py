"""Ellipsoid fits: accelerometer bias/scale/misalignment and magnetometer hard/soft iron."""

from __future__ import annotations

import numpy as np
import pytest

from poise.calibrate import (
    calibrate_accel_ellipsoid,
    calibrate_mag_ellipsoid,
    detect_static,
    fit_ellipsoid,
    sphere_coverage,
)
from poise.conventions import GRAVITY
from poise.errors import DegenerateInputError
from poise.sensors import (
    consumer_mems_imu,
    simulate_imu,
    six_face_rotation,
    sphere_tumble,
    static_poses,
)

FS = 100.0


def _random_quats(n: int, seed: int) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _angles(m: np.ndarray) -> np.ndarray:
    return np.array([m[1, 0], m[2, 0], m[2, 1]])


def test_accel_ellipsoid_from_static_poses_recovers_bias_scale_misalignment() -> None:
    imu = consumer_mems_imu()
    m, _ = static_poses(_random_quats(24, 0), 2.0, 1.0, FS)
    r = simulate_imu(m, imu, seed=1)
    st = detect_static(r.gyr, r.acc, FS)
    assert len(st.segments) == 24
    cal = calibrate_accel_ellipsoid(st.means(r.acc))
    np.testing.assert_allclose(cal.bias, imu.acc.bias, atol=0.01)  # m/s²
    np.testing.assert_allclose(cal.scale, imu.acc.scale, rtol=0.002)
    mis = np.rad2deg(cal.misalignment_angles - _angles(imu.acc.misalignment))
    assert np.all(np.abs(mis) < 0.1)  # degrees
    np.testing.assert_allclose(cal.misalignment, cal.misalignment * np.tri(3), atol=0)
    # the corrected means have magnitude g
    fixed = (st.means(r.acc) - cal.bias) @ cal.correction.T
    np.testing.assert_allclose(np.linalg.norm(fixed, axis=1), GRAVITY, atol=0.01)


def test_accel_ellipsoid_from_a_tumble_and_its_uncertainty() -> None:
    imu = consumer_mems_imu()
    r = simulate_imu(sphere_tumble(90.0, FS), imu, seed=2)
    cal = calibrate_accel_ellipsoid(r.acc)
    err = cal.bias - imu.acc.bias
    assert np.all(np.abs(err) < 0.01)
    assert np.all(np.abs(err) < 4 * cal.fit.center_std)  # the reported σ is honest
    np.testing.assert_allclose(cal.scale, imu.acc.scale, rtol=0.002)
    mis = np.rad2deg(cal.misalignment_angles - _angles(imu.acc.misalignment))
    assert np.all(np.abs(mis) < 0.1)
    sigma = imu.acc.white_sigma(FS)[0]
    assert abs(cal.fit.rms / sigma - 1) < 0.1  # residuals are the noise, nothing else


def test_mag_hard_and_soft_iron() -> None:
    imu = consumer_mems_imu()
    r = simulate_imu(sphere_tumble(90.0, FS), imu, seed=3)
    b = imu.field_strength
    mc = calibrate_mag_ellipsoid(r.mag, field_strength=b)
    assert np.all(np.abs(mc.hard_iron - imu.mag.bias) < 0.005 * b)
    assert mc.field_strength == b
    t_inv = np.linalg.inv(imu.mag.matrix)
    # K is fixed up to a rotation: compare KᵀK with T⁻ᵀT⁻¹
    np.testing.assert_allclose(mc.soft_iron.T @ mc.soft_iron, t_inv.T @ t_inv, atol=2e-3)
    np.testing.assert_allclose(mc.soft_iron, mc.soft_iron.T, atol=1e-12)
    assert (
        abs(
            np.linalg.norm(mc.fit.apply(r.mag_true @ imu.mag.matrix.T + imu.mag.bias), axis=1) - b
        ).max()
        < 0.01 * b
    )
    assert mc.residuals.shape == (len(r.t),) and mc.rms < 0.02 * b
    # without the field strength: volume-preserving soft iron, radius = B·det(T)^(1/3)
    free = calibrate_mag_ellipsoid(r.mag)
    assert abs(np.linalg.det(free.soft_iron) - 1) < 1e-9
    expect = b * np.linalg.det(imu.mag.matrix) ** (1 / 3)
    assert abs(free.field_strength / expect - 1) < 0.002
    np.testing.assert_allclose(free.hard_iron, mc.hard_iron, atol=1e-3 * b)


def test_coverage_measure() -> None:
    rng = np.random.default_rng(0)
    u = rng.normal(size=(20000, 3))
    assert abs(sphere_coverage(u) - 1) < 0.05
    hemi = sphere_coverage(u[u[:, 2] > 0])
    assert 0.01 < hemi < 0.05
    six = np.vstack([np.eye(3), -np.eye(3)])
    assert sphere_coverage(six) < 1e-12  # misalignment is unobservable from six poses


def test_degenerate_coverage_is_refused() -> None:
    imu = consumer_mems_imu()
    # two tumbles about fixed axes: directions span space, but two great circles do not fix
    # a quadric (the fit would put the hard iron ~6 % of the field off)
    r = simulate_imu(six_face_rotation(), imu, seed=4)
    with pytest.raises(DegenerateInputError, match="cover too little of the sphere"):
        calibrate_mag_ellipsoid(r.mag)
    with pytest.raises(DegenerateInputError, match="cross-coupling"):
        calibrate_accel_ellipsoid(r.acc)
    with pytest.raises(DegenerateInputError, match="cover too little of the sphere"):
        calibrate_accel_ellipsoid(np.vstack([np.eye(3), -np.eye(3)] * 3) * GRAVITY)
    circle = np.column_stack([np.cos(np.arange(50.0)), np.sin(np.arange(50.0)), np.zeros(50)])
    with pytest.raises(DegenerateInputError, match="cover too little of the sphere"):
        fit_ellipsoid(circle * 40 + 3)
    with pytest.raises(DegenerateInputError, match="too few samples"):
        fit_ellipsoid(np.ones((5, 3)))
