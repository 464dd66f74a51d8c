"""Tilt-compensated yaw and heading (thesis 3.6–3.10, sign slips corrected) in every frame."""

from __future__ import annotations

import numpy as np
import pytest

from poise.errors import DegenerateInputError, InputShapeError, NonFiniteInputError
from poise.measure import (
    heading_from_accel_mag,
    heading_from_yaw,
    roll_pitch_from_accel,
    yaw_from_accel_mag,
    yaw_from_heading,
    yaw_from_mag,
)
from poise.rotation import Frame
from tests.measure.conftest import G, angle_diff, measurements, random_euler, up_in_frame

YAW_TOL = 1e-10  # rad, noise-free data away from pitch ±90°


def _true_heading(rot, frame: Frame) -> np.ndarray:
    """Azimuth of the body x axis from true north, clockwise — from geometry alone."""
    x_e = rot.as_matrix()[:, :, 0]  # body x in the Earth frame
    enu_rows = {
        Frame.ENU: (np.array([1.0, 0, 0]), np.array([0, 1.0, 0])),
        Frame.NED: (np.array([0, 1.0, 0]), np.array([1.0, 0, 0])),
        Frame.NWU: (np.array([0, -1.0, 0]), np.array([1.0, 0, 0])),
    }
    east, north = enu_rows[frame]
    return np.mod(np.arctan2(x_e @ east, x_e @ north), 2 * np.pi)


@pytest.mark.parametrize("frame", list(Frame))
@pytest.mark.parametrize(("inclination", "declination"), [(1.15, 0.0), (-0.6, 0.35), (0.0, -2.4)])
def test_yaw_recovers_true_yaw(frame: Frame, inclination: float, declination: float) -> None:
    rng = np.random.default_rng(51)
    euler = random_euler(rng, 400)
    acc, mag, _ = measurements(euler, frame, inclination, declination)
    yaw = yaw_from_accel_mag(acc, mag, frame=frame, declination=declination)
    assert angle_diff(yaw, euler[:, 0]).max() < YAW_TOL
    assert np.all((yaw > -np.pi) & (yaw <= np.pi))
    # the two-step route gives the same
    rp = roll_pitch_from_accel(acc, frame=frame)
    np.testing.assert_array_equal(yaw_from_mag(mag, rp, frame=frame, declination=declination), yaw)


@pytest.mark.parametrize("frame", list(Frame))
def test_heading_is_the_compass_azimuth(frame: Frame) -> None:
    rng = np.random.default_rng(52)
    euler = random_euler(rng, 300)
    decl = rng.uniform(-0.5, 0.5, 300)  # per-sample declination
    acc = np.empty((300, 3))
    mag = np.empty((300, 3))
    for i in range(300):
        a, m, _ = measurements(euler[i : i + 1], frame, 1.0, decl[i])
        acc[i], mag[i] = a[0], m[0]
    _, _, rot = measurements(euler, frame)
    ref = _true_heading(rot, frame)
    heading = heading_from_accel_mag(acc, mag, declination=decl)
    assert angle_diff(heading, ref).max() < YAW_TOL
    assert np.all((heading >= 0) & (heading < 2 * np.pi))
    # heading from the frame's yaw
    yaw = yaw_from_accel_mag(acc, mag, frame=frame, declination=decl)
    assert angle_diff(heading_from_yaw(yaw, frame=frame), ref).max() < YAW_TOL
    # magnetic heading = true heading − declination
    magnetic = heading_from_accel_mag(acc, mag)
    assert angle_diff(magnetic, ref - decl).max() < YAW_TOL


def test_inclination_does_not_change_yaw() -> None:
    rng = np.random.default_rng(53)
    euler = random_euler(rng, 50)
    yaws = []
    for inc in (-1.3, 0.0, 0.8, 1.4):
        acc, mag, _ = measurements(euler, Frame.ENU, inclination=inc)
        yaws.append(yaw_from_accel_mag(acc, mag))
    for y in yaws[1:]:
        assert angle_diff(y, yaws[0]).max() < YAW_TOL


