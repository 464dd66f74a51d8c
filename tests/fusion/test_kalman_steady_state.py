"""The steady-state gain of the [θ, b] Kalman filter (discrete Riccati equation, scipy) is the
gain the full filter's own covariance recursion converges to."""

from __future__ import annotations

import numpy as np
import pytest

from poise.errors import ParameterError, PoiseError
from poise.fusion.kalman1d import steady_state_gain


def _iterate(q_theta: float, q_bias: float, r: float, h: float, n: int) -> tuple[float, float]:
    """The full filter's predict/correct recursion of P (the firmware's and ThetaBiasKF's)."""
    p00, p01, p11 = 10.0, 0.0, 1e-3
    for _ in range(n):
        p00 = p00 - 2 * h * p01 + h * h * p11 + q_theta
        p01 = p01 - h * p11
        p11 = p11 + q_bias
        s = p00 + r
        k0, k1 = p00 / s, p01 / s
        a = 1 - k0
        p00, p01, p11 = (
            a * a * p00 + k0 * k0 * r,
            a * (p01 - k1 * p00) + k0 * k1 * r,
            k1 * k1 * p00 - 2 * k1 * p01 + p11 + k1 * k1 * r,
        )
    return k0, k1


@pytest.mark.parametrize(
    ("q_theta", "q_bias", "r", "dt"),
    [(3.55e-7, 3.55e-7, 4.39e-5, 0.01), (1e-6, 1e-7, 1e-4, 0.002), (0.0, 1e-6, 1e-3, 0.05)],
)
def test_the_gain_the_full_filter_converges_to(q_theta, q_bias, r, dt) -> None:
    k0, k1 = steady_state_gain(q_theta, q_bias, r, dt)
    i0, i1 = _iterate(q_theta, q_bias, r, dt, 100_000)
    assert k0 == pytest.approx(i0, rel=1e-6) and k1 == pytest.approx(i1, rel=1e-6)
    assert 0 < k0 < 1 and k1 < 0  # the bias enters the angle with −dt


def test_bad_noise_is_refused() -> None:
    with pytest.raises(ParameterError, match="q_bias and r"):
        steady_state_gain(1e-6, 0.0, 1e-4, 0.01)
    with pytest.raises(ParameterError, match="q_theta"):
        steady_state_gain(float("nan"), 1e-6, 1e-4, 0.01)
    with pytest.raises(PoiseError, match="period"):
        steady_state_gain(1e-6, 1e-6, 1e-4, -0.01)
    assert np.isfinite(steady_state_gain(1e-6, 1e-6, 1e-4, 0.01)).all()
