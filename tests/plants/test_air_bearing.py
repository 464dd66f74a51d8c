"""The air-bearing platform: conservation laws and the analytic linearisation."""

from __future__ import annotations

import numpy as np
import pytest

from poise.plants import (
    AirBearingParams,
    AirBearingPlatform,
    WheelArray,
    WheelSpec,
    cubesat_platform,
    cubesat_platform_params,
)
from poise.plants.base import ParameterError


def _frictionless(com=(0.0, 0.0, 0.0), wheels="pyramid") -> AirBearingPlatform:
    spec = WheelSpec(inertia=2e-5, torque_limit=4e-3, speed_limit=628.0)
    arr = WheelArray.pyramid(spec) if wheels == "pyramid" else WheelArray.orthogonal(spec)
    p = cubesat_platform_params()
    return AirBearingPlatform(
        AirBearingParams(inertia=p.inertia, mass=6.0, com_offset=com, wheels=arr, bearing_drag=0.0)
    )


def test_torque_free_motion_conserves_energy_and_momentum_over_100_s() -> None:
    pl = _frictionless()
    x = pl.initial_state(
        q=[1, 0.1, 0.2, 0.3], rate=[0.3, -0.2, 0.5], wheel_speed=[100, -50, 20, 300]
    )
    e0, h0 = pl.energy(x), pl.momentum(x)
    y = pl.step(x, 100.0, substeps=100_000)
    assert abs(pl.energy(y) - e0) <= 1e-9 * abs(e0)
    assert np.linalg.norm(pl.momentum(y) - h0) <= 1e-9 * np.linalg.norm(h0)
    assert not np.allclose(y[4:7], x[4:7])  # the body did tumble


def test_gravity_keeps_energy_and_vertical_momentum() -> None:
    pl = _frictionless(com=(1e-4, 0.0, -2e-4))
    x = pl.initial_state(
        q=[1, 0.1, 0.2, 0.3], rate=[0.3, -0.2, 0.5], wheel_speed=[100, -50, 20, 300]
    )
    e0, h0 = pl.energy(x), pl.momentum(x)
    y = pl.step(x, 100.0, substeps=100_000)
    assert abs(pl.energy(y) - e0) <= 1e-9 * abs(e0)
    assert abs(pl.momentum(y)[2] - h0[2]) <= 1e-9 * np.linalg.norm(h0)
    assert np.linalg.norm(pl.momentum(y)[:2] - h0[:2]) > 1e-6 * np.linalg.norm(h0)


def _qexp(v: np.ndarray) -> np.ndarray:
    a = np.linalg.norm(v)
    if a == 0.0:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.concatenate([[np.cos(a / 2)], np.sin(a / 2) * v / a])


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, v1 = a[0], a[1:]
    w2, v2 = b[0], b[1:]
    return np.concatenate([[w1 * w2 - v1 @ v2], w1 * v2 + w2 * v1 + np.cross(v1, v2)])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_linearisation_matches_finite_differences(seed: int) -> None:
    rng = np.random.default_rng(seed)
    pl = cubesat_platform("pyramid")
    q0 = rng.normal(size=4)
    x0 = pl.initial_state(
        q=q0, rate=rng.normal(scale=0.05, size=3), wheel_speed=rng.normal(scale=50, size=4)
    )
    tm, dip, te = (
        rng.normal(scale=1e-3, size=4),
        rng.normal(scale=0.1, size=3),
        rng.normal(scale=1e-4, size=3),
    )
    a_mat, b_mat = pl.linearize(x0, tm, dip, te)
    n = pl.n_states - 1
    eps = 1e-6

    def err_rhs(dx: np.ndarray, du: np.ndarray) -> np.ndarray:
        # ω and Ω rows only: the δθ rows depend on the reference's motion (checked below)
        x = x0.copy()
        x[:4] = _qmul(x0[:4], _qexp(dx[:3]))
        x[4:] = x0[4:] + dx[3:]
        f = pl.dynamics(x, tm + du[:4], dip + du[4:7], te + du[7:])
        return f[4:]

    num_a = np.column_stack(
        [
            (err_rhs(eps * e, np.zeros(10)) - err_rhs(-eps * e, np.zeros(10))) / (2 * eps)
            for e in np.eye(n)
        ]
    )
    num_b = np.column_stack(
        [
            (err_rhs(np.zeros(n), eps * e) - err_rhs(np.zeros(n), -eps * e)) / (2 * eps)
            for e in np.eye(10)
        ]
    )
    # central differences lose about |ẋ| 1e-16 / eps to rounding in each row
    f0 = np.abs(err_rhs(np.zeros(n), np.zeros(10)))[:, None]
    tol = 1e-8 * (f0 + 1e-3)
    assert np.all(np.abs(a_mat[3:] - num_a) <= 1e-5 * np.abs(num_a) + tol)
    assert np.all(np.abs(b_mat[3:] - num_b) <= 1e-5 * np.abs(num_b) + tol)
    # δθ rows: the error against a reference turning at ω₀ obeys δθ̇ = −[ω₀×]δθ + δω
    w0 = x0[4:7]
    np.testing.assert_allclose(a_mat[:3, :3], -np.cross(np.eye(3), w0), atol=1e-15)
    np.testing.assert_allclose(a_mat[:3, 3:6], np.eye(3))


def test_parameter_checks_name_the_problem() -> None:
    p = cubesat_platform_params()
    spec = p.wheels
    with pytest.raises(ParameterError, match="triangle"):
        AirBearingParams(inertia=[1.0, 1.0, 3.0], mass=1.0, com_offset=[0, 0, 0], wheels=spec)
    with pytest.raises(ParameterError, match="in m, not mm"):
        AirBearingParams(inertia=p.inertia, mass=1.0, com_offset=[0, 0, -20.0], wheels=spec)
    with pytest.raises(ParameterError, match="positive definite"):
        AirBearingParams(inertia=-p.inertia, mass=1.0, com_offset=[0, 0, 0], wheels=spec)


def test_linearize_without_the_coulomb_slope_keeps_only_viscous_wheel_friction() -> None:
    pl = cubesat_platform()
    x0 = pl.initial_state()
    a_on, _ = pl.linearize(x0)
    a_off, _ = pl.linearize(x0, coulomb_slope=False)
    w = pl.params.wheels
    # the wheel rows' own damping: −(1/I_w + a_iᵀ J_s⁻¹ a_i) × slope
    assert a_on[6, 6] < 10 * a_off[6, 6]  # much stronger damping with the smoothing slope
    np.testing.assert_allclose(
        np.diag(a_off[6:, 6:])[0] * w.inertias[0],
        -w.viscous[0] * (1 + w.inertias[0] * np.linalg.inv(pl.params.reduced_inertia)[0, 0]),
        rtol=1e-9,
    )
