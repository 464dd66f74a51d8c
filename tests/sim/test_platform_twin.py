"""The air-bearing platform's twin: compiled loop against the Python reference, the sensors
against poise.sensors.simulate_imu, the slew against closed forms, momentum with internal
torques only, the MEKF in the loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from poise.errors import InputShapeError
from poise.plants.base import ParameterError
from poise.plants.platform_presets import cubesat_platform_params
from poise.sensors.imu import simulate_imu
from poise.sensors.motion import RigidBodyMotion
from poise.sensors.presets import consumer_mems_imu
from poise.sim._platform_pack import draw_noise, pack
from poise.sim.platform_twin import PlatformConfig, PlatformTwin, slew_time_bounds

SHORT = PlatformConfig(slew_start=0.5)


@pytest.fixture(scope="module")
def twin() -> PlatformTwin:
    return PlatformTwin(SHORT)


@pytest.mark.parametrize("controller", ["pd", "lqr"])
@pytest.mark.parametrize("estimator", ["mekf", "truth"])
def test_compiled_matches_python_reference(twin, controller, estimator) -> None:
    # 3 s: the slew's acceleration phase with the MEKF averaging then updating
    a = twin.run(duration=3.0, seed=7, controller=controller, estimator=estimator)
    b = twin.run(duration=3.0, seed=7, controller=controller, estimator=estimator,
                 engine="python")  # fmt: skip
    assert a.info["engine"] == "compiled" and b.info["engine"] == "python"
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.q_est, b.q_est, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.wheel_torque, b.wheel_torque, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.gyr, b.gyr, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.wheel_speed_meas, b.wheel_speed_meas, rtol=0, atol=1e-9)
    assert np.max(np.abs(a.omega[:, 2])) > 1e-3  # the slew started: not a trivial run


def test_sensors_equal_simulate_imu_on_the_same_stream(twin) -> None:
    """With default_rng(seed) the kernel's readings are simulate_imu's for the same truth."""
    imu = consumer_mems_imu(with_errors=True, lever_arm=np.array([0.04, -0.03, 0.1]))
    tw = PlatformTwin(PlatformConfig(imu=imu, slew_start=0.5, estimator="truth"))
    pk = pack(tw, math.pi / 2, np.array([0.0, 0.0, 1.0]), 4.0, "pd", "truth")
    noise = draw_noise(pk, np.random.default_rng(11))
    run = tw._run_from(pk, noise, "compiled", tw._meta(math.pi / 2, np.array([0, 0, 1.0]),
                                                        "pd", "truth", 11))  # fmt: skip
    # the truth: ω̇ from the plant's rhs with the inputs held over the period before each tick
    n = len(run.t)
    wd = np.zeros((n, 3))
    for k in range(n):
        tau = run.wheel_torque[k - 1] if k else np.zeros(3)
        wd[k] = tw.plant.dynamics(run.x[k], tau, run.dipole[k - 1] if k else None)[4:7]
    motion = RigidBodyMotion(run.t, run.q_true.copy(), run.omega.copy(), wd, np.zeros((n, 3)))
    b = tw.config.params.lab_field * 1e6
    inc = math.atan2(-b[2], math.hypot(b[0], b[1]))
    from dataclasses import replace

    lab = replace(imu, inclination=inc, declination=0.0, field_strength=float(np.linalg.norm(b)))
    ref = simulate_imu(motion, lab, seed=11)
    np.testing.assert_allclose(run.gyr, ref.gyr, rtol=0, atol=1e-9)
    np.testing.assert_allclose(run.acc, ref.acc, rtol=0, atol=1e-9)
    np.testing.assert_allclose(run.mag, ref.mag, rtol=0, atol=1e-9)
    # and the error model did something: bias and noise present
    assert np.max(np.abs(run.gyr - run.omega)) > 1e-3


def test_batch_equals_single_runs(twin) -> None:
    runs = twin.run_batch([3, 4], duration=2.0)
    for r, s in zip(runs, [3, 4], strict=True):
        one = twin.run(duration=2.0, seed=s)
        np.testing.assert_array_equal(r.x, one.x)
        np.testing.assert_array_equal(r.q_est, one.q_est)
    assert not np.array_equal(runs[0].gyr, runs[1].gyr)


def test_time_optimal_bounds_closed_form() -> None:
    p = cubesat_platform_params()
    p = type(p)(inertia=np.diag([0.09, 0.11, 0.14]), mass=p.mass, com_offset=p.com_offset,
                wheels=p.wheels)  # fmt: skip
    b = slew_time_bounds(p, (0, 0, 1), math.pi / 2)
    tau, h = 4.0e-3, 2.0e-5 * 6000 * 2 * math.pi / 60
    assert b["acc_max"] == pytest.approx(tau / 0.14, rel=1e-9)
    assert b["rate_max"] == pytest.approx(h / 0.14, rel=1e-9)
    assert b["t_torque"] == pytest.approx(2 * math.sqrt(math.pi / 2 * 0.14 / tau), rel=1e-9)
    w, a = h / 0.14, tau / 0.14
    assert b["t_torque_momentum"] == pytest.approx(math.pi / 2 / w + w / a, rel=1e-9)
    small = slew_time_bounds(p, (0, 0, 1), 0.01)  # triangle: the momentum limit not reached
    assert small["t_torque_momentum"] == small["t_torque"]


def test_slew_with_truth_against_closed_forms() -> None:
    tw = PlatformTwin(PlatformConfig(estimator="truth"))
    run = tw.run(duration=40.0)
    m = run.metrics()
    bound = m["t_torque_momentum"]
    assert bound <= m["settling_time"] <= 1.3 * bound
    assert m["overshoot_pct"] < 2.0
    # the z wheel takes the slew's momentum: |J a| ω_peak / I_w at the profile's top rate
    prof = tw.slew_profile(math.pi / 2, (0, 0, 1))
    peak = prof["inertia_axis"] * prof["rate_max"] / 2.0e-5
    assert np.max(np.abs(run.wheel_speed[:, 2])) == pytest.approx(peak, rel=0.03)
    assert m["peak_wheel_speed"] < run.info["speed_limit"]
    assert m["pointing_rms"] < math.radians(0.3)
    assert m["estimation_rms"] < 1e-6


def test_momentum_conserved_with_internal_torques_only() -> None:
    p = cubesat_platform_params(com_offset=(0.0, 0.0, 0.0))
    p = type(p)(inertia=p.inertia, mass=p.mass, com_offset=p.com_offset, wheels=p.wheels,
                bearing_drag=0.0)  # fmt: skip
    run = PlatformTwin(PlatformConfig(params=p, slew_start=0.2)).run(duration=6.0)
    h = run.momentum
    assert np.max(np.abs(run.body_torque)) > 1e-3  # the wheels pushed hard
    np.testing.assert_allclose(h, 0.0, rtol=0, atol=1e-10)


def test_mekf_in_the_loop_pointing_against_estimation() -> None:
    tw = PlatformTwin()
    m = tw.run(duration=45.0, seed=1).metrics()
    t = tw.run(duration=45.0, seed=1, estimator="truth").metrics()
    assert m["settling_time"] == pytest.approx(t["settling_time"], abs=1.0)
    assert 0.0 < m["estimation_rms"] < math.radians(0.5)
    # pointing error = the estimate's error plus the controller's own residual (at most)
    assert m["pointing_rms"] <= m["estimation_rms"] + t["pointing_rms"] + math.radians(0.05)
    assert m["pointing_rms"] >= 0.3 * m["estimation_rms"]
    # the MEKF's own tilt σ is of the order of its tilt error, heading σ is conservative
    assert 0 < m["mekf_sigma_tilt"] < math.radians(1.0)
    assert m["mekf_sigma_heading"] > m["mekf_sigma_tilt"]


def test_magnetorquer_dumping_stays_within_the_dipole_limit() -> None:
    from poise.plants.actuators3d import cubesat_magnetorquers

    mt = cubesat_magnetorquers()
    tw = PlatformTwin(PlatformConfig(magnetorquers=mt, dump_gain=0.05, slew_start=0.5))
    run = tw.run(duration=5.0, estimator="truth")
    assert np.max(np.abs(run.dipole)) > 0.0
    assert np.all(np.abs(run.dipole) <= mt.max_dipole * (1 + 1e-12))
    off = PlatformTwin(PlatformConfig(slew_start=0.5)).run(duration=5.0, estimator="truth")
    assert np.all(off.dipole == 0.0)


def test_config_and_run_errors() -> None:
    with pytest.raises(ParameterError, match="jitter_s"):
        PlatformConfig(imu=consumer_mems_imu().__class__(rate_hz=100.0, jitter_s=1e-4))
    with pytest.raises(ParameterError, match="controller"):
        PlatformConfig(controller="pid")
    with pytest.raises(ParameterError, match="slew_margin"):
        PlatformConfig(slew_margin=1.5)
    tw = PlatformTwin(SHORT)
    with pytest.raises(InputShapeError, match="axis"):
        tw.run(axis=(0, 0, 0), duration=1.0)
    with pytest.raises(ParameterError, match="duration"):
        tw.run(duration=0.0)
    with pytest.raises(ParameterError, match="engine"):
        tw.run(duration=0.1, engine="gpu")
