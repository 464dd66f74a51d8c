"""Tests of the thesis's [θ, bias] Kalman filter (5.6–5.9) against a plain NumPy reference,
filterpy, poise's general linear filter, the DARE steady state and python-control."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from poise.errors import InputShapeError, PoiseError, UnitsWarning
from poise.fusion.kalman1d import (
    THESIS_ACC_ANGLE_VAR,
    THESIS_GYRO_VAR,
    ThetaBiasKF,
    ThetaBiasKFParams,
    ThetaBiasKFState,
    observability_matrix,
    theta_bias_model,
)
from poise.fusion.linear_kalman import LinearKalmanFilter, LinearKalmanParams

DT = 0.01


def reference(omega, z, dt, prm: ThetaBiasKFParams):
    """Plain NumPy matrices: (5.8), (3.33), (3.35), (3.34), Joseph form; init as documented."""
    x = np.array([prm.theta0, prm.bias0])
    P = np.diag([prm.theta0_std**2, prm.bias0_std**2])
    R = prm.accel_angle_std**2
    H = np.array([[1.0, 0.0]])
    init = not prm.init_from_acc
    xs, Ps = [], []
    for w, za, h in zip(omega, z, np.broadcast_to(dt, omega.shape), strict=True):
        A = np.array([[1.0, -h], [0.0, 1.0]])
        B = np.array([h, 0.0])
        Q = np.diag([(prm.gyro_noise_std * h) ** 2, prm.bias_rw_std**2 * h])
        if np.isfinite(w):
            x = A @ x + B * w
            P = A @ P @ A.T + Q
        else:
            P = P + Q
        if np.isfinite(za):
            if init:
                S = H @ P @ H.T + R
                K = P @ H.T / S
                y = za - x[0]
                if prm.wrap:
                    y = (y + np.pi) % (2 * np.pi) - np.pi
                x = x + (K * y).ravel()
                IKH = np.eye(2) - K @ H
                P = IKH @ P @ IKH.T + K @ K.T * R
            else:
                x = np.array([za, x[1]])
                P = np.array([[R, 0.0], [0.0, P[1, 1]]])
                init = True
        if prm.wrap:
            x[0] = (x[0] + np.pi) % (2 * np.pi) - np.pi
        xs.append(x.copy())
        Ps.append(P.copy())
    return np.array(xs), np.array(Ps)


def pendulum(rng, n=3000, dt=DT, bias=0.03, acc_std=0.01):
    t = np.arange(n) * dt
    w = 0.5 * 2.0 * np.cos(2.0 * t) + 0.2 * 3.3 * np.cos(3.3 * t)
    theta = 0.05 + np.cumsum(w) * dt
    omega = w + bias + rng.normal(0, 0.006, n)
    z = theta + rng.normal(0, acc_std, n)
    return theta, omega, z


@pytest.mark.parametrize("wrap", [False, True])
def test_kernel_matches_numpy_reference(rng, wrap):
    _, omega, z = pendulum(rng)
    omega[rng.choice(len(omega), 30, replace=False)] = np.nan
    z[rng.choice(len(z), 50, replace=False)] = np.nan
    z[:3] = np.nan
    dt = DT * (1 + 0.3 * rng.uniform(-1, 1, len(z)))
    dt[1000] = 0.3  # gap
    prm = ThetaBiasKFParams(accel_angle_std=0.01, bias_rw_std=3e-4, wrap=wrap)
    res = ThetaBiasKF(prm, DT).run(omega, z, dt)
    xs, Ps = reference(omega, z, dt, prm)
    np.testing.assert_allclose(res.angle, xs[:, 0], rtol=0, atol=1e-11)
    np.testing.assert_allclose(res.bias, xs[:, 1], rtol=0, atol=1e-11)
    np.testing.assert_allclose(res.angle_var, Ps[:, 0, 0], rtol=1e-10, atol=0)
    np.testing.assert_allclose(res.bias_var, Ps[:, 1, 1], rtol=1e-10, atol=0)
    np.testing.assert_array_equal(res.flags["invalid_gyr"], np.isnan(omega))
    np.testing.assert_array_equal(res.flags["invalid_acc"], np.isnan(z))
    assert np.isfinite(res.angle).all() and np.isfinite(res.bias).all()


def test_matches_filterpy_sample_by_sample(rng):
    fp = pytest.importorskip("filterpy.kalman")
    _, omega, z = pendulum(rng, n=1500)
    z[200:230] = np.nan
    prm = ThetaBiasKFParams(accel_angle_std=0.01, init_from_acc=False, theta0=0.1)
    res = ThetaBiasKF(prm, DT).run(omega, z)
    A, B, H = theta_bias_model(DT)
    kf = fp.KalmanFilter(dim_x=2, dim_z=1, dim_u=1)
    kf.F, kf.B, kf.H = A, B, H
    kf.Q, kf.R = prm.process_noise(DT), np.array([[prm.accel_angle_std**2]])
    kf.x = np.array([[prm.theta0], [prm.bias0]])
    kf.P = np.diag([prm.theta0_std**2, prm.bias0_std**2])
    for k in range(len(z)):
        kf.predict(u=np.array([[omega[k]]]))
        kf.update(None if np.isnan(z[k]) else z[k])
        assert res.angle[k] == pytest.approx(kf.x[0, 0], abs=1e-11)
        assert res.bias[k] == pytest.approx(kf.x[1, 0], abs=1e-11)
        assert res.angle_var[k] == pytest.approx(kf.P[0, 0], rel=1e-9)
        assert res.bias_var[k] == pytest.approx(kf.P[1, 1], rel=1e-9)


def test_matches_general_linear_filter_with_time_varying_steps(rng):
    _, omega, z = pendulum(rng, n=800)
    dt = DT * (1 + 0.3 * rng.uniform(-1, 1, len(z)))
    prm = ThetaBiasKFParams(init_from_acc=False)
    res = ThetaBiasKF(prm, DT).run(omega, z, dt)
    A = np.stack([theta_bias_model(h)[0] for h in dt])
    B = np.stack([theta_bias_model(h)[1] for h in dt])
    Q = np.stack([prm.process_noise(h) for h in dt])
    lin = LinearKalmanFilter(
        LinearKalmanParams(
            A[0], np.array([[1.0, 0.0]]), Q[0], [[prm.accel_angle_std**2]], B[0],
            x0=[prm.theta0, prm.bias0], P0=np.diag([prm.theta0_std**2, prm.bias0_std**2]),
        )
    ).run(z, omega, A=A, B=B, Q=Q)  # fmt: skip
    np.testing.assert_allclose(res.angle, lin.x[:, 0], rtol=0, atol=1e-11)
    np.testing.assert_allclose(res.bias, lin.x[:, 1], rtol=0, atol=1e-11)
    np.testing.assert_allclose(res.angle_var, lin.P[:, 0, 0], rtol=1e-9)


def test_covariance_converges_to_the_dare_solution():
    prm = ThetaBiasKFParams(accel_angle_std=0.02, bias_rw_std=1e-3)
    n = 20000
    res = ThetaBiasKF(prm, DT).run(np.zeros(n), np.zeros(n))
    A, _, H = theta_bias_model(DT)
    Q, R = prm.process_noise(DT), np.array([[prm.accel_angle_std**2]])
    Pm = solve_discrete_are(A.T, H.T, Q, R)  # steady prior covariance
    K = Pm @ H.T / (H @ Pm @ H.T + R)
    Pp = (np.eye(2) - K @ H) @ Pm
    assert res.angle_var[-1] == pytest.approx(Pp[0, 0], rel=1e-6)
    assert res.bias_var[-1] == pytest.approx(Pp[1, 1], rel=1e-6)


def test_bias_is_observable():
    O = observability_matrix(DT)  # noqa: E741
    np.testing.assert_array_equal(O, [[1.0, 0.0], [1.0, -DT]])
    assert np.linalg.matrix_rank(O) == 2  # the thesis says the bias is "not observable"
    control = pytest.importorskip("control")
    A, _, H = theta_bias_model(DT)
    assert np.linalg.matrix_rank(control.obsv(A, H)) == 2


def test_estimates_bias_and_beats_each_sensor(rng):
    theta, omega, z = pendulum(rng, n=6000, bias=0.03)
    res = ThetaBiasKF(ThetaBiasKFParams(accel_angle_std=0.01), DT).run(omega, z)
    assert res.bias[-1000:].mean() == pytest.approx(0.03, abs=0.003)
    rmse = np.sqrt(np.mean((res.angle - theta)[1000:] ** 2))
    gyro_only = np.cumsum(omega) * DT + theta[0] - omega[0] * DT
    assert rmse < 0.3 * np.sqrt(np.mean((z - theta) ** 2))
    assert rmse < 0.1 * np.sqrt(np.mean((gyro_only - theta)[1000:] ** 2))
    # the 2-sigma band covers the truth most of the time (consistent covariance)
    inside = np.abs(res.angle - theta)[1000:] < 2 * np.sqrt(res.angle_var[1000:])
    assert inside.mean() > 0.9


def test_thesis_preset_is_5_9_with_the_variance():
    prm = ThetaBiasKFParams.thesis(DT)
    np.testing.assert_allclose(prm.process_noise(DT), DT * THESIS_GYRO_VAR * np.eye(2), rtol=1e-14)
    assert prm.accel_angle_std**2 == pytest.approx(THESIS_ACC_ANGLE_VAR, rel=1e-14)
    assert pytest.approx(0.1166 * (math.pi / 180) ** 2, rel=1e-15) == THESIS_GYRO_VAR
    assert ThetaBiasKFParams.thesis(DT, wrap=True).wrap
    with pytest.raises(TypeError, match="no field wrapp; fields: gyro_noise_std"):
        ThetaBiasKFParams.thesis(DT, wrapp=True)


def test_two_halves_equal_one_run_and_update_equals_run(rng):
    _, omega, z = pendulum(rng, n=1200)
    z[[0, 5, 600]] = np.nan
    omega[[3, 601]] = np.nan
    dt = DT * (1 + 0.2 * rng.uniform(-1, 1, len(z)))
    prm = ThetaBiasKFParams()
    full = ThetaBiasKF(prm, DT).run(omega, z, dt)
    a = ThetaBiasKF(prm, DT)
    r1 = a.run(omega[:600], z[:600], dt[:600])
    b = ThetaBiasKF(prm, DT)
    b.set_state(a.get_state())
    r2 = b.run(omega[600:], z[600:], dt[600:])
    for name in ("angle", "bias", "angle_var", "bias_var"):
        np.testing.assert_array_equal(
            np.concatenate([getattr(r1, name), getattr(r2, name)]), getattr(full, name)
        )
    c = ThetaBiasKF(prm, DT)
    one = [c.update(w, za, h) for w, za, h in zip(omega[:40], z[:40], dt[:40], strict=True)]
    np.testing.assert_array_equal(one, full.angle[:40])
    assert c.bias == full.bias[39]
    s = c.get_state()
    s.x[0] = 99.0  # a copy: the filter is not affected
    assert c.angle == one[-1]
    c.reset()
    assert not c.get_state().initialized
    with pytest.raises(TypeError, match="ThetaBiasKFState"):
        c.set_state(None)  # type: ignore[arg-type]
    assert isinstance(c.get_state(), ThetaBiasKFState)


def test_gyro_nan_holds_state_and_grows_covariance():
    prm = ThetaBiasKFParams(init_from_acc=False, bias0=0.1)
    f = ThetaBiasKF(prm, DT)
    before = f.get_state()
    res = f.run([np.nan], [np.nan])
    assert res.angle[0] == before.x[0] and res.bias[0] == before.x[1]
    Q = prm.process_noise(DT)
    assert res.angle_var[0] == pytest.approx(before.P[0, 0] + Q[0, 0], rel=1e-14)
    assert res.flags["invalid_gyr"][0] and res.flags["invalid_acc"][0]
    # Inf behaves like NaN
    r2 = ThetaBiasKF(prm, DT).run([np.inf, 0.0], [0.0, -np.inf])
    np.testing.assert_array_equal(r2.flags["invalid_gyr"], [True, False])
    np.testing.assert_array_equal(r2.flags["invalid_acc"], [False, True])
    assert np.isfinite(r2.angle).all()


def test_init_from_first_accelerometer_angle():
    f = ThetaBiasKF(ThetaBiasKFParams(), DT)
    res = f.run([0.5, 0.5], [np.nan, 0.3])
    assert res.angle[0] == pytest.approx(0.5 * DT)  # gyro integrates until then
    assert res.angle[1] == 0.3
    assert res.angle_var[1] == pytest.approx(ThetaBiasKFParams().accel_angle_std ** 2)


def test_param_and_input_errors():
    with pytest.raises(ValueError, match="accel_angle_std must be > 0"):
        ThetaBiasKFParams(accel_angle_std=0.0)
    with pytest.raises(ValueError, match="bias0_std must be >= 0"):
        ThetaBiasKFParams(bias0_std=-1.0)
    with pytest.raises(ValueError, match="theta0 must be finite"):
        ThetaBiasKFParams(theta0=np.nan)
    f = ThetaBiasKF()
    with pytest.raises(PoiseError, match="dt must be > 0"):
        f.run([0.0, 0.0], [0.0, 0.0], [0.01, -0.01])
    with pytest.raises(InputShapeError, match="lengths differ"):
        f.run([0.0], [0.0, 0.0])
    with pytest.raises(TypeError, match="ThetaBiasKFParams"):
        ThetaBiasKF(object())  # type: ignore[arg-type]


def test_units_warning_for_degrees_per_second(rng):
    _, omega, z = pendulum(rng, n=500)
    with pytest.warns(UnitsWarning, match="°/s"):
        ThetaBiasKF().run(np.rad2deg(omega) * 30, z)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ThetaBiasKF().run(omega, z)
