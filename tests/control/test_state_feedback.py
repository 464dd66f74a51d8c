"""Runtime state feedback: saturation, integral action, LQG observer."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from poise.control import (
    ControllerConfigError,
    DiscreteObserver,
    StateFeedbackController,
    bryson_weights,
    discretize,
    dlqe,
    dlqr,
    lqr_integral,
)
from poise.plants import get_preset


def cubli_discrete(dt: float = 0.005):
    plant = get_preset("cubli").plant()
    A, B = plant.linearize()
    Ad, Bd = discretize(A, B, dt)
    Q, R = bryson_weights([0.05, 0.5, 300.0], [5.0])
    return plant, Ad, Bd, Q, R


def test_plain_feedback_and_limits() -> None:
    ctrl = StateFeedbackController([[2.0, 1.0]], 0.01, u_min=-1.0, u_max=1.0)
    assert ctrl.step([0.1, 0.2]) == pytest.approx(-0.4)
    assert ctrl.step([1.0, 0.0]) == -1.0
    ctrl2 = StateFeedbackController([[2.0, 1.0]], 0.01, x_ref=[0.5, 0.0])
    assert ctrl2.step([0.5, 0.0]) == 0.0
    two = StateFeedbackController(np.eye(2), 0.01)
    np.testing.assert_allclose(two.step([1.0, -2.0]), [-1.0, 2.0])


def test_linear_closed_loop_matches_ad_minus_bk() -> None:
    _, Ad, Bd, Q, R = cubli_discrete()
    d = dlqr(Ad, Bd, Q, R, 0.005)
    ctrl = StateFeedbackController(d.K, 0.005)
    x = np.array([0.05, 0.0, 0.0])
    for _ in range(50):
        x = Ad @ x + Bd[:, 0] * ctrl.step(x)
    np.testing.assert_allclose(
        x, np.linalg.matrix_power(Ad - Bd @ d.K, 50) @ [0.05, 0, 0], atol=1e-14
    )


def test_integral_action_removes_offset_under_disturbance() -> None:
    dt = 0.01
    Ad = np.array([[1.0, dt], [0.0, 1.0]])  # discrete double integrator
    Bd = np.array([[0.5 * dt**2], [dt]])
    Ci = np.array([[1.0, 0.0]])
    d = lqr_integral(
        Ad, Bd, Ci, scipy.linalg.block_diag(np.diag([10.0, 1.0]), [[50.0]]), 1.0, dt=dt
    )
    ctrl = StateFeedbackController(d.K, dt, C_int=Ci)
    x = np.zeros(2)
    for _ in range(3000):
        x = Ad @ x + Bd[:, 0] * (ctrl.step(x) + 0.3)  # constant input disturbance
    assert abs(x[0]) < 1e-6
    plain = StateFeedbackController(d.K[:, :2], dt)
    x = np.zeros(2)
    for _ in range(3000):
        x = Ad @ x + Bd[:, 0] * (plain.step(x) + 0.3)
    assert abs(x[0]) > 1e-2  # without the integrator the offset stays


def test_integrator_clamps_while_saturated() -> None:
    dt = 0.01
    ctrl = StateFeedbackController([[1.0, 0.0, 5.0]], dt, u_min=-0.1, u_max=0.1, C_int=[[1.0, 0.0]])
    for _ in range(100):
        ctrl.step([-1.0, 0.0])  # output saturated high; integrating −1 would push higher
    assert ctrl.z[0] == 0.0


def test_lqg_observer_converges_and_matches_dlqe() -> None:
    plant, Ad, Bd, Q, R = cubli_discrete()
    C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # tilt (IMU) and wheel speed (encoder)
    o = dlqe(Ad, np.eye(3), C, np.diag([1e-8, 1e-5, 1e-3]), np.diag([1e-6, 1e-2]), 0.005)
    d = dlqr(Ad, Bd, Q, R, 0.005)
    obs = DiscreteObserver(Ad, Bd, C, o.M)
    ctrl = StateFeedbackController(d.K, 0.005, observer=obs)
    x = np.array([0.05, 0.1, 5.0])
    errs = []
    for _ in range(400):
        u = ctrl.step(C @ x)
        errs.append(np.linalg.norm(obs.x_hat - x))
        x = Ad @ x + Bd[:, 0] * u
    assert errs[-1] < 1e-6 * errs[0]
    # The loop on estimates balances the body (the wheel-speed mode is slow, τ ≈ 7 s).
    assert abs(x[0]) < 1e-3 and abs(x[1]) < 1e-3
    ctrl.reset()
    np.testing.assert_array_equal(obs.x_hat, np.zeros(3))


def test_bad_configuration() -> None:
    with pytest.raises(ControllerConfigError, match="dt"):
        StateFeedbackController([[1.0]], 0.0)
    with pytest.raises(ControllerConfigError, match="u_min < u_max"):
        StateFeedbackController([[1.0]], 0.1, u_min=1.0, u_max=0.0)
    with pytest.raises(ControllerConfigError, match="n \\+ q"):
        StateFeedbackController([[1.0, 2.0]], 0.1, C_int=[[1.0, 0.0]])
    ctrl = StateFeedbackController([[1.0, 2.0]], 0.1)
    with pytest.raises(ControllerConfigError, match="shape"):
        ctrl.step([1.0, 2.0, 3.0])
    with pytest.raises(ControllerConfigError, match="NaN"):
        ctrl.step([np.nan, 0.0])
