"""Earth frames: the axes of ENU, NED and NWU, and conversions of vectors and orientations."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from poise.rotation import (
    Frame,
    convert_orientation,
    convert_vectors,
    frame_matrix,
    quat_distance,
    quat_rotate,
)
from tests.conftest import random_unit_quaternions


def test_axes() -> None:
    np.testing.assert_array_equal(Frame.ENU.up, [0, 0, 1])
    np.testing.assert_array_equal(Frame.NED.up, [0, 0, -1])
    np.testing.assert_array_equal(Frame.NED.north, [1, 0, 0])
    np.testing.assert_array_equal(Frame.NWU.east, [0, -1, 0])
    np.testing.assert_array_equal(Frame.NWU.north, [1, 0, 0])


def test_known_conversions() -> None:
    # a vector 1 m east, 2 m north, 3 m up
    v = np.array([1.0, 2.0, 3.0])
    np.testing.assert_array_equal(convert_vectors(v, Frame.ENU, Frame.NED), [2.0, 1.0, -3.0])
    np.testing.assert_array_equal(convert_vectors(v, Frame.ENU, Frame.NWU), [2.0, -1.0, 3.0])


@pytest.mark.parametrize(("src", "dst"), list(itertools.permutations(Frame, 2)))
def test_frame_matrices_are_rotations_and_compose(src: Frame, dst: Frame) -> None:
    c = frame_matrix(src, dst)
    np.testing.assert_allclose(c @ c.T, np.eye(3), atol=0)
    assert np.linalg.det(c) == pytest.approx(1.0)
    for mid in Frame:
        np.testing.assert_allclose(frame_matrix(mid, dst) @ frame_matrix(src, mid), c, atol=0)


@pytest.mark.parametrize(("src", "dst"), list(itertools.permutations(Frame, 2)))
def test_orientation_conversion_consistent_with_vectors(
    rng: np.random.Generator, src: Frame, dst: Frame
) -> None:
    q = random_unit_quaternions(rng, 200)
    v_body = rng.normal(size=(200, 3))
    q_dst = convert_orientation(q, src, dst)
    np.testing.assert_allclose(
        quat_rotate(q_dst, v_body), convert_vectors(quat_rotate(q, v_body), src, dst), atol=1e-12
    )
    back = convert_orientation(q_dst, dst, src)
    np.testing.assert_allclose(quat_distance(back, q), 0.0, atol=1e-7)


def test_parse() -> None:
    assert Frame.parse("NED") is Frame.NED
    assert Frame.parse(Frame.NWU) is Frame.NWU
    with pytest.raises(ValueError, match="unknown frame"):
        Frame.parse("xyz")


def test_frame_names_in_any_case() -> None:
    np.testing.assert_array_equal(frame_matrix("ENU", "Ned"), frame_matrix(Frame.ENU, Frame.NED))
    with pytest.raises(ValueError, match="xyz"):
        frame_matrix("enu", "xyz")
