"""Mass properties of the air-bearing platform: identification, excitation, balancing, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from poise.calibrate.mass_properties import (
    MassSite,
    PoorExcitationWarning,
    SlidingMass,
    balance_masses,
    design_excitation,
    equilibrium_attitude,
    identify_from_run,
    identify_mass_properties,
    simulate_excitation,
)
from poise.errors import InputShapeError, ParameterError
from poise.plants.platform_presets import cubesat_platform_params
from poise.rotation.dcm import matrix_from_quaternion
from poise.rotation.quaternion import quat_multiply

_IJ = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


@pytest.fixture(scope="module")
def params():
    return cubesat_platform_params()


@pytest.fixture(scope="module")
def run60(params):
    """The must-show run: 60 s, consumer-MEMS IMU (calibrated), encoders, MEKF attitude."""
    return simulate_excitation(params, seed=3, duration=60.0)


@pytest.fixture(scope="module")
def est60(run60):
    return identify_from_run(run60)


def _truth_theta(p):
    return np.r_[[p.inertia[a, b] for a, b in _IJ], p.unbalance]


# ------------------------------------------------------------------ exact signals


def test_momentum_method_exact_on_true_signals(run60, params):
    """With the true rate, wheel speeds and attitude only quadrature error is left."""
    est = identify_mass_properties(
        run60.t, run60.rate_true, run60.wheel_speed_true, None, run60.q_true, params.wheels,
        mass=params.mass, encoder_centred=True,
    )  # fmt: skip
    assert np.allclose(est.inertia, params.inertia, rtol=0, atol=1e-7)
    assert np.allclose(est.com_offset, params.com_offset, rtol=0, atol=1e-9)
    assert est.drag == pytest.approx(params.bearing_drag, abs=1e-7)


def test_differential_method_exact_on_true_signals(run60, params):
    """The body-frame equation with Savitzky–Golay derivatives, noise-free: exact too."""
    rot = matrix_from_quaternion(run60.q_true)
    gb = np.einsum("nji,j->ni", rot, np.array([0.0, 0.0, -params.gravity]))
    est = identify_mass_properties(
        run60.t, run60.rate_true, run60.wheel_speed_true, None, None, params.wheels,
        mass=params.mass, gravity_body=gb, encoder_centred=True, sg_window_s=0.3,
    )  # fmt: skip
    assert est.method == "differential"
    assert np.allclose(est.inertia, params.inertia, rtol=0, atol=2e-6)
    assert np.allclose(est.com_offset, params.com_offset, rtol=0, atol=1e-8)


def test_constant_heading_error_drops_out(run60, params):
    """A rotation of the Earth frame about the vertical leaves g_E and the estimate alone."""
    yaw = np.array([np.cos(0.35), 0.0, 0.0, np.sin(0.35)])
    q2 = quat_multiply(np.broadcast_to(yaw, run60.q_est.shape), run60.q_est)
    a = identify_from_run(run60)
    b = identify_mass_properties(
        run60.t, run60.gyr, run60.wheel_speed, None, q2, params.wheels, mass=params.mass
    )
    assert np.allclose(a.theta, b.theta, rtol=1e-9, atol=1e-12)


# ------------------------------------------------------------------ must show


def test_must_show_inertia_1pct_and_offset_01mm(est60, params):
    """Issue 13: inertia within 1 % and offset within 0.1 mm, 60 s, consumer-MEMS IMU."""
    lam_true = np.linalg.eigvalsh(params.inertia)
    entry_err = np.abs(est60.inertia - params.inertia) / lam_true[-1]
    assert entry_err.max() < 0.01
    assert np.all(np.abs(est60.principal_moments - lam_true) / lam_true < 0.01)
    off_err = np.linalg.norm(est60.com_offset - params.com_offset)
    assert off_err < 1e-4
    assert off_err < 3e-6  # and in fact to a few µm (the 0.1 mm target is loose)


def test_truth_inside_intervals(est60, params):
    lo, hi = est60.interval(0.95)
    truth = _truth_theta(params)
    inside = (truth >= lo[:9]) & (truth <= hi[:9])
    assert inside.sum() >= 8
    k = est60.quantile(0.95)
    lam_true = np.linalg.eigvalsh(params.inertia)
    assert np.all(np.abs(est60.principal_moments - lam_true) <= k * est60.principal_moments_std)
    assert est60.condition < 100


def test_principal_moments_and_axes(est60):
    v, lam = est60.principal_axes, est60.principal_moments
    assert np.allclose(v @ np.diag(lam) @ v.T, est60.inertia, atol=1e-14)
    assert np.linalg.det(v) == pytest.approx(1.0)
    # delta method against a finite-difference Jacobian of the eigenvalues
    base = np.linalg.eigvalsh(est60.inertia)
    grad = np.empty((3, 6))
    for c, (a, b) in enumerate(_IJ):
        dj = np.zeros((3, 3))
        dj[a, b] = dj[b, a] = 1e-7
        grad[:, c] = (np.linalg.eigvalsh(est60.inertia + dj) - base) / 1e-7
    ref = np.sqrt(np.diag(grad @ est60.covariance[:6, :6] @ grad.T))
    assert np.allclose(est60.principal_moments_std, ref, rtol=1e-4)


def test_to_dict_is_json(est60):
    d = est60.to_dict()
    text = json.dumps(d)
    assert "inertia_kg_m2" in text and d["parameters"]["Jxx"]["ci"][0] < d["inertia_kg_m2"][0][0]


# ------------------------------------------------------------------ excitation


def test_excitation_design():
    t, tq = design_excitation(60.0, 100.0, 1e-3, 0.05, 1.0, rest_s=2.0, taper_s=3.0)
    assert t.shape == (6000,) and tq.shape == (6000, 3)
    assert np.all(tq[t < 2.0] == 0.0)
    mid = (t > 6.0) & (t < 56.0)
    assert np.allclose(np.sqrt(np.mean(tq[mid] ** 2, axis=0)), 1e-3, rtol=0.15)
    # interleaved harmonics: the axes are uncorrelated
    c = np.corrcoef(tq[t >= 2.0].T)
    assert np.all(np.abs(c[np.triu_indices(3, 1)]) < 0.1)
    with pytest.raises(ParameterError):
        design_excitation(5.0)


def test_run_within_limits(run60, params):
    assert run60.max_tilt < np.radians(30.0)
    assert np.all(np.abs(run60.wheel_speed_true) < params.wheels.speed_limits)
    assert np.all(np.abs(run60.wheel_torque) <= params.wheels.torque_limits + 1e-15)
    # starts at rest at the gravity equilibrium: the offset straight down
    r_e = matrix_from_quaternion(equilibrium_attitude(params)) @ params.com_offset
    assert np.allclose(r_e / np.linalg.norm(r_e), [0.0, 0.0, -1.0], atol=1e-12)
    assert np.allclose(run60.q_true[0], equilibrium_attitude(params))


def _spin(rate, dt):
    """Attitudes integrated from body rates (exact per-step exponential), shape (N, 4)."""
    q = np.empty((len(rate), 4))
    q[0] = [1.0, 0.0, 0.0, 0.0]
    for k in range(1, len(rate)):
        w = rate[k - 1] * dt
        a = np.linalg.norm(w)
        dq = np.r_[np.cos(a / 2), np.sinc(a / (2 * np.pi)) * w / 2]
        q[k] = quat_multiply(q[k - 1], dq)
    return q


def test_poor_excitation_warns_or_raises(params):
    """Turning about z only leaves the unbalance's z unobservable (an error); a faint tilt
    makes it observable but poorly (a warning)."""
    n = 3000
    t = np.arange(n) / 100.0
    rate = np.zeros((n, 3))
    rate[:, 2] = 0.02 * np.sin(2 * np.pi * 0.3 * t)
    speed = (rate @ params.inertia.T) / -2e-5  # wheel momentum cancels J ω (no gravity)
    with pytest.raises(ParameterError, match="unobservable"):
        identify_mass_properties(
            t, rate, speed, None, _spin(rate, 0.01), params.wheels, mass=6.0,
            encoder_centred=True,
        )  # fmt: skip
    rate[:, 0] = 2e-5 * np.sin(2 * np.pi * 0.11 * t)
    rate[:, 1] = 2e-5 * np.cos(2 * np.pi * 0.13 * t)
    speed = (rate @ params.inertia.T) / -2e-5
    gyr = rate + np.random.default_rng(5).normal(0.0, 1e-3, rate.shape)  # a MEMS gyro's noise
    with pytest.warns(PoorExcitationWarning, match="poor excitation"):
        identify_mass_properties(
            t, gyr, speed, None, _spin(rate, 0.01), params.wheels, mass=6.0,
            encoder_centred=True,
        )  # fmt: skip


def test_input_errors(run60, params):
    args = (run60.t, run60.gyr, run60.wheel_speed, None, run60.q_est, params.wheels)
    with pytest.raises(InputShapeError, match="gyr"):
        identify_mass_properties(run60.t, run60.gyr[:, :2], *args[2:], mass=6.0)
    with pytest.raises(ParameterError, match="mass"):
        identify_mass_properties(*args, mass=0.0)
    with pytest.raises(ParameterError, match="method"):
        identify_mass_properties(*args, mass=6.0, method="magic")
    with pytest.raises(ParameterError, match="needs q or gravity_body"):
        identify_mass_properties(*args[:4], None, params.wheels, mass=6.0)
    with pytest.raises(InputShapeError, match="wheel_torque"):
        identify_mass_properties(*args[:3], np.zeros((3, 3)), *args[4:], mass=6.0)


# ------------------------------------------------------------------ balancing


def test_balance_closed_form(est60):
    """Three trims on x, y, z at the centre: s_i = −(M r)_i / m; parallel-axis inertia."""
    m = 0.2
    trims = [SlidingMass(m, np.eye(3)[i]) for i in range(3)]
    bal = balance_masses(est60, trims)
    assert np.allclose(bal.moves, -est60.unbalance / m, rtol=1e-6, atol=1e-12)
    assert np.allclose(bal.predicted_offset, 0.0, atol=1e-12)
    s = bal.moves
    expect = est60.inertia + sum(m * (s[i] ** 2) * (np.eye(3) - np.outer(*[np.eye(3)[i]] * 2))
                                 for i in range(3))  # fmt: skip
    assert np.allclose(bal.new_inertia, expect, atol=1e-15)
    cov = est60.covariance[6:9, 6:9] / est60.mass**2
    assert np.allclose(bal.offset_std, np.sqrt(np.diag(cov)))


def test_balance_travel_and_sites(est60):
    """A screw's travel binds; a mass site makes up what is left (and adds to the mass)."""
    trims = [
        SlidingMass(0.1, [1.0, 0.0, 0.0], travel=(-1e-4, 1e-4)),
        SlidingMass(0.1, [0.0, 1.0, 0.0], position=[0.0, 0.05, 0.0]),
    ]
    bal = balance_masses(est60, trims)
    assert -1e-4 - 1e-12 <= bal.moves[0] <= 1e-4 + 1e-12
    assert np.linalg.norm(bal.predicted_offset) > 1e-6  # z not reachable
    site = MassSite(position=[0.0, 0.0, 0.1], max_mass=0.05)
    bal2 = balance_masses(est60, [SlidingMass(0.1, [1, 0, 0]), SlidingMass(0.1, [0, 1, 0])],
                          [site])  # fmt: skip
    assert bal2.added[0] == pytest.approx(-est60.unbalance[2] / 0.1, rel=1e-6)
    assert bal2.new_mass == pytest.approx(est60.mass + bal2.added[0])
    assert np.allclose(bal2.predicted_offset, 0.0, atol=1e-10)
    with pytest.raises(ParameterError):
        balance_masses(est60)
    with pytest.raises(ParameterError):
        SlidingMass(0.1, [1, 0, 0], travel=(0.01, 0.02))


