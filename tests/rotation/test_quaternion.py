"""Quaternion algebra against scipy's Rotation and closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from poise.errors import (
    DegenerateInputError,
    InputShapeError,
    NonFiniteInputError,
    NotUnitQuaternionError,
)
from poise.rotation import (
    quat_canonical,
    quat_compose,
    quat_conjugate,
    quat_distance,
    quat_exp,
    quat_identity,
    quat_inverse,
    quat_log,
    quat_multiply,
    quat_norm,
    quat_normalize,
    quat_power,
    quat_rotate,
    quat_rotate_inverse,
    quat_slerp,
    quaternion_from_axis_angle,
    quaternion_from_scipy,
    scipy_from_quaternion,
)
from tests.conftest import random_unit_quaternions

ATOL = 1e-12  # double-precision algebra on unit quaternions


def test_hamilton_units() -> None:
    """i j = k, j k = i, k i = j, i² = j² = k² = ijk = −1 (thesis 2.7)."""
    one, i, j, k = np.eye(4)
    np.testing.assert_allclose(quat_multiply(i, j), k, atol=0)
    np.testing.assert_allclose(quat_multiply(j, k), i, atol=0)
    np.testing.assert_allclose(quat_multiply(k, i), j, atol=0)
    for u in (i, j, k):
        np.testing.assert_allclose(quat_multiply(u, u), -one, atol=0)
    np.testing.assert_allclose(quat_compose(i, j, k), -one, atol=0)


def test_product_matches_scipy_composition(rng: np.random.Generator) -> None:
    a = random_unit_quaternions(rng, 2000)
    b = random_unit_quaternions(rng, 2000)
    ref = quaternion_from_scipy(scipy_from_quaternion(a) * scipy_from_quaternion(b))
    got = quat_multiply(a, b)
    np.testing.assert_allclose(quat_canonical(got), quat_canonical(ref), atol=ATOL)


def test_product_broadcasts_single_against_batch(rng: np.random.Generator) -> None:
    a = random_unit_quaternions(rng, 1)[0]
    b = random_unit_quaternions(rng, 50)
    np.testing.assert_allclose(quat_multiply(a, b), [quat_multiply(a, x) for x in b], atol=0)
    assert quat_multiply(a, a).shape == (4,)


def test_conjugate_inverse_norm(rng: np.random.Generator) -> None:
    q = rng.normal(size=(100, 4)) * 3.0
    np.testing.assert_allclose(quat_multiply(q, quat_inverse(q)), quat_identity(100), atol=ATOL)
    u = quat_normalize(q)
    np.testing.assert_allclose(quat_norm(u), 1.0, atol=ATOL)
    np.testing.assert_allclose(quat_conjugate(u), quat_inverse(u), atol=ATOL)


def test_rotate_matches_scipy_and_inverse(rng: np.random.Generator) -> None:
    q = random_unit_quaternions(rng, 1000)
    v = rng.normal(size=(1000, 3))
    np.testing.assert_allclose(quat_rotate(q, v), scipy_from_quaternion(q).apply(v), atol=ATOL)
    np.testing.assert_allclose(quat_rotate_inverse(q, quat_rotate(q, v)), v, atol=ATOL)


def test_exp_log_round_trip_and_closed_form(rng: np.random.Generator) -> None:
    q = rng.normal(size=(500, 4))
    np.testing.assert_allclose(quat_exp(quat_log(q)), q, rtol=1e-12, atol=ATOL)
    # exp of the pure quaternion (0, θ/2 â) is the rotation by θ about â (thesis 2.10)
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    theta = 0.7
    np.testing.assert_allclose(
        quat_exp(np.r_[0.0, 0.5 * theta * axis]),
        np.r_[np.cos(theta / 2), np.sin(theta / 2) * axis],
        atol=ATOL,
    )
    np.testing.assert_allclose(quat_log(quat_identity()), np.zeros(4), atol=0)


def test_power_scales_angle(rng: np.random.Generator) -> None:
    axis = rng.normal(size=(200, 3))
    ang = rng.uniform(0, np.pi, 200)
    t = rng.uniform(-2, 2, 200)
    got = quat_power(quaternion_from_axis_angle(axis, ang), t)
    ref = quaternion_from_axis_angle(axis, ang * t)
    np.testing.assert_allclose(got, ref, atol=1e-12)
    # q = -1 (a 2π turn): the power is still a unit quaternion
    np.testing.assert_allclose(quat_norm(quat_power([-1.0, 0, 0, 0], 0.5)), 1.0, atol=ATOL)


def test_slerp_matches_scipy(rng: np.random.Generator) -> None:
    q = random_unit_quaternions(rng, 2)
    t = np.linspace(0, 1, 11)
    ref = Slerp([0, 1], scipy_from_quaternion(q))(t)
    got = quat_slerp(q[0], q[1], t)
    assert got.shape == (11, 4)
    np.testing.assert_allclose(quat_distance(got, quaternion_from_scipy(ref)), 0.0, atol=1e-7)
    # shortest arc: slerp towards -q1 is the same path
    np.testing.assert_allclose(
        quat_canonical(quat_slerp(q[0], -q[1], t)), quat_canonical(got), atol=ATOL
    )


def test_distance_matches_scipy_and_sign_invariance(rng: np.random.Generator) -> None:
    a = random_unit_quaternions(rng, 1000)
    b = random_unit_quaternions(rng, 1000)
    ref = (scipy_from_quaternion(a).inv() * scipy_from_quaternion(b)).magnitude()
    np.testing.assert_allclose(quat_distance(a, b), ref, atol=1e-9)
    np.testing.assert_allclose(quat_distance(a, -b), ref, atol=1e-9)
    # accurate for tiny angles, where acos(|w|) would lose all digits
    tiny = quaternion_from_axis_angle([0, 0, 1], 1e-10)
    assert quat_distance(quat_identity(), tiny) == pytest.approx(1e-10, rel=1e-6)


def test_canonical() -> None:
    q = np.array([[-0.5, 0.5, 0.5, 0.5], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, -1.0]])
    out = quat_canonical(q)
    np.testing.assert_array_equal(out, -q)
    np.testing.assert_array_equal(quat_canonical(out), out)


def test_non_commutative() -> None:
    qx = quaternion_from_axis_angle([1, 0, 0], np.pi / 2)
    qy = quaternion_from_axis_angle([0, 1, 0], np.pi / 2)
    assert quat_distance(quat_multiply(qx, qy), quat_multiply(qy, qx)) > 1.0


@pytest.mark.parametrize(
    ("func", "args"),
    [
        (quat_multiply, ([1.0, 0, 0], [1.0, 0, 0, 0])),
        (quat_normalize, (np.ones((3, 5)),)),
        (quat_rotate, ([1.0, 0, 0, 0], [1.0, 0])),
    ],
)
def test_wrong_shape_raises(func, args) -> None:  # noqa: ANN001
    with pytest.raises(InputShapeError, match="shape"):
        func(*args)


def test_bad_values_raise() -> None:
    with pytest.raises(NonFiniteInputError, match="index 1"):
        quat_normalize([[1.0, 0, 0, 0], [np.nan, 0, 0, 0]])
    with pytest.raises(DegenerateInputError, match="zero norm"):
        quat_normalize([0.0, 0, 0, 0])
    with pytest.raises(NotUnitQuaternionError, match="unit"):
        quat_rotate([2.0, 0, 0, 0], [1.0, 0, 0])
    with pytest.raises(NotUnitQuaternionError):
        quat_distance([1.0, 0, 0, 0], [1.0, 1.0, 0, 0])
    with pytest.raises(ValueError, match="different lengths"):
        quat_multiply(np.eye(4)[:2], np.eye(4)[:3])
    # input is never modified in place
    q = np.array([[2.0, 0, 0, 0]])
    quat_normalize(q)
    assert q[0, 0] == 2.0


def test_scipy_boundary_is_scalar_last() -> None:
    q = quaternion_from_axis_angle([0, 0, 1], 0.3)
    xyzw = scipy_from_quaternion(q).as_quat()
    np.testing.assert_allclose(xyzw, [0, 0, np.sin(0.15), np.cos(0.15)], atol=ATOL)
    assert isinstance(scipy_from_quaternion(q), Rotation)


def test_nonfinite_detected_even_when_sum_overflows() -> None:
    """The finite fast path (a sum) must not hide NaN/Inf, nor flag huge finite values."""
    big = np.full((3, 4), 1e308)
    quat_conjugate(big)  # finite, though the sum overflows: accepted
    big[2, 1] = np.inf
    with pytest.raises(NonFiniteInputError, match="index 2"):
        quat_conjugate(big)
    q = np.ones((4, 4))
    q[1, 0] = np.inf
    q[1, 1] = -np.inf  # inf − inf: the sum is NaN, still caught
    with pytest.raises(NonFiniteInputError, match="index 1"):
        quat_conjugate(q)
