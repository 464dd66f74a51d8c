"""Tests of the motion-adaptive [θ, b] Kalman filter (thesis 5.2–5.3): a plain NumPy reference
sample by sample, the online sharpness estimator in closed form, and the gain over the
fixed-R filter on a motion with sharp phases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from poise.fusion.adaptive import (
    THESIS_SHARPNESS_GAIN_MIXED,
    AdaptiveKFParams,
    AdaptiveKFState,
    AdaptiveThetaBiasKF,
    sharpness_variance,
)
from poise.fusion.kalman1d import ThetaBiasKF, ThetaBiasKFParams, ThetaBiasKFState

DT = 0.01


def reference(omega, z, dt, prm: AdaptiveKFParams):
    """Plain NumPy: EWMA of ((ω_k − ω_{k−1})/Δt)² minus the noise floor, R = a ᾱ² + b, then the
    [θ, b] filter with matrices (5.8), (3.33)–(3.35), Joseph form."""
    x = np.array([prm.theta0, prm.bias0])
    P = np.diag([prm.theta0_std**2, prm.bias0_std**2])
    H = np.array([[1.0, 0.0]])
    init = not prm.init_from_acc
    s, w_prev = 0.0, math.nan
    xs, rs = [], []
    for w, za, h in zip(omega, z, np.broadcast_to(dt, omega.shape), strict=True):
        if np.isfinite(w):
            if np.isfinite(w_prev):
                nu = 2 * prm.gyro_noise_std**2 / h**2 if prm.subtract_noise_floor else 0.0
                beta = h / (prm.sharpness_tau + h)
                s = (1 - beta) * s + beta * (((w - w_prev) / h) ** 2 - nu)
            w_prev = w
        else:
            w_prev = math.nan
        R = prm.sharpness_gain * max(s, 0.0) + prm.accel_angle_std**2
        A = np.array([[1.0, -h], [0.0, 1.0]])
        Q = np.diag([(prm.gyro_noise_std * h) ** 2, prm.bias_rw_std**2 * h])
        if np.isfinite(w):
            x = A @ x + np.array([h, 0.0]) * w
            P = A @ P @ A.T + Q
        else:
            P = P + Q
        if np.isfinite(za):
            if init:
                K = P @ H.T / (H @ P @ H.T + R)
                x = x + (K * (za - x[0])).ravel()
                M = np.eye(2) - K @ H
                P = M @ P @ M.T + K @ K.T * R
            else:
                x = np.array([za, x[1]])
                P = np.array([[R, 0.0], [0.0, P[1, 1]]])
                init = True
        xs.append(x.copy())
        rs.append(R)
    return np.array(xs), np.array(rs)


def sharp_motion(rng, n=6000, dt=DT, a=THESIS_SHARPNESS_GAIN_MIXED, b=4.4e-5, bias=0.02):
    """Calm swings with bursts of fast shaking; the accelerometer angle's noise variance follows
    (5.3) with the true angular acceleration's mean square over the last 0.1 s."""
    t = np.arange(n) * dt
    burst = ((t % 15.0) > 10.0).astype(float)  # 5 s of shaking every 15 s
    env = np.convolve(burst, np.ones(50) / 50, mode="same")  # smooth on/off
    f_shake = 3.0
    theta = 0.3 * np.sin(0.4 * t) + 0.15 * env * np.sin(2 * np.pi * f_shake * t)
    w = np.gradient(theta, dt)
    alpha = np.gradient(w, dt)
    alpha2 = np.convolve(alpha**2, np.ones(10) / 10, mode="full")[:n]
    var = a * alpha2 + b
    z = theta + rng.normal(size=n) * np.sqrt(var)
    omega = w + bias + rng.normal(0, 0.006, n)
    return theta, omega, z, var


@pytest.mark.parametrize("floor", [True, False])
def test_kernel_matches_numpy_reference(rng, floor):
    _, omega, z, _ = sharp_motion(rng, n=2500)
    omega[rng.choice(2500, 20, replace=False)] = np.nan
    z[rng.choice(2500, 30, replace=False)] = np.nan
    dt = DT * (1 + 0.1 * rng.uniform(-1, 1, 2500))
    prm = AdaptiveKFParams(subtract_noise_floor=floor, sharpness_tau=0.08)
    res = AdaptiveThetaBiasKF(prm, DT).run(omega, z, dt)
    xs, rs = reference(omega, z, dt, prm)
    np.testing.assert_allclose(res.angle, xs[:, 0], rtol=0, atol=1e-11)
    np.testing.assert_allclose(res.bias, xs[:, 1], rtol=0, atol=1e-11)
    np.testing.assert_allclose(res.extra["r"], rs, rtol=1e-12, atol=0)
    np.testing.assert_allclose(
        res.extra["r"], sharpness_variance(res.extra["sharpness"], prm.sharpness_gain,
                                           prm.accel_angle_std**2), rtol=1e-14
    )  # fmt: skip
    np.testing.assert_array_equal(res.flags["invalid_gyr"], np.isnan(omega))


