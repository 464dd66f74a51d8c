"""Momentum management: wheel momentum decays while the attitude is held."""

from __future__ import annotations

import math

import numpy as np
import pytest

from poise.control._attitude_kernels import magnetic_unload_impl
from poise.control.attitude3d import QuaternionPD
from poise.control.momentum import MagneticUnloader, ThrusterDesaturator, simulate_unloading
from poise.plants import (
    AirBearingParams,
    AirBearingPlatform,
    WheelArray,
    WheelSpec,
    cubesat_platform_params,
)
from poise.plants.actuators3d import cubesat_magnetorquers, cubesat_thrusters
from poise.plants.base import ParameterError


def _ideal() -> AirBearingPlatform:
    """No friction, no drag, pendulous only along z (no level gravity torque)."""
    spec = WheelSpec(inertia=2e-5, torque_limit=4e-3, speed_limit=628.0)
    p = cubesat_platform_params()
    return AirBearingPlatform(
        AirBearingParams(
            inertia=p.inertia,
            mass=6.0,
            com_offset=(0.0, 0.0, -20e-6),
            wheels=WheelArray.orthogonal(spec),
        )
    )


def test_cross_product_law_makes_the_torque_perpendicular_to_the_field() -> None:
    rng = np.random.default_rng(5)
    for _ in range(20):
        b, dh = rng.normal(size=3) * 4e-5, rng.normal(size=3) * 1e-3
        m = np.empty(3)
        magnetic_unload_impl(b, dh, 0.1, np.full(3, 1e9), m)
        bh = b / np.linalg.norm(b)
        np.testing.assert_allclose(np.cross(m, b), 0.1 * (dh - bh * (bh @ dh)), atol=1e-15)
        magnetic_unload_impl(b, dh, 0.1, np.full(3, 0.2), m)
        assert np.all(np.abs(m) <= 0.2 * (1 + 1e-12))


def test_magnetic_unloading_decays_the_perpendicular_momentum_and_not_the_parallel() -> None:
    pl = _ideal()
    pd = QuaternionPD.from_bandwidth(pl, 0.5, 1.0)
    k = 0.05
    mu = MagneticUnloader(pl, [50.0, 50.0, 50.0], gain=k)  # coils big enough not to saturate
    x0 = pl.initial_state(wheel_speed=[-100.0, 150.0, 50.0])
    run = simulate_unloading(pl, pd, mu, x0, t_end=40.0, dt=0.1)
    bh = pl.params.lab_field / np.linalg.norm(pl.params.lab_field)
    perp = run.h - np.outer(run.h @ bh, bh)
    ratio = np.linalg.norm(perp, axis=1) / np.linalg.norm(perp[0])
    # h⊥(t) = h⊥(0) e^{−k t}
    np.testing.assert_allclose(ratio[::50], np.exp(-k * run.t[::50]), atol=0.02)
    # the component along B is what the lab field cannot take
    par = run.h @ bh
    assert abs(par[-1] - par[0]) < 0.03 * abs(par[0])
    # Δh = 0 − h: the stuck part of the change wanted is −h∥
    np.testing.assert_allclose(mu.undumpable(run.x[-1]), -bh * par[-1], rtol=1e-9)
    assert math.degrees(run.error.max()) < 0.2


def test_preset_magnetorquers_saturate_to_a_slow_linear_dump() -> None:
    pl = _ideal()
    pd = QuaternionPD.from_bandwidth(pl, 0.5, 1.0)
    mq = cubesat_magnetorquers()
    mu = MagneticUnloader(pl, mq.max_dipole, gain=0.05)
    x0 = pl.initial_state(wheel_speed=[-100.0, 150.0, 50.0])
    run = simulate_unloading(pl, pd, mu, x0, t_end=20.0, dt=0.1)
    bh = pl.params.lab_field / np.linalg.norm(pl.params.lab_field)
    perp = np.linalg.norm(run.h - np.outer(run.h @ bh, bh), axis=1)
    # at most |m × B| ≤ |m| |B| of torque: the dump rate is bounded by the coils
    bound = np.linalg.norm(mq.max_dipole) * np.linalg.norm(pl.params.lab_field)
    assert perp[0] - perp[-1] <= bound * 20.0 * (1 + 1e-6)
    assert perp[0] - perp[-1] > 0.3 * bound * 20.0


def test_thruster_desaturation_dumps_every_component_at_gamma_l1_fuel() -> None:
    pl = AirBearingPlatform(cubesat_platform_params(com_offset=(0.0, 0.0, -20e-6)))
    pd = QuaternionPD.from_bandwidth(pl, 0.5, 1.0)
    th = cubesat_thrusters()
    td = ThrusterDesaturator(pl, th, gain=0.2, torque_max=2e-3, period=0.1)
    x0 = pl.initial_state(wheel_speed=[-300.0, 400.0, 250.0])
    run = simulate_unloading(pl, pd, td, x0, t_end=30.0, dt=0.1)
    bit = 2 * 0.05 * 0.15 * th.min_on_time  # a couple's minimum impulse bit, N·m·s
    assert np.all(np.abs(run.h[-1]) < bit)
    dumped = np.abs(run.h[0] - run.h[-1]).sum()
    assert run.fuel >= th.gamma * dumped * (1 - 0.01)
    assert run.fuel == pytest.approx(th.gamma * dumped, rel=0.06)
    assert math.degrees(run.error.max()) < 0.2  # the wheels hold the attitude


def test_unloader_arguments_are_checked() -> None:
    pl = _ideal()
    with pytest.raises(ParameterError):
        MagneticUnloader(pl, [0.2, -0.2, 0.2])
    with pytest.raises(ParameterError):
        MagneticUnloader(pl, [0.2, 0.2, 0.2], gain=0.0)
    with pytest.raises(ParameterError):
        ThrusterDesaturator(pl, cubesat_thrusters(), torque_max=-1.0)
