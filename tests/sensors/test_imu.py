"""Tests for poise.sensors.imu: specific force at a lever arm, field, timing, mounting."""

from __future__ import annotations

import numpy as np

from poise.conventions import GRAVITY
from poise.rotation import quat_rotate, quaternion_from_euler
from poise.sensors import (
    ImuModel,
    MotionSpec,
    RigidBodyMotion,
    TriadErrorModel,
    motion_from_synthetic,
    oscillation,
    simulate_imu,
    specific_force_at,
    synthetic_motion,
)


def test_at_rest_up_axis_reads_plus_g() -> None:
    m = RigidBodyMotion.static([1.0, 0, 0, 0], 1.0, 50.0)
    r = simulate_imu(m, ImuModel(rate_hz=50.0))
    np.testing.assert_allclose(r.acc, np.tile([0, 0, GRAVITY], (50, 1)), atol=1e-12)
    np.testing.assert_allclose(r.gyr, 0.0, atol=0)


def test_centripetal_and_tangential_terms() -> None:
    # pendulum about body y: θ = A sin(wt); point at r = (0, 0, -d) (below the pivot)
    a, f, d = 0.4, 1.0, 0.2
    m = oscillation([1.0, 0, 0, 0], [0, 1, 0], a, f, 2.0, 200.0)
    fb = specific_force_at(m, [0, 0, -d])
    w = m.gyr[:, 1]
    wd = m.gyr_dot[:, 1]
    th = a * np.sin(2 * np.pi * f * m.t)
    # closed form in body axes: gravity Rᵀ g up + ω̇ × r + ω × (ω × r)
    expect_x = -GRAVITY * np.sin(th) - wd * d
    expect_z = GRAVITY * np.cos(th) + w**2 * d
    np.testing.assert_allclose(fb[:, 0], expect_x, atol=1e-9)
    np.testing.assert_allclose(fb[:, 2], expect_z, atol=1e-9)
    np.testing.assert_allclose(fb[:, 1], 0.0, atol=1e-12)


def test_imu_at_the_reference_point_reads_the_synthetic_motion() -> None:
    m = motion_from_synthetic(MotionSpec(duration=5.0, rate_hz=200.0), seed=3)
    r = simulate_imu(m, ImuModel(rate_hz=200.0))
    # at zero lever arm the IMU reads the synthetic motion's own specific force
    s = synthetic_motion(MotionSpec(duration=5.0, rate_hz=200.0), 3)
    np.testing.assert_allclose(r.acc, s.acc, atol=1e-10)
    np.testing.assert_allclose(r.mag, s.mag, atol=1e-10)
    np.testing.assert_allclose(r.gyr, s.gyr, atol=0)


def test_mounting_rotation_and_field() -> None:
    qm = quaternion_from_euler([0.3, 0.2, -0.4], "ZYX")
    m = RigidBodyMotion.static([1.0, 0, 0, 0], 0.5, 20.0)
    r = simulate_imu(m, ImuModel(rate_hz=20.0, q_mount=qm, inclination=1.0, declination=0.1))
    # the sensor's readings rotated by its true orientation give the Earth-frame vectors
    np.testing.assert_allclose(quat_rotate(r.q_true, r.acc), [[0, 0, GRAVITY]] * 10, atol=1e-12)
    b = quat_rotate(r.q_true, r.mag)[0]
    assert np.isclose(np.linalg.norm(b), 49.0)
    assert np.isclose(np.arcsin(-b[2] / 49.0), 1.0)


def test_resampling_and_jitter_are_seeded() -> None:
    m = motion_from_synthetic(MotionSpec(duration=3.0, rate_hz=400.0), seed=1)
    imu = ImuModel(rate_hz=100.0, jitter_s=1e-3, gyr=TriadErrorModel(noise_density=0.01))
    a, b = simulate_imu(m, imu, seed=4), simulate_imu(m, imu, seed=4)
    np.testing.assert_array_equal(a.gyr, b.gyr)
    assert len(a.t) == 300 and np.allclose(np.diff(a.t), 0.01)
    # without jitter, resampled truth equals the motion at those instants
    r = simulate_imu(m, ImuModel(rate_hz=100.0), seed=0)
    np.testing.assert_allclose(r.gyr_true, m.gyr[::4][: len(r.t)], atol=1e-12)
    # jitter perturbs the truth by about ω̇·δ
    assert 0 < np.abs(a.gyr_true - r.gyr_true).max() < 0.05
