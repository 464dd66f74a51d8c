"""Tests for poise.sensors.error_model."""

from __future__ import annotations

import numpy as np
import pytest

from poise.errors import InputShapeError
from poise.sensors.error_model import TriadErrorModel, apply_triad_errors, misalignment_matrix


def test_deterministic_part_is_T_x_plus_b() -> None:
    rng = np.random.default_rng(1)
    x = rng.normal(size=(50, 3))
    m = TriadErrorModel(
        bias=[0.1, -0.2, 0.3],
        scale=[1.1, 0.9, 1.0],
        misalignment=misalignment_matrix([0.01, 0.02, -0.03]),
    )
    y = apply_triad_errors(x, m, 100.0, rng)
    t = np.diag([1.1, 0.9, 1.0]) @ np.array([[1, 0, 0], [0.01, 1, 0], [0.02, -0.03, 1]])
    np.testing.assert_allclose(y, x @ t.T + [0.1, -0.2, 0.3], atol=1e-14)


def test_thesis_model_5_1_special_case() -> None:
    m = TriadErrorModel.from_thesis(scale=1.0167, steady=[0.0, -0.03, 0.0])
    x = np.array([[0.5, 1.0, -2.0]])
    y = apply_triad_errors(x, m, 100.0, np.random.default_rng(0))
    np.testing.assert_allclose(y, 1.0167 * (x + [0.0, -0.03, 0.0]), atol=1e-15)
    np.testing.assert_allclose(m.steady, [0.0, -0.03, 0.0], atol=1e-15)


def test_white_noise_sigma_is_density_times_sqrt_rate() -> None:
    m = TriadErrorModel(noise_density=0.01)
    y = apply_triad_errors(np.zeros((200_000, 3)), m, 400.0, np.random.default_rng(2))
    np.testing.assert_allclose(y.std(axis=0), 0.01 * 20.0, rtol=0.01)


def test_random_walk_variance_grows_linearly() -> None:
    m = TriadErrorModel(bias_random_walk=0.1)
    rng = np.random.default_rng(3)
    ends = np.array([apply_triad_errors(np.zeros((101, 3)), m, 100.0, rng)[-1] for _ in range(400)])
    # after 1 s: variance K² t = 0.01
    assert abs(ends.var() / 0.01 - 1) < 0.12


def test_gauss_markov_bias_is_stationary_with_given_sigma() -> None:
    m = TriadErrorModel(bias_instability=0.05, bias_correlation_time=0.5)
    y = apply_triad_errors(np.zeros((100_000, 3)), m, 100.0, np.random.default_rng(4))
    np.testing.assert_allclose(y.std(axis=0), 0.05, rtol=0.08)
    lag = 50  # 0.5 s = τ_c → correlation e⁻¹
    c = np.mean(y[lag:, 0] * y[:-lag, 0]) / y[:, 0].var()
    assert abs(c - np.exp(-1)) < 0.08


def test_quantisation_and_saturation() -> None:
    m = TriadErrorModel(quantization=0.5, range=2.0)
    y = apply_triad_errors(
        np.array([[0.26, -0.74, 5.0], [1.9, -9.0, 0.1]]), m, 10.0, None or np.random.default_rng(0)
    )
    np.testing.assert_array_equal(y, [[0.5, -0.5, 2.0], [2.0, -2.0, 0.0]])


def test_sharpness_noise_follows_angular_acceleration() -> None:
    m = TriadErrorModel(sharpness_noise=(0.01, 0.0004))
    wd = np.zeros((100_000, 3))
    wd[50_000:, 0] = 3.0
    y = apply_triad_errors(
        np.zeros((100_000, 3)), m, 100.0, np.random.default_rng(5), angular_acceleration=wd
    )
    np.testing.assert_allclose(y[:50_000].var(), 0.0004, rtol=0.03)
    np.testing.assert_allclose(y[50_000:].var(), 0.0004 + 0.09, rtol=0.03)
    with pytest.raises(ValueError, match="angular_acceleration"):
        apply_triad_errors(np.zeros((3, 3)), m, 100.0, np.random.default_rng(0))


def test_bad_parameters_are_refused() -> None:
    with pytest.raises(InputShapeError, match="bias"):
        TriadErrorModel(bias=[1.0, 2.0])
    with pytest.raises(InputShapeError, match="misalignment"):
        TriadErrorModel(misalignment=np.eye(2))
    with pytest.raises(ValueError, match="noise_density"):
        TriadErrorModel(noise_density=-1.0)
    with pytest.raises(InputShapeError, match="truth"):
        apply_triad_errors(np.zeros((4, 2)), TriadErrorModel(), 10.0, np.random.default_rng(0))


def test_same_seed_same_readings() -> None:
    m = TriadErrorModel(noise_density=0.1, bias_random_walk=0.01, bias_instability=0.01)
    a = apply_triad_errors(np.zeros((100, 3)), m, 50.0, np.random.default_rng(9))
    b = apply_triad_errors(np.zeros((100, 3)), m, 50.0, np.random.default_rng(9))
    np.testing.assert_array_equal(a, b)


def test_with_changes_fields_and_rejects_unknown_keys() -> None:
    m = TriadErrorModel(noise_density=0.01).with_(bias=[0.1, 0.2, 0.3])
    np.testing.assert_array_equal(m.bias, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(m.noise_density, [0.01, 0.01, 0.01])
    with pytest.raises(TypeError, match="'noise_densty'"):
        m.with_(noise_densty=0.02)
    with pytest.raises(ValueError, match="noise_density"):
        m.with_(noise_density=-1.0)
