"""Rotation matrices: conversions against scipy, robustness near 180°, orthonormalisation."""

from __future__ import annotations

import numpy as np
import pytest

from poise.errors import DegenerateInputError, NotUnitQuaternionError
from poise.rotation import (
    matrix_from_quaternion,
    orthonormalize,
    quat_canonical,
    quat_distance,
    quaternion_from_axis_angle,
    quaternion_from_matrix,
    scipy_from_quaternion,
    skew,
)
from tests.conftest import random_unit_quaternions


def test_matrix_matches_scipy(rng: np.random.Generator) -> None:
    q = random_unit_quaternions(rng, 10_000)
    np.testing.assert_allclose(
        matrix_from_quaternion(q), scipy_from_quaternion(q).as_matrix(), atol=1e-12
    )


def test_round_trip(rng: np.random.Generator) -> None:
    q = random_unit_quaternions(rng, 10_000)
    back = quaternion_from_matrix(matrix_from_quaternion(q))
    assert np.all(back[:, 0] >= 0.0)
    np.testing.assert_allclose(back, quat_canonical(q), atol=1e-12)


@pytest.mark.parametrize("axis", [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1], [1, -2, 0.5]])
def test_half_turns_are_robust(axis: list[float]) -> None:
    """At 180° the trace is −1 and the naive formula divides by ~0; Shepperd's does not."""
    for ang in (np.pi, np.pi - 1e-9, np.pi - 1e-5):
        q = quaternion_from_axis_angle(axis, ang)
        back = quaternion_from_matrix(matrix_from_quaternion(q))
        assert quat_distance(back, q) < 1e-8


def test_orthonormalize_nearest_rotation(rng: np.random.Generator) -> None:
    r = matrix_from_quaternion(random_unit_quaternions(rng, 100))
    noisy = r + 1e-3 * rng.normal(size=r.shape)
    fixed = orthonormalize(noisy)
    np.testing.assert_allclose(
        fixed @ np.swapaxes(fixed, 1, 2), np.tile(np.eye(3), (100, 1, 1)), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(fixed), 1.0, atol=1e-12)
    assert np.abs(fixed - r).max() < 1e-2
    with pytest.raises(DegenerateInputError, match="reflection"):
        orthonormalize(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(DegenerateInputError, match="rank"):
        orthonormalize(np.zeros((3, 3)))


def test_checks() -> None:
    with pytest.raises(DegenerateInputError, match="not a rotation matrix"):
        quaternion_from_matrix(2.0 * np.eye(3))
    with pytest.raises(NotUnitQuaternionError):
        matrix_from_quaternion([1.0, 0.1, 0, 0])


def test_skew_is_cross_product(rng: np.random.Generator) -> None:
    a = rng.normal(size=(10, 3))
    b = rng.normal(size=(10, 3))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", skew(a), b), np.cross(a, b), atol=1e-14)


def test_out_buffer(rng: np.random.Generator) -> None:
    q = random_unit_quaternions(rng, 50)
    buf = np.empty((50, 3, 3))
    res = matrix_from_quaternion(q, out=buf)
    assert res is buf
    np.testing.assert_array_equal(buf, matrix_from_quaternion(q))
    from poise.errors import InputShapeError

    with pytest.raises(InputShapeError, match="out must be"):
        matrix_from_quaternion(q, out=np.empty((49, 3, 3)))
