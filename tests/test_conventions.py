"""Pins poise's conventions (see poise.conventions and docs/conventions.md).

If one of these fails, a convention changed: that breaks every user, so it must be deliberate.
"""

from __future__ import annotations

import numpy as np

from poise.conventions import GRAVITY, QUATERNION_ORDER
from poise.rotation import (
    Frame,
    matrix_from_quaternion,
    quat_multiply,
    quat_rotate,
    quaternion_from_axis_angle,
    scipy_from_quaternion,
)

QZ90 = np.array([np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)])  # 90° about z, scalar first


def test_scalar_first_order() -> None:
    assert QUATERNION_ORDER == ("w", "x", "y", "z")
    np.testing.assert_allclose(quaternion_from_axis_angle([0, 0, 1], np.pi / 2), QZ90, atol=1e-15)


def test_matrix_of_90_deg_about_z_maps_body_to_earth() -> None:
    """R(q) of +90° about z: body x lies along Earth y; v_E = R v_B."""
    r = matrix_from_quaternion(QZ90)
    np.testing.assert_allclose(r, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(quat_rotate(QZ90, [1.0, 0, 0]), [0, 1, 0], atol=1e-15)
    # the same meaning as scipy's Rotation (active, body → Earth)
    np.testing.assert_allclose(scipy_from_quaternion(QZ90).as_matrix(), r, atol=1e-15)


def test_hamilton_product_composes_intrinsically() -> None:
    """q_a ⊗ q_b applies q_b first in the body frame: Hamilton, not JPL."""
    qz = QZ90
    qx = quaternion_from_axis_angle([1, 0, 0], np.pi / 2)
    r = matrix_from_quaternion(quat_multiply(qz, qx))
    np.testing.assert_allclose(
        r, matrix_from_quaternion(qz) @ matrix_from_quaternion(qx), atol=1e-15
    )


def test_enu_default_and_specific_force_up() -> None:
    """At rest, level, an accelerometer reads +g on the up axis (specific force)."""
    f_earth = GRAVITY * Frame.ENU.up
    np.testing.assert_allclose(f_earth, [0, 0, 9.80665])
    np.testing.assert_allclose(GRAVITY * Frame.NED.up, [0, 0, -9.80665])
