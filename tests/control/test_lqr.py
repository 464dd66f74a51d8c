"""LQR / DLQR / placement: closed forms, python-control and scipy cross-checks, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

import control
from poise.control import (
    UncontrollableError,
    UnobservableError,
    WeightMatrixError,
    augment_integral,
    bryson_weights,
    check_weights,
    discretize,
    dlqr,
    lqr,
    lqr_integral,
    place_poles,
)
from poise.errors import InputShapeError
from poise.plants import get_preset


@pytest.mark.parametrize(("Q", "R"), [(1.0, 1.0), (4.0, 0.25), (0.3, 7.0)])
def test_scalar_integrator_closed_form(Q: float, R: float) -> None:
    d = lqr([[0.0]], [[1.0]], [[Q]], [[R]])
    assert d.S[0, 0] == pytest.approx(math.sqrt(Q * R), rel=1e-12)
    assert d.K[0, 0] == pytest.approx(math.sqrt(Q / R), rel=1e-12)
    assert d.poles[0].real == pytest.approx(-math.sqrt(Q / R), rel=1e-12)


def test_scalar_unstable_plant_closed_form() -> None:
    a, b, Q, R = 2.0, 0.5, 3.0, 0.7
    d = lqr([[a]], [[b]], Q, R)
    k = (a + math.sqrt(a**2 + b**2 * Q / R)) / b  # from the scalar Riccati equation
    assert d.K[0, 0] == pytest.approx(k, rel=1e-12)
    assert d.poles[0].real == pytest.approx(-math.sqrt(a**2 + b**2 * Q / R), rel=1e-12)


def plant_and_weights(name: str = "cubli"):
    plant = get_preset(name).plant()
    A, B = plant.linearize()
    Q, R = bryson_weights([0.05, 0.5, 300.0], [plant.input_limit])
    return A, B, Q, R


@pytest.mark.parametrize("name", ["cubli", "thesis"])
def test_continuous_lqr_equals_python_control_and_scipy(name: str) -> None:
    A, B, Q, R = plant_and_weights(name)
    d = lqr(A, B, Q, R)
    K_ct, S_ct, _ = control.lqr(A, B, Q, R)
    np.testing.assert_allclose(d.K, K_ct, rtol=1e-9, atol=0)
    S = scipy.linalg.solve_continuous_are(A, B, Q, R)
    np.testing.assert_allclose(d.S, S, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(d.K, np.linalg.solve(R, B.T @ S), rtol=1e-9)
    assert np.all(np.linalg.eigvals(A - B @ d.K).real < 0)


@pytest.mark.parametrize("name", ["cubli", "thesis"])
def test_discrete_lqr_equals_python_control_and_scipy(name: str) -> None:
    A, B, Q, R = plant_and_weights(name)
    Ad, Bd = discretize(A, B, 0.005)
    d = dlqr(Ad, Bd, Q, R, 0.005)
    K_ct, _, _ = control.dlqr(Ad, Bd, Q, R)
    np.testing.assert_allclose(d.K, K_ct, rtol=1e-9, atol=0)
    S = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
    K = np.linalg.solve(R + Bd.T @ S @ Bd, Bd.T @ S @ Ad)
    np.testing.assert_allclose(d.K, K, rtol=1e-9)
    assert np.all(np.abs(np.linalg.eigvals(Ad - Bd @ d.K)) < 1)
    assert d.dt == 0.005


def test_discretize_matches_python_control_c2d() -> None:
    A, B, _, _ = plant_and_weights()
    Ad, Bd = discretize(A, B, 0.01)
    sysd = control.c2d(control.ss(A, B, np.eye(3), 0), 0.01, method="zoh")
    np.testing.assert_allclose(Ad, sysd.A, rtol=1e-12)
    np.testing.assert_allclose(Bd, sysd.B, rtol=1e-10)


def test_integral_lqr_matches_python_control_integral_action() -> None:
    A, B, Q, R = plant_and_weights()
    # Integrate the wheel speed (a constant torque gives a constant wheel speed).
    Ci = np.array([[0.0, 0.0, 1.0]])
    Qa = scipy.linalg.block_diag(Q, [[1e-4]])
    d = lqr_integral(A, B, Ci, Qa, R)
    K_ct, _, _ = control.lqr(A, B, Qa, R, integral_action=Ci)
    np.testing.assert_allclose(d.K, K_ct, rtol=1e-9)
    assert d.n_integrators == 1 and d.K.shape == (1, 4)
    Aa, Ba = augment_integral(A, B, Ci, dt=0.01)
    np.testing.assert_allclose(Aa[3], [0, 0, 0.01, 1.0])


def test_integral_of_tilt_is_rejected() -> None:
    """The wheel pendulum cannot hold a constant tilt: θ/τ has a zero at s = 0."""
    A, B, Q, R = plant_and_weights()
    Qa = scipy.linalg.block_diag(Q, [[100.0]])
    with pytest.raises(UncontrollableError, match="zero at s = 0"):
        lqr_integral(A, B, [[1.0, 0.0, 0.0]], Qa, R)


def test_bryson_rule() -> None:
    Q, R = bryson_weights([0.1, 2.0, np.inf], 5.0)
    np.testing.assert_allclose(Q, np.diag([100.0, 0.25, 0.0]))
    np.testing.assert_allclose(R, [[0.04]])
    with pytest.raises(WeightMatrixError, match="x_max"):
        bryson_weights([0.1, -1.0], 1.0)
    with pytest.raises(WeightMatrixError, match="u_max"):
        bryson_weights([0.1], np.inf)


@pytest.mark.parametrize(
    ("Q", "R", "exc", "match"),
    [
        ([[1, 2], [0, 1]], [[1]], WeightMatrixError, "Q must be symmetric"),
        ([[1, 0], [0, -1]], [[1]], WeightMatrixError, "Q must be positive semidefinite"),
        (np.eye(2), [[0.0]], WeightMatrixError, "R must be positive definite"),
        (np.eye(2), [[-1.0]], WeightMatrixError, "R must be positive definite"),
        (np.eye(3), [[1]], InputShapeError, r"Q must have shape \(2, 2\)"),
        (np.eye(2), np.eye(2), InputShapeError, r"R must have shape \(1, 1\)"),
        (np.eye(2), [[np.nan]], Exception, "NaN"),
    ],
)
def test_bad_weights(Q: object, R: object, exc: type, match: str) -> None:
    A = np.array([[0.0, 1.0], [1.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    with pytest.raises(exc, match=match):
        lqr(A, B, Q, R)
    with pytest.raises(exc, match=match):
        dlqr(A, B, Q, R, 0.01)


def test_semidefinite_q_accepted() -> None:
    A = np.array([[0.0, 1.0], [1.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    Qm, _ = check_weights([[1.0, 0.0], [0.0, 0.0]], 1.0, 2, 1)
    d = lqr(A, B, Qm, 1.0)
    assert np.all(d.poles.real < 0)


def test_uncontrollable_pair_is_named() -> None:
    A = np.diag([1.5, -1.0])
    B = np.array([[0.0], [1.0]])
    with pytest.raises(UncontrollableError, match=r"not stabilisable.*λ = 1\.5"):
        lqr(A, B, np.eye(2), 1.0)
    with pytest.raises(UncontrollableError, match="unit circle"):
        dlqr(np.diag([1.2, 0.5]), B, np.eye(2), 1.0, 0.1)
    # A stable uncontrollable mode is fine (stabilisable).
    d = lqr(np.diag([-1.5, 1.0]), B, np.eye(2), 1.0)
    assert np.all(d.poles.real < 0)


def test_boundary_mode_hidden_from_q() -> None:
    with pytest.raises(UnobservableError, match="λ = 0"):
        lqr([[0.0]], [[1.0]], [[0.0]], [[1.0]])


def test_place_poles() -> None:
    A, B, _, _ = plant_and_weights()
    target = [-20.0, -15.0 + 3j, -15.0 - 3j]
    d = place_poles(A, B, target)
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(A - B @ d.K)), np.sort_complex(target), rtol=1e-8
    )
    with pytest.raises(InputShapeError, match="conjugation"):
        place_poles(A, B, [-1.0, -2.0 + 1j, -3.0])
    with pytest.raises(InputShapeError, match="3 values"):
        place_poles(A, B, [-1.0, -2.0])
    with pytest.raises(UncontrollableError, match="not controllable"):
        place_poles(np.diag([1.0, -1.0]), [[0.0], [1.0]], [-1.0, -2.0])