def test_yaw_heading_conversions_pinned() -> None:
    # body x pointing East: ENU yaw 0, NED yaw π/2, NWU yaw −π/2; heading π/2 in all
    assert heading_from_yaw(0.0, frame=Frame.ENU) == pytest.approx(np.pi / 2)
    assert heading_from_yaw(np.pi / 2, frame=Frame.NED) == pytest.approx(np.pi / 2)
    assert heading_from_yaw(-np.pi / 2, frame=Frame.NWU) == pytest.approx(np.pi / 2)
    # body x pointing North: ENU yaw π/2 → heading 0 (not 2π)
    assert heading_from_yaw(np.pi / 2, frame=Frame.ENU) == 0.0
    assert heading_from_yaw(-1e-17, frame=Frame.NED) == 0.0  # wraps into [0, 2π)
    rng = np.random.default_rng(54)
    yaw = rng.uniform(-np.pi, np.pi, 100)
    for frame in Frame:
        back = yaw_from_heading(heading_from_yaw(yaw, frame=frame), frame=frame)
        np.testing.assert_allclose(back, yaw, atol=1e-14)
        assert yaw_from_heading(heading_from_yaw(yaw, frame=frame), frame=frame).shape == (100,)


def test_thesis_literal_3_10_is_wrong() -> None:
    """(3.10) prints atan2(cφ m_y + sφ m_z, h_x); the correct numerator is sφ m_z − cφ m_y."""
    rng = np.random.default_rng(55)
    euler = random_euler(rng, 200, max_pitch=1.0)
    acc, mag, _ = measurements(euler, Frame.NWU, inclination=1.1)  # thesis field (3.6): NWU
    roll, pitch = euler[:, 2], euler[:, 1]
    mx, my, mz = mag.T
    hx = np.cos(pitch) * mx + np.sin(pitch) * (np.sin(roll) * my + np.cos(roll) * mz)
    literal = np.arctan2(np.cos(roll) * my + np.sin(roll) * mz, hx)
    corrected = np.arctan2(np.sin(roll) * mz - np.cos(roll) * my, hx)
    assert angle_diff(corrected, euler[:, 0]).max() < YAW_TOL
    assert np.median(angle_diff(literal, euler[:, 0])) > 0.3
    np.testing.assert_allclose(
        yaw_from_accel_mag(acc, mag, frame=Frame.NWU), corrected, atol=YAW_TOL
    )


def test_single_sample_returns_float() -> None:
    acc, mag, _ = measurements(np.array([[0.4, 0.1, -0.2]]), Frame.ENU)
    y = yaw_from_accel_mag(acc[0], mag[0])
    assert isinstance(y, float)
    assert y == pytest.approx(0.4, abs=YAW_TOL)
    assert isinstance(heading_from_accel_mag(acc[0], mag[0]), float)


def test_bad_input() -> None:
    up = G * up_in_frame(Frame.ENU)
    with pytest.raises(DegenerateInputError, match="parallel to gravity"):
        yaw_from_accel_mag(up, [0.0, 0.0, -40.0])
    with pytest.raises(DegenerateInputError, match="parallel to gravity"):
        heading_from_accel_mag(up, [0.0, 0.0, 40.0])
    with pytest.raises(DegenerateInputError, match="mag has zero norm"):
        yaw_from_accel_mag(up, [0.0, 0.0, 0.0])
    with pytest.raises(DegenerateInputError, match="acc has zero norm"):
        yaw_from_accel_mag([0.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    with pytest.raises(InputShapeError, match="same shape"):
        yaw_from_accel_mag(np.ones((2, 3)), np.ones((3, 3)))
    with pytest.raises(InputShapeError, match="same number of samples"):
        yaw_from_mag(np.ones((2, 3)), np.zeros((3, 2)))
    with pytest.raises(InputShapeError, match="declination"):
        yaw_from_accel_mag(np.ones((2, 3)), np.eye(3)[:2], declination=[0.1, 0.2, 0.3])
    with pytest.raises(NonFiniteInputError, match="declination"):
        yaw_from_accel_mag(up, [1.0, 0.0, 0.0], declination=np.nan)
    with pytest.raises(NonFiniteInputError, match="mag holds NaN"):
        yaw_from_accel_mag(up, [np.nan, 0.0, 0.0])
    with pytest.raises(NonFiniteInputError, match="yaw"):
        heading_from_yaw(np.inf)