def test_zero_gain_is_the_fixed_filter(rng):
    _, omega, z, _ = sharp_motion(rng, n=1500)
    base = ThetaBiasKFParams(accel_angle_std=0.01)
    fixed = ThetaBiasKF(base, DT).run(omega, z)
    adapt = AdaptiveThetaBiasKF(AdaptiveKFParams(accel_angle_std=0.01, sharpness_gain=0.0), DT)
    res = adapt.run(omega, z)
    np.testing.assert_array_equal(res.angle, fixed.angle)
    np.testing.assert_array_equal(res.angle_var, fixed.angle_var)


def test_sharpness_of_a_sinusoid_is_half_the_squared_amplitude():
    # ω = A sin(Ω t): the mean square of dω/dt is A²Ω²/2 (5.2 with the 1/n mean)
    amp, om, n = 0.8, 2 * np.pi * 1.5, 20000
    t = np.arange(n) * DT
    f = AdaptiveThetaBiasKF(AdaptiveKFParams(subtract_noise_floor=False, sharpness_tau=0.5), DT)
    s = f.run(amp * np.sin(om * t), np.zeros(n)).extra["sharpness"]
    # discrete difference: (2/Δt) sin(ΩΔt/2) instead of Ω
    want = amp**2 * (2 / DT * math.sin(om * DT / 2)) ** 2 / 2
    assert np.mean(s[2000:]) == pytest.approx(want, rel=0.01)


def test_noise_floor_makes_a_still_noisy_gyro_read_calm(rng):
    n, sw = 20000, 0.006
    prm = AdaptiveKFParams(gyro_noise_std=sw, sharpness_tau=0.5)
    s_on = AdaptiveThetaBiasKF(prm, DT).run(rng.normal(0, sw, n), np.zeros(n))
    off = AdaptiveKFParams(gyro_noise_std=sw, sharpness_tau=0.5, subtract_noise_floor=False)
    s_off = AdaptiveThetaBiasKF(off, DT).run(rng.normal(0, sw, n), np.zeros(n))
    nu = 2 * sw**2 / DT**2  # E[(Δω/Δt)²] of white noise
    assert np.mean(s_off.extra["sharpness"][1000:]) == pytest.approx(nu, rel=0.05)
    assert np.mean(s_on.extra["sharpness"][1000:]) < 0.15 * nu


def test_beats_every_fixed_r_filter_on_a_motion_with_sharp_phases(rng):
    theta, omega, z, var = sharp_motion(rng)
    prm = AdaptiveKFParams(accel_angle_std=math.sqrt(4.4e-5))
    res = AdaptiveThetaBiasKF(prm, DT).run(omega, z)
    skip = slice(300, None)
    rmse = lambda a: float(np.sqrt(np.mean((a - theta)[skip] ** 2)))  # noqa: E731
    adaptive = rmse(res.angle)
    fixed = {
        s: rmse(ThetaBiasKF(ThetaBiasKFParams(accel_angle_std=s), DT).run(omega, z).angle)
        for s in (6.6e-3, 0.02, 0.05, 0.1, 0.2, 0.4)
    }
    assert adaptive < 0.9 * min(fixed.values()), (adaptive, fixed)
    assert adaptive < 0.7 * fixed[6.6e-3]  # the thesis's R at rest
    # R follows the sharpness: large in the bursts, near b in the calm phases
    t = np.arange(len(z)) * DT
    calm = ((t % 15.0) > 2.0) & ((t % 15.0) < 9.0)
    shake = ((t % 15.0) > 11.0) & ((t % 15.0) < 14.5)
    r = res.extra["r"]
    assert np.median(r[shake]) > 100 * np.median(r[calm])
    assert np.median(r[shake]) == pytest.approx(np.median(var[shake]), rel=0.5)


def test_two_halves_equal_one_run_and_update_equals_run(rng):
    _, omega, z, _ = sharp_motion(rng, n=800)
    prm = AdaptiveKFParams()
    full = AdaptiveThetaBiasKF(prm, DT).run(omega, z)
    f1 = AdaptiveThetaBiasKF(prm, DT)
    a = f1.run(omega[:333], z[:333])
    f2 = AdaptiveThetaBiasKF(prm, DT)
    f2.set_state(f1.get_state())
    b = f2.run(omega[333:], z[333:])
    np.testing.assert_allclose(np.concatenate([a.angle, b.angle]), full.angle, rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        np.concatenate([a.extra["r"], b.extra["r"]]), full.extra["r"], rtol=1e-12
    )
    f3 = AdaptiveThetaBiasKF(prm, DT)
    one = [f3.update(w, za) for w, za in zip(omega, z, strict=True)]
    np.testing.assert_allclose(one, full.angle, rtol=0, atol=1e-12)
    assert isinstance(f3.get_state(), AdaptiveKFState)
    with pytest.raises(TypeError, match="AdaptiveKFState"):
        f3.set_state(ThetaBiasKFState(np.zeros(2), np.eye(2), True))
    f3.reset()
    assert f3.sharpness == 0.0 and math.isnan(f3.get_state().omega_prev)


def test_param_errors():
    with pytest.raises(ValueError, match="sharpness_gain"):
        AdaptiveKFParams(sharpness_gain=-1.0)
    with pytest.raises(ValueError, match="sharpness_tau"):
        AdaptiveKFParams(sharpness_tau=0.0)
    with pytest.raises(TypeError, match="AdaptiveKFParams"):
        AdaptiveThetaBiasKF(ThetaBiasKFParams(), DT)
