"""poise.sensors.motion: the rigid-body motion's checks and builders, and the synthetic motion's
analytic truth is self-consistent."""

from __future__ import annotations

import numpy as np
import pytest

from poise.conventions import GRAVITY
from poise.errors import InputShapeError
from poise.rotation import quat_conjugate, quat_multiply, quat_rotate
from poise.sensors.motion import (
    MotionSpec,
    RigidBodyMotion,
    motion_from_synthetic,
    synthetic_motion,
)
from poise.sim import motion as old_motion


def test_seeded_and_reproducible() -> None:
    a = synthetic_motion(MotionSpec(duration=2.0), seed=3)
    b = synthetic_motion(MotionSpec(duration=2.0), seed=3)
    c = synthetic_motion(MotionSpec(duration=2.0), seed=4)
    np.testing.assert_array_equal(a.q, b.q)
    assert np.abs(a.q - c.q).max() > 1e-3


def test_body_rate_is_the_derivative_of_the_orientation() -> None:
    """ω = 2 Im(q* ⊗ q̇), with q̇ from a central difference of the analytic orientation."""
    spec = MotionSpec(duration=5.0, rate_hz=1000.0)
    m = synthetic_motion(spec, seed=1)
    h = 1e-6
    plus = synthetic_motion(spec, seed=1, time_offset=h).q
    minus = synthetic_motion(spec, seed=1, time_offset=-h).q
    qdot = (plus - minus) / (2 * h)
    omega = 2.0 * quat_multiply(quat_conjugate(m.q), qdot)
    np.testing.assert_allclose(omega[:, 0], 0.0, atol=1e-7)
    np.testing.assert_allclose(omega[:, 1:], m.gyr, atol=1e-6)


def test_specific_force_and_field() -> None:
    m = synthetic_motion(MotionSpec(duration=3.0, translation_amplitude=0.0), seed=2)
    # without translation the accelerometer sees only gravity, +g along Earth up
    np.testing.assert_allclose(
        quat_rotate(m.q, m.acc), np.tile([0, 0, GRAVITY], (len(m.t), 1)), atol=1e-12
    )
    np.testing.assert_allclose(
        quat_rotate(m.q, m.mag), np.tile(m.mag_ref, (len(m.t), 1)), atol=1e-11
    )
    np.testing.assert_allclose(np.linalg.norm(m.mag_ref), m.spec.field_strength)


def test_pitch_bounded_and_spec_checked() -> None:
    m = synthetic_motion(MotionSpec(duration=20.0), seed=5)
    assert np.abs(m.euler[:, 1]).max() <= m.spec.pitch_amplitude + 1e-12
    with pytest.raises(ValueError, match="pitch_amplitude"):
        MotionSpec(pitch_amplitude=1.6)
    with pytest.raises(ValueError, match="positive"):
        MotionSpec(duration=0.0)
    with pytest.raises(ValueError, match="Nyquist"):
        MotionSpec(rate_hz=1.0)


def test_rigid_body_motion_from_synthetic_has_the_angular_acceleration() -> None:
    m = motion_from_synthetic(MotionSpec(duration=5.0, rate_hz=200.0), seed=3)
    num = np.gradient(m.gyr, m.t, axis=0)  # ω̇ matches a numerical derivative of ω
    np.testing.assert_allclose(m.gyr_dot[2:-2], num[2:-2], atol=2e-3)
    s = synthetic_motion(MotionSpec(duration=5.0, rate_hz=200.0), 3)
    np.testing.assert_array_equal(m.q, s.q)
    np.testing.assert_array_equal(m.acc_ref, s.lin_acc)


def test_static_and_constant_rate() -> None:
    m = RigidBodyMotion.static([2.0, 0, 0, 0], 1.0, 50.0)  # normalised
    assert len(m.t) == 50 and np.allclose(m.q, [1.0, 0, 0, 0])
    assert not m.gyr.any() and not m.gyr_dot.any() and not m.acc_ref.any()
    w = np.array([0.3, -0.2, 1.1])
    m = RigidBodyMotion.constant_rate([1.0, 0, 0, 0], w, 2.0, 500.0)
    # ω = 2 Im(q* ⊗ q̇) from a central difference of the exact orientation
    qdot = np.gradient(m.q, m.t, axis=0)
    omega = 2.0 * quat_multiply(quat_conjugate(m.q), qdot)
    np.testing.assert_allclose(omega[2:-2, 1:], np.tile(w, (len(m.t) - 4, 1)), atol=1e-5)


def test_bad_motion_is_refused() -> None:
    with pytest.raises(InputShapeError, match="increasing"):
        RigidBodyMotion(
            np.zeros(3),
            np.tile([1.0, 0, 0, 0], (3, 1)),
            np.zeros((3, 3)),
            np.zeros((3, 3)),
            np.zeros((3, 3)),
        )
    with pytest.raises(InputShapeError, match="gyr"):
        RigidBodyMotion(
            np.arange(3.0),
            np.tile([1.0, 0, 0, 0], (3, 1)),
            np.zeros((2, 3)),
            np.zeros((3, 3)),
            np.zeros((3, 3)),
        )


def test_old_import_paths_give_the_same_objects() -> None:
    """The motion moved below ``sim`` (``sensors`` must not import ``sim``); sim re-exports."""
    import poise.sensors
    import poise.sensors.motion as new

    for name in ("Motion", "MotionSpec", "synthetic_motion"):
        assert getattr(poise.sim, name) is getattr(new, name)
        assert getattr(old_motion, name) is getattr(new, name)
        assert getattr(poise.sensors, name) is getattr(new, name)
    assert poise.sensors.RigidBodyMotion is RigidBodyMotion