def test_balance_in_simulation(est60, params):
    """Apply the moves to the true platform, re-identify: the offset drops below the CI."""
    trims = [SlidingMass(0.1, np.eye(3)[i], position=0.05 * np.eye(3)[i]) for i in range(3)]
    bal = balance_masses(est60, trims)
    new_params = bal.apply_to(params)
    r_true = np.linalg.norm(new_params.com_offset)
    assert r_true <= bal.offset_bound
    assert r_true < 0.1 * np.linalg.norm(params.com_offset)
    assert np.allclose(new_params.inertia - params.inertia, bal.new_inertia - est60.inertia)
    run2 = simulate_excitation(new_params, seed=11, duration=40.0)
    est2 = identify_from_run(run2)
    k = est2.quantile(0.95)
    # the re-identified offset is zero within its interval, and the interval holds the truth
    assert np.all(np.abs(est2.com_offset) <= k * est2.com_offset_std)
    assert np.all(np.abs(est2.com_offset - new_params.com_offset) <= k * est2.com_offset_std)
    lam = np.linalg.eigvalsh(new_params.inertia)
    assert np.all(np.abs(est2.principal_moments - lam) / lam < 0.01)


# ------------------------------------------------------------------ CLI


def test_cli_simulate_and_file(tmp_path):
    from poise.cli import main

    runner = CliRunner()
    csv = tmp_path / "run.csv"
    res = runner.invoke(
        main, ["calibrate", "platform", "--simulate", "--duration", "40", "--save", str(csv),
               "--json", "-"],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    sim = json.loads(res.stdout)
    truth = np.array(sim["truth"]["com_offset_m"])
    assert np.linalg.norm(np.array(sim["estimate"]["com_offset_m"]) - truth) < 1e-4
    res2 = runner.invoke(main, ["calibrate", "platform", str(csv), "--mass", "6"])
    assert res2.exit_code == 0, res2.output
    assert "Principal moments" in res2.stdout and "mm" in res2.stdout
    res3 = runner.invoke(main, ["calibrate", "platform", str(csv)])
    assert res3.exit_code != 0 and "--mass" in res3.output
