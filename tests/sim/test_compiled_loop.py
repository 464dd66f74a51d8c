"""The compiled twin loop against the object loop: the same trajectory on the same stream."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from poise.plants.base import ParameterError
from poise.plants.motor import DriveMode
from poise.plants.reaction_wheel import ReactionWheelPendulum
from poise.sim.closed_loop import ClosedLoopTrajectory, simulate_closed_loop
from poise.sim.compiled import (
    METRIC_NAMES,
    NotCompiledError,
    RunParams,
    compiled_coverage,
    draw_sensor_noise,
    run_batch,
    run_compiled,
    trajectory_metrics,
)
from poise.sim.twin import DigitalTwin, Scenario, TwinConfig, recovery, tap
from poise.sim.twin_control import CONTROLLERS, ESTIMATORS, TwinEstimator
from poise.sim.twin_sensors import TwinSensors, TwinSensorSpec

FIELDS = ("t", "x", "u", "u_cmd", "armed", "estimate", "t_sensor", "measurements", "estimates",
          "x_sensor")  # fmt: skip


def assert_same(a: ClosedLoopTrajectory, b: ClosedLoopTrajectory, tol: float = 1e-9) -> None:
    assert a.stopped_early == b.stopped_early
    assert a.measurement_names == b.measurement_names
    assert a.estimate_names == b.estimate_names
    assert a.timing == b.timing
    for f in FIELDS:
        va, vb = getattr(a, f), getattr(b, f)
        assert va.shape == vb.shape, f
        assert va.dtype == vb.dtype, f
        np.testing.assert_allclose(va, vb, rtol=0.0, atol=tol, err_msg=f)


def both(twin: DigitalTwin, sc: Scenario, seed: int, **kw: str) -> tuple[ClosedLoopTrajectory, ...]:
    c = twin.run(sc, seed, engine="compiled", **kw)
    o = twin.run(sc, seed, engine="object", **kw)
    assert c.info["engine"] == "compiled" and o.info["engine"] == "object"
    assert {k: v for k, v in c.info.items() if k != "engine"} == {
        k: v for k, v in o.info.items() if k != "engine"
    }
    return c, o


# a twin with everything on: noise (white and motion), calibration, encoder, 8-bit PWM, a
# sensing delay of 2 samples and an actuation delay of 1 tick
DELAYED = DigitalTwin(TwinConfig(sensing_delay=2, actuation_delay=1))
BUSY = recovery(3.0, 1.5, tap_impulse=3e-3, tap_time=0.6, arm_time=0.05, hold=0.3)


@pytest.mark.parametrize("controller", CONTROLLERS)
@pytest.mark.parametrize("estimator", ESTIMATORS)
def test_every_estimator_and_controller_gives_the_object_loops_trajectory(
    estimator: str, controller: str
) -> None:
    c, o = both(DELAYED, BUSY, 7, controller=controller, estimator=estimator)
    assert_same(c, o)
    assert np.any(c.u != 0.0) and np.any(np.diff(c.u) != 0.0)
    if estimator != "truth":  # the noise, the tap and the controller all acted
        assert np.std(np.diff(c.measurements[:, 0])) > 0.0


@pytest.mark.parametrize("estimator", ["kalman", "complementary", "adaptive"])
def test_a_fall_ends_both_loops_at_the_same_sample(estimator: str) -> None:
    twin = DigitalTwin(TwinConfig(estimator=estimator, sensing_delay=1))
    c, o = both(twin, tap(0.03, 0.4, 3.0), 2)  # a hard tap knocks the body over
    assert c.info["fallen"] and o.info["fallen"]
    assert_same(c, o)
    c, o = both(twin, Scenario("never armed", tilt0=0.02, duration=3.0, arm_time=math.inf), 4)
    assert c.info["fallen"] and np.all(c.u == 0.0)
    assert_same(c, o)


@pytest.mark.parametrize(
    "config",
    [
        TwinConfig(imu_rate_hz=1000.0, substeps=1),  # ratio 10: control every 10 samples
        TwinConfig(imu_rate_hz=500.0, control_dt=0.002, controller="pid", substeps=2),
        TwinConfig(calibration="raw", encoder_cpr=0, pwm_bits=0),
        TwinConfig(calibration="ideal", sharpness_noise=False, pwm_bits=12, actuation_delay=3),
        TwinConfig(noise=False, estimator="complementary", complementary_gain=0.9),
        TwinConfig(preset="cubli", imu_rate_hz=200.0, estimator="adaptive", controller="pid"),
        TwinConfig(sensing_delay=5, estimator="adaptive", controller="pid"),
    ],
    ids=["1kHz-imu", "500Hz-pid", "raw-exact-encoder", "ideal-12bit", "quiet", "cubli", "delay5"],
)
def test_configurations_give_the_object_loops_trajectory(config: TwinConfig) -> None:
    twin = DigitalTwin(config)
    c, o = both(twin, recovery(2.0, 1.0, tap_impulse=1e-3, tap_time=0.3, hold=0.2), 11)
    assert_same(c, o)


@pytest.mark.parametrize("hold", [0.0, 0.02])
def test_sensing_delay_longer_than_the_hold(hold: float) -> None:
    # no hold: the FIFO starts full of the first sample; a hold of 2 samples < delay 4
    twin = DigitalTwin(TwinConfig(sensing_delay=4, actuation_delay=2, controller="pid"))
    c, o = both(twin, recovery(2.0, 0.8, hold=hold), 5)
    assert_same(c, o)


def test_short_and_empty_runs() -> None:
    twin = DigitalTwin()
    for duration in (0.004, 0.01, 0.03):  # 0, 1 and 3 ticks
        c, o = both(twin, recovery(1.0, duration, hold=0.05), 1)
        assert_same(c, o)


def test_numpy_generator_draws_the_same_numbers_in_one_call_as_in_many() -> None:
    for seed in (0, 1, 12345):
        rng = np.random.default_rng([seed, 0x7717])
        phase = float(rng.uniform(0.0, 2 * math.pi / 2048))
        one_by_one = np.concatenate([rng.normal(size=(1, 3)).ravel() for _ in range(3000)])
        p2, bulk = draw_sensor_noise(seed, 2048, 9000)
        assert phase == p2
        np.testing.assert_array_equal(one_by_one, bulk)
    # and what TwinSensors draws is that stream: its phase is the first number
    sensors = TwinSensors(TwinSensorSpec(0.1251, 0.03))
    sensors.reset(3)
    assert sensors._phase == draw_sensor_noise(3, 2048, 0)[0]


def test_batch_metrics_equal_the_single_runs_and_their_reference() -> None:
    twin = DigitalTwin(TwinConfig(actuation_delay=1))
    sc = recovery(3.0, 1.0, tap_impulse=2e-3, tap_time=0.5, hold=0.1)
    seeds = [0, 1, 2, 3, 4]
    res = run_batch(twin, sc, seeds, chunk=2)  # three parallel kernel calls
    full = run_batch(twin, sc, seeds, trajectories=True)
    assert res.metrics.shape == (5, len(METRIC_NAMES))
    np.testing.assert_array_equal(res.metrics, full.metrics)
    for i, s in enumerate(seeds):
        single = run_compiled(twin, sc, s)
        assert_same(full.trajectories[i], single, tol=0.0)  # type: ignore[index]
        ref = trajectory_metrics(single)
        np.testing.assert_allclose(res.metrics[i], ref, rtol=1e-12, atol=1e-15, equal_nan=True)
    assert np.all(res.column("fallen") == 0.0)
    assert np.all(res.column("settling_time") > 0.0)
    assert len(set(res.column("rms_theta"))) == 5  # the seeds differ
    # a fall: metrics of the stop tick
    fall = run_batch(twin, tap(0.03, 0.3, 2.0), [9, 10])
    tr = run_compiled(twin, tap(0.03, 0.3, 2.0), 9)
    assert tr.stopped_early and fall.column("fallen")[0] == 1.0
    np.testing.assert_allclose(fall.metrics[0], trajectory_metrics(tr), rtol=1e-12,
                               equal_nan=True)  # fmt: skip
    assert math.isnan(fall.column("settling_time")[0])
    with pytest.raises(ParameterError, match="no metric"):
        res.column("nope")


def test_batch_mismatch_is_the_object_loop_on_the_true_twin() -> None:
    twin = DigitalTwin(TwinConfig(estimator="adaptive"))
    prm = twin.preset.params
    true_plant = dataclasses.replace(prm, body_mass=1.2 * prm.body_mass,
                                     wheel_viscous=0.8 * prm.wheel_viscous)  # fmt: skip
    arms = (0.9 * twin.sensor_spec.d1, 1.1 * twin.sensor_spec.d2)
    sc = recovery(2.0, 1.0, hold=0.2)
    res = run_batch(twin, sc, [4, 4], params=[None, RunParams(true_plant, arms)],
                    trajectories=True)  # fmt: skip
    # reference: the object loop with the true plant and IMUs, the nominal estimator/controller
    true_spec = dataclasses.replace(twin.sensor_spec, d1=arms[0], d2=arms[1])
    sensors = TwinSensors(true_spec, prm.gravity)
    nominal = TwinSensors(twin.sensor_spec, prm.gravity)
    est = TwinEstimator("adaptive", nominal.imu1, nominal.imu2, twin.mu, twin.timing.sensor_dt)
    ref = simulate_closed_loop(
        ReactionWheelPendulum(true_plant), np.array([sc.tilt0, 0.0, 0.0]), sc.duration,
        twin.timing, sensors, est, twin.make_controller(), seed=4, arm_time=sc.arm_time,
        hold=sc.hold, actuator=twin.actuator,
        stop=lambda x: abs(x[0]) >= twin.preset.fall_angle or not np.all(np.isfinite(x)),
    )  # fmt: skip
    assert_same(res.trajectories[1], ref)  # type: ignore[index]
    assert not np.array_equal(res.trajectories[0].x, ref.x)  # type: ignore[index]


def test_a_tap_on_a_mismatched_body_acts_on_its_true_inertia() -> None:
    """Δθ̇ = P/J with the simulated (true) body's J, not the nominal one the controller knows."""
    twin = DigitalTwin()
    prm = twin.preset.params
    true_plant = dataclasses.replace(prm, body_inertia=1.15 * prm.body_inertia)
    sc = recovery(0.0, 0.6, tap_impulse=2e-3, tap_time=0.2, hold=0.1)
    res = run_batch(twin, sc, [3], params=[RunParams(true_plant)], trajectories=True)
    true_twin = DigitalTwin()
    true_twin.plant = ReactionWheelPendulum(true_plant)
    true_twin.preset = dataclasses.replace(twin.preset, params=true_plant)
    sensors, est = twin.make_sensing()  # the nominal estimator and controller
    ref = simulate_closed_loop(
        true_twin.plant, np.array([sc.tilt0, 0.0, 0.0]), sc.duration, twin.timing, sensors,
        est, twin.make_controller(), seed=3, arm_time=sc.arm_time, hold=sc.hold,
        actuator=twin.actuator, events=[(sc.tap_time, true_twin.tap_event(sc.tap_impulse))],
        stop=lambda x: abs(x[0]) >= twin.preset.fall_angle or not np.all(np.isfinite(x)),
    )  # fmt: skip
    assert_same(res.trajectories[0], ref)  # type: ignore[index]


