"""Alignment of two sensors' frames from common gravity (or rate) measurements (thesis 5.2)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from poise.errors import DegenerateInputError, InputShapeError, NonFiniteInputError
from poise.measure import align_sensor_frames, align_single_pose
from poise.rotation import quat_distance, quat_rotate, quaternion_from_scipy
from tests.measure.conftest import G

Q_TOL = 1e-12  # rad, noise-free poses


def _poses(rng: np.random.Generator, q_ab: Rotation, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Gravity in sensor A for m random static poses, and the same vectors in sensor B."""
    acc_a = Rotation.random(m, random_state=rng).inv().apply([0.0, 0.0, G])
    acc_b = q_ab.inv().apply(acc_a)  # v_A = q_ab v_B
    return acc_a, acc_b


@pytest.mark.parametrize("m", [2, 3, 10])
def test_recovers_known_rotation(m: int) -> None:
    rng = np.random.default_rng(81)
    for _ in range(20):
        truth = Rotation.random(random_state=rng)
        acc_a, acc_b = _poses(rng, truth, m)
        res = align_sensor_frames(acc_a, acc_b)
        assert quat_distance(res.q_ab, quaternion_from_scipy(truth)) < Q_TOL
        assert res.residual < 1e-12
        assert res.residuals.shape == (m,)
        np.testing.assert_allclose(quat_rotate(res.q_ab, acc_b), acc_a, atol=1e-12)


def test_gyro_rates_while_moving_work_too() -> None:
    rng = np.random.default_rng(82)
    truth = Rotation.random(random_state=rng)
    w_a = rng.normal(size=(200, 3))
    w_b = truth.inv().apply(w_a)
    res = align_sensor_frames(w_a, w_b)
    assert quat_distance(res.q_ab, quaternion_from_scipy(truth)) < Q_TOL


def test_noisy_poses_match_scipy_and_report_residual() -> None:
    rng = np.random.default_rng(83)
    truth = Rotation.random(random_state=rng)
    acc_a, acc_b = _poses(rng, truth, 6)
    acc_b = acc_b + 0.02 * rng.normal(size=acc_b.shape)
    w = rng.uniform(0.5, 2.0, 6)
    res = align_sensor_frames(acc_a, acc_b, weights=w)
    a_u = acc_a / np.linalg.norm(acc_a, axis=1, keepdims=True)
    b_u = acc_b / np.linalg.norm(acc_b, axis=1, keepdims=True)
    expected, _ = Rotation.align_vectors(a_u, b_u, weights=w)
    assert quat_distance(res.q_ab, quaternion_from_scipy(expected)) < 1e-10
    assert 1e-4 < res.residual < 1e-2
    np.testing.assert_allclose(res.residual, np.sqrt(np.mean(res.residuals**2)))


def test_single_pose_is_minimal_and_misses_the_turn_about_gravity() -> None:
    rng = np.random.default_rng(84)
    # a pure tilt (axis ⟂ gravity of the pose) is recovered
    tilt = Rotation.from_rotvec([0.2, -0.1, 0.0])
    g_a = np.array([0.0, 0.0, G])
    g_b = tilt.inv().apply(g_a)
    q = align_single_pose(g_a, g_b)
    assert quat_distance(q, quaternion_from_scipy(tilt)) < Q_TOL
    # a general rotation is not: the turn about gravity is lost (thesis 5.2's limitation)
    truth = Rotation.random(random_state=rng)
    acc_a, acc_b = _poses(rng, truth, 1)
    q = align_single_pose(acc_a[0], acc_b[0])
    np.testing.assert_allclose(quat_rotate(q, acc_b[0]), acc_a[0], atol=1e-12)
    assert quat_distance(q, quaternion_from_scipy(truth)) > 1e-3
    # batch of poses gives one minimal rotation per pose
    acc_a, acc_b = _poses(rng, truth, 4)
    assert align_single_pose(acc_a, acc_b).shape == (4, 4)


def test_refuses_undetermined_alignments() -> None:
    g = np.array([[0.0, 0.0, G]])
    with pytest.raises(DegenerateInputError, match="too few poses"):
        align_sensor_frames(g, g)
    # several poses, all with gravity along one line (also upside down): still one direction
    a = np.array([[0.0, 0.0, G], [0.0, 0.0, 1.01 * G], [0.0, 0.0, -G]])
    with pytest.raises(DegenerateInputError, match="all poses parallel"):
        align_sensor_frames(a, a)


def test_bad_input() -> None:
    a = np.eye(3) * G
    with pytest.raises(InputShapeError, match=r"acc_a must have shape \(M, 3\)"):
        align_sensor_frames(a[0], a[0])
    with pytest.raises(InputShapeError, match="same shape"):
        align_sensor_frames(a, a[:2])
    with pytest.raises(DegenerateInputError, match="acc_b has a zero-norm"):
        align_sensor_frames(a, np.vstack([a[:2], [0.0, 0.0, 0.0]]))
    bad = a.copy()
    bad[0, 0] = np.nan
    with pytest.raises(NonFiniteInputError, match="acc_a holds NaN"):
        align_sensor_frames(bad, a)
    with pytest.raises(DegenerateInputError, match="acc_a has zero norm"):
        align_single_pose([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    with pytest.raises(InputShapeError, match="same shape"):
        align_single_pose(np.ones((2, 3)), np.ones(3))
