"""Overlapping Allan deviation (numpy) against allantools, and the noise terms read off it."""

from __future__ import annotations

import numpy as np
import pytest

from poise.calibrate import AllanCoefficients, AllanDeviation, allan_coefficients, allan_deviation
from poise.errors import DegenerateInputError, InputShapeError
from poise.sensors import (
    RigidBodyMotion,
    TriadErrorModel,
    apply_triad_errors,
    consumer_mems_imu,
    simulate_imu,
    thesis_prototype_imu,
)

FS = 100.0


@pytest.mark.peers
def test_matches_allantools_oadev() -> None:
    allantools = pytest.importorskip("allantools")
    rng = np.random.default_rng(0)
    y = rng.normal(size=(20_000, 2)) + np.cumsum(rng.normal(size=(20_000, 2)) * 0.01, axis=0)
    ad = allan_deviation(y, 50.0)
    for c in range(2):
        taus, dev, _, n = allantools.oadev(y[:, c], rate=50.0, data_type="freq", taus=ad.tau)
        np.testing.assert_allclose(taus, ad.tau, rtol=1e-12)
        np.testing.assert_allclose(dev, ad.adev[:, c], rtol=1e-10)
        np.testing.assert_array_equal(n, ad.n_terms)
    one = allan_deviation(y[:, 0], 50.0, m=[1, 10, 100])
    np.testing.assert_allclose(one.tau, [0.02, 0.2, 2.0])
    assert one.adev.shape == (3,)


def test_white_noise_gives_the_density_as_angle_random_walk() -> None:
    n = 0.01
    y = apply_triad_errors(
        np.zeros((100_000, 3)), TriadErrorModel(noise_density=n), FS, np.random.default_rng(1)
    )
    ad = allan_deviation(y, FS)
    # σ(τ) = N/√τ at every τ with enough clusters
    ok = ad.tau < 10
    np.testing.assert_allclose(ad.adev[ok] * np.sqrt(ad.tau[ok])[:, None], n, rtol=0.1)


def test_arw_of_the_presets_within_10_percent() -> None:
    for imu, seed in ((consumer_mems_imu(), 2), (thesis_prototype_imu(1), 3)):
        r = simulate_imu(RigidBodyMotion.static([1.0, 0, 0, 0], 600.0, FS), imu, seed=seed)
        ad = allan_deviation(r.gyr, FS)
        for i in range(3):
            c = allan_coefficients(ad, i)
            assert abs(c.random_walk / imu.gyr.noise_density[i] - 1) < 0.1, imu.name


def test_rate_random_walk_from_a_long_record() -> None:
    nd, k = np.deg2rad(0.005), np.deg2rad(0.0005)  # crossover √3·N/K ≈ 17 s
    m = TriadErrorModel(noise_density=nd, bias_random_walk=k)
    y = apply_triad_errors(np.zeros((300_000, 3)), m, FS, np.random.default_rng(4))
    ad = allan_deviation(y, FS)
    for i in range(3):
        c = allan_coefficients(ad, i)
        assert abs(c.random_walk / nd - 1) < 0.02
        # 3000 s hold only ~20 clusters of the longest τ: K is good to a few tens of %
        assert abs(c.rate_random_walk / k - 1) < 0.35


def test_all_four_terms_from_an_exact_curve() -> None:
    true = AllanCoefficients(2e-4, 3e-3, 5e-4, 2e-5, 0.0)
    tau = np.logspace(-2, 4, 70)
    ad = AllanDeviation(tau, true.model(tau), np.full(70, 10**6, dtype=np.int64))
    c = allan_coefficients(ad)
    for name in ("quantization", "random_walk", "bias_instability", "rate_random_walk"):
        assert abs(getattr(c, name) / getattr(true, name) - 1) < 1e-3, name
    # the classic floor read-off includes the other terms at the minimum: above B
    assert c.bias_instability_floor > c.bias_instability


def test_degenerate_allan_input() -> None:
    with pytest.raises(DegenerateInputError, match="too few samples"):
        allan_deviation(np.zeros(10), FS)
    with pytest.raises(InputShapeError, match="NaN"):
        allan_deviation(np.r_[np.zeros(20), np.nan], FS)
    with pytest.raises(ValueError, match="cluster sizes"):
        allan_deviation(np.zeros(100), FS, m=[60])
    with pytest.raises(DegenerateInputError, match="non-zero"):
        allan_coefficients(allan_deviation(np.ones(100), FS))
