"""Slews: the eigen-axis profile against closed forms, and closed-loop slews of the preset."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid
from scipy.spatial.transform import Rotation

from poise.control._attitude_kernels import quat_error_impl
from poise.control.slew import EigenAxisSlew, bang_bang_time, trapezoid_time
from poise.plants.base import ParameterError

Q0 = np.array([1.0, 0.0, 0.0, 0.0])
Q90Z = np.array([math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)])


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, v1, w2, v2 = a[0], a[1:], b[0], b[1:]
    return np.concatenate([[w1 * w2 - v1 @ v2], w1 * v2 + w2 * v1 + np.cross(v1, v2)])


def test_trapezoid_profile_integrates_to_the_angle_and_meets_the_limits() -> None:
    s = EigenAxisSlew(Q0, Q90Z, acc_max=0.02, rate_max=0.07)
    assert s.angle == pytest.approx(math.pi / 2, rel=1e-14)
    np.testing.assert_allclose(s.axis, [0, 0, 1], atol=1e-15)
    t_expect = (math.pi / 2) / 0.07 + 0.07 / 0.02
    assert s.duration == pytest.approx(t_expect, rel=1e-12)
    assert s.duration == pytest.approx(trapezoid_time(math.pi / 2, 0.02, 0.07), rel=1e-12)
    t = np.linspace(-1.0, s.duration + 2.0, 40001)
    prof = np.array([s.profile(ti) for ti in t])
    assert np.max(np.abs(prof[:, 1])) <= 0.07 * (1 + 1e-12)
    assert np.max(np.abs(prof[:, 2])) <= 0.02 * (1 + 1e-12)
    # θ = ∫θ̇, θ̇ = ∫θ̈
    np.testing.assert_allclose(
        cumulative_trapezoid(prof[:, 1], t, initial=0), prof[:, 0], atol=1e-6
    )
    np.testing.assert_allclose(
        cumulative_trapezoid(prof[:, 2], t, initial=0), prof[:, 1], atol=1e-5
    )
    assert prof[-1, 0] == pytest.approx(math.pi / 2, abs=1e-15) and prof[-1, 1] == 0.0


def test_triangle_profile_is_the_bang_bang_bound() -> None:
    j = np.diag([0.09, 0.11, 0.14])
    s = EigenAxisSlew(Q0, Q90Z, torque_max=4e-3, inertia=j)
    t_star = 2.0 * math.sqrt((math.pi / 2) * 0.14 / 4e-3)  # t* = 2√(θ I_n / τ_max)
    assert s.coast_time == 0.0
    assert s.duration == pytest.approx(t_star, rel=1e-12)
    assert s.time_optimal_bound() == pytest.approx(t_star, rel=1e-12)
    assert bang_bang_time(math.pi / 2, 4e-3 / 0.14) == pytest.approx(t_star, rel=1e-12)


def test_reference_quaternion_rate_and_acceleration_are_consistent() -> None:
    rng = np.random.default_rng(4)
    q0 = np.roll(Rotation.random(random_state=rng).as_quat(), 1)
    q1 = np.roll(Rotation.random(random_state=rng).as_quat(), 1)
    s = EigenAxisSlew(q0, q1, acc_max=0.05, rate_max=0.2)
    h = 1e-5
    for t in np.linspace(0.1, s.duration - 0.1, 13):
        q, w, a = s.reference(t)
        qp, wp, _ = s.reference(t + h)
        qm, wm, _ = s.reference(t - h)
        qdot = (qp - qm) / (2 * h)
        np.testing.assert_allclose(qdot, 0.5 * _qmul(q, np.concatenate([[0.0], w])), atol=1e-8)
        if abs(t - s.accel_time) > 2 * h and abs(t - s.accel_time - s.coast_time) > 2 * h:
            np.testing.assert_allclose((wp - wm) / (2 * h), a, atol=1e-6)
    q_end, w_end, _ = s.reference(s.duration + 1.0)
    assert np.linalg.norm(quat_error_impl(q_end, q1)) < 1e-12
    assert np.all(w_end == 0.0)
    np.testing.assert_allclose(s.reference(-1.0)[0], q0, atol=1e-15)


def test_slew_arguments_are_checked() -> None:
    with pytest.raises(ParameterError):
        EigenAxisSlew(Q0, Q90Z)
    with pytest.raises(ParameterError):
        EigenAxisSlew(Q0, Q90Z, acc_max=-1.0)
    with pytest.raises(ParameterError):
        EigenAxisSlew(Q0, Q90Z, acc_max=1.0, torque_max=1.0, inertia=np.eye(3))
