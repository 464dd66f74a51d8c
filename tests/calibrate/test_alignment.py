"""Alignment of two IMUs' frames from common gravity at rest (thesis 5.2) and from motion."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from poise.calibrate import align_from_gravity, align_from_motion
from poise.errors import DegenerateInputError
from poise.rotation import quat_conjugate, quat_multiply, quat_rotate, quaternion_from_euler
from poise.sensors import (
    consumer_mems_imu,
    oscillation,
    simulate_imu,
    specific_force_at,
    sphere_tumble,
    static_poses,
)

FS = 100.0
QA = quaternion_from_euler(np.deg2rad([10.0, -5.0, 3.0]), "ZYX")  # sensor A → body
QB = quaternion_from_euler(np.deg2rad([95.0, 4.0, 178.0]), "ZYX")  # sensor B → body
Q_AB = quat_multiply(quat_conjugate(QA), QB)  # B's vectors into A's frame


def _angle(q1: np.ndarray, q2: np.ndarray) -> float:
    d = quat_multiply(quat_conjugate(q1), q2)
    return float(np.rad2deg(2 * np.arccos(min(1.0, abs(d[0])))))


def _pair():
    base = consumer_mems_imu(with_errors=False)
    a = replace(base, q_mount=QA, lever_arm=np.array([0.05, 0.0, 0.02]))
    b = replace(base, q_mount=QB, lever_arm=np.array([-0.08, 0.03, 0.0]))
    return a, b


def test_from_gravity_in_static_poses() -> None:
    poses = quaternion_from_euler(
        np.deg2rad([[0, 0, 0], [0, 40, 0], [0, 0, 50], [30, -35, 20], [0, 80, 0], [0, 0, -70]]),
        "ZYX",
    )
    m, _ = static_poses(poses, 3.0, 2.0, FS)
    a, b = _pair()
    ra, rb = simulate_imu(m, a, seed=1), simulate_imu(m, b, seed=2)
    res = align_from_gravity(ra.acc, rb.acc, FS, gyr_a=ra.gyr)
    assert _angle(res.q_ab, Q_AB) < 0.1  # degrees
    assert len(res.residuals) == 6 and res.residual < np.deg2rad(0.1)


def test_from_motion_with_lever_arms() -> None:
    a, b = _pair()
    m = sphere_tumble(30.0, FS)
    ra, rb = simulate_imu(m, a, seed=3), simulate_imu(m, b, seed=4)
    res = align_from_motion(ra.gyr, rb.gyr)
    assert _angle(res.q_ab, Q_AB) < 0.1
    # the specific forces differ while moving (lever arms): gravity pairs only at rest
    diff = ra.acc_true - quat_rotate(Q_AB, rb.acc_true)
    lever = specific_force_at(m, a.lever_arm) - specific_force_at(m, b.lever_arm)
    np.testing.assert_allclose(diff, quat_rotate(quat_conjugate(QA), lever), atol=1e-9)
    assert np.abs(diff).max() > 0.01


def test_degenerate_alignments() -> None:
    a, b = _pair()
    m, _ = static_poses(quaternion_from_euler(np.zeros((1, 3)), "ZYX"), 4.0, 1.0, FS)
    ra, rb = simulate_imu(m, a, seed=5), simulate_imu(m, b, seed=6)
    with pytest.raises(DegenerateInputError, match="too few poses"):
        align_from_gravity(ra.acc, rb.acc, FS, gyr_a=ra.gyr)
    pend = oscillation([1.0, 0, 0, 0], [0, 1, 0], 0.5, 0.5, 10.0, FS)  # the thesis's pendulum
    ra, rb = simulate_imu(pend, a, seed=7), simulate_imu(pend, b, seed=8)
    with pytest.raises(DegenerateInputError, match="one axis only"):
        align_from_motion(ra.gyr, rb.gyr)
    with pytest.raises(DegenerateInputError, match="too few moving samples"):
        align_from_motion(np.zeros((50, 3)), np.zeros((50, 3)))
    with pytest.raises(DegenerateInputError, match="no static segment found"):
        align_from_gravity(ra.acc, rb.acc, FS, gyr_a=ra.gyr)


def test_direction_spread() -> None:
    from poise.calibrate import direction_spread

    assert direction_spread(np.array([[0, 0, 1.0], [0, 0, -2.0]])) < 1e-7
    t = np.deg2rad(20.0)
    v = np.array([[np.sin(t), 0, np.cos(t)], [-np.sin(t), 0, np.cos(t)]])
    assert abs(direction_spread(v) - t) < 1e-12
