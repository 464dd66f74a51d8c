"""The digital twin: physics of its sensors, the balance it achieves, and its inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from poise.control.design import lqr_design_report
from poise.control.metrics import recovery_metrics
from poise.plants.base import ParameterError
from poise.rotation.frames import Frame
from poise.sensors.imu import specific_force_at
from poise.sensors.motion import RigidBodyMotion
from poise.sim.twin import DigitalTwin, Scenario, TwinConfig, recovery, tap
from poise.sim.twin_control import PWMActuator, dual_accel_angle_std
from poise.sim.twin_sensors import TwinSensors, TwinSensorSpec


@pytest.fixture(scope="module")
def twin() -> DigitalTwin:
    return DigitalTwin()


def test_twin_pole_and_geometry_are_the_plants(twin: DigitalTwin) -> None:
    d = twin.describe()
    assert d["plant"]["unstable_pole"] == pytest.approx(twin.plant.unstable_pole(), rel=1e-12)
    # the largest real eigenvalue of the linearisation is the same pole
    A, _ = twin.plant.linearize()
    assert max(np.linalg.eigvals(A).real) == pytest.approx(d["plant"]["unstable_pole"], rel=1e-9)
    assert d["sensors"]["mu"] == pytest.approx(4.17)
    assert d["sensors"]["gyro_bias_deg_s"] == pytest.approx(-1.764)
    assert d["sensors"]["gyro_sigma_deg_s"] ** 2 == pytest.approx(0.1166, rel=1e-9)
    assert d["sensors"]["gyro_scale"] == pytest.approx(1.0167, abs=1e-4)
    # (5.5) amplifies the noise by sqrt(1 + mu^2)/|1 - mu|
    mu = 4.17
    assert dual_accel_angle_std(mu) == pytest.approx(
        math.radians(math.sqrt(0.1442)) * math.sqrt(1 + mu**2) / (mu - 1)
    )


def test_specific_force_matches_the_rigid_body_imu_model() -> None:
    spec = TwinSensorSpec(d1=0.1251, d2=0.03, noise=False, calibration="ideal")
    sensors = TwinSensors(spec)
    rng = np.random.default_rng(3)
    theta = rng.uniform(-0.5, 0.5, 8)
    rate = rng.uniform(-3, 3, 8)
    accel = rng.uniform(-40, 40, 8)
    half = theta / 2
    q = np.column_stack([np.cos(half), np.zeros(8), np.sin(half), np.zeros(8)])  # about +y
    zeros = np.zeros(8)
    motion = RigidBodyMotion(np.arange(8) * 0.01, q, np.column_stack([zeros, rate, zeros]),
                             np.column_stack([zeros, accel, zeros]), np.zeros((8, 3)),
                             Frame.ENU)  # fmt: skip
    for idx, d in enumerate((0.1251, 0.03)):
        ref = specific_force_at(motion, [0.0, 0.0, d])
        ours = np.array([sensors.specific_force(a, b, c, idx)
                         for a, b, c in zip(theta, rate, accel, strict=True)])  # fmt: skip
        np.testing.assert_allclose(ours, ref, atol=1e-12)
        # and (5.4) with the thesis's angle θ + π
        g = sensors.gravity
        np.testing.assert_allclose(ours[:, 0], d * accel - g * np.sin(theta), atol=1e-12)
        np.testing.assert_allclose(ours[:, 2], g * np.cos(theta) - d * rate**2, atol=1e-12)


def test_dual_accel_angle_in_the_loop_tracks_the_truth() -> None:
    # noise off: the tangential and centripetal terms cancel exactly, even through calibration
    quiet = DigitalTwin(TwinConfig(noise=False))
    tr = quiet.run(recovery(3.0, 2.0))
    truth = tr.x_sensor[:, 0]
    np.testing.assert_allclose(tr.estimated("theta_acc"), truth, atol=1e-12)
    # while one accelerometer alone (IMU 1, calibrated) is off by its tangential term
    a = tr.measurements
    imu1 = TwinSensors(quiet.sensor_spec).imu1
    ax, az = [(a[:, i] - imu1.acc.bias[i]) / imu1.acc.scale[i] for i in (0, 2)]
    single = np.arctan2(-ax, az)
    assert np.max(np.abs(single - truth)) > math.radians(2.0)
    # noise on: the dual-accelerometer angle is noisy but unbiased, the Kalman tilt close
    tr = DigitalTwin().run(recovery(3.0, 3.0), seed=1)
    err = tr.estimated("theta_acc") - tr.x_sensor[:, 0]
    at_rest = tr.t_sensor > 1.5
    sigma = dual_accel_angle_std(4.17)
    assert abs(np.mean(err[at_rest])) < 0.3 * sigma
    assert 0.7 * sigma < np.std(err[at_rest]) < 3.0 * sigma  # motion-dependent noise adds
    kf_err = tr.estimated("theta") - tr.x_sensor[:, 0]
    assert np.sqrt(np.mean(kf_err**2)) < 0.25 * np.sqrt(np.mean(err**2))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lqr_twin_balances_from_3_degrees_with_noisy_imus(twin: DigitalTwin, seed: int) -> None:
    tr = twin.run(recovery(3.0, 3.0), seed=seed)
    assert not tr.info["fallen"]
    late = tr.t >= 2.0
    assert np.max(np.abs(tr.x[late, 0])) < math.radians(0.5)
    assert np.max(np.abs(tr.u)) <= twin.u_limit + 1e-12


def test_truth_twin_reproduces_poise_design_lqr() -> None:
    ref = lqr_design_report("thesis", capture=False)["step_metrics"]
    ideal = DigitalTwin(TwinConfig(estimator="truth", pwm_bits=0))
    tr = ideal.run(Scenario("2°", tilt0=math.radians(2.0), duration=3.0, hold=0.0))
    m = recovery_metrics(tr.t, tr.x[:, 0], tr.u, zero_order_hold=True).as_dict()
    for key in ("settling_time_2pct", "settling_time_5pct", "overshoot", "u_peak", "u_energy",
                "steady_state_error"):  # fmt: skip
        assert m[key] == pytest.approx(ref[key], rel=1e-9, abs=1e-12), key
    # the full estimator chain with noise off comes close (the filter lags a little)
    quiet = DigitalTwin(TwinConfig(noise=False, calibration="ideal", encoder_cpr=0, pwm_bits=0))
    tr = quiet.run(Scenario("2°", tilt0=math.radians(2.0), duration=3.0))
    m = recovery_metrics(tr.t, tr.x[:, 0], tr.u, zero_order_hold=True).as_dict()
    assert m["rise_time"] == pytest.approx(ref["rise_time"], abs=0.02)
    assert m["u_peak"] == pytest.approx(ref["u_peak"], rel=0.01)
    assert m["u_energy"] == pytest.approx(ref["u_energy"], rel=0.05)


def test_disarmed_twin_has_zero_input_and_falls(twin: DigitalTwin) -> None:
    tr = twin.run(Scenario("never armed", tilt0=math.radians(1.0), arm_time=math.inf))
    assert tr.info["fallen"]
    np.testing.assert_array_equal(tr.u, 0.0)
    assert abs(tr.x[-1, 0]) >= twin.preset.fall_angle


def test_tap_changes_momentum_by_the_impulse(twin: DigitalTwin) -> None:
    x = np.array([0.01, 0.2, 30.0])
    P = 2e-3
    y = twin.tap_event(P)(x)
    Iw = twin.preset.params.wheel_inertia
    assert twin.plant.angular_momentum(y) - twin.plant.angular_momentum(x) == pytest.approx(P)
    assert Iw * (y[1] + y[2]) == pytest.approx(Iw * (x[1] + x[2]), abs=1e-15)
    tr = twin.run(tap(P, 0.5, 3.0), seed=0)
    before, after = tr.t < 0.5, tr.t > 0.6
    assert np.max(np.abs(tr.x[before, 0])) < math.radians(0.3)
    assert np.max(np.abs(tr.x[after, 0])) > math.radians(1.0)  # Δθ̇ = P/J = 0.72 rad/s
    assert not tr.info["fallen"]


def test_actuation_delay_shifts_the_twins_response() -> None:
    base = TwinConfig(noise=False, estimator="truth", pwm_bits=0)
    fast = DigitalTwin(base).run(recovery(2.0, 1.5, hold=0.0))
    slow = DigitalTwin(TwinConfig(**{**base.__dict__, "actuation_delay": 3})).run(
        recovery(2.0, 1.5, hold=0.0)
    )
    np.testing.assert_array_equal(slow.u[:3], 0.0)
    assert slow.u[3] == pytest.approx(fast.u[0])
    # the body falls further before the motor acts, and peaks later
    assert slow.x[:, 0].max() > fast.x[:, 0].max() > 0
    assert np.argmax(slow.x[:, 0]) > np.argmax(fast.x[:, 0])


def test_bad_configuration_is_a_clear_error() -> None:
    with pytest.raises(ParameterError, match="unknown plant preset"):
        TwinConfig(preset="segway")
    with pytest.raises(ParameterError, match="imu_rate_hz"):
        TwinConfig(imu_rate_hz=-100.0)
    with pytest.raises(ParameterError, match="whole number"):
        TwinConfig(sensing_delay=0.5)
    with pytest.raises(ParameterError, match="unknown controller"):
        TwinConfig(controller="mpc")
    with pytest.raises(ParameterError, match="unknown estimator"):
        TwinConfig(estimator="ekf")
    with pytest.raises(ParameterError, match="integer multiple"):
        DigitalTwin(TwinConfig(imu_rate_hz=150.0))
    with pytest.raises(ParameterError, match="duration"):
        Scenario("x", duration=0.0)
    with pytest.raises(ParameterError, match="calibration"):
        TwinSensorSpec(d1=0.1, d2=0.03, calibration="factory")
    with pytest.raises(ParameterError, match="encoder_cpr"):
        TwinSensorSpec(d1=0.1, d2=0.03, encoder_cpr=-4)


def test_scenario_helpers_pass_scenario_fields_and_reject_others() -> None:
    sc = recovery(2.0, 1.5, hold=0.25, arm_time=0.1, tap_impulse=1e-3, tap_time=0.7)
    assert (sc.tilt0, sc.duration) == (math.radians(2.0), 1.5)
    assert (sc.hold, sc.arm_time, sc.tap_impulse, sc.tap_time) == (0.25, 0.1, 1e-3, 0.7)
    sc = tap(-1e-3, 0.3, 2.0, tilt0=0.01, hold=0.0)
    assert (sc.tap_impulse, sc.tap_time, sc.duration, sc.tilt0, sc.hold) == (
        -1e-3, 0.3, 2.0, 0.01, 0.0,
    )  # fmt: skip
    with pytest.raises(ParameterError, match=r"recovery\(\).*'hodl'.*hold"):
        recovery(3.0, hodl=0.5)
    with pytest.raises(ParameterError, match="'tilt0'"):  # set by tilt_deg
        recovery(3.0, tilt0=0.1)
    with pytest.raises(ParameterError, match=r"tap\(\).*'tap_time'"):  # set by ``at``
        tap(2e-3, tap_time=0.2)


def test_pwm_actuator_quantises_and_clips() -> None:
    pwm = PWMActuator(12.0, 8)
    assert pwm.step_size == 12.0 / 255
    assert pwm(20.0) == 12.0 and pwm(-20.0) == -12.0
    assert abs(pwm(1.0) - 1.0) <= 0.5 * pwm.step_size and pwm(1.0) != 1.0
    assert PWMActuator(12.0, 0)(1.0) == 1.0
    with pytest.raises(ParameterError, match="full scale"):
        PWMActuator(0.0)


def test_encoder_quantises_the_wheel_speed() -> None:
    tw = DigitalTwin(TwinConfig(noise=False))
    tr = tw.run(recovery(3.0, 1.0))
    q = tw.sensor_spec.encoder_speed_quantum
    enc = tr.measurement("wheel_speed_encoder")
    np.testing.assert_allclose(enc / q, np.round(enc / q), atol=1e-9)
    # it is the mean speed over the last period: within one step of the true speeds around it
    true = tr.x_sensor[:, 2]
    mid = 0.5 * (true[1:] + true[:-1])
    assert np.max(np.abs(enc[1:] - mid)) < q + 0.05 * np.max(np.abs(true))
