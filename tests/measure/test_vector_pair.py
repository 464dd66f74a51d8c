"""Full attitude: TRIAD (accelerometer + magnetometer), accelerometer only, Wahba (SVD)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from poise.errors import DegenerateInputError, InputShapeError, NonFiniteInputError
from poise.measure import (
    attitude_from_accel,
    attitude_from_accel_mag,
    attitude_from_vector_pairs,
    quaternion_between_vectors,
    roll_pitch_from_accel,
    yaw_from_accel_mag,
)
from poise.rotation import Frame, quat_distance, quat_rotate, quaternion_from_scipy
from tests.conftest import random_unit_quaternions
from tests.measure.conftest import (
    G,
    field_in_frame,
    measurements,
    random_euler,
    up_in_frame,
)

Q_TOL = 1e-9  # rad, angle between estimated and true orientation


@pytest.mark.parametrize("frame", list(Frame))
@pytest.mark.parametrize(("inclination", "declination"), [(1.15, 0.0), (-0.4, 0.6), (0.2, -2.9)])
def test_triad_recovers_orientation(frame: Frame, inclination: float, declination: float) -> None:
    rng = np.random.default_rng(61)
    # any orientation, including pitch near ±90° (TRIAD has no gimbal lock)
    euler = random_euler(rng, 400, max_pitch=np.pi / 2)
    acc, mag, rot = measurements(euler, frame, inclination, declination)
    q = attitude_from_accel_mag(acc, mag, frame=frame, declination=declination)
    assert q.shape == (400, 4)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-14)
    assert np.all(q[:, 0] >= 0)
    assert quat_distance(q, quaternion_from_scipy(rot)).max() < Q_TOL
    # the gravity direction is matched exactly
    np.testing.assert_allclose(
        quat_rotate(q, acc / G), np.broadcast_to(up_in_frame(frame), acc.shape), atol=1e-14
    )


@pytest.mark.parametrize("frame", list(Frame))
def test_triad_agrees_with_roll_pitch_heading_route(frame: Frame) -> None:
    rng = np.random.default_rng(62)
    euler = random_euler(rng, 200)
    acc, mag, _ = measurements(euler, frame, 0.9, 0.25)
    rp = roll_pitch_from_accel(acc, frame=frame)
    yaw = yaw_from_accel_mag(acc, mag, frame=frame, declination=0.25)
    route = Rotation.from_euler("ZYX", np.column_stack([yaw, rp[:, 1], rp[:, 0]]))
    q = attitude_from_accel_mag(acc, mag, frame=frame, declination=0.25)
    assert quat_distance(q, quaternion_from_scipy(route)).max() < Q_TOL


def test_triad_ignores_magnitudes_and_single_sample() -> None:
    acc, mag, rot = measurements(np.array([[0.3, -0.4, 2.0]]), Frame.ENU)
    q = attitude_from_accel_mag(acc[0] * 0.01, mag[0] * 1e6)
    assert q.shape == (4,)
    assert quat_distance(q, quaternion_from_scipy(rot)[0]) < Q_TOL


@pytest.mark.parametrize("frame", list(Frame))
def test_attitude_from_accel(frame: Frame) -> None:
    rng = np.random.default_rng(63)
    euler = random_euler(rng, 200)
    acc, _, rot = measurements(euler, frame)
    q = attitude_from_accel(acc, frame=frame, yaw=euler[:, 0])
    assert quat_distance(q, quaternion_from_scipy(rot)).max() < Q_TOL
    q0 = attitude_from_accel(acc, frame=frame)  # yaw 0
    ref0 = Rotation.from_euler("ZYX", np.column_stack([np.zeros(200), euler[:, 1:]]))
    assert quat_distance(q0, quaternion_from_scipy(ref0)).max() < Q_TOL
    np.testing.assert_allclose(
        quat_rotate(q0, acc / G), np.broadcast_to(up_in_frame(frame), acc.shape), atol=1e-14
    )


def test_wahba_exact_pairs() -> None:
    rng = np.random.default_rng(64)
    q_true = random_unit_quaternions(rng, 50)
    rot = Rotation.from_quat(q_true[:, [1, 2, 3, 0]])
    for m in (2, 3, 7):
        ref = rng.normal(size=(m, 3))
        body = np.einsum("nji,mj->nmi", rot.as_matrix(), ref) * rng.uniform(0.1, 10, (50, m, 1))
        q = attitude_from_vector_pairs(body, ref)
        assert quat_distance(q, q_true).max() < Q_TOL
    # the accelerometer + magnetometer case through the general solver
    euler = random_euler(rng, 30)
    acc, mag, rot2 = measurements(euler, Frame.NED, 1.2, 0.1)
    ref = np.stack([up_in_frame(Frame.NED), field_in_frame(1.2, 0.1, 1.0, Frame.NED)])
    q = attitude_from_vector_pairs(np.stack([acc, mag], axis=1), ref)
    assert quat_distance(q, quaternion_from_scipy(rot2)).max() < Q_TOL


def test_wahba_matches_scipy_on_noisy_weighted_pairs() -> None:
    rng = np.random.default_rng(65)
    ref = rng.normal(size=(6, 3))
    ref /= np.linalg.norm(ref, axis=1, keepdims=True)
    true = Rotation.random(random_state=rng)
    body = true.inv().apply(ref) + 0.05 * rng.normal(size=(6, 3))
    body /= np.linalg.norm(body, axis=1, keepdims=True)
    w = rng.uniform(0.2, 3.0, 6)
    q = attitude_from_vector_pairs(body, ref, w)
    expected, _ = Rotation.align_vectors(ref, body, weights=w)
    assert quat_distance(q, quaternion_from_scipy(expected)) < 1e-10
    assert q.shape == (4,)


def test_quaternion_between_vectors() -> None:
    rng = np.random.default_rng(66)
    a = rng.normal(size=(100, 3))
    b = rng.normal(size=(100, 3))
    q = quaternion_between_vectors(a, b)
    a_u = a / np.linalg.norm(a, axis=1, keepdims=True)
    b_u = b / np.linalg.norm(b, axis=1, keepdims=True)
    np.testing.assert_allclose(quat_rotate(q, a_u), b_u, atol=1e-14)
    # minimal: the angle equals the angle between the vectors, the axis is a × b
    angle = np.arccos(np.clip(np.einsum("ij,ij->i", a_u, b_u), -1, 1))
    np.testing.assert_allclose(2 * np.arctan2(np.linalg.norm(q[:, 1:], axis=1), q[:, 0]), angle)
    np.testing.assert_allclose(np.einsum("ij,ij->i", q[:, 1:], a), 0.0, atol=1e-13)
    # antiparallel and identical
    for v in ([1.0, 0, 0], [0, 0, 2.0], [0.3, -0.4, 0.5]):
        v = np.asarray(v)
        q = quaternion_between_vectors(v, -v)
        np.testing.assert_allclose(quat_rotate(q, v), -v, atol=1e-14)
        np.testing.assert_allclose(quaternion_between_vectors(v, 3 * v), [1, 0, 0, 0], atol=1e-16)


def test_bad_input() -> None:
    up = [0.0, 0.0, G]
    with pytest.raises(DegenerateInputError, match="parallel to gravity"):
        attitude_from_accel_mag(up, [0.0, 0.0, -30.0])
    with pytest.raises(DegenerateInputError, match="mag has zero norm"):
        attitude_from_accel_mag(up, [0.0, 0.0, 0.0])
    with pytest.raises(DegenerateInputError, match="acc has zero norm"):
        attitude_from_accel_mag([0.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    with pytest.raises(DegenerateInputError, match="acc has zero norm"):
        attitude_from_accel([0.0, 0.0, 0.0])
    with pytest.raises(NonFiniteInputError, match="mag holds NaN"):
        attitude_from_accel_mag(up, [np.nan, 1.0, 0.0])
    with pytest.raises(InputShapeError, match="same shape"):
        attitude_from_accel_mag(np.ones((2, 3)), np.ones((1, 3)))
    with pytest.raises(InputShapeError, match="yaw"):
        attitude_from_accel(np.ones((2, 3)), yaw=[0.0, 1.0, 2.0])
    with pytest.raises(DegenerateInputError, match="all parallel"):
        attitude_from_vector_pairs([[0, 0, 1.0], [0, 0, -2.0]], [[1.0, 0, 0], [-1.0, 0, 0]])
    with pytest.raises(DegenerateInputError, match="too few vector pairs"):
        attitude_from_vector_pairs([[0, 0, 1.0]], [[1.0, 0, 0]])
    with pytest.raises(DegenerateInputError, match="zero-norm"):
        attitude_from_vector_pairs([[0, 0, 0.0], [0, 1.0, 0]], [[1.0, 0, 0], [0, 1.0, 0]])
    with pytest.raises(DegenerateInputError, match="all parallel"):  # zero weight on one pair
        attitude_from_vector_pairs(np.eye(3)[:2], np.eye(3)[:2], weights=[1.0, 0.0])
    with pytest.raises(DegenerateInputError, match="non-negative"):
        attitude_from_vector_pairs(np.eye(3)[:2], np.eye(3)[:2], weights=[1.0, -1.0])
    with pytest.raises(InputShapeError, match="weights"):
        attitude_from_vector_pairs(np.eye(3)[:2], np.eye(3)[:2], weights=[1.0, 1.0, 1.0])
    with pytest.raises(InputShapeError, match=r"\(M, 3\)"):
        attitude_from_vector_pairs(np.ones(3), np.ones(3))
    with pytest.raises(DegenerateInputError, match="v_from has zero norm"):
        quaternion_between_vectors([0.0, 0.0, 0.0], [1.0, 0.0, 0.0])


@pytest.mark.parametrize("frame", list(Frame))
def test_euler_angles_rebuild_the_orientation_with_poise_euler(frame: Frame) -> None:
    """[yaw, pitch, roll] from the measurements, fed to poise's own Z-Y-X conversion."""
    euler_mod = pytest.importorskip("poise.rotation.euler")
    if not hasattr(euler_mod, "quaternion_from_euler"):
        pytest.skip("poise.rotation.euler.quaternion_from_euler not available yet")
    rng = np.random.default_rng(67)
    acc, mag, rot = measurements(random_euler(rng, 100), frame, 1.0, -0.4)
    rp = roll_pitch_from_accel(acc, frame=frame)
    yaw = yaw_from_accel_mag(acc, mag, frame=frame, declination=-0.4)
    q = euler_mod.quaternion_from_euler(np.column_stack([yaw, rp[:, 1], rp[:, 0]]), "ZYX")
    assert quat_distance(q, quaternion_from_scipy(rot)).max() < Q_TOL
