"""Slews: the eigen-axis profile against closed forms, and closed-loop slews of the preset."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid
from scipy.spatial.transform import Rotation

from poise.control._attitude_kernels import quat_error_impl
from poise.control.attitude3d import QuaternionPD
from poise.control.slew import EigenAxisSlew, bang_bang_time, simulate_slew, trapezoid_time
from poise.control.thruster_slew import ThrusterSlew
from poise.plants import AirBearingPlatform, cubesat_platform, cubesat_platform_params
from poise.plants.actuators3d import cubesat_thrusters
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


def test_closed_loop_90_degree_slew_of_the_preset_against_the_bounds() -> None:
    """The must-show: a 90° eigen-axis slew about z of ``cubesat_platform`` at 100 Hz."""
    pl = cubesat_platform()
    slew = EigenAxisSlew.for_platform(pl, Q0, Q90Z)
    # limits: 0.8 × the wheel envelopes along J_s ê (torque) and J ê (momentum)
    je = pl.params.inertia @ slew.axis
    rate_env = 628.3185307179587 * 2e-5 / je[2] * (1.0 - 1e-6)  # the z wheel binds
    assert slew.envelope_rate == pytest.approx(rate_env, rel=1e-3)
    # the bound for the unmargined limits: trapezoid, since ω_max²/a < θ
    bound = slew.time_optimal_bound()
    assert bound == pytest.approx(
        trapezoid_time(math.pi / 2, slew.envelope_acc, slew.envelope_rate), rel=1e-12
    )
    assert bound > bang_bang_time(math.pi / 2, slew.envelope_acc)
    # margins 0.8/0.8: T = θ/(0.8 ω) + 0.8 ω/(0.8 a) — 21 % over the bound here
    assert slew.duration / bound == pytest.approx(1.212, abs=0.01)
    pd = QuaternionPD.from_bandwidth(pl, 1.0, 1.0, gravity_compensation=True)
    run = simulate_slew(pl, pd, slew, dt=0.01, t_end=slew.duration + 10.0)
    m = run.metrics
    assert m.settling_time <= slew.duration + 0.5  # 0.1° band
    assert m.overshoot_deg < 0.05
    # peak wheel speed: the z wheel holds H = 0, Ω_z = −(Jê)_z ω_p / I_w, within 2 %
    omega_z = je[2] * slew.peak_rate / 2e-5
    assert m.peak_wheel_speed == pytest.approx(omega_z, rel=0.02)
    assert m.peak_wheel_speed < 628.0
    # within the band at the end; not 0: the level gravity torque of the 5 µm / −3 µm offset
    # (3.4e-4 N·m) has by then filled the x/y wheels to ~90 % (test_momentum), and the drives'
    # back-EMF limit takes the compensation's edge off
    assert m.final_error_deg < 0.1
    # without gravity compensation the level torque of the x/y offset and the friction of the
    # spun-up wheels leave the static error K_p δθ = τ_g + A f(Ω)
    pd_plain = QuaternionPD.from_bandwidth(pl, 1.0, 1.0)
    plain = simulate_slew(pl, pd_plain, slew, dt=0.01, t_end=slew.duration + 10.0)
    xf = plain.x[-1]
    w = pl.params.wheels
    fric = w.viscous * xf[7:] + w.coulomb * np.tanh(xf[7:] / w.coulomb_speed)
    tau = pl.gravity_torque(xf[:4]) + w.axes @ fric
    expect = math.degrees(np.linalg.norm(tau[:2] / pd_plain.kp[:2]))
    assert plain.metrics.final_error_deg == pytest.approx(expect, rel=0.03)


def test_thruster_slew_fuel_against_gamma_2_i_omega() -> None:
    pl = AirBearingPlatform(cubesat_platform_params(com_offset=(0.0, 0.0, -20e-6)))
    th = cubesat_thrusters()
    ts = ThrusterSlew(pl, th, Q0, Q90Z, rate_max=math.radians(5.0))
    i_n = pl.params.inertia[2, 2]
    assert ts.ideal_fuel == pytest.approx(th.gamma * 2 * i_n * math.radians(5.0), rel=1e-12)
    assert ts.impulsive_time == pytest.approx(18.0, rel=1e-12)  # α / ω_max
    assert ts.slew.duration == pytest.approx(18.0 + ts.burn_time, rel=1e-12)
    run = ts.run(t_end=ts.slew.duration + 10.0)
    # the two burns spend the thesis's γ ΔL each, to the quantisation of their last pulses
    bit_fuel = th.gamma * 2 * 0.05 * 0.15 * th.min_on_time
    assert abs(run.fuel_burns - run.ideal_fuel) < 4 * bit_fuel
    # and the least fuel of body-axis couples is the L1 bound, never beaten
    assert run.fuel_slew >= run.l1_fuel * (1 - 1e-9)
    assert run.fuel_ratio < 1.2
    assert run.settling_time <= ts.slew.duration + 1.0
    assert run.final_error_deg < 0.1
