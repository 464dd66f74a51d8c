"""Structural properties: SVD ranks, controllability/observability matrices, PBH modes."""

from __future__ import annotations

import numpy as np
import pytest

from poise.control import (
    controllability,
    controllability_matrix,
    is_detectable,
    is_stabilizable,
    numerical_rank,
    observability,
    observability_matrix,
    uncontrollable_modes,
    unobservable_modes,
)
from poise.plants import (
    get_preset,
)


def test_numerical_rank_uses_relative_tolerance() -> None:
    rng = np.random.default_rng(82)
    M = rng.normal(size=(5, 2)) @ rng.normal(size=(2, 5)) * 1e6  # rank 2, large scale
    rep = numerical_rank(M)
    assert rep.rank == 2 == np.linalg.matrix_rank(M)
    assert rep.tol == pytest.approx(5 * np.finfo(float).eps * rep.singular_values[0])
    # Two identical modes driven alike: uncontrollable, blurred by a 1e-13 perturbation.
    A = np.diag([-1.0, -1.0 + 1e-13])
    B = np.array([[1.0], [1.0]])
    assert controllability(A, B).rank == 2  # machine-precision tolerance sees two
    assert controllability(A, B, rtol=1e-9).rank == 1  # a sound tolerance sees one
    assert numerical_rank(np.zeros((3, 3))).rank == 0


def test_controllability_and_observability_matrices() -> None:
    A = np.array([[0.0, 1.0], [2.0, -1.0]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[1.0, 0.0]])
    np.testing.assert_allclose(controllability_matrix(A, B), np.hstack([B, A @ B]))
    np.testing.assert_allclose(observability_matrix(A, C), np.vstack([C, C @ A]))
    assert controllability(A, B).full and observability(A, C).full


def test_reaction_wheel_ranks_and_pbh() -> None:
    plant = get_preset("cubli").plant()
    A, B = plant.linearize()
    C = plant.output_matrix()
    assert controllability(A, B).full
    assert observability(A, C).full  # friction couples the wheel speed into θ̈
    # Without friction the wheel speed is invisible from θ: the mode at 0 is unobservable.
    import dataclasses

    p0 = dataclasses.replace(plant.params, pivot_viscous=0.0, wheel_viscous=0.0)
    from poise.plants import ReactionWheelPendulum

    A0, B0 = ReactionWheelPendulum(p0).linearize()
    assert observability(A0, C).rank == 2
    np.testing.assert_allclose(unobservable_modes(A0, C), [0.0], atol=1e-9)
    assert not is_detectable(A0, C)
    assert is_detectable(A0, np.eye(3))


def test_uncontrollable_modes_named() -> None:
    A = np.diag([1.0, -2.0, -3.0])
    B = np.array([[0.0], [1.0], [1.0]])
    np.testing.assert_allclose(uncontrollable_modes(A, B), [1.0])
    assert not is_stabilizable(A, B)
    assert is_stabilizable(np.diag([-1.0, 2.0]), [[0.0], [1.0]])
