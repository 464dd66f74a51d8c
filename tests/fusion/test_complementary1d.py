"""Tests of the 1-D complementary filter (thesis 3.37–3.40), against a plain-Python reference,
scipy.signal.lfilter and the closed-form steady state."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy import signal

from poise.errors import InputShapeError, NonFiniteInputError, PoiseError, UnitsWarning
from poise.fusion.complementary1d import (
    THESIS_GAIN,
    Complementary1D,
    Complementary1DParams,
    Complementary1DState,
    complementary_transfer_functions,
)

DT = 0.01


def reference(omega, z, dt, tau, wrap=False, theta=0.0, initialized=False):
    """Plain-Python (3.39) in its original form θ = c(θ + Δt ω) + (1 − c) θ_acc."""
    out = []
    dts = np.broadcast_to(np.asarray(dt, dtype=float), omega.shape)
    for w, za, h in zip(omega, z, dts, strict=True):
        c = tau / (tau + h)
        pred = theta + h * w if math.isfinite(w) else theta
        if math.isfinite(za):
            if not initialized:
                theta, initialized = za, True
            elif wrap:
                e = (za - pred + math.pi) % (2 * math.pi) - math.pi
                theta = pred + (1 - c) * e
            else:
                theta = c * pred + (1 - c) * za
        else:
            theta = pred
        if wrap:
            theta = (theta + math.pi) % (2 * math.pi) - math.pi
        out.append(theta)
    return np.array(out)


def motion(rng, n=2000, dt=DT, bias=0.02):
    t = np.arange(n) * dt
    theta = 0.4 * np.sin(1.3 * t) + 0.1 * np.sin(4.1 * t)
    w = 0.4 * 1.3 * np.cos(1.3 * t) + 0.41 * np.cos(4.1 * t)
    omega = w + bias + rng.normal(0, 0.006, n)
    z = theta + rng.normal(0, 0.02, n)
    return theta, omega, z


def with_gaps(rng, omega, z):
    omega, z = omega.copy(), z.copy()
    omega[rng.choice(len(omega), 40, replace=False)] = np.nan
    omega[7] = np.inf
    z[rng.choice(len(z), 60, replace=False)] = np.nan
    z[11] = -np.inf
    z[0] = np.nan  # initialisation waits for the first finite accelerometer angle
    return omega, z


@pytest.mark.parametrize("wrap", [False, True])
def test_kernel_matches_reference_sample_by_sample(rng, wrap):
    _, omega, z = motion(rng)
    omega, z = with_gaps(rng, omega, z)
    dt = DT * (1 + 0.2 * rng.uniform(-1, 1, len(z)))  # jitter
    dt[500] = 0.5  # a gap
    f = Complementary1D(Complementary1DParams(gain=0.95, wrap=wrap), dt=DT)
    res = f.run(omega, z, dt)
    ref = reference(omega, z, dt, f.tau, wrap)
    np.testing.assert_allclose(res.angle, ref, rtol=0, atol=1e-12)
    assert np.isfinite(res.angle).all()
    np.testing.assert_array_equal(res.flags["invalid_gyr"], ~np.isfinite(omega))
    np.testing.assert_array_equal(res.flags["invalid_acc"], ~np.isfinite(z))
    assert res.bias is None and res.angle_var is None


def test_matches_scipy_lfilter(rng):
    # θ_k = c θ_{k-1} + c Δt ω_k + (1 − c) z_k: a first-order IIR filter
    _, omega, z = motion(rng)
    c = 0.97
    p = Complementary1DParams(gain=c, init_from_acc=False, theta0=0.0)
    got = Complementary1D(p, DT).run(omega, z).angle
    want = signal.lfilter([1.0], [1.0, -c], c * DT * omega + (1 - c) * z)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    tf = complementary_transfer_functions(c, DT)
    via_tf = signal.lfilter(*tf["rate"], omega) + signal.lfilter(*tf["low"], z)
    np.testing.assert_allclose(got, via_tf, rtol=0, atol=1e-12)


def test_transfer_functions_are_complementary():
    c, dt = 0.97, DT
    tf = complementary_transfer_functions(c, dt)
    w = np.linspace(1e-4, np.pi, 400)
    _, hh = signal.freqz(*tf["high"], worN=w)
    _, hl = signal.freqz(*tf["low"], worN=w)
    np.testing.assert_allclose(hh + hl, 1.0, atol=1e-12)
    _, h0 = signal.freqz(*tf["low"], worN=[0.0])
    assert abs(h0[0] - 1.0) < 1e-12  # low-pass: unit DC gain (3.37's α/(1+αs) has gain α)
    _, g0 = signal.freqz(*tf["high"], worN=[0.0])
    assert abs(g0[0]) < 1e-12  # high-pass: gyro bias (DC) is rejected
    # at low frequency the discrete low-pass follows G_low(s) = 1/(1 + τ s)
    tau = c * dt / (1 - c)
    f_hz = np.array([0.05, 0.2, 0.5])
    _, hz = signal.freqz(*tf["low"], worN=2 * np.pi * f_hz * dt)
    g = 1.0 / (1.0 + 1j * 2 * np.pi * f_hz * tau)
    np.testing.assert_allclose(hz, g, atol=0.02)
    # the ω path is τ/(1 + τ s) (the high-pass applied to the integral of ω)
    _, hr = signal.freqz(*tf["rate"], worN=2 * np.pi * f_hz * dt)
    np.testing.assert_allclose(hr, tau / (1.0 + 1j * 2 * np.pi * f_hz * tau), atol=0.01 * tau)


def test_gain_and_time_constant():
    p = Complementary1DParams()
    assert p.gain_for(DT) == pytest.approx(THESIS_GAIN, abs=1e-15)
    assert p.tau_for(DT) == pytest.approx(0.97 * DT / 0.03, rel=1e-14)
    q = Complementary1DParams(tau=0.5)
    assert q.gain_for(0.01) == pytest.approx(0.5 / 0.51, rel=1e-14)  # (3.40)
    # the same tau at two rates: gain from tau, and back
    assert Complementary1DParams(gain=q.gain_for(0.02)).tau_for(0.02) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="not both"):
        Complementary1DParams(gain=0.9, tau=0.3)
    with pytest.raises(ValueError, match="gain must be in"):
        Complementary1DParams(gain=1.0)
    with pytest.raises(ValueError, match="tau must be"):
        Complementary1DParams(tau=-1.0)


def test_steady_state_error_from_gyro_bias_is_tau_times_bias():
    # constant angle, constant rate bias b: θ → θ_true + τ b (exactly, discrete)
    b, tau, n = 0.03, 0.2, 3000
    f = Complementary1D(Complementary1DParams(tau=tau), DT)
    out = f.run(np.full(n, b), np.full(n, 0.25)).angle
    c = tau / (tau + DT)
    assert out[-1] == pytest.approx(0.25 + c * DT * b / (1 - c), abs=1e-12)
    assert out[-1] == pytest.approx(0.25 + tau * b, abs=1e-12)


def test_tracks_motion_better_than_either_sensor(rng):
    theta, omega, z = motion(rng, n=6000, bias=0.0)
    res = Complementary1D(Complementary1DParams(tau=0.5), DT).run(omega, z)
    rmse = np.sqrt(np.mean((res.angle - theta)[300:] ** 2))
    assert rmse < 0.4 * np.sqrt(np.mean((z - theta) ** 2))


def test_two_halves_equal_one_run(rng):
    _, omega, z = motion(rng)
    omega, z = with_gaps(rng, omega, z)
    dt = DT * (1 + 0.1 * rng.uniform(-1, 1, len(z)))
    p = Complementary1DParams(gain=0.9)
    full = Complementary1D(p, DT).run(omega, z, dt).angle
    a = Complementary1D(p, DT)
    first = a.run(omega[:777], z[:777], dt[:777]).angle
    b = Complementary1D(p, DT)
    b.set_state(a.get_state())
    second = b.run(omega[777:], z[777:], dt[777:]).angle
    np.testing.assert_array_equal(np.concatenate([first, second]), full)
    # one sample at a time equals the batch
    c = Complementary1D(p, DT)
    one = [c.update(w, za, h) for w, za, h in zip(omega[:50], z[:50], dt[:50], strict=True)]
    np.testing.assert_array_equal(one, full[:50])
    assert c.angle == one[-1]
    c.reset()
    assert c.get_state() == Complementary1DState(0.0, False)
    with pytest.raises(TypeError, match="Complementary1DState"):
        c.set_state((0.0, True))


def test_wrap_handles_the_pi_crossing():
    n = 1000
    truth = 2.8 + 0.002 * np.arange(n)  # passes +π after ~170 samples
    omega = np.full(n, 0.002 / DT)
    z = (truth + np.pi) % (2 * np.pi) - np.pi
    wrapped = Complementary1D(Complementary1DParams(gain=0.9, wrap=True), DT).run(omega, z).angle
    err = (wrapped - truth + np.pi) % (2 * np.pi) - np.pi
    assert np.abs(err).max() < 1e-9
    assert (wrapped > -np.pi).all() and (wrapped <= np.pi).all()
    plain = Complementary1D(Complementary1DParams(gain=0.9), DT).run(omega, z).angle
    assert np.abs((plain - truth + np.pi) % (2 * np.pi) - np.pi).max() > 1.0  # why wrap exists


def test_bad_samples_hold_and_skip():
    f = Complementary1D(Complementary1DParams(gain=0.5), DT)
    res = f.run([0.0, np.nan, 1.0, np.nan], [1.0, 1.0, np.nan, np.nan])
    # 1: first acc initialises; 2: gyro NaN -> held, corrected towards 1.0 (no change);
    # 3: acc NaN -> prediction 1 + 0.01; 4: both NaN -> held
    np.testing.assert_allclose(res.angle, [1.0, 1.0, 1.01, 1.01], atol=1e-15)
    np.testing.assert_array_equal(res.flags["invalid_gyr"], [False, True, False, True])
    np.testing.assert_array_equal(res.flags["invalid_acc"], [False, False, True, True])


def test_init_from_acc_false_starts_at_theta0():
    f = Complementary1D(Complementary1DParams(gain=0.5, init_from_acc=False, theta0=0.2), DT)
    assert f.update(0.0, 1.0) == pytest.approx(0.6)


def test_dt_errors():
    f = Complementary1D(dt=DT)
    with pytest.raises(PoiseError, match=r"dt must be > 0 s .* first at index 2"):
        f.run(np.zeros(4), np.zeros(4), [0.01, 0.01, 0.0, 0.01])
    with pytest.raises(PoiseError, match="positive sample period"):
        f.run(np.zeros(4), np.zeros(4), -0.01)
    with pytest.raises(NonFiniteInputError, match="dt holds NaN"):
        f.run(np.zeros(4), np.zeros(4), [0.01, np.nan, 0.01, 0.01])
    with pytest.raises(InputShapeError, match=r"dt must be a scalar or have shape \(4,\)"):
        f.run(np.zeros(4), np.zeros(4), [0.01, 0.01])
    with pytest.raises(PoiseError, match="positive sample period"):
        Complementary1D(dt=0.0)


def test_shape_errors():
    f = Complementary1D()
    with pytest.raises(InputShapeError, match="lengths differ"):
        f.run(np.zeros(3), np.zeros(4))
    with pytest.raises(InputShapeError, match=r"omega must have shape \(N,\)"):
        f.run(np.zeros((3, 1)), np.zeros(3))
    with pytest.raises(InputShapeError, match="one number"):
        f.update([0.0, 1.0], 0.0)
    with pytest.raises(TypeError, match="Complementary1DParams"):
        Complementary1D(object())  # type: ignore[arg-type]


def test_units_warnings(rng):
    _, omega, z = motion(rng)
    with pytest.warns(UnitsWarning, match="is it in °/s"):
        Complementary1D().run(np.rad2deg(omega) * 40, z)  # peaks ~1300 °/s
    with pytest.warns(UnitsWarning, match="beyond 2000 °/s"):
        Complementary1D().run(np.full(10, 5000.0), np.zeros(10))
    with pytest.warns(UnitsWarning, match="looks like degrees"):
        Complementary1D().run(omega, np.rad2deg(z) * 30)
    f = Complementary1D()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        f.run(omega, z)  # SI input: silent
    with pytest.warns(UnitsWarning):
        f.update(100.0, 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        f.update(100.0, 0.0)  # warned once per instance
