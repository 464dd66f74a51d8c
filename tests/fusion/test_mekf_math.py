"""The MEKF kernels' small numeric helpers against the closed forms they replace."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from poise.fusion._mekf_math import _atan2, _qnormalize_near


@njit(cache=False)
def _atan2_many(y, x, out):  # noqa: ANN001, ANN202
    for i in range(y.shape[0]):
        out[i] = _atan2(y[i], x[i])


@njit(cache=False)
def _norm_many(q, out):  # noqa: ANN001, ANN202
    for i in range(q.shape[0]):
        out[i] = _qnormalize_near(q[i, 0], q[i, 1], q[i, 2], q[i, 3])


def test_atan2_matches_math_atan2_everywhere():
    rng = np.random.default_rng(0)
    y = np.concatenate(
        [
            rng.normal(size=100_000) * 10.0 ** rng.uniform(-6, 6, 100_000),
            [0.0, -0.0, 0.0, -0.0, 1.0, -1.0, 1e-300, -1e-300, 1.0, 0.0, 1e300, 5.0],
        ]
    )
    x = np.concatenate(
        [
            rng.normal(size=100_000) * 10.0 ** rng.uniform(-6, 6, 100_000),
            [1.0, 1.0, -1.0, -1.0, 0.0, 0.0, 1.0, -1.0, 1.0, 0.0, 1.0, 5.0],
        ]
    )
    out = np.empty_like(y)
    _atan2_many(y, x, out)
    ref = np.array([math.atan2(a, b) for a, b in zip(y, x, strict=True)])
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(np.signbit(out), np.signbit(ref))  # signed zeros too


def test_near_unit_normalisation_is_exact_to_rounding():
    rng = np.random.default_rng(1)
    q = rng.normal(size=(10_000, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q *= 1.0 + rng.uniform(-1e-11, 1e-11, (len(q), 1))  # near unit (the Newton step)
    q[:10] *= 3.0  # far from unit (the exact path)
    out = np.empty_like(q)
    _norm_many(q, out)
    np.testing.assert_allclose(out, q / np.linalg.norm(q, axis=1, keepdims=True), atol=1e-15)
