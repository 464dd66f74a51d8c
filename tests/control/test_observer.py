"""The Kalman observer gain (LQE/DLQE): duality with LQR, predictor/current forms, detectability."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

import control
from poise.control import UnobservableError, discretize, dlqe, lqe
from poise.plants import get_preset


def cubli_linear() -> tuple[np.ndarray, np.ndarray]:
    """The Cubli preset linearised about the top: (A, B)."""
    return get_preset("cubli").plant().linearize()


def test_lqe_is_dual_of_lqr() -> None:
    A, _ = cubli_linear()
    C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    G = np.eye(3)
    QN, RN = np.diag([1e-6, 1e-3, 1e-2]), np.diag([1e-5, 1e-2])
    o = lqe(A, G, C, QN, RN)
    P = scipy.linalg.solve_continuous_are(A.T, C.T, G @ QN @ G.T, RN)
    np.testing.assert_allclose(o.L, P @ C.T @ np.linalg.inv(RN), rtol=1e-8)
    assert np.all(np.linalg.eigvals(A - o.L @ C).real < 0)


def test_dlqe_predictor_and_current_gains() -> None:
    A, B = cubli_linear()
    Ad, _ = discretize(A, B, 0.005)
    C = np.array([[1.0, 0.0, 0.0]])
    o = dlqe(Ad, np.eye(3), C, np.diag([1e-8, 1e-5, 1e-3]), [[1e-6]], 0.005)
    L_ct, _, _ = control.dlqe(Ad, np.eye(3), C, np.diag([1e-8, 1e-5, 1e-3]), [[1e-6]])
    np.testing.assert_allclose(o.L, L_ct, rtol=1e-9)
    np.testing.assert_allclose(o.L, Ad @ o.M, rtol=1e-8, atol=1e-14)
    assert np.all(np.abs(np.linalg.eigvals(Ad - o.L @ C)) < 1)


def test_undetectable_observer_rejected() -> None:
    A = np.diag([1.0, -1.0])
    with pytest.raises(UnobservableError, match=r"not detectable.*λ = 1"):
        lqe(A, np.eye(2), [[0.0, 1.0]], np.eye(2), [[1.0]])
