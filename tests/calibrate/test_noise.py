"""Noise statistics at rest: variance, histogram and Gaussian fit (thesis Fig 21)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from poise.calibrate import noise_statistics
from poise.errors import DegenerateInputError
from poise.sensors import RigidBodyMotion, simulate_imu, thesis_prototype_imu


def test_thesis_gyro_noise_figure_21() -> None:
    r = simulate_imu(RigidBodyMotion.static([1.0, 0, 0, 0], 100.0, 100.0), thesis_prototype_imu())
    ns = noise_statistics(np.rad2deg(r.gyr), bins=40)
    y = ns.axes[1]
    assert abs(y.mean - (-1.764)) < 0.02  # °/s; σ/√n = 0.0034
    assert abs(y.variance / 0.1166 - 1) < 0.05  # (°/s)²; relative σ √(2/n) = 1.4 %
    assert abs(y.gauss_sigma / np.sqrt(y.variance) - 1) < 1e-3  # ML σ vs sample σ
    assert y.ks_pvalue > 0.01  # Gaussian noise is not rejected
    assert y.counts.sum() == 10_000 and len(y.edges) == 41
    # the fitted density integrates the histogram
    centres = 0.5 * (y.edges[1:] + y.edges[:-1])
    dens = y.counts / (y.counts.sum() * np.diff(y.edges))
    assert np.abs(dens - y.density(centres)).max() < 0.15 * dens.max()
    np.testing.assert_allclose(ns.variance, [a.variance for a in ns.axes])
    text = ns.format_table("°/s")
    assert "variance" in text.splitlines()[0] and text.count("\n") == 3


def test_non_gaussian_noise_is_flagged() -> None:
    x = stats.uniform.rvs(size=(5000, 3), random_state=1)
    ns = noise_statistics(x)
    assert all(a.ks_pvalue < 1e-3 for a in ns.axes)
    np.testing.assert_allclose(ns.variance, 1 / 12, rtol=0.05)


def test_degenerate_noise_input() -> None:
    with pytest.raises(DegenerateInputError, match="too few samples"):
        noise_statistics(np.zeros((10, 3)))
    ns = noise_statistics(np.zeros((30, 3)))  # constant: no fit, no crash
    assert np.isnan(ns.axes[0].ks_pvalue)