def test_uncompiled_corner_falls_back_or_raises() -> None:
    twin = DigitalTwin()
    prm = twin.preset.params
    motor = dataclasses.replace(prm.motor, inductance=1e-3)
    twin.plant = ReactionWheelPendulum(dataclasses.replace(prm, motor=motor))
    assert twin.plant.params.drive is DriveMode.VOLTAGE and twin.plant.n_states == 4
    reason = compiled_coverage(twin)
    assert reason is not None and "4 states" in reason
    with pytest.raises(NotCompiledError, match="4 states"):
        run_compiled(twin, recovery(1.0, 0.1))
    tr = twin.run(recovery(1.0, 0.1, hold=0.0))
    assert tr.info["engine"] == "object" and "4 states" in tr.info["engine_fallback"]
    assert tr.x.shape[1] == 4
    true4 = RunParams(plant=dataclasses.replace(prm, motor=motor))
    with pytest.raises(NotCompiledError, match="inductance"):
        run_batch(DigitalTwin(), recovery(1.0, 0.1), [0], params=[true4])


def test_bad_arguments_are_clear_errors() -> None:
    twin = DigitalTwin()
    with pytest.raises(ParameterError, match="engine"):
        twin.run(recovery(), engine="fast")
    with pytest.raises(ParameterError, match="unknown estimator"):
        run_compiled(twin, recovery(), estimator="magic")
    with pytest.raises(ParameterError, match="Scenario"):
        run_compiled(twin, "recovery")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="one entry per seed"):
        run_batch(twin, [recovery()], [0, 1])
    with pytest.raises(ParameterError, match="chunk"):
        run_batch(twin, recovery(), [0], chunk=0)


