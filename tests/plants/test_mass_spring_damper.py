"""Mass–spring–damper: canonical form, corrected impulse response (4.2), linearisation."""

from __future__ import annotations

import math

import numpy as np
import pytest

import control
from poise.plants import (
    MassSpringDamper,
    MassSpringDamperParams,
    ParameterError,
    finite_difference_jacobians,
)


def test_defaults_give_damped_frequency_10() -> None:
    p = MassSpringDamperParams()
    assert p.damped_frequency == pytest.approx(10.0, rel=1e-15)
    assert p.natural_frequency == pytest.approx(math.sqrt(101.0))
    assert p.damping_ratio == pytest.approx(2.0 / (2 * math.sqrt(101.0)))


def test_from_canonical_round_trip() -> None:
    p = MassSpringDamperParams.from_canonical(zeta=0.3, omega_n=4.0, mass=2.0)
    assert p.damping_ratio == pytest.approx(0.3)
    assert p.natural_frequency == pytest.approx(4.0)
    plant = MassSpringDamper(p)
    A, B = plant.linearize()
    # (4.31) scaled by 1/m: poles of 1/(s² + 2ζω_n s + ω_n²)
    np.testing.assert_allclose(np.poly(A), [1.0, 2 * 0.3 * 4.0, 16.0], rtol=1e-12)
    np.testing.assert_allclose(B, [[0.0], [0.5]])


def test_impulse_response_closed_form_matches_python_control() -> None:
    plant = MassSpringDamper(MassSpringDamperParams(mass=2.0, damping=1.0, stiffness=50.0))
    num, den = plant.transfer_function_coefficients()
    t = np.linspace(0, 3, 601)
    resp = control.impulse_response(control.tf(num, den), T=t)
    np.testing.assert_allclose(plant.impulse_response(t), resp.outputs, atol=1e-10)
    # The impulse c gives initial momentum m ẏ(0⁺) = c (the amplitude the thesis drops).
    c = 0.7
    h = plant.impulse_response(np.array([0.0, 1e-7]), impulse=c)
    assert 2.0 * (h[1] - h[0]) / 1e-7 == pytest.approx(c, rel=1e-5)
    assert plant.impulse_response(np.array([-1.0]))[0] == 0.0


def test_linearization_with_cubic_spring() -> None:
    plant = MassSpringDamper(MassSpringDamperParams(cubic_stiffness=30.0))
    x0 = np.array([0.4, -0.2])
    A, B = plant.linearize(x0, 1.5)
    Af, Bf = finite_difference_jacobians(plant.dynamics, x0, 1.5)
    np.testing.assert_allclose(A, Af, rtol=1e-8)
    np.testing.assert_allclose(B, Bf, rtol=1e-8)
    with pytest.raises(ParameterError, match="cubic_stiffness = 0"):
        plant.impulse_response([0.0])


def test_energy_rate_is_input_power_minus_damping() -> None:
    rng = np.random.default_rng(61)
    plant = MassSpringDamper(MassSpringDamperParams(cubic_stiffness=-5.0))
    p = plant.params
    for _ in range(20):
        x, u = rng.normal(size=2), rng.normal()
        xd = plant.dynamics(x, u)
        e_dot = p.mass * x[1] * xd[1] + (p.stiffness * x[0] + p.cubic_stiffness * x[0] ** 3) * x[1]
        assert e_dot == pytest.approx(u * x[1] - p.damping * x[1] ** 2, rel=1e-12, abs=1e-14)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"mass": 0.0}, "mass"),
        ({"stiffness": -1.0}, "stiffness"),
        ({"damping": -0.1}, "damping"),
        ({"cubic_stiffness": float("inf")}, "cubic_stiffness"),
    ],
)
def test_bad_parameters(kwargs: dict, match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        MassSpringDamperParams(**kwargs)


def test_overdamped_has_no_damped_frequency() -> None:
    with pytest.raises(ParameterError, match="not underdamped"):
        MassSpringDamperParams(damping=30.0).damped_frequency
    with pytest.raises(ParameterError, match="zeta"):
        MassSpringDamperParams.from_canonical(-0.1, 1.0)
