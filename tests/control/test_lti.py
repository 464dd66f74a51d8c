"""LTI analysis: models, stability classes, closed loop, Φ(t)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import control
from poise.control import (
    Stability,
    classify_stability,
    closed_loop_tf,
    plant_state_space,
    poles,
    state_space,
    state_transition_matrix,
    state_transition_series,
    transfer_function,
)
from poise.errors import InputShapeError
from poise.plants import (
    InvertedPendulum,
    MassSpringDamper,
    MassSpringDamperParams,
    get_preset,
)


def test_state_space_checks_shapes() -> None:
    sys = state_space([[0, 1], [-2, -3]], [0, 1], [[1, 0]])
    assert sys.nstates == 2 and sys.ninputs == 1 and sys.noutputs == 1
    with pytest.raises(InputShapeError, match="A must be square"):
        state_space(np.zeros((2, 3)), [0, 1])
    with pytest.raises(InputShapeError, match="B must have shape"):
        state_space(np.eye(2), np.ones((3, 1)))
    with pytest.raises(InputShapeError, match="dt"):
        state_space(np.eye(2), [0, 1], dt=-1.0)


def test_transfer_function_of_mass_spring_damper() -> None:
    p = MassSpringDamperParams(mass=2.0, damping=0.6, stiffness=8.0)
    tf = transfer_function(plant_state_space(MassSpringDamper(p)))
    s = np.array([0.5j, 1 + 1j, 3.0])
    np.testing.assert_allclose(tf(s), 1 / (2 * s**2 + 0.6 * s + 8), rtol=1e-12)


def test_poles_equal_eigenvalues() -> None:
    rng = np.random.default_rng(81)
    A = rng.normal(size=(4, 4))
    sys = state_space(A, rng.normal(size=(4, 1)), rng.normal(size=(1, 4)))
    tf = transfer_function(sys)
    np.testing.assert_allclose(
        np.sort_complex(poles(tf)), np.sort_complex(np.linalg.eigvals(A)), atol=1e-8
    )
    np.testing.assert_allclose(np.sort_complex(poles(sys)), np.sort_complex(poles(A)))


@pytest.mark.parametrize(
    ("A", "expected"),
    [
        ([[0, 1], [-4, -0.4]], Stability.ASYMPTOTIC),
        ([[0, 1], [-4, 0]], Stability.MARGINAL),  # undamped oscillator, ±2j
        (np.zeros((2, 2)), Stability.MARGINAL),  # two semisimple zeros
        ([[0, 1], [0, 0]], Stability.UNSTABLE),  # double integrator: a Jordan block at 0
        ([[0, 1], [9.81, 0]], Stability.UNSTABLE),  # inverted pendulum
        (np.kron(np.eye(2), [[0, 1], [-1, 0]]), Stability.MARGINAL),  # ±j twice, semisimple
        ([[0, 1, 1, 0], [-1, 0, 0, 1], [0, 0, 0, 1], [0, 0, -1, 0]], Stability.UNSTABLE),
    ],
)
def test_classify_continuous(A: object, expected: Stability) -> None:
    assert classify_stability(A) is expected


def test_classify_discrete_and_transfer_functions() -> None:
    th = 0.3
    rot = [[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]]
    assert classify_stability(rot, dt=0.1) is Stability.MARGINAL
    assert classify_stability(0.5 * np.eye(2), dt=0.1) is Stability.ASYMPTOTIC
    assert classify_stability([[1, 1], [0, 1]], dt=0.1) is Stability.UNSTABLE
    assert classify_stability(state_space(1.2 * np.eye(1), [1], dt=0.1)) is Stability.UNSTABLE
    s = control.tf("s")
    assert classify_stability(1 / s) is Stability.MARGINAL
    assert classify_stability(1 / s**2) is Stability.UNSTABLE
    assert classify_stability(1 / (s**2 + 1) ** 2) is Stability.UNSTABLE
    assert classify_stability(1 / (s**2 + 1)) is Stability.MARGINAL
    assert classify_stability(1 / (s + 1) ** 3) is Stability.ASYMPTOTIC


def test_closed_loop_pid_on_canonical_plant_matches_4_34() -> None:
    zeta, wn, kp, ki, kd = 0.2, 3.0, 4.0, 2.5, 1.5
    s = control.tf("s")
    P = 1 / (s**2 + 2 * zeta * wn * s + wn**2)
    C = kp + ki / s + kd * s
    H = closed_loop_tf(C, P)
    char = [1.0, 2 * zeta * wn + kd, wn**2 + kp, ki]  # (4.34)
    np.testing.assert_allclose(
        np.sort_complex(poles(H)), np.sort_complex(np.roots(char)), atol=1e-8
    )
    for sv in (0.7j, 1 + 2j):
        cp = (kp + ki / sv + kd * sv) / (sv**2 + 2 * zeta * wn * sv + wn**2)
        assert H(sv) == pytest.approx(cp / (1 + cp), rel=1e-10)  # (4.6)


def test_state_transition_matrix_properties() -> None:
    rng = np.random.default_rng(83)
    A = rng.normal(size=(3, 3))
    I3 = np.eye(3)
    np.testing.assert_allclose(state_transition_matrix(A, 0.0), I3)
    P1, P2 = state_transition_matrix(A, 0.3), state_transition_matrix(A, 0.5)
    np.testing.assert_allclose(P1 @ P2, state_transition_matrix(A, 0.8), rtol=1e-12)
    np.testing.assert_allclose(state_transition_matrix(A, -0.3) @ P1, I3, atol=1e-13)
    np.testing.assert_allclose(state_transition_series(A, 0.3), P1, rtol=1e-13)
    assert state_transition_matrix(A, [0.1, 0.2]).shape == (2, 3, 3)


def test_state_transition_matrix_of_pendulum_closed_form() -> None:
    A, _ = InvertedPendulum().linearize()
    w = math.sqrt(A[1, 0])
    t = 0.4
    expected = [[math.cosh(w * t), math.sinh(w * t) / w], [w * math.sinh(w * t), math.cosh(w * t)]]
    np.testing.assert_allclose(state_transition_matrix(A, t), expected, rtol=1e-13)


def test_zero_input_plus_zero_state_response_4_14() -> None:
    A = np.array([[0.0, 1.0], [-5.0, -0.8]])
    B = np.array([[0.0], [1.0]])
    x0 = np.array([0.3, -0.1])
    u, t = 2.0, 1.7
    # (4.14) with constant input: x = Φ x0 + A⁻¹ (Φ − I) B u
    Phi = state_transition_matrix(A, t)
    x = Phi @ x0 + np.linalg.solve(A, (Phi - np.eye(2)) @ B[:, 0] * u)
    resp = control.forced_response(
        control.ss(A, B, np.eye(2), 0), np.linspace(0, t, 2001), u, X0=x0
    )
    np.testing.assert_allclose(resp.states[:, -1], x, rtol=1e-9)


def test_reaction_wheel_tilt_transfer_function_has_a_zero_at_the_origin() -> None:
    """θ/i = 0 at DC: a constant torque ends in a constant wheel speed, not a held tilt."""
    plant = get_preset("cubli").plant()
    tf = transfer_function(plant_state_space(plant))
    assert abs(tf(1e-9)) < 1e-6 * abs(tf(1.0))
    zeros = np.asarray(tf.zeros())
    assert np.min(np.abs(zeros)) < 1e-9
    np.testing.assert_allclose(
        np.sort(poles(tf).real),
        np.sort(np.roots(plant.characteristic_polynomial()).real),
        rtol=1e-8,
    )