def test_tanh_is_exactly_one_where_the_kernel_skips_it() -> None:
    from poise.sim._loop_parts import TANH_ONE, _tanh

    a = np.concatenate([TANH_ONE + np.geomspace(1e-12, 1e300, 2000), [TANH_ONE]])
    for v in a:
        assert math.tanh(v) == 1.0 and math.tanh(-v) == -1.0
        assert _tanh(v) == 1.0 and _tanh(-v) == -1.0
    b = np.linspace(-TANH_ONE, TANH_ONE, 2001)[1:-1]
    assert all(_tanh(v) == math.tanh(v) for v in b)


def test_mod_2pi_is_pythons_modulo() -> None:
    from poise.sim._loop_parts import TWO_PI, _mod_2pi

    rng = np.random.default_rng(3)
    a = np.concatenate([
        rng.uniform(-4 * math.pi, 4 * math.pi, 20_000), rng.normal(0.0, 1e-300, 100),
        [0.0, -0.0, TWO_PI, -TWO_PI, np.nextafter(TWO_PI, 0), np.nextafter(-TWO_PI, 0),
         5e-324, -5e-324, 1e300, -1e300, math.inf, -math.inf, math.nan],
    ])  # fmt: skip
    for v in a:
        got, ref = _mod_2pi(v), float(v) % TWO_PI
        assert (got == ref and math.copysign(1, got) == math.copysign(1, ref)) or (
            math.isnan(got) and math.isnan(ref)
        ), v


