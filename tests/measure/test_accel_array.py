"""Gravity from M accelerometers on a rigid body: the 3-D generalisation of thesis 5.5."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from poise.errors import DegenerateInputError, InputShapeError, NonFiniteInputError
from poise.measure import gravity_from_accel_array, roll_pitch_from_accel
from poise.rotation import Frame
from tests.measure.conftest import G

G_TOL = 1e-11  # m/s², noise-free data (readings are up to ~100 m/s²)


def _motion(rng: np.random.Generator, n: int):
    """Random attitude, body rate ω (rad/s) and angular acceleration α (rad/s²), P fixed."""
    rot = Rotation.random(n, random_state=rng)
    w = 4.0 * rng.normal(size=(n, 3))
    alpha = 30.0 * rng.normal(size=(n, 3))
    g_b = rot.inv().apply([0.0, 0.0, G])  # specific force of gravity, ENU
    return rot, w, alpha, g_b


def _readings(g_b, w, alpha, arms, a_p=None):
    """f_i = s_P + α × r_i + ω × (ω × r_i), (N, M, 3), by cross products."""
    a = alpha[:, None, :]
    om = w[:, None, :]
    r = np.asarray(arms)[None]
    f = g_b[:, None, :] + np.cross(a, r) + np.cross(om, np.cross(om, r))
    return f if a_p is None else f + a_p[:, None, :]


def _skew(v):
    out = np.zeros((len(v), 3, 3))
    out[:, 0, 1], out[:, 0, 2], out[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    out[:, 1, 0], out[:, 2, 0], out[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    return out


@pytest.mark.parametrize("m", [4, 7])
def test_without_gyro_recovers_gravity_and_k(m: int) -> None:
    rng = np.random.default_rng(71)
    _, w, alpha, g_b = _motion(rng, 300)
    arms = 0.3 * rng.normal(size=(m, 3))
    res = gravity_from_accel_array(_readings(g_b, w, alpha, arms), arms)
    np.testing.assert_allclose(res.gravity, g_b, atol=G_TOL)
    k = _skew(alpha) + _skew(w) @ _skew(w)
    assert res.k_matrix is not None
    np.testing.assert_allclose(res.k_matrix, k, atol=1e-9)
    assert res.angular_acceleration is None
    assert res.residual.max() < 1e-11


def test_with_gyro_two_sensors_collinear_with_pivot() -> None:
    rng = np.random.default_rng(72)
    _, w, alpha, g_b = _motion(rng, 300)
    u = rng.normal(size=3)
    arms = np.array([0.25 * u, 0.06 * u])  # the thesis's layout, in 3-D
    res = gravity_from_accel_array(_readings(g_b, w, alpha, arms), arms, gyr=w)
    np.testing.assert_allclose(res.gravity, g_b, atol=G_TOL)
    assert res.angular_acceleration is None  # its component along u is unobservable
    # without the gyro the same two sensors also determine gravity (5.5 in 3-D)
    res0 = gravity_from_accel_array(_readings(g_b, w, alpha, arms), arms)
    np.testing.assert_allclose(res0.gravity, g_b, atol=G_TOL)
    assert res0.k_matrix is None


def test_with_gyro_three_sensors_recovers_angular_acceleration() -> None:
    rng = np.random.default_rng(73)
    _, w, alpha, g_b = _motion(rng, 300)
    arms = 0.2 * rng.normal(size=(3, 3))
    res = gravity_from_accel_array(_readings(g_b, w, alpha, arms), arms, gyr=w)
    np.testing.assert_allclose(res.gravity, g_b, atol=G_TOL)
    assert res.angular_acceleration is not None
    np.testing.assert_allclose(res.angular_acceleration, alpha, atol=1e-9)
    assert res.residual.max() < 1e-11


def test_coplanar_arms_through_pivot_still_give_gravity() -> None:
    rng = np.random.default_rng(74)
    _, w, alpha, g_b = _motion(rng, 100)
    arms = np.column_stack([0.3 * rng.normal(size=(3, 2)), np.zeros(3)])  # plane z = 0 ∋ P
    res = gravity_from_accel_array(_readings(g_b, w, alpha, arms), arms)
    np.testing.assert_allclose(res.gravity, g_b, atol=G_TOL)
    assert res.k_matrix is None


def test_tilt_from_extracted_gravity() -> None:
    rng = np.random.default_rng(75)
    rot, w, alpha, g_b = _motion(rng, 200)
    arms = 0.3 * rng.normal(size=(5, 3))
    res = gravity_from_accel_array(_readings(g_b, w, alpha, arms), arms)
    euler = rot.as_euler("ZYX")  # [yaw, pitch, roll]
    rp = roll_pitch_from_accel(res.gravity, frame=Frame.ENU)
    np.testing.assert_allclose(np.angle(np.exp(1j * (rp[:, 0] - euler[:, 2]))), 0, atol=1e-10)
    np.testing.assert_allclose(rp[:, 1], euler[:, 1], atol=1e-10)


def test_accelerating_reference_point_gives_its_specific_force() -> None:
    rng = np.random.default_rng(76)
    _, w, alpha, g_b = _motion(rng, 50)
    a_p = 3.0 * rng.normal(size=(50, 3))
    arms = 0.3 * rng.normal(size=(4, 3))
    res = gravity_from_accel_array(_readings(g_b, w, alpha, arms, a_p), arms)
    np.testing.assert_allclose(res.gravity, g_b + a_p, atol=G_TOL)


def test_noise_shows_in_the_residual_and_single_sample() -> None:
    rng = np.random.default_rng(77)
    _, w, alpha, g_b = _motion(rng, 20)
    arms = 0.3 * rng.normal(size=(6, 3))
    f = _readings(g_b, w, alpha, arms) + 0.05 * rng.normal(size=(20, 6, 3))
    res = gravity_from_accel_array(f, arms)
    assert 0.005 < res.residual.mean() < 0.1
    one = gravity_from_accel_array(f[3], arms, gyr=None)
    np.testing.assert_allclose(one.gravity, res.gravity[3], atol=1e-12)
    assert isinstance(one.residual, float)
    one_g = gravity_from_accel_array(f[3], arms, gyr=w[3])
    assert one_g.gravity.shape == (3,)


def test_unidentifiable_geometries_raise() -> None:
    rng = np.random.default_rng(78)
    _, w, alpha, g_b = _motion(rng, 5)
    same = np.array([[0.1, 0.2, 0.3]] * 3)
    for gyr in (None, w):
        with pytest.raises(DegenerateInputError, match="not identifiable"):
            gravity_from_accel_array(_readings(g_b, w, alpha, same), same, gyr=gyr)
        with pytest.raises(DegenerateInputError, match="not identifiable"):
            gravity_from_accel_array(_readings(g_b, w, alpha, same[:1]), same[:1], gyr=gyr)
    # no gyro: arms on a plane (z = 0.1) that misses P
    plane = np.column_stack([rng.normal(size=(5, 2)), np.full(5, 0.1)])
    with pytest.raises(DegenerateInputError, match="plane, line or point"):
        gravity_from_accel_array(_readings(g_b, w, alpha, plane), plane)
    # gyro: two sensors on a line that misses P
    line = np.array([[0.1, 0.0, 0.0], [0.1, 0.0, 0.2]])
    with pytest.raises(DegenerateInputError, match="line that misses"):
        gravity_from_accel_array(_readings(g_b, w, alpha, line), line, gyr=w)


def test_line_missing_pivot_is_truly_ambiguous() -> None:
    """Why the refusal above is right: two motions with different gravity read the same."""
    rng = np.random.default_rng(79)
    _, w, alpha, g_b = _motion(rng, 5)
    line = np.array([[0.1, 0.0, 0.0], [0.1, 0.0, 0.2]])
    u = np.array([0.0, 0.0, 1.0])  # line direction
    c = 2.0
    alpha2 = alpha + c * u
    g2 = g_b - np.cross(c * u, line[0])
    np.testing.assert_allclose(
        _readings(g_b, w, alpha, line), _readings(g2, w, alpha2, line), atol=1e-12
    )
    assert np.linalg.norm(g2 - g_b, axis=1).min() > 0.1


def test_bad_input() -> None:
    arms = np.eye(3)[:2] * 0.1
    f = np.ones((4, 2, 3))
    with pytest.raises(InputShapeError, match=r"acc must have shape \(M, 3\)"):
        gravity_from_accel_array(np.ones((4, 2, 2)), arms)
    with pytest.raises(InputShapeError, match="lever_arms"):
        gravity_from_accel_array(f, np.eye(3) * 0.1)
    with pytest.raises(InputShapeError, match="gyr"):
        gravity_from_accel_array(f, arms, gyr=np.ones((3, 3)))
    with pytest.raises(InputShapeError, match="gyr"):
        gravity_from_accel_array(f[0], arms, gyr=np.ones((1, 3)))
    bad = f.copy()
    bad[1, 1, 2] = np.inf
    with pytest.raises(NonFiniteInputError, match="acc holds NaN or Inf"):
        gravity_from_accel_array(bad, arms)
    with pytest.raises(NonFiniteInputError, match="lever_arms"):
        gravity_from_accel_array(f, [[0, 0, np.nan], [0, 0, 1.0]])
    with pytest.raises(NonFiniteInputError, match="gyr"):
        gravity_from_accel_array(f, arms, gyr=np.full((4, 3), np.nan))
    with pytest.raises(ValueError, match="rcond"):
        gravity_from_accel_array(f, arms, rcond=0.0)
