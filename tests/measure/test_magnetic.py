"""The reference magnetic field (thesis 3.6 generalised) and the measured dip angle."""

from __future__ import annotations

import numpy as np
import pytest

from poise.errors import DegenerateInputError, InputShapeError, NonFiniteInputError
from poise.measure import dip_angle, dip_angle_error, magnetic_reference
from poise.rotation import Frame, convert_vectors
from tests.measure.conftest import field_in_frame, measurements, random_euler


@pytest.mark.parametrize("frame", list(Frame))
def test_reference_matches_hand_written_field(frame: Frame) -> None:
    for inc, dec in [(0.0, 0.0), (1.2, 0.3), (-0.7, -2.0), (np.pi / 2, 1.0)]:
        np.testing.assert_allclose(
            magnetic_reference(inc, dec, 50.0, frame=frame),
            field_in_frame(inc, dec, 50.0, frame),
            atol=1e-13,
        )


def test_reference_pinned_and_thesis_form() -> None:
    # ENU: (cγ sδ, cγ cδ, −sγ)
    np.testing.assert_allclose(
        magnetic_reference(np.pi / 6, np.pi / 2), [np.cos(np.pi / 6), 0, -0.5], atol=1e-15
    )
    # thesis (3.6): (B cos γ, 0, −B sin γ) with x north, z up, δ = 0 — that is NWU
    g = 1.1
    np.testing.assert_allclose(
        magnetic_reference(g, 0.0, 2.0, frame=Frame.NWU),
        [2 * np.cos(g), 0.0, -2 * np.sin(g)],
        atol=1e-15,
    )
    # northern-hemisphere field points down: positive z in NED
    assert magnetic_reference(1.0, frame=Frame.NED)[2] > 0


def test_reference_broadcasts_and_is_consistent_across_frames() -> None:
    rng = np.random.default_rng(41)
    inc = rng.uniform(-1.5, 1.5, 30)
    dec = rng.uniform(-np.pi, np.pi, 30)
    enu = magnetic_reference(inc, dec, 3.0)
    assert enu.shape == (30, 3)
    np.testing.assert_allclose(np.linalg.norm(enu, axis=1), 3.0, rtol=1e-14)
    for frame in (Frame.NED, Frame.NWU):
        np.testing.assert_allclose(
            magnetic_reference(inc, dec, 3.0, frame=frame),
            convert_vectors(enu, Frame.ENU, frame),
            atol=1e-14,
        )
    assert magnetic_reference(0.5).shape == (3,)


@pytest.mark.parametrize("frame", list(Frame))
def test_dip_angle_recovers_inclination(frame: Frame) -> None:
    rng = np.random.default_rng(42)
    euler = random_euler(rng, 200, max_pitch=np.pi / 2)
    for inc in (-1.2, 0.0, 0.4, 1.3):
        acc, mag, _ = measurements(euler, frame, inclination=inc, declination=0.7)
        np.testing.assert_allclose(dip_angle(acc, mag), inc, atol=1e-12)
        np.testing.assert_allclose(dip_angle_error(acc, mag, inc), 0.0, atol=1e-12)


def test_dip_angle_flags_a_disturbance() -> None:
    rng = np.random.default_rng(43)
    acc, mag, _ = measurements(random_euler(rng, 10), Frame.ENU, inclination=1.1)
    disturbed = mag + np.array([0.0, 0.0, 20.0])  # a body-fixed hard-iron offset
    assert np.abs(dip_angle_error(acc, disturbed, 1.1)).max() > 0.05
    assert isinstance(dip_angle([0.0, 0.0, 1.0], [1.0, 0.0, -1.0]), float)
    assert dip_angle([0.0, 0.0, 1.0], [1.0, 0.0, -1.0]) == pytest.approx(np.pi / 4)


def test_bad_input() -> None:
    with pytest.raises(DegenerateInputError, match="mag has zero norm"):
        dip_angle([0.0, 0.0, 1.0], [0.0, 0.0, 0.0])
    with pytest.raises(DegenerateInputError, match="acc has zero norm"):
        dip_angle([0.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    with pytest.raises(InputShapeError, match="same shape"):
        dip_angle(np.ones((3, 3)), np.ones((2, 3)))
    with pytest.raises(NonFiniteInputError, match="inclination"):
        magnetic_reference(np.nan)
    with pytest.raises(NonFiniteInputError, match="mag holds NaN"):
        dip_angle([0.0, 0.0, 1.0], [np.nan, 0.0, 0.0])
    with pytest.raises(InputShapeError):
        magnetic_reference([0.1, 0.2], [0.1, 0.2, 0.3])
    with pytest.raises(InputShapeError, match="inclination"):
        dip_angle_error(np.eye(3)[:2], np.eye(3)[1:], [0.1, 0.2, 0.3])
    with pytest.raises(NonFiniteInputError, match="inclination"):
        dip_angle_error([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], np.nan)
    with pytest.raises(TypeError):
        magnetic_reference(0.1, frame="enu")  # type: ignore[arg-type]