def test_batch_patches_the_nominal_pack_per_draw() -> None:
    """The metrics kernel on patched packs equals each run recorded on its own."""
    twin = DigitalTwin()
    prm = twin.preset.params
    plants = [dataclasses.replace(prm, body_inertia=f * prm.body_inertia) for f in (0.85, 1.15)]
    arms = (0.9 * twin.sensor_spec.d1, 1.1 * twin.sensor_spec.d2)
    sc = recovery(2.0, 0.6, tap_impulse=1e-3, tap_time=0.3, hold=0.1)
    params = [RunParams(plants[0], arms), None, RunParams(plants[1])]
    fast = run_batch(twin, sc, [5, 5, 5], params=params)
    for r, p in enumerate(params):
        one = run_batch(twin, sc, [5], params=[p], trajectories=True)
        np.testing.assert_allclose(fast.metrics[r], one.metrics[0], rtol=1e-12, equal_nan=True)
    assert not np.allclose(fast.metrics[0], fast.metrics[2], equal_nan=True)


def test_the_sensing_cache_follows_every_input_of_make_sensing() -> None:
    from poise.sim import _loop_pack

    sc = recovery(3.0, 0.2)
    twins = [
        DigitalTwin(),
        DigitalTwin(TwinConfig(calibration="raw")),
        DigitalTwin(TwinConfig(imu_rate_hz=500.0, control_dt=2e-3)),
        DigitalTwin(TwinConfig(complementary_gain=0.9)),
    ]
    quiet = DigitalTwin()
    quiet.sensor_spec = dataclasses.replace(quiet.sensor_spec, noise=False, encoder_cpr=0)
    twins.append(quiet)
    for est in ("kalman", "complementary", "truth"):
        packs = []
        for twin in twins:
            _loop_pack._SENSING_CACHE.clear()
            fresh = _loop_pack._pack(twin, sc, "lqr", est)
            cached = _loop_pack._pack(twin, sc, "lqr", est)  # from the cache
            np.testing.assert_array_equal(cached.P, fresh.P)
            assert (cached.per_sample, cached.cpr, cached.meas_names, cached.est_names) == (
                fresh.per_sample, fresh.cpr, fresh.meas_names, fresh.est_names
            )  # fmt: skip
            packs.append(fresh)
        for twin, fresh in zip(twins, packs, strict=True):  # all in the cache at once
            np.testing.assert_array_equal(_loop_pack._pack(twin, sc, "lqr", est).P, fresh.P)
    c, o = both(quiet, sc, 3)
    assert_same(c, o)
