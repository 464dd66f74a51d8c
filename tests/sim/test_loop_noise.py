"""The compiled loop's fast normals against NumPy's ``Generator.standard_normal``."""

from __future__ import annotations

import numpy as np
import pytest
from numba.np.random._constants import ki_double

from poise.sim._loop_noise import normals_from_raw, standard_normals
from poise.sim.compiled import NOISE_SEED_TAG, draw_sensor_noise


@pytest.mark.parametrize("n", [0, 1, 2, 3, 15, 1000, 65_537])
def test_standard_normals_equal_numpys_values_and_final_state(n: int) -> None:
    for seed in range(25):
        a = np.random.default_rng([seed, NOISE_SEED_TAG])
        b = np.random.default_rng([seed, NOISE_SEED_TAG])
        a.uniform(0.0, 1.0), b.uniform(0.0, 1.0)  # the encoder phase comes first
        x, y = np.empty(n), np.empty(n)
        a.standard_normal(out=x)
        standard_normals(b, y)
        np.testing.assert_array_equal(x, y)
        assert np.signbit(x).tolist() == np.signbit(y).tolist()
        assert a.bit_generator.state == b.bit_generator.state
        assert a.random() == b.random()


def test_the_rejection_and_tail_paths_are_exercised_and_exact() -> None:
    rng = np.random.default_rng(20261218)
    raw = rng.bit_generator.random_raw(3_000_000)
    idx = (raw & np.uint64(0xFF)).astype(np.intp)
    rabs = (raw >> np.uint64(9)) & np.uint64(0x000FFFFFFFFFFFFF)
    miss = rabs >= ki_double[idx]
    assert np.count_nonzero(miss & (idx == 0)) > 50  # tail draws
    assert np.count_nonzero(miss & (idx != 0)) > 10_000  # wedge rejections
    out = np.empty(2_900_000)
    used = normals_from_raw(raw, out)
    assert used > out.size
    ref = np.random.default_rng(20261218).standard_normal(out.size)
    np.testing.assert_array_equal(out, ref)


def test_too_few_words_is_reported_and_the_public_draw_still_exact() -> None:
    raw = np.random.default_rng(1).bit_generator.random_raw(10)
    assert normals_from_raw(raw, np.empty(20)) == -1
    phase, normals = draw_sensor_noise(5, 2048, 4501)
    rng = np.random.default_rng([5, NOISE_SEED_TAG])
    assert phase == rng.uniform(0.0, 2 * np.pi / 2048)
    np.testing.assert_array_equal(normals, rng.normal(size=4501))


def test_the_port_is_in_use_with_this_numpy() -> None:
    """The check made once per process finds the port equal to this NumPy's draws (else
    the compiled loop would silently fall back to the slower plain draw)."""
    from poise.sim import _loop_noise

    assert _loop_noise._port_agrees()
