"""Simple inverted pendulum: corrected (4.22)–(4.28) and (4.35)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import control
from poise.plants import (
    InvertedPendulum,
    InvertedPendulumParams,
    ParameterError,
    finite_difference_jacobians,
)


def test_falls_away_from_the_top() -> None:
    plant = InvertedPendulum()
    # Measured from the top, gravity increases θ (the thesis's θ̈ + (g/l) sin θ = 0 would not).
    assert plant.dynamics([0.1, 0.0], 0.0)[1] > 0


def test_eigenvalues_are_plus_minus_sqrt_g_over_l() -> None:
    p = InvertedPendulumParams(length=0.5)
    A, B = InvertedPendulum(p).linearize()
    eig = np.sort(np.linalg.eigvals(A).real)
    np.testing.assert_allclose(eig, [-math.sqrt(p.gravity / 0.5), math.sqrt(p.gravity / 0.5)])
    # ... and not ±√g / l as printed after (4.23)
    assert not np.isclose(eig[1], math.sqrt(p.gravity) / 0.5)


def test_transfer_function_is_one_over_s2_minus_g_over_l() -> None:
    plant = InvertedPendulum()  # m l² = 1
    A, B = plant.linearize()
    tf = control.ss2tf(A, B, plant.output_matrix(), 0)
    num, den = plant.transfer_function_coefficients()
    g = plant.params.gravity
    np.testing.assert_allclose(den, [1.0, 0.0, -g])
    s = np.array([0.3j, 1.0 + 2.0j, 5.0, -7.0j])
    np.testing.assert_allclose(tf(s), 1.0 / (s**2 - g), rtol=1e-12)
    np.testing.assert_allclose(np.polyval(num, s) / np.polyval(den, s), 1.0 / (s**2 - g))


def test_pd_characteristic_polynomial_matches_closed_loop() -> None:
    p = InvertedPendulumParams(mass=0.8, length=0.4, damping=0.05)
    plant = InvertedPendulum(p)
    A, B = plant.linearize()
    for kp, kd in [(5.0, 0.5), (1.0, 0.1), (3.136, 0.0)]:
        acl = A - B @ np.array([[kp, kd]])
        np.testing.assert_allclose(
            np.sort_complex(np.linalg.eigvals(acl)),
            np.sort_complex(np.roots(plant.pd_characteristic_polynomial(kp, kd))),
            atol=1e-10,
        )


def test_linearization_matches_finite_differences() -> None:
    rng = np.random.default_rng(71)
    plant = InvertedPendulum(InvertedPendulumParams(damping=0.2))
    for _ in range(10):
        x0, u0 = rng.uniform(-2, 2, 2), rng.normal()
        A, B = plant.linearize(x0, u0)
        Af, Bf = finite_difference_jacobians(plant.dynamics, x0, u0)
        np.testing.assert_allclose(A, Af, rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(B, Bf, rtol=1e-9)


def test_bad_parameters() -> None:
    with pytest.raises(ParameterError, match="length"):
        InvertedPendulumParams(length=0.0)
    with pytest.raises(ParameterError, match="damping"):
        InvertedPendulumParams(damping=-1.0)
