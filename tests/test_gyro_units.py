"""The °/s check (:mod:`poise._gyro_units`): the issue's 17 "rad/s" log in °/s is caught, genuine
fast rad/s logs, turns about gravity, rest and noise are not flagged; the kernel against a
plain NumPy integration; the warning through the filters."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from poise._gyro_units import (
    GYRO_PEAK_LIMIT,
    MAX_WINDOWS,
    MIN_VOTES,
    VOTE_FRACTION,
    _tilt_residuals_impl,
    angle_rate_unit_evidence,
    gyro_unit_evidence,
    warn_gyro_units,
)
from poise.errors import UnitsWarning
from poise.fusion.registry import get_filter
from poise.rotation.axis_angle import quaternion_from_rotvec
from poise.rotation.dcm import matrix_from_quaternion
from poise.rotation.quaternion import quat_multiply
from poise.sensors import (
    MotionSpec,
    RigidBodyMotion,
    consumer_mems_imu,
    motion_from_synthetic,
    simulate_imu,
    thesis_prototype_imu,
)

FS = 100.0
DT = 1.0 / FS
R2D = 180.0 / math.pi

#: Slow handling: ≈ 0.2–0.3 rad/s peaks, i.e. 10–17 in °/s — below the 35 of the peak rule.
SLOW = MotionSpec(
    duration=30.0,
    roll_amplitude=0.35,
    pitch_amplitude=0.3,
    yaw_amplitude=0.4,
    yaw_rate=0.05,
    max_frequency_hz=0.15,
    translation_amplitude=0.005,
)
#: Fast swings: ≈ 20 rad/s peaks (genuine rad/s, within a 2000 °/s gyro).
FAST = MotionSpec(
    duration=30.0,
    roll_amplitude=0.9,
    pitch_amplitude=0.7,
    yaw_amplitude=1.2,
    max_frequency_hz=5.0,
    translation_amplitude=0.001,
)


def _log(spec: MotionSpec, seed: int, imu=None):  # noqa: ANN001, ANN202
    imu = consumer_mems_imu() if imu is None else imu
    r = simulate_imu(motion_from_synthetic(spec, seed), imu, seed=seed)
    return r.gyr, r.acc, r.gyr_true


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_issue_slow_degrees_log_read_as_rad_is_caught(seed: int) -> None:
    """The issue: a °/s log with a peak below 35 (17 "rad/s") went unnoticed."""
    gyr, acc, true = _log(SLOW, seed, thesis_prototype_imu())
    g = gyr * R2D  # °/s numbers, labelled rad/s
    assert 8.0 < np.abs(g).max() < GYRO_PEAK_LIMIT  # the peak rule alone is blind to it
    v = gyro_unit_evidence(g, acc, DT)
    assert v.suspect
    assert 45.0 < v.scale < 70.0  # 57.3 within the sensor's errors
    assert v.n_windows == MAX_WINDOWS and v.n_agree >= 0.9 * v.n_windows
    assert "looks like °/s" in v.message and "π/180" in v.message
    assert f"over {v.n_windows} windows of motion" in v.message
    assert v.peak_rad_s == pytest.approx(np.abs(g).max())


def test_issue_log_of_17_rad_s_peak() -> None:
    """Scaled so the °/s numbers peak at exactly 17, the issue's figure."""
    gyr, acc, _ = _log(SLOW, 3)
    k = 17.0 / np.abs(gyr * R2D).max()
    spec = MotionSpec(**{**SLOW.__dict__, "roll_amplitude": 0.35 * k, "pitch_amplitude": 0.3 * k})
    gyr, acc, _ = _log(spec, 3)
    g = gyr * R2D
    assert 14.0 < np.abs(g).max() < 20.0
    v = gyro_unit_evidence(g, acc, DT)
    assert v.suspect and 45.0 < v.scale < 70.0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_genuine_fast_rad_s_log_is_not_flagged(seed: int) -> None:
    imu = consumer_mems_imu(gyro_range_deg_s=2000, accel_range_g=16)
    gyr, acc, true = _log(FAST, seed, imu)
    assert 15.0 < np.abs(true).max() < GYRO_PEAK_LIMIT
    v = gyro_unit_evidence(gyr, acc, DT)
    assert not v.suspect
    assert 0.85 < v.scale < 1.2
    assert v.n_agree >= VOTE_FRACTION * v.n_windows
    assert "consistent with rad/s" in v.message


