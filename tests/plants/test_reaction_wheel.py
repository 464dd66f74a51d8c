"""Reaction-wheel pendulum: Lagrange model, conservation laws, linearisation, drive limits."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import control
from poise.plants import (
    DCMotorParams,
    DriveMode,
    ParameterError,
    ReactionWheelParams,
    ReactionWheelPendulum,
    finite_difference_jacobians,
    get_preset,
    simulate,
    simulate_ivp,
    to_nonlinear_iosystem,
)
from poise.plants.reaction_wheel import _motor_impl, _pack

CUBLI = get_preset("cubli").params


def frictionless(params: ReactionWheelParams, **kw: object) -> ReactionWheelParams:
    return dataclasses.replace(
        params, pivot_viscous=0.0, wheel_viscous=0.0, pivot_coulomb=0.0, wheel_coulomb=0.0, **kw
    )


def with_drive(params: ReactionWheelParams, drive: DriveMode, inductance: float = 0.0):
    motor = dataclasses.replace(params.motor, inductance=inductance)
    return dataclasses.replace(params, drive=drive, motor=motor)


# ---------------------------------------------------------------- closed forms


def test_unstable_pole_closed_form_frictionless() -> None:
    p = frictionless(CUBLI)
    plant = ReactionWheelPendulum(p)
    # By hand from the published values: M = (m_b l_b + m_w l_w) g, J = I_b + m_w l_w².
    M = (0.419 * 0.075 + 0.204 * 0.085) * 9.80665
    J = 3.34e-3 + 0.204 * 0.085**2
    A, _ = plant.linearize()
    eig = np.sort(np.linalg.eigvals(A).real)
    np.testing.assert_allclose(eig, [-math.sqrt(M / J), 0.0, math.sqrt(M / J)], atol=1e-12)
    assert plant.unstable_pole() == pytest.approx(math.sqrt(M / J), rel=1e-14)
    assert plant.unstable_pole() == pytest.approx(9.9670, abs=1e-4)


@pytest.mark.parametrize("drive", [DriveMode.CURRENT, DriveMode.VOLTAGE])
def test_characteristic_polynomial_matches_eigenvalues_with_friction(drive: DriveMode) -> None:
    plant = ReactionWheelPendulum(with_drive(CUBLI, drive))
    A, _ = plant.linearize()
    np.testing.assert_allclose(np.poly(A), plant.characteristic_polynomial(), rtol=1e-10)
    assert max(np.linalg.eigvals(A).real) == pytest.approx(plant.unstable_pole(), rel=1e-10)
    # Friction lowers the unstable pole below the frictionless √(M/J).
    assert plant.unstable_pole() < math.sqrt(CUBLI.gravity_torque / CUBLI.pivot_inertia)


# ---------------------------------------------------------------- conservation laws


def random_states(rng: np.random.Generator, n: int) -> np.ndarray:
    return np.column_stack(
        [rng.uniform(-1, 1, n), rng.uniform(-3, 3, n), rng.uniform(-300, 300, n)]
    )


@pytest.mark.parametrize("preset", ["cubli", "thesis"])
def test_angular_momentum_rate_is_gravity_minus_pivot_friction(preset: str) -> None:
    rng = np.random.default_rng(51)
    plant = get_preset(preset).plant()
    p = plant.params
    for x in random_states(rng, 50):
        u = rng.uniform(-1.5, 1.5) * plant.input_limit
        xd = plant.dynamics(x, u)
        h_dot = (p.pivot_inertia + p.wheel_inertia) * xd[1] + p.wheel_inertia * xd[2]
        f_b = p.pivot_viscous * x[1] + p.pivot_coulomb * math.tanh(x[1] / p.coulomb_speed)
        expected = p.gravity_torque * math.sin(x[0]) - f_b
        assert h_dot == pytest.approx(expected, rel=1e-10, abs=1e-13)


@pytest.mark.parametrize("preset", ["cubli", "thesis"])
def test_energy_rate_is_motor_power_minus_friction(preset: str) -> None:
    rng = np.random.default_rng(52)
    plant = get_preset(preset).plant()
    p = plant.params
    for x in random_states(rng, 50):
        u = rng.uniform(-1.5, 1.5) * plant.input_limit
        xd = plant.dynamics(x, u)
        th, om, wr = x
        e_dot = (
            p.pivot_inertia * om * xd[1]
            + p.wheel_inertia * (om + wr) * (xd[1] + xd[2])
            - p.gravity_torque * math.sin(th) * om
        )
        f_b = p.pivot_viscous * om + p.pivot_coulomb * math.tanh(om / p.coulomb_speed)
        f_w = p.wheel_viscous * wr + p.wheel_coulomb * math.tanh(wr / p.coulomb_speed)
        tau = plant.motor_torque(x, u)
        expected = tau * wr - f_b * om - f_w * wr
        assert e_dot == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_frictionless_energy_conserved_dop853_over_10_s() -> None:
    plant = ReactionWheelPendulum(frictionless(CUBLI))
    x0 = np.array([0.3, 0.0, 50.0])  # tilted, wheel spinning, no torque: swings through
    t = np.linspace(0.0, 10.0, 2001)
    traj = simulate_ivp(plant, x0, t, 0.0)
    e = np.array([plant.energy(x) for x in traj.x])
    assert np.max(np.abs(e - e[0])) / abs(e[0]) < 1e-6
    assert np.ptp(traj.x[:, 0]) > 3.0  # it really swung (a full turn and more)


def test_frictionless_energy_conserved_fixed_step_rk4_over_10_s() -> None:
    plant = ReactionWheelPendulum(frictionless(CUBLI))
    traj = simulate(plant, [0.3, 0.0, 50.0], 10.0, 1e-3, 0.0, substeps=1)
    e = np.array([plant.energy(x) for x in traj.x])
    assert np.max(np.abs(e - e[0])) / abs(e[0]) < 1e-6


def test_work_energy_theorem_under_constant_torque() -> None:
    """E(t) − E(0) = τ φ(t) without friction: the motor's work is torque × relative angle."""
    p = frictionless(CUBLI)
    plant = ReactionWheelPendulum(p)
    u = 1.0  # A, well inside the limits over this run
    tau = p.motor.torque_constant * u

    def f(t: float, y: np.ndarray) -> np.ndarray:
        return np.append(plant.dynamics(y[:3], u), y[2])

    from scipy.integrate import solve_ivp

    sol = solve_ivp(f, (0, 2.0), [0.2, 0.0, 0.0, 0.0], method="DOP853", rtol=1e-12, atol=1e-12)
    x_end, phi_end = sol.y[:3, -1], sol.y[3, -1]
    assert abs(x_end[2]) < p.motor.speed_limit
    work = tau * phi_end
    assert plant.energy(x_end) - plant.energy(sol.y[:3, 0]) == pytest.approx(work, rel=1e-8)


