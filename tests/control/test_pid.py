"""Runtime PID: discrete transfer function, weighting, filter, anti-windup, bumpless enable."""

from __future__ import annotations

import math

import numpy as np
import pytest

import control
from poise.control import PID, AntiWindup, ControllerConfigError, PIDParams, step_metrics
from poise.plants import MassSpringDamper, MassSpringDamperParams, simulate


def test_step_equals_its_discrete_transfer_function() -> None:
    rng = np.random.default_rng(91)
    p = PIDParams(kp=1.3, ki=0.7, kd=0.2, dt=0.01, derivative_filter=0.03,
                  setpoint_weight=1.0, derivative_setpoint_weight=1.0)  # fmt: skip
    pid = PID(p)
    e = rng.normal(size=300)
    e[0] = 0.0  # the runtime skips the derivative kick of the very first sample
    u = np.array([pid.step(ei, 0.0) for ei in e])
    ref = control.forced_response(p.discrete_tf(), U=e).outputs
    np.testing.assert_allclose(u, ref, atol=1e-12)


def test_discrete_tf_approaches_continuous_at_low_frequency() -> None:
    p = PIDParams(kp=2.0, ki=1.0, kd=0.1, dt=1e-4, derivative_filter=0.01)
    w = 3.0
    zc = np.exp(1j * w * p.dt)
    assert p.discrete_tf()(zc) == pytest.approx(p.continuous_tf()(1j * w), rel=1e-3)


def test_derivative_on_measurement_and_setpoint_weight() -> None:
    pid = PID(PIDParams(kp=2.0, kd=5.0, dt=0.01, setpoint_weight=0.5))
    assert pid.step(0.0, 0.0) == 0.0
    # A setpoint step: only b·K_p·Δr, no derivative kick.
    assert pid.step(1.0, 0.0) == pytest.approx(0.5 * 2.0 * 1.0)
    # A measurement step does kick the derivative: −K_d Δy / dt.
    assert pid.step(1.0, 0.1) == pytest.approx(2.0 * (0.5 - 0.1) - 5.0 * 0.1 / 0.01)


def test_derivative_filter_time_constant() -> None:
    tf_ = 0.05
    pid = PID(PIDParams(kp=0.0, kd=1.0, dt=0.001, derivative_filter=tf_))
    slope = -2.0  # measurement ramp y = slope·t → d(−y)/dt = 2
    out = [pid.step(0.0, slope * k * 0.001) for k in range(1001)]
    # Filtered derivative reaches 1 − e^{−1} of K_d·2 after one time constant.
    assert out[50] == pytest.approx(2.0 * (1 - math.exp(-1)), rel=0.02)
    assert out[-1] == pytest.approx(2.0, rel=1e-6)


def test_output_limits() -> None:
    pid = PID(PIDParams(kp=10.0, u_min=-1.0, u_max=2.0))
    assert pid.step(5.0, 0.0) == 2.0
    assert pid.step(-5.0, 0.0) == -1.0


def run_saturated_loop(mode: AntiWindup):
    # A slow plant and a tight actuator: the output saturates for about a second.
    plant = MassSpringDamper(MassSpringDamperParams(mass=1.0, damping=0.5, stiffness=1.0))
    params = PIDParams(kp=8.0, ki=6.0, kd=3.0, dt=0.01, derivative_filter=0.02,
                       u_min=-2.0, u_max=2.0, anti_windup=mode)  # fmt: skip
    pid = PID(params)
    return simulate(plant, [0.0, 0.0], 20.0, params.dt, lambda x: pid.step(1.0, x[0]), substeps=2)


def test_anti_windup_reduces_overshoot_under_saturation() -> None:
    over = {}
    for mode in AntiWindup:
        traj = run_saturated_loop(mode)
        assert np.max(np.abs(traj.u)) <= 2.0 + 1e-12
        assert traj.x[-1, 0] == pytest.approx(1.0, abs=1e-3)  # integral action: no offset
        over[mode] = step_metrics(traj.t, traj.x[:, 0], setpoint=1.0, final_value=1.0).overshoot
    assert over[AntiWindup.NONE] > 30.0  # measured 42.6 %
    assert over[AntiWindup.BACK_CALCULATION] < 0.5 * over[AntiWindup.NONE]  # 11.3 %
    assert over[AntiWindup.CLAMPING] < 0.5 * over[AntiWindup.NONE]  # 7.3 %


def test_bumpless_enable() -> None:
    pid = PID(PIDParams(kp=3.0, ki=2.0, kd=0.5, dt=0.01, derivative_filter=0.05))
    pid.disable(manual_output=0.7)
    for k in range(100):  # manual mode, measurement drifting at 1 unit/s
        assert pid.step(1.0, 0.01 * k) == 0.7
    pid.enable()
    outs = [pid.step(1.0, 0.01 * k) for k in range(100, 103)]
    assert outs[0] == pytest.approx(0.7, abs=1e-12)  # no bump at the switch
    # Afterwards only P (−3·0.01/step) and I (+2·0.01·e) move it: no derivative jump either.
    assert np.all(np.abs(np.diff(outs)) < 0.04)
    pid.disable()
    assert pid.state.manual_output == pytest.approx(outs[-1])


def test_enable_without_warm_filter_would_bump() -> None:
    """Reference: an abrupt switch (fresh controller at the same instant) jumps."""
    fresh = PID(PIDParams(kp=3.0, ki=2.0, kd=0.5, dt=0.01, derivative_filter=0.05))
    assert abs(fresh.step(1.0, 1.0) - 0.7) > 0.5


def test_reset_and_state() -> None:
    pid = PID(PIDParams(kp=1.0, ki=10.0, dt=0.1))
    for _ in range(5):
        pid.step(1.0, 0.0)
    assert pid.state.integral == pytest.approx(5.0)
    pid.reset()
    assert pid.state.integral == 0.0 and pid.state.previous_error_d is None
    assert pid.step(1.0, 0.0) == pytest.approx(1.0)


def test_negative_gains_and_anti_windup() -> None:
    # Back-calculation works whatever the gain sign.
    pid = PID(PIDParams(kp=-2.0, ki=-4.0, dt=0.01, u_min=-1.0, u_max=1.0))
    for _ in range(500):
        u = pid.step(1.0, 0.0)
    assert u == -1.0
    assert abs(pid.state.integral + 2.0 * 1.0) < 2.0  # stays near the limit, not −20


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"kp": float("nan")}, "kp"),
        ({"kp": 1.0, "dt": 0.0}, "dt"),
        ({"kp": 1.0, "derivative_filter": -1.0}, "derivative_filter"),
        ({"kp": 1.0, "setpoint_weight": 1.5}, "setpoint_weight"),
        ({"kp": 1.0, "u_min": 1.0, "u_max": -1.0}, "u_min < u_max"),
        ({"kp": 1.0, "tracking_time": 0.0}, "tracking_time"),
        ({"kp": 1.0, "anti_windup": "clamping"}, "AntiWindup"),
    ],
)
def test_bad_parameters(kwargs: dict, match: str) -> None:
    with pytest.raises(ControllerConfigError, match=match):
        PIDParams(**kwargs)


def test_non_finite_step_rejected() -> None:
    with pytest.raises(ControllerConfigError, match="finite"):
        PID(PIDParams(kp=1.0)).step(0.0, float("nan"))
