"""Tests of Bayesian fusion of Gaussian measurements (thesis 3.21–3.27): closed forms, the
product of densities evaluated numerically, the Kalman-correction identity and Monte Carlo."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate, stats

from poise.errors import DegenerateInputError, InputShapeError, NonFiniteInputError
from poise.fusion.bayes import (
    combination_variance,
    fuse_many,
    fuse_scalar,
    fuse_vector,
    optimal_weight,
)


def random_spd(rng, n, k=None):
    shape = (n, n) if k is None else (k, n, n)
    a = rng.normal(size=shape)
    return a @ np.swapaxes(a, -1, -2) + 0.3 * np.eye(n)


def test_scalar_is_the_normalised_product_of_the_densities():
    # (3.21) evaluated by quadrature: the posterior's mean and variance
    mu0, s0, mu1, s1 = 1.2, 0.5, 2.0, 1.5
    dens = lambda x: stats.norm.pdf(x, mu0, s0) * stats.norm.pdf(x, mu1, s1)  # noqa: E731
    z = integrate.quad(dens, -20, 20)[0]
    m = integrate.quad(lambda x: x * dens(x), -20, 20)[0] / z
    v = integrate.quad(lambda x: (x - m) ** 2 * dens(x), -20, 20)[0] / z
    mu, var = fuse_scalar(mu0, s0**2, mu1, s1**2)
    assert float(mu) == pytest.approx(m, rel=1e-10)
    assert float(var) == pytest.approx(v, rel=1e-9)
    # the precise measurement dominates (the thesis's (3.22) would give the opposite)
    assert abs(float(mu) - mu0) < abs(float(mu) - mu1)
    thesis_322 = (s0**2 * mu0 + s1**2 * mu1) / (s0**2 + s1**2)
    assert abs(thesis_322 - m) > 0.5


def test_scalar_closed_form_broadcasts():
    mu0 = np.array([0.0, 1.0, -3.0])
    v0 = np.array([1.0, 4.0, 0.25])
    mu, var = fuse_scalar(mu0, v0, 2.0, 1.0)
    np.testing.assert_allclose(mu, (1.0 * mu0 + v0 * 2.0) / (v0 + 1.0), rtol=1e-15)
    np.testing.assert_allclose(var, v0 * 1.0 / (v0 + 1.0), rtol=1e-15)
    assert (var <= np.minimum(v0, 1.0)).all()


def test_infinite_variance_means_no_information():
    mu, var = fuse_scalar(3.0, np.inf, -1.0, 0.2)
    assert float(mu) == -1.0 and float(var) == pytest.approx(0.2)
    with pytest.raises(DegenerateInputError, match="both infinite"):
        fuse_scalar(0.0, np.inf, 1.0, np.inf)


def test_optimal_weight_minimises_the_combination_variance():
    v0, v1 = 0.3, 1.7
    alpha = float(optimal_weight(v0, v1))
    grid = np.linspace(0, 1, 100001)
    best = grid[np.argmin(combination_variance(grid, v0, v1))]
    assert alpha == pytest.approx(best, abs=2e-5)  # (3.26), corrected
    assert alpha == pytest.approx(v1 / (v0 + v1), rel=1e-15)
    # (3.27) = (3.23)
    assert float(combination_variance(alpha, v0, v1)) == pytest.approx(
        float(fuse_scalar(0.0, v0, 0.0, v1)[1]), rel=1e-14
    )


def test_monte_carlo_variance_of_the_fused_estimate(rng):
    v0, v1, n = 0.4, 2.5, 200_000
    x0 = rng.normal(0.0, np.sqrt(v0), n)
    x1 = rng.normal(0.0, np.sqrt(v1), n)
    mu, var = fuse_scalar(x0, v0, x1, v1)
    assert np.var(mu) == pytest.approx(float(var[0]), rel=0.01)


def test_vector_matches_the_kalman_correction_and_information_form(rng):
    n = 4
    P0, P1 = random_spd(rng, n), random_spd(rng, n)
    x0, x1 = rng.normal(size=n), rng.normal(size=n)
    x, P = fuse_vector(x0, P0, x1, P1)
    K = P0 @ np.linalg.inv(P0 + P1)  # one Kalman correction, H = I, R = P1
    np.testing.assert_allclose(x, x0 + K @ (x1 - x0), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(P, (np.eye(n) - K) @ P0, rtol=1e-10, atol=1e-12)
    info = np.linalg.inv(P0) + np.linalg.inv(P1)
    np.testing.assert_allclose(P, np.linalg.inv(info), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(P, P.T, atol=0)


def test_vector_with_diagonal_covariances_is_componentwise_scalar(rng):
    v0, v1 = rng.uniform(0.1, 2, 3), rng.uniform(0.1, 2, 3)
    x0, x1 = rng.normal(size=3), rng.normal(size=3)
    x, P = fuse_vector(x0, np.diag(v0), x1, np.diag(v1))
    mu, var = fuse_scalar(x0, v0, x1, v1)
    np.testing.assert_allclose(x, mu, rtol=1e-12)
    np.testing.assert_allclose(np.diag(P), var, rtol=1e-12)


def test_vector_batches_and_many(rng):
    N, n = 5, 3
    P0, P1 = random_spd(rng, n, N), random_spd(rng, n, N)
    x0, x1 = rng.normal(size=(N, n)), rng.normal(size=(N, n))
    x, P = fuse_vector(x0, P0, x1, P1)
    for i in range(N):
        xi, Pi = fuse_vector(x0[i], P0[i], x1[i], P1[i])
        np.testing.assert_allclose(x[i], xi, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(P[i], Pi, rtol=1e-12, atol=1e-14)
    # fusing three at once equals fusing them in sequence (associativity of the product)
    P2, x2 = random_spd(rng, n), rng.normal(size=n)
    xa, Pa = fuse_many(np.stack([x0[0], x1[0], x2]), np.stack([P0[0], P1[0], P2]))
    xb, Pb = fuse_vector(*fuse_vector(x0[0], P0[0], x1[0], P1[0]), x2, P2)
    np.testing.assert_allclose(xa, xb, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(Pa, Pb, rtol=1e-10, atol=1e-12)
    # a shared covariance broadcasts against a batch of means
    xs, _ = fuse_vector(x0, P0[0], x1, P1[0])
    np.testing.assert_allclose(xs[2], fuse_vector(x0[2], P0[0], x1[2], P1[0])[0], rtol=1e-12)


def test_errors():
    with pytest.raises(DegenerateInputError, match="> 0"):
        fuse_scalar(0.0, 0.0, 1.0, 1.0)
    with pytest.raises(NonFiniteInputError, match="mu1"):
        fuse_scalar(0.0, 1.0, np.nan, 1.0)
    with pytest.raises(NonFiniteInputError, match="NaN"):
        fuse_scalar(0.0, np.nan, 0.0, 1.0)
    with pytest.raises(DegenerateInputError, match="positive definite"):
        fuse_vector(np.zeros(2), np.diag([1.0, -1.0]), np.zeros(2), np.eye(2))
    with pytest.raises(DegenerateInputError, match="symmetric"):
        fuse_vector(np.zeros(2), np.array([[1.0, 0.5], [0.0, 1.0]]), np.zeros(2), np.eye(2))
    with pytest.raises(InputShapeError, match="disagree"):
        fuse_vector(np.zeros(3), np.eye(3), np.zeros(2), np.eye(2))
    with pytest.raises(InputShapeError, match="batch lengths"):
        fuse_vector(np.zeros((3, 2)), np.eye(2), np.zeros((4, 2)), np.eye(2))
    with pytest.raises(InputShapeError):
        fuse_many(np.zeros((2, 3)), np.zeros((3, 3, 3)))
