"""The platform twin with thrusters: the thesis's thruster slew against ThrusterSlew's run, the
compiled loop against the Python reference, desaturation and magnetorquer unloading against
the momentum balance and the lab field's geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from poise.plants.actuators3d import cubesat_magnetorquers, cubesat_thrusters
from poise.plants.base import ParameterError
from poise.plants.platform_presets import cubesat_platform_params
from poise.sim.platform_twin import PlatformConfig, PlatformTwin

TH = cubesat_thrusters()


def test_thruster_slew_equals_thruster_slew_run() -> None:
    """The kernel's slew is ThrusterSlew's: same states at the PWM periods, same fuel."""
    tw = PlatformTwin(PlatformConfig(actuator="thrusters", thrusters=TH, estimator="truth",
                                     slew_start=0.0))  # fmt: skip
    run = tw.run(math.pi / 2, (0, 0, 1), 22.0)
    ts = tw.thruster_slew(math.pi / 2, (0, 0, 1))
    ref = ts.run(t_end=22.0)
    np.testing.assert_allclose(run.x[::10], ref.x, rtol=0, atol=1e-8)
    per_period = run.thruster_on[:-1].reshape(-1, 10, TH.n).sum(axis=1)  # ticks → PWM periods
    np.testing.assert_allclose(per_period, ref.on_times, rtol=0, atol=1e-9)  # RK4 steps differ
    tm = run.thruster_metrics()
    assert tm["fuel"] == pytest.approx(ref.fuel, rel=1e-9)
    assert tm["fuel_slew"] == pytest.approx(ref.fuel_slew, rel=1e-9)
    assert tm["pulses"] == ref.pulses
    # the thesis's figures, independently: γ · 2 I_zz ω_max and α / ω_max
    i_zz, w = tw.config.params.inertia[2, 2], math.radians(5.0)
    assert tm["ideal_fuel"] == pytest.approx(TH.gamma * 2 * i_zz * w, rel=1e-12)
    assert tm["impulsive_time"] == pytest.approx(18.0, rel=1e-12)
    assert 1.0 <= tm["fuel_ratio"] < 1.2
    assert tm["settling_time"] < 18.0 + ts.burn_time + 1.0
    assert np.all(run.wheel_torque == 0.0)  # wheels off (their friction drags them along)


@pytest.mark.parametrize("estimator", ["truth", "mekf"])
@pytest.mark.parametrize("mode", ["slew", "desat"])
def test_thrusters_compiled_match_python_reference(mode: str, estimator: str) -> None:
    if mode == "slew":
        cfg = PlatformConfig(actuator="thrusters", thrusters=TH, slew_start=0.5)
        angle = math.radians(30)
    else:  # a large offset so that the desaturation fires within the run
        p = cubesat_platform_params(com_offset=(20e-6, 0.0, -20e-6))
        cfg = PlatformConfig(params=p, thrusters=TH, desat_gain=0.2, slew_start=0.5)
        angle = 0.0
    tw = PlatformTwin(cfg)
    a = tw.run(angle, (0, 0, 1), 4.0, seed=5, estimator=estimator)
    b = tw.run(angle, (0, 0, 1), 4.0, seed=5, estimator=estimator, engine="python")
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.thruster_on, b.thruster_on, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.fuel, b.fuel, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(a.wheel_torque, b.wheel_torque, rtol=0, atol=1e-12)
    assert a.momentum_metrics()["pulses"] >= 3  # the thrusters fired


def _gravity_impulse(tw: PlatformTwin, run) -> np.ndarray:  # noqa: ANN001
    """∫ τ_g dt (N·m·s, body frame) by the trapezoid on the run's attitudes."""
    g = np.array([tw.plant.gravity_torque(q) for q in run.q_true])
    return 0.5 * (g[1:] + g[:-1]).sum(axis=0) * run.dt