@pytest.mark.parametrize("seed", [0, 1])
def test_slow_rad_s_log_is_not_flagged(seed: int) -> None:
    gyr, acc, _ = _log(SLOW, seed)
    v = gyro_unit_evidence(gyr, acc, DT)
    assert not v.suspect and 0.85 < v.scale < 1.2


@pytest.mark.parametrize("seed", [0, 1])
def test_rad_s_converted_as_degrees_is_caught(seed: int) -> None:
    """The reverse: rad/s in a column labelled °/s, converted by π/180 (57× too small)."""
    gyr, acc, _ = _log(MotionSpec(duration=30.0), seed)
    v = gyro_unit_evidence(gyr / R2D, acc, DT)
    assert v.suspect and 1 / 70.0 < v.scale < 1 / 45.0
    assert "too small" in v.message and "180/π" in v.message
    v = gyro_unit_evidence(gyr / R2D, acc, DT, name="log.csv: gyr (labelled °/s)", labelled="°/s")
    assert v.suspect and "looks like rad/s labelled °/s" in v.message


def test_turns_about_gravity_give_no_tilt_evidence() -> None:
    """A level body spinning about the vertical: the tilt never changes, nothing is judged."""
    for rate in (0.3, 17.0, 30.0):  # as if °/s (0.3) … a genuine fast spin
        m = RigidBodyMotion.constant_rate([1.0, 0, 0, 0], [0, 0, rate], 20.0, FS)
        r = simulate_imu(m, consumer_mems_imu(gyro_range_deg_s=2000), seed=4)
        for g in (r.gyr, r.gyr * R2D if rate < 1 else r.gyr):
            v = gyro_unit_evidence(g, r.acc, DT)
            assert v.n_windows == 0 and not v.suspect and math.isnan(v.scale)
            assert "no tilt evidence" in v.message


def test_rest_and_noise_do_not_false_alarm(rng: np.random.Generator) -> None:
    m = RigidBodyMotion.static([0.9, 0.3, -0.2, 0.1], 60.0, FS)
    r = simulate_imu(m, thesis_prototype_imu(), seed=5)
    for g in (r.gyr, r.gyr * R2D, r.gyr / R2D):
        v = gyro_unit_evidence(g, r.acc, DT)
        assert not v.suspect and v.n_windows == 0
    # pure noise: gyro noise of 0.1 rad/s, accelerometer vibration of 1 m/s² about 1 g (the
    # ends of many windows pass for quasi-static and "tilt" at random: no unit fits them)
    n = 6000
    g = rng.normal(0.0, 0.1, (n, 3))
    a = np.array([0.0, 0.0, 9.81]) + rng.normal(0.0, 1.0, (n, 3))
    for gg in (g, g * R2D, g / R2D):
        v = gyro_unit_evidence(gg, a, DT)
        assert not v.suspect and v.n_windows > 20 and v.n_agree < MIN_VOTES, v.message


