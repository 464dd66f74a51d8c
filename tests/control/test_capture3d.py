"""Capture and stability analysis of the three-axis PD against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

import control
from poise.control.attitude3d import QuaternionPD
from poise.control.capture3d import (
    axis_loops,
    capture_table,
    closed_loop_eigenvalues,
    gravity_stiffness,
    sphere_directions,
)
from poise.plants import (
    AirBearingParams,
    AirBearingPlatform,
    WheelArray,
    WheelSpec,
    cubesat_platform,
)
from poise.plants.base import ParameterError


def _platform(rz: float) -> AirBearingPlatform:
    spec = WheelSpec(inertia=2e-5, torque_limit=4e-3, speed_limit=628.0)
    return AirBearingPlatform(
        AirBearingParams(
            inertia=np.array([0.09, 0.11, 0.14]),
            mass=6.0,
            com_offset=(0.0, 0.0, rz),
            wheels=WheelArray.orthogonal(spec),
        )
    )


def test_gravity_stiffness_is_m_g_r_on_the_horizontal_axes() -> None:
    for rz in (-20e-6, 1e-4):
        pl = _platform(rz)
        k = gravity_stiffness(pl)
        mgr = 6.0 * pl.params.gravity * rz
        np.testing.assert_allclose(k, [mgr, mgr, 0.0], rtol=1e-12, atol=1e-18)


def test_top_heavy_platform_needs_kp_above_m_g_r() -> None:
    pl = _platform(1e-4)  # 0.1 mm above the centre: M g r = 5.9e-3 N·m/rad
    mgr = 6.0 * pl.params.gravity * 1e-4
    for factor, stable in ((0.8, False), (1.3, True)):
        kp = np.full(3, factor * mgr)
        pd = QuaternionPD(pl, kp, np.full(3, 0.02))
        eig = closed_loop_eigenvalues(pl, pd)
        assert bool(np.all(eig.real < 0)) is stable
        for i, loop in enumerate(axis_loops(pl, pd)[:2]):
            js = pl.params.reduced_inertia[i, i]
            expect = np.roots([js, 0.02, kp[i] - mgr])
            np.testing.assert_allclose(
                np.sort_complex(loop.poles), np.sort_complex(expect), rtol=1e-9
            )
            assert bool(loop.stiffness > 0) is stable


def test_phase_margin_matches_the_double_integrator_pd() -> None:
    pl = _platform(0.0)
    pd = QuaternionPD.from_bandwidth(pl, 1.0, 0.7)
    for i, loop in enumerate(axis_loops(pl, pd)):
        js, kp, kd = pl.params.reduced_inertia[i, i], pd.kp[i], pd.kd[i]
        # |L(jω)| = 1: J² ω⁴ = K_d² ω² + K_p²; PM = atan(K_d ω / K_p)
        w2 = (kd**2 + math.sqrt(kd**4 + 4 * js**2 * kp**2)) / (2 * js**2)
        wc = math.sqrt(w2)
        assert loop.crossover == pytest.approx(wc, rel=1e-6)
        assert loop.phase_margin_deg == pytest.approx(
            math.degrees(math.atan(kd * wc / kp)), rel=1e-6
        )


def test_rate_capture_is_bounded_by_the_wheel_momentum() -> None:
    pl = _platform(0.0)
    pd = QuaternionPD.from_bandwidth(pl, 0.5, 1.0)
    rows = capture_table(pl, pd, kind="rate", t_end=40.0, dt=0.1, resolution=0.05)
    assert len(rows) == 6
    for r in rows:
        # h_max / J: 12.6 mN·m·s over the axis inertia
        assert r.bound == pytest.approx(628.0 * 2e-5 / [0.09, 0.11, 0.14][r.axis], rel=1e-6)
        assert r.captured <= r.bound * 1.05  # past it the wheel saturates
        assert r.captured >= 0.6 * r.bound


def test_gain_margin_is_the_closed_form_and_python_control_agrees_where_it_can() -> None:
    pendulous = _platform(-20e-6)
    pd = QuaternionPD.from_bandwidth(pendulous, 0.5, 0.7)
    assert all(math.isinf(lp.gain_margin) for lp in axis_loops(pendulous, pd))
    top = _platform(1e-4)
    mgr = 6.0 * top.params.gravity * 1e-4
    pd = QuaternionPD(top, np.full(3, 2.0 * mgr), np.full(3, 0.02))
    for i, lp in enumerate(axis_loops(top, pd)[:2]):
        assert lp.gain_margin == pytest.approx(0.5, rel=1e-9)
        for k, stable in ((0.49, False), (0.51, True)):
            cl = control.feedback(k * lp.loop, 1)
            assert bool(np.all(cl.poles().real < 0)) is stable, (i, k)


def test_mimo_poles_are_the_axis_poles_when_coulomb_smoothing_is_left_out() -> None:
    pl = cubesat_platform()
    pd = QuaternionPD.from_bandwidth(pl, 0.5, 0.7)
    mimo = np.sort_complex(closed_loop_eigenvalues(pl, pd))
    axes = np.sort_complex(np.concatenate([lp.poles for lp in axis_loops(pl, pd)]))
    np.testing.assert_allclose(mimo.real, axes.real, rtol=0.05)
    np.testing.assert_allclose(np.abs(mimo), np.abs(axes), rtol=0.05)


def test_off_axis_rate_capture_follows_the_momentum_envelope_along_its_direction() -> None:
    pl = _platform(0.0)
    pd = QuaternionPD.from_bandwidth(pl, 0.5, 1.0)
    d = np.array([[1.0, 1.0, 1.0], [1.0, -2.0, 0.5]])
    rows = capture_table(pl, pd, kind="rate", t_end=40.0, dt=0.1, resolution=0.05, directions=d)
    for r, di in zip(rows, d, strict=True):
        e = di / np.linalg.norm(di)
        np.testing.assert_allclose(r.direction, e, atol=1e-15)
        assert r.axis == -1 and math.isnan(r.sign)
        je = pl.params.inertia @ e
        # orthogonal wheels: the momentum envelope along u is h_max / max|u_i| (closed form)
        u = je / np.linalg.norm(je)
        assert r.bound == pytest.approx(628.0 * 2e-5 / np.max(np.abs(u)) / np.linalg.norm(je))
        assert 0.6 * r.bound <= r.captured <= 1.05 * r.bound


def test_sphere_directions_are_unit_and_spread() -> None:
    d = sphere_directions(50)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, rtol=1e-12)
    assert np.linalg.norm(d.mean(axis=0)) < 0.05
    cos = d @ d.T - 2 * np.eye(50)
    assert np.max(cos) < math.cos(math.radians(15))  # no two closer than 15°
    with pytest.raises(ParameterError):
        sphere_directions(0)