# ---------------------------------------------------------------- linearisation


@pytest.mark.parametrize(
    ("drive", "inductance"),
    [(DriveMode.CURRENT, 0.0), (DriveMode.VOLTAGE, 0.0), (DriveMode.VOLTAGE, 2e-4)],
)
def test_linearization_matches_finite_differences(drive: DriveMode, inductance: float) -> None:
    rng = np.random.default_rng(53)
    base = get_preset("thesis").params  # has Coulomb friction
    plant = ReactionWheelPendulum(with_drive(base, drive, inductance))
    lim = plant.input_limit
    for _ in range(20):
        x0 = np.array([rng.uniform(-1, 1), rng.uniform(-3, 3), rng.uniform(-100, 100)])
        if plant.n_states == 4:
            x0 = np.append(x0, rng.uniform(-1.0, 1.0))
        u0 = rng.uniform(-0.3, 0.3) * lim
        A, B = plant.linearize(x0, u0, include_coulomb=True)
        Af, Bf = finite_difference_jacobians(plant.dynamics, x0, u0, rel_step=1e-7)
        np.testing.assert_allclose(A, Af, rtol=1e-5, atol=1e-5 * np.abs(A).max())
        np.testing.assert_allclose(B, Bf, rtol=1e-5, atol=1e-8)