def test_nan_samples_are_tolerated(rng: np.random.Generator) -> None:
    gyr, acc, _ = _log(SLOW, 0)
    g = gyr * R2D
    bad = rng.choice(len(g), len(g) // 20, replace=False)
    g[bad[: len(bad) // 2]] = np.nan
    acc = acc.copy()
    acc[bad[len(bad) // 2 :]] = np.nan
    g[rng.choice(len(g), 10)] = np.inf
    v = gyro_unit_evidence(g, acc, DT)
    assert v.suspect and v.n_windows >= MIN_VOTES and 45.0 < v.scale < 70.0
    assert np.isfinite(v.peak_rad_s)
    v = gyro_unit_evidence(np.full((500, 3), np.nan), np.full((500, 3), np.nan), DT)
    assert not v.suspect and math.isnan(v.peak_rad_s) and v.n_windows == 0


def test_short_and_degenerate_inputs() -> None:
    for n in (0, 1, 2, 3, 10, 30):
        g = np.full((n, 3), 0.5)
        a = np.tile([0.0, 0.0, 9.81], (n, 1))
        v = gyro_unit_evidence(g, a, DT)
        assert not v.suspect and v.n_windows == 0
    assert gyro_unit_evidence(np.array([[0.0, 0.0, 40.0]]), None, None).suspect  # peak rule
    v = gyro_unit_evidence(np.zeros((100, 3)), np.zeros((100, 3)), DT)  # zero accelerometer
    assert not v.suspect and v.n_windows == 0
    gyr, acc, _ = _log(SLOW, 0)
    for dt in (None, np.nan, -0.01, np.full(7, DT)):  # no usable time base: the peak only
        v = gyro_unit_evidence(gyr * R2D, acc, dt)
        assert v.n_windows == 0 and not v.suspect
    assert gyro_unit_evidence(gyr * R2D, acc[:-1], DT).n_windows == 0  # lengths differ


def test_per_sample_periods_and_other_rates(rng: np.random.Generator) -> None:
    gyr, acc, _ = _log(SLOW, 1)
    dts = DT * (1.0 + 0.05 * rng.uniform(-1, 1, len(gyr)))  # jitter: the truth is at k·DT
    assert gyro_unit_evidence(gyr * R2D, acc, dts).suspect
    assert not gyro_unit_evidence(gyr, acc, dts).suspect
    imu = consumer_mems_imu(rate_hz=1000.0, gyro_range_deg_s=2000, accel_range_g=16)
    spec = MotionSpec(**{**FAST.__dict__, "duration": 12.0, "rate_hz": 1000.0})
    gyr, acc, _ = _log(spec, 2, imu)
    v = gyro_unit_evidence(gyr, acc, 1e-3)  # blocks of 10 samples
    assert not v.suspect and 0.85 < v.scale < 1.2
    assert gyro_unit_evidence(gyr / R2D, acc, 1e-3).suspect


def test_peak_rule_kept_without_evidence() -> None:
    v = gyro_unit_evidence(np.full((20, 3), 40.0))
    assert v.suspect and "is it in °/s" in v.message
    v = gyro_unit_evidence(np.full((20, 3), 5000.0))
    assert v.suspect and "beyond 2000 °/s even read as °/s" in v.message
    assert not gyro_unit_evidence(np.full((20, 3), 30.0)).suspect
    assert not gyro_unit_evidence(np.full((20, 3), 40.0), labelled="°/s").suspect


def _reference_residuals(gyr, dt, i, j, u0, u1, factor):  # noqa: ANN001, ANN202
    """Plain NumPy: q ← q ⊗ exp(factor·ω dt) sample by sample; gravity in the body: Rᵀ u0."""
    q = np.array([1.0, 0.0, 0.0, 0.0])
    for k in range(i + 1, j + 1):
        q = quat_multiply(q, quaternion_from_rotvec(factor * gyr[k] * dt))
    v = matrix_from_quaternion(q).T @ u0
    return (
        math.atan2(np.linalg.norm(np.cross(v, u1)), v @ u1),
        math.atan2(np.linalg.norm(np.cross(u0, v)), u0 @ v),
    )


def test_kernel_against_numpy_integration(rng: np.random.Generator) -> None:
    n = 400
    gyr = rng.normal(0.0, 2.0, (n, 3))
    gyr[123] = np.nan
    u = rng.normal(size=(6, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    starts = np.array([0, 10, 200, 300, 100, 50], dtype=np.int64)
    stops = np.array([25, 110, 299, 399, 140, 90], dtype=np.int64)
    factors = np.array([1.0, math.pi / 180.0, 180.0 / math.pi])
    resid = np.empty((6, 3))
    turned = np.empty((6, 3))
    u1 = u[::-1].copy()
    _tilt_residuals_impl(gyr, np.array([DT]), starts, stops, u, u1, factors, 1, resid, turned)
    for w in range(6):
        if starts[w] < 123 <= stops[w]:
            assert np.isnan(resid[w]).all() and np.isnan(turned[w]).all()
            continue
        for h in range(3):
            r, t = _reference_residuals(gyr, DT, starts[w], stops[w], u[w], u1[w], factors[h])
            assert resid[w, h] == pytest.approx(r, abs=1e-9)
            assert turned[w, h] == pytest.approx(t, abs=1e-9)


def test_blocks_match_sample_by_sample_for_smooth_motion() -> None:
    gyr, acc, _ = _log(SLOW, 0)
    u = acc[[0, 100]] / np.linalg.norm(acc[[0, 100]], axis=1, keepdims=True)
    one = np.empty((1, 3)), np.empty((1, 3))
    blk = np.empty((1, 3)), np.empty((1, 3))
    args = (np.array([DT]), np.array([0]), np.array([100]), u[:1], u[1:], np.array([1.0] * 3))
    _tilt_residuals_impl(gyr, *args, 1, *one)
    _tilt_residuals_impl(gyr, *args, 5, *blk)
    np.testing.assert_allclose(blk[0], one[0], atol=1e-5)


def test_one_angle_rate_against_the_accelerometer_angle(rng: np.random.Generator) -> None:
    t = np.arange(3000) * DT
    theta = 0.3 * np.sin(2 * np.pi * 0.1 * t) + 0.1 * np.sin(2 * np.pi * 0.3 * t + 1.0)
    omega = np.gradient(theta, DT) + rng.normal(0.0, 0.006, t.size) + 0.02
    z = theta + rng.normal(0.0, 0.007, t.size)
    assert not angle_rate_unit_evidence(omega, z, DT).suspect
    v = angle_rate_unit_evidence(omega * R2D, z, DT)
    assert v.suspect and np.abs(omega * R2D).max() < GYRO_PEAK_LIMIT and 50 < v.scale < 65
    assert "theta_acc" in v.message
    assert angle_rate_unit_evidence(omega / R2D, z, DT).suspect
    # a heading-like angle wrapped into (-π, π]: differences are taken modulo 2π
    w = np.full(t.size, 1.5)
    zz = (1.5 * t + np.pi) % (2 * np.pi) - np.pi
    assert not angle_rate_unit_evidence(w, zz, DT).suspect
    assert angle_rate_unit_evidence(w * R2D, zz, DT).suspect


def test_filters_warn_with_the_evidence_once_per_instance() -> None:
    gyr, acc, _ = _log(SLOW, 0)
    g = gyr * R2D
    f = get_filter("mahony")(dt=DT)
    with pytest.warns(UnitsWarning, match=r"gyr looks like °/s.*windows of motion") as rec:
        f.run(g[:1500], acc[:1500])
    assert len([w for w in rec if issubclass(w.category, UnitsWarning)]) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnitsWarning)
        f.run(g[1500:], acc[1500:])  # the same instance: warned already
        get_filter("mahony")(dt=DT).run(gyr, acc)  # rad/s: silent
    with pytest.warns(UnitsWarning, match="too small"):
        get_filter("mahony")(dt=DT).run(gyr / R2D, acc)


def test_warn_gyro_units_returns_whether_it_warned() -> None:
    gyr, acc, _ = _log(SLOW, 2)
    with pytest.warns(UnitsWarning, match="log: gyr"):
        assert warn_gyro_units(gyr * R2D, acc, DT, name="log: gyr")
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnitsWarning)
        assert not warn_gyro_units(gyr, acc, DT)
