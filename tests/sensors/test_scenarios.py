"""Calibration scenarios: exact kinematics (rate = derivative of the attitude) and coverage."""

from __future__ import annotations

import numpy as np
import pytest

from poise.calibrate import sphere_coverage
from poise.conventions import GRAVITY
from poise.rotation import quat_conjugate, quat_multiply, quaternion_from_euler
from poise.rotation.axis_angle import rotvec_from_quaternion
from poise.sensors import (
    ImuModel,
    RigidBodyMotion,
    concatenate_motions,
    oscillation,
    simulate_imu,
    six_face_rotation,
    smooth_turn,
    sphere_tumble,
    static_poses,
)

FS = 200.0


def _check_kinematics(m: RigidBodyMotion, rate_hz: float) -> None:
    # the body rate is the attitude's derivative: q_{k+1} = q_k ⊗ exp(ω̄ Δt) to O(Δt³);
    # a step of the rate (six_face_rotation switches axes halfway) is skipped
    steady = np.abs(np.diff(m.gyr, axis=0)).max(axis=1) < 0.05
    dq = quat_multiply(quat_conjugate(m.q[:-1]), m.q[1:])
    rv = rotvec_from_quaternion(dq) * rate_hz
    mid = 0.5 * (m.gyr[1:] + m.gyr[:-1])
    np.testing.assert_allclose(rv[steady], mid[steady], atol=2e-4)
    assert (~steady).sum() <= 1
    # the angular acceleration is the rate's derivative
    num = np.gradient(m.gyr, 1 / rate_hz, axis=0)[1:-1]
    ok = steady[1:] & steady[:-1]
    tol = 2e-3 * max(1.0, np.abs(num[ok]).max())
    np.testing.assert_allclose(m.gyr_dot[1:-1][ok], num[ok], atol=tol)


@pytest.mark.parametrize(
    "motion",
    [
        lambda: sphere_tumble(20.0, FS),
        lambda: smooth_turn([1.0, 0, 0, 0], [0.3, -0.2, 1.0], 2.0, 3.0, FS),
        lambda: oscillation([1.0, 0, 0, 0], [0, 1, 0], 0.4, 0.7, 5.0, FS),
        lambda: six_face_rotation(FS),
    ],
)
def test_rates_are_exact(motion) -> None:
    _check_kinematics(motion(), FS)


def test_smooth_turn_starts_and_ends_at_rest() -> None:
    m = smooth_turn([1.0, 0, 0, 0], [0, 0, 1], np.pi / 2, 2.0, FS)
    assert np.abs(m.gyr[0]).max() == 0 and np.abs(m.gyr_dot[0]).max() == 0
    # reaches the angle at T (the last sample is one step before T)
    ang = np.linalg.norm(rotvec_from_quaternion(m.q[-1]))
    assert abs(ang - np.pi / 2) < 1e-5


def test_static_poses_holds_and_turns() -> None:
    poses = quaternion_from_euler(np.deg2rad([[0, 0, 0], [0, 90, 0], [45, 0, 30]]), "ZYX")
    m, holds = static_poses(poses, 1.0, 0.5, FS)
    assert holds == [(0, 200), (300, 500), (600, 800)]
    for (s, e), q in zip(holds, poses, strict=True):
        assert np.abs(m.gyr[s:e]).max() == 0
        np.testing.assert_allclose(np.abs(m.q[s:e] @ q), 1.0, atol=1e-9)
    assert np.abs(m.gyr[200:300]).max() > 1.0  # the turn between the first two poses
    with pytest.raises(ValueError, match="at least one"):
        concatenate_motions([], FS)


def test_sphere_tumble_covers_every_direction_and_six_faces_do_not() -> None:
    r = simulate_imu(sphere_tumble(90.0, 100.0), ImuModel())
    np.testing.assert_allclose(np.linalg.norm(r.acc, axis=1), GRAVITY, atol=1e-9)
    assert sphere_coverage(r.acc) > 0.3 and sphere_coverage(r.mag) > 0.3  # 24 random poses: 0.38
    s = simulate_imu(six_face_rotation(100.0), ImuModel())
    assert np.abs(s.acc).max(axis=0) == pytest.approx([GRAVITY] * 3, abs=1e-3)
    assert sphere_coverage(s.acc) < 1e-3  # two great circles