def test_thruster_desaturation_keeps_the_wheels_bounded() -> None:
    """Six times the preset's lateral offset fills a wheel in about a minute; with thrusters
    the wheels stay far from it, the attitude held, the momentum balance closed."""
    p = cubesat_platform_params(com_offset=(3e-6, -1.8e-6, -20e-6))
    none = PlatformTwin(PlatformConfig(params=p)).run(0.0, (0, 0, 1), 90.0, estimator="truth")
    tw = PlatformTwin(PlatformConfig(params=p, thrusters=TH, desat_gain=0.05))
    run = tw.run(0.0, (0, 0, 1), 90.0, estimator="truth")
    mn, mt = none.momentum_metrics(), run.momentum_metrics()
    assert mn["wheel_fill_peak"] > 0.95  # saturated without unloading
    assert mt["wheel_fill_peak"] < 0.5
    assert mt["pointing_max"] < math.radians(1.0)
    # momentum balance: thrusters + gravity = what the platform holds at the end
    imp = run.thruster_torque[:-1].sum(axis=0) * run.dt
    grav = _gravity_impulse(tw, run)
    h_end = run.wheel_momentum[-1] + tw.config.params.inertia @ run.omega[-1]
    np.testing.assert_allclose(imp + grav, h_end, rtol=0, atol=0.02 * np.linalg.norm(grav))
    assert mt["unloaded_momentum"] == pytest.approx(np.linalg.norm(imp), rel=1e-12)
    # fuel: at least γ times the L1 norm of the unloaded momentum (couples on the body axes)
    l1 = TH.gamma * np.sum(np.abs(imp))
    assert l1 * (1 - 1e-9) <= mt["fuel"] < 2.0 * l1


def test_magnetorquers_dump_only_the_part_normal_to_the_field() -> None:
    """Gravity torque below the coils' 0.2 A·m² × 48 µT: the normal part stays small, the
    part along the lab field grows as ∫ τ_g · B̂ dt."""
    p = cubesat_platform_params(com_offset=(0.1e-6, -0.06e-6, -20e-6))
    cfg = PlatformConfig(params=p, magnetorquers=cubesat_magnetorquers(), dump_gain=0.05)
    tw = PlatformTwin(cfg)
    run = tw.run(0.0, (0, 0, 1), 150.0, estimator="truth")
    none = PlatformTwin(PlatformConfig(params=p)).run(0.0, (0, 0, 1), 150.0, estimator="truth")
    m, mn = run.momentum_metrics(), none.momentum_metrics()
    b_hat = p.lab_field / np.linalg.norm(p.lab_field)  # held level at q = 1: body = Earth
    expect = abs(float(_gravity_impulse(tw, run) @ b_hat))
    assert m["along_field_end"] == pytest.approx(expect, rel=0.05)
    assert m["along_field_end"] == pytest.approx(mn["along_field_end"], rel=0.05)
    assert m["normal_to_field_end"] < 0.25 * mn["normal_to_field_end"]
    assert np.all(np.abs(run.dipole) <= 0.2 * (1 + 1e-12))


def test_thruster_config_errors() -> None:
    with pytest.raises(ParameterError, match="needs thrusters"):
        PlatformConfig(actuator="thrusters")
    with pytest.raises(ParameterError, match="whole number"):
        PlatformConfig(thrusters=TH, thruster_period=0.015)
    with pytest.raises(ParameterError, match="actuator='wheels'"):
        PlatformConfig(actuator="thrusters", thrusters=TH, desat_gain=0.1)
    with pytest.raises(ParameterError, match="actuator"):
        PlatformConfig(actuator="rockets")
    tw = PlatformTwin(PlatformConfig(actuator="thrusters", thrusters=TH))
    with pytest.raises(ParameterError, match="at most π"):
        tw.run(angle=4.0, duration=1.0)
    assert PlatformConfig(thrusters=TH, desat_gain=0.1).unload == "thrusters"
    assert PlatformConfig().unload == "none"