def test_linearization_matches_python_control_linearize() -> None:
    plant = get_preset("cubli").plant()
    x0, u0 = np.array([0.1, -0.5, 30.0]), 0.7
    lin = control.linearize(to_nonlinear_iosystem(plant), x0, [u0])
    A, B = plant.linearize(x0, u0)
    np.testing.assert_allclose(A, lin.A, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(B, lin.B, rtol=1e-5, atol=1e-6)


def test_default_linearization_omits_coulomb_slope() -> None:
    plant = get_preset("thesis").plant()
    A0, _ = plant.linearize()
    A1, _ = plant.linearize(include_coulomb=True)
    p = plant.params
    # At rest the smoothed Coulomb slope is F/ω_c; it is left out of the design model.
    assert A1[1, 1] - A0[1, 1] == pytest.approx(
        -p.pivot_coulomb / p.coulomb_speed / p.pivot_inertia
    )
    assert A0[1, 1] == pytest.approx(-p.pivot_viscous / p.pivot_inertia)


def test_linearization_on_saturated_branch_has_no_input_slope() -> None:
    plant = get_preset("cubli").plant()
    _, B = plant.linearize(np.zeros(3), 2 * plant.input_limit)
    np.testing.assert_array_equal(B, np.zeros((3, 1)))
    _, B = plant.linearize(np.array([0, 0, 600.0]), 1.0)  # past the speed limit
    np.testing.assert_array_equal(B, np.zeros((3, 1)))


def test_current_state_model() -> None:
    plant = ReactionWheelPendulum(with_drive(CUBLI, DriveMode.VOLTAGE, 1e-4))
    assert plant.n_states == 4 and plant.state_names[-1] == "current"
    xd = plant.dynamics([0, 0, 10.0, 0.5], 3.0)
    m = CUBLI.motor
    assert xd[3] == pytest.approx((3.0 - m.resistance * 0.5 - m.k_e * 10.0) / 1e-4)
    with pytest.raises(ParameterError, match="3-state"):
        plant.characteristic_polynomial()


# ---------------------------------------------------------------- drive limits


def test_current_drive_limits() -> None:
    plant = get_preset("cubli").plant()
    m = CUBLI.motor
    assert plant.motor_torque([0, 0, 0], 100.0) == pytest.approx(m.torque_constant * 5.0)
    assert plant.motor_torque([0, 0, 0], -2.0) == pytest.approx(-m.torque_constant * 2.0)
    # At 500 rad/s the back-EMF leaves (24 − 0.0251·500)/1 = 11.45 A headroom: no effect.
    assert plant.motor_torque([0, 0, 500.0], 5.0) == pytest.approx(m.torque_constant * 5.0)
    # At the speed limit, torque that would speed the wheel up is cut; braking is allowed.
    assert plant.motor_torque([0, 0, 548.7], 3.0) == 0.0
    assert plant.motor_torque([0, 0, 548.7], -3.0) == pytest.approx(-3.0 * m.torque_constant)
    assert plant.motor_torque([0, 0, -548.7], -3.0) == 0.0


def test_voltage_headroom_limits_current_drive() -> None:
    motor = DCMotorParams(
        torque_constant=0.02, resistance=2.0, current_limit=5.0, voltage_limit=10.0,
        speed_limit=1000.0,
    )  # fmt: skip
    plant = ReactionWheelPendulum(dataclasses.replace(CUBLI, motor=motor))
    # At 400 rad/s: back-EMF 8 V, so at most (10 − 8)/2 = 1 A forward.
    assert plant.motor_torque([0, 0, 400.0], 5.0) == pytest.approx(0.02 * 1.0)
    assert plant.motor_torque([0, 0, 400.0], -5.0) == pytest.approx(-0.02 * 5.0)


def test_voltage_drive_current_follows_ohms_law() -> None:
    plant = get_preset("thesis").plant()
    m = plant.params.motor
    assert plant.motor_torque([0, 0, 100.0], 6.0) == pytest.approx(
        m.torque_constant * (6.0 - m.k_e * 100.0) / m.resistance
    )
    assert plant.motor_torque([0, 0, 0.0], 50.0) == pytest.approx(m.torque_constant * 2.0)


def test_kernel_and_python_motor_models_agree() -> None:
    from poise.plants.motor import motor_current, speed_limited_torque

    rng = np.random.default_rng(54)
    for preset in ("cubli", "thesis"):
        p = get_preset(preset).params
        packed = _pack(p)
        for _ in range(200):
            w = rng.uniform(-900, 900)
            u = rng.uniform(-2, 2) * (5.0 if p.drive is DriveMode.CURRENT else 15.0)
            ref = speed_limited_torque(
                p.motor, p.motor.torque_constant * motor_current(p.motor, p.drive, u, w), w
            )
            assert _motor_impl(u, w, 0.0, packed)[0] == pytest.approx(ref, abs=1e-15)


# ---------------------------------------------------------------- bad parameters


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"body_mass": -0.4}, "body_mass must be a finite positive"),
        ({"wheel_inertia": float("nan")}, "wheel_inertia"),
        ({"pivot_viscous": -1e-3}, "pivot_viscous must be a finite non-negative"),
        ({"body_inertia": 1e-3}, "parallel-axis"),
        ({"drive": "current"}, "DriveMode"),
        ({"motor": None}, "DCMotorParams"),
    ],
)
def test_non_physical_parameters_rejected(change: dict, match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        dataclasses.replace(CUBLI, **change)


def test_bad_state_and_input_shapes() -> None:
    from poise.errors import InputShapeError, NonFiniteInputError

    plant = get_preset("cubli").plant()
    with pytest.raises(InputShapeError, match=r"shape \(3,\)"):
        plant.dynamics([0.0, 0.0], 0.0)
    with pytest.raises(InputShapeError, match="scalar"):
        plant.dynamics([0.0, 0.0, 0.0], [1.0, 2.0])
    with pytest.raises(NonFiniteInputError):
        plant.dynamics([0.0, np.nan, 0.0], 0.0)
    with pytest.raises(ParameterError, match="dt"):
        plant.step([0.0, 0.0, 0.0], 0.0, -1.0)
