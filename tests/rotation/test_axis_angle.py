"""Axis–angle and rotation vectors against scipy, including the small-angle series."""

from __future__ import annotations

import numpy as np
import pytest

from poise.errors import DegenerateInputError
from poise.rotation import (
    axis_angle_from_quaternion,
    quat_canonical,
    quaternion_from_axis_angle,
    quaternion_from_rotvec,
    quaternion_from_scipy,
    rotvec_from_quaternion,
    scipy_from_quaternion,
    wxyz_from_xyzw,
    xyzw_from_wxyz,
)
from tests.conftest import random_unit_quaternions


def test_rotvec_matches_scipy(rng: np.random.Generator) -> None:
    q = random_unit_quaternions(rng, 5000)
    np.testing.assert_allclose(
        rotvec_from_quaternion(q), scipy_from_quaternion(q).as_rotvec(), atol=1e-12
    )
    r = rng.normal(size=(5000, 3))
    from scipy.spatial.transform import Rotation

    np.testing.assert_allclose(
        quat_canonical(quaternion_from_rotvec(r)),
        quat_canonical(quaternion_from_scipy(Rotation.from_rotvec(r))),
        atol=1e-12,
    )


@pytest.mark.parametrize("scale", [0.0, 1e-12, 1e-9, 1e-7, 1e-4])
def test_small_angles_exact(scale: float) -> None:
    r = scale * np.array([0.3, -0.4, 1.2])
    q = quaternion_from_rotvec(r)
    th = np.linalg.norm(r)
    expected = np.r_[np.cos(th / 2), (np.sin(th / 2) / th if th else 0.5) * r]
    np.testing.assert_allclose(q, expected, rtol=1e-15, atol=1e-300)
    np.testing.assert_allclose(rotvec_from_quaternion(q), r, rtol=1e-12, atol=1e-300)


def test_axis_angle_round_trip(rng: np.random.Generator) -> None:
    axis = rng.normal(size=(100, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    ang = rng.uniform(0, np.pi, 100)
    a2, g2 = axis_angle_from_quaternion(quaternion_from_axis_angle(axis, ang))
    np.testing.assert_allclose(a2, axis, atol=1e-10)
    np.testing.assert_allclose(g2, ang, atol=1e-12)
    ax0, ang0 = axis_angle_from_quaternion([1.0, 0, 0, 0])
    assert ang0 == 0.0 and np.linalg.norm(ax0) == 1.0
    with pytest.raises(DegenerateInputError, match="zero length"):
        quaternion_from_axis_angle([0.0, 0, 0], 1.0)


def test_scalar_order_swaps() -> None:
    q = np.array([1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(xyzw_from_wxyz(q), [2.0, 3.0, 4.0, 1.0])
    np.testing.assert_array_equal(wxyz_from_xyzw(xyzw_from_wxyz(q)), q)
