"""The synthetic motion's analytic truth is self-consistent."""

from __future__ import annotations

import numpy as np
import pytest

from poise.conventions import GRAVITY
from poise.rotation import quat_conjugate, quat_multiply, quat_rotate
from poise.sim.motion import MotionSpec, synthetic_motion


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
