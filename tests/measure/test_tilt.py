"""Roll and pitch from the accelerometer (thesis 3.3–3.5) in ENU, NED and NWU."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from poise.errors import (
    DegenerateInputError,
    GimbalLockWarning,
    InputShapeError,
    NonFiniteInputError,
)
from poise.measure import roll_pitch_from_accel
from poise.rotation import Frame
from tests.measure.conftest import G, angle_diff, measurements, random_euler

ANGLE_TOL = 1e-12  # rad, noise-free data


@pytest.mark.parametrize("frame", list(Frame))
def test_recovers_roll_and_pitch(frame: Frame) -> None:
    rng = np.random.default_rng(31)
    euler = random_euler(rng, 500)
    acc, _, _ = measurements(euler, frame)
    rp = roll_pitch_from_accel(acc, frame=frame)
    assert rp.shape == (500, 2)
    assert angle_diff(rp[:, 0], euler[:, 2]).max() < ANGLE_TOL
    assert np.abs(rp[:, 1] - euler[:, 1]).max() < ANGLE_TOL


def test_pinned_values() -> None:
    # level: ENU/NWU read +g on z, NED reads -g on z
    np.testing.assert_allclose(roll_pitch_from_accel([0.0, 0.0, G]), [0.0, 0.0], atol=0)
    np.testing.assert_allclose(
        roll_pitch_from_accel([0.0, 0.0, -G], frame=Frame.NED), [0.0, 0.0], atol=0
    )
    # ENU: pitch θ gives f = g(−sin θ, 0, cos θ)
    np.testing.assert_allclose(roll_pitch_from_accel([-1.0, 0.0, 1.0]), [0.0, np.pi / 4])
    # NED: the same pitch gives f = g(sin θ, 0, −cos θ)
    np.testing.assert_allclose(
        roll_pitch_from_accel([1.0, 0.0, -1.0], frame=Frame.NED), [0.0, np.pi / 4]
    )
    # ENU roll 90°: body y up, reads +g on y
    np.testing.assert_allclose(roll_pitch_from_accel([0.0, G, 0.0]), [np.pi / 2, 0.0])
    # upside down in ENU: roll = π
    assert roll_pitch_from_accel([0.0, 0.0, -G])[0] == pytest.approx(np.pi)


def test_ned_needs_flipped_signs() -> None:
    """The ENU formulas (3.4)/(3.5) applied to NED data are wrong: roll off by π."""
    rng = np.random.default_rng(32)
    euler = random_euler(rng, 50, max_pitch=1.0)
    acc, _, _ = measurements(euler, Frame.NED)
    wrong = roll_pitch_from_accel(acc, frame=Frame.ENU)
    np.testing.assert_allclose(angle_diff(wrong[:, 0], euler[:, 2]), np.pi, atol=1e-9)
    np.testing.assert_allclose(wrong[:, 1], -euler[:, 1], atol=1e-12)


def test_scale_invariant_and_batch_equals_single() -> None:
    rng = np.random.default_rng(33)
    acc, _, _ = measurements(random_euler(rng, 20), Frame.ENU)
    batch = roll_pitch_from_accel(acc)
    np.testing.assert_allclose(roll_pitch_from_accel(acc * 1e-3), batch, atol=1e-15)
    for i in range(len(acc)):
        np.testing.assert_array_equal(roll_pitch_from_accel(acc[i]), batch[i])


def test_empty_batch() -> None:
    assert roll_pitch_from_accel(np.zeros((0, 3))).shape == (0, 2)


def test_gimbal_lock_warns_and_sets_roll_zero() -> None:
    with pytest.warns(GimbalLockWarning, match="pitch ±90"):
        rp = roll_pitch_from_accel([[-G, 0.0, 0.0], [0.0, 0.0, G]])
    np.testing.assert_allclose(rp, [[0.0, np.pi / 2], [0.0, 0.0]], atol=1e-15)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        roll_pitch_from_accel([-G, 1e-3, 0.0])  # close but not locked: no warning


def test_bad_input() -> None:
    with pytest.raises(InputShapeError, match=r"acc must have shape \(3,\) or \(N, 3\)"):
        roll_pitch_from_accel(np.zeros((4, 2)))
    with pytest.raises(NonFiniteInputError, match="acc holds NaN"):
        roll_pitch_from_accel([[0.0, 0.0, 1.0], [np.nan, 0.0, 1.0]])
    with pytest.raises(NonFiniteInputError):
        roll_pitch_from_accel([np.inf, 0.0, 1.0])
    with pytest.raises(DegenerateInputError, match="acc has zero norm .* index 1"):
        roll_pitch_from_accel([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    with pytest.raises(TypeError, match="Frame.parse"):
        roll_pitch_from_accel([0.0, 0.0, 1.0], frame="ned")  # type: ignore[arg-type]
