"""Pendulum angle from two accelerometers (thesis 5.4–5.5, sign and (1 − μ) slips corrected).

The sensors' readings are simulated from rigid-body kinematics (specific force
f = α×r + ω×(ω×r) + Rᵀ g·up, checked against finite differences of the sensor positions), not
from the thesis's (5.4), which is then verified against the simulation.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from poise.errors import DegenerateInputError, InputShapeError, NonFiniteInputError
from poise.measure import (
    gravity_from_accel_array,
    gravity_from_dual_accel,
    lever_arm_ratio,
    pendulum_angle_dual_accel,
)
from tests.measure.conftest import G, angle_diff

THETA_TOL = 1e-12  # rad, noise-free data
R0 = np.diag([1.0, -1.0, -1.0])  # body axes at θ = 0 in world (X east, Y north, Z up): z down


def _theta(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """θ(t) sweeping all quadrants with |θ̇| up to ~15 rad/s and |θ̈| up to ~85 rad/s²."""
    th = 3.5 * np.sin(2.1 * t) + 0.8 * np.sin(9.3 * t + 0.4)
    thd = 3.5 * 2.1 * np.cos(2.1 * t) + 0.8 * 9.3 * np.cos(9.3 * t + 0.4)
    thdd = -3.5 * 2.1**2 * np.sin(2.1 * t) - 0.8 * 9.3**2 * np.sin(9.3 * t + 0.4)
    return th, thd, thdd


def _orientation(theta: np.ndarray) -> np.ndarray:
    """Body → world matrices: a turn θ about the body y axis (the pivot axis) from R0."""
    return R0 @ Rotation.from_euler("y", np.asarray(theta)[:, None]).as_matrix()


def _simulate(t: np.ndarray, d: float) -> np.ndarray:
    """Specific force (N, 3) of a sensor at distance d along body z from the pivot."""
    th, thd, thdd = _theta(t)
    r = np.array([0.0, 0.0, d])
    w = np.outer(thd, [0.0, 1.0, 0.0])
    alpha = np.outer(thdd, [0.0, 1.0, 0.0])
    kin = np.cross(alpha, r) + np.cross(w, np.cross(w, r))
    grav = np.einsum("nji,j->ni", _orientation(th), [0.0, 0.0, G])
    return kin + grav


T = np.linspace(0.0, 3.0, 2001)


def test_simulation_matches_finite_differences() -> None:
    t = T[::50]
    d, h = 0.25, 1e-4
    pos = [_orientation(_theta(t + k * h)[0]) @ np.array([0.0, 0.0, d]) for k in (-1, 0, 1)]
    acc_world = (pos[0] - 2 * pos[1] + pos[2]) / h**2
    f_fd = np.einsum("nji,nj->ni", _orientation(_theta(t)[0]), acc_world + [0.0, 0.0, G])
    np.testing.assert_allclose(_simulate(t, d), f_fd, atol=2e-5)


def test_thesis_model_5_4_is_right() -> None:
    th, thd, thdd = _theta(T)
    for d in (0.06, 0.25):
        f = _simulate(T, d)
        np.testing.assert_allclose(f[:, 0], d * thdd + G * np.sin(th), atol=1e-12)
        np.testing.assert_allclose(f[:, 2], -(thd**2) * d - G * np.cos(th), atol=1e-12)
        np.testing.assert_allclose(f[:, 1], 0.0, atol=1e-12)


@pytest.mark.parametrize(("d1", "d2"), [(0.2502, 0.06), (0.06, 0.2), (0.1, 0.35)])
def test_recovers_angle_exactly(d1: float, d2: float) -> None:
    mu = lever_arm_ratio(d1, d2)
    a1, a2 = _simulate(T, d1), _simulate(T, d2)
    th = _theta(T)[0]
    assert np.abs(_theta(T)[1]).max() > 10 and np.abs(_theta(T)[2]).max() > 60  # sharp motion
    for cols in ([0, 1, 2], [0, 2]):  # (N, 3) and (N, 2) layouts
        res = pendulum_angle_dual_accel(a1[:, cols], a2[:, cols], mu)
        assert angle_diff(res.theta, th).max() < THETA_TOL
        np.testing.assert_allclose(res.gravity, G, rtol=1e-12)
    # a single accelerometer is fooled by the rotational terms
    single = np.arctan2(a1[:, 0], -a1[:, 2])
    assert angle_diff(single, th).max() > 0.5


def test_thesis_literal_5_5_is_wrong() -> None:
    th = _theta(T)[0]
    for d1, d2 in [(0.2502, 0.06), (0.06, 0.2)]:
        mu = d1 / d2
        a1, a2 = _simulate(T, d1), _simulate(T, d2)
        # (5.5) as printed: atan2(a1x − μ a2x, −a1z − μ a2z): centripetal terms do not cancel
        literal = np.arctan2(a1[:, 0] - mu * a2[:, 0], -a1[:, 2] - mu * a2[:, 2])
        assert angle_diff(literal, th).max() > 0.3
        # with the denominator sign fixed but without 1/(1 − μ): off by π when μ > 1
        no_scale = np.arctan2(a1[:, 0] - mu * a2[:, 0], -(a1[:, 2] - mu * a2[:, 2]))
        expected_offset = np.pi if mu > 1 else 0.0
        np.testing.assert_allclose(angle_diff(no_scale, th), expected_offset, atol=1e-9)


def test_gravity_vector_and_3d_generalisation_agree() -> None:
    d1, d2 = 0.2502, 0.06
    a1, a2 = _simulate(T, d1), _simulate(T, d2)
    g = gravity_from_dual_accel(a1, a2, d1 / d2)
    th = _theta(T)[0]
    np.testing.assert_allclose(
        g, G * np.column_stack([np.sin(th), 0 * th, -np.cos(th)]), atol=1e-12
    )
    arr = gravity_from_accel_array(np.stack([a1, a2], axis=1), [[0, 0, d1], [0, 0, d2]])
    np.testing.assert_allclose(arr.gravity, g, atol=1e-12)


def test_single_sample() -> None:
    res = pendulum_angle_dual_accel(
        [G * np.sin(0.3) + 0.5, -G * np.cos(0.3) - 0.2],
        [G * np.sin(0.3) + 0.25, -G * np.cos(0.3) - 0.1],
        2.0,
    )
    assert isinstance(res.theta, float)
    assert res.theta == pytest.approx(0.3, abs=1e-14)
    theta, gravity = res  # unpacks
    assert gravity == pytest.approx(G)


def test_bad_input() -> None:
    a = np.ones((5, 3))
    with pytest.raises(DegenerateInputError, match="same distance"):
        pendulum_angle_dual_accel(a, a, 1.0)
    with pytest.raises(DegenerateInputError, match="d1 == d2|same distance"):
        lever_arm_ratio(0.1, 0.1)
    with pytest.raises(DegenerateInputError, match="positive"):
        lever_arm_ratio(-0.1, 0.2)
    with pytest.raises(DegenerateInputError, match="positive"):
        lever_arm_ratio(0.1, 0.0)
    with pytest.raises(DegenerateInputError, match="positive"):
        pendulum_angle_dual_accel(a, a, -2.0)
    with pytest.raises(NonFiniteInputError, match="mu"):
        pendulum_angle_dual_accel(a, a, np.nan)
    with pytest.raises(NonFiniteInputError):
        lever_arm_ratio(np.inf, 0.1)
    with pytest.raises(InputShapeError, match="same shape"):
        pendulum_angle_dual_accel(np.ones((5, 3)), np.ones((5, 2)), 2.0)
    with pytest.raises(InputShapeError, match=r"\(N, 2\)"):
        pendulum_angle_dual_accel(np.ones((5, 4)), np.ones((5, 4)), 2.0)
    bad = np.ones((5, 3))
    bad[2, 0] = np.nan
    with pytest.raises(NonFiniteInputError, match="acc2 holds NaN"):
        pendulum_angle_dual_accel(a, bad, 2.0)
    # both sensors reading zero: no gravity estimate
    with pytest.raises(DegenerateInputError, match="gravity estimate is zero"):
        pendulum_angle_dual_accel(np.zeros((2, 2)), np.zeros((2, 2)), 2.0)
