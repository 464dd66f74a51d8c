"""Capture region and physical limit of the reaction-wheel pendulum (coarse settings)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from poise.control import (
    CaptureSettings,
    PIDParams,
    bang_bang_recovery,
    bryson_weights,
    capture_region,
    discretize,
    dlqr,
    physical_limit,
    pid_policy,
    recovers,
    state_feedback_policy,
)
from poise.plants import ParameterError, ReactionWheelPendulum, get_preset

PRESET = get_preset("cubli")
PLANT = PRESET.plant()
COARSE = CaptureSettings(t_end=2.0, dt=0.005, substeps=2, fall_angle=PRESET.fall_angle,
                         resolution=math.radians(0.5))  # fmt: skip


@pytest.fixture(scope="module")
def limit():
    return physical_limit(PLANT, fall_angle=PRESET.fall_angle, resolution=1e-3)


@pytest.fixture(scope="module")
def lqr_policy():
    A, B = PLANT.linearize()
    Ad, Bd = discretize(A, B, 0.005)
    Q, R = bryson_weights([0.05, 0.5, 274.0], [5.0])
    return state_feedback_policy(dlqr(Ad, Bd, Q, R, 0.005).K, 0.005, 5.0)


def test_physical_limit_below_static_bound(limit) -> None:
    p = PLANT.params
    static = math.asin(p.motor.torque_constant * 5.0 / p.gravity_torque)
    assert limit.static_bound == pytest.approx(static, rel=1e-12)
    assert math.degrees(static) == pytest.approx(15.214, abs=1e-3)
    assert 0.95 * static < limit.angle <= static  # measured 15.07° vs 15.21°
    assert limit.push_input == 5.0  # +5 A tilts the body back toward the upright


def test_admissible_input_recovers_just_inside_the_limit(limit) -> None:
    t_switch, traj = bang_bang_recovery(PLANT, 0.95 * limit.angle)
    assert 0 < t_switch < traj.t[-1]
    assert abs(traj.x[-1, 0]) < math.radians(0.2) and abs(traj.x[-1, 1]) < 0.05
    assert np.max(np.abs(traj.u)) == 5.0


def test_beyond_the_limit_nothing_recovers(limit) -> None:
    with pytest.raises(ParameterError, match="beyond the physical limit"):
        bang_bang_recovery(PLANT, 1.02 * limit.angle)


def test_speed_limit_lowers_the_physical_limit(limit) -> None:
    """The wheel must absorb the momentum gravity injects: a slow wheel recovers less."""
    angles = []
    for w_max in (200.0, 60.0, 30.0):  # rad/s; measured 15.07°, 14.03°, 11.04°
        motor = dataclasses.replace(PLANT.params.motor, speed_limit=w_max)
        slow = ReactionWheelPendulum(dataclasses.replace(PLANT.params, motor=motor))
        angles.append(physical_limit(slow, fall_angle=PRESET.fall_angle, resolution=1e-3).angle)
    assert angles[0] == pytest.approx(limit.angle, abs=2e-3)  # not binding at 200 rad/s
    assert angles[0] > angles[1] > angles[2] and angles[2] < 0.8 * limit.angle


def test_lqr_capture_is_a_fraction_of_the_physical_limit(limit, lqr_policy) -> None:
    res = capture_region(PLANT, lqr_policy, COARSE)
    frac = res.angle / limit.angle
    assert 0.8 < frac <= 1.0 + 1e-9  # saturated LQR is nearly bang–bang (measured ≈ 0.99)
    lo, hi = res.bracket
    assert hi - lo <= COARSE.resolution
    assert recovers(PLANT, lqr_policy, lo, COARSE) and not recovers(PLANT, lqr_policy, hi, COARSE)


def test_pd_capture_smaller_than_lqr(limit, lqr_policy) -> None:
    A, B = PLANT.linearize()
    a, b = A[1, 0], -B[1, 0]
    p = math.sqrt(a)  # double closed-loop pole at −√a
    params = PIDParams(kp=-(p**2 + a) / b, kd=-2 * p / b, dt=0.005, u_min=-5.0, u_max=5.0)
    pd = capture_region(PLANT, pid_policy(params), COARSE)
    lqr = capture_region(PLANT, lqr_policy, COARSE)
    assert 0 < pd.angle < lqr.angle


def test_settings_validated() -> None:
    with pytest.raises(ParameterError, match="dt"):
        CaptureSettings(dt=0.0)
    with pytest.raises(ParameterError, match="substeps"):
        CaptureSettings(substeps=0)
