"""Interface conformance of every registered 3-D filter (poise.fusion.base.AttitudeFilter):
state handover, update() against run(), frames, bad input, initialisation, errors."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from poise.errors import InputShapeError, NonFiniteInputError, PoiseError, UnitsWarning
from poise.fusion.base import (
    FLAG_NAMES,
    AttitudeFilter,
    FilterResult,
    sample_periods,
    warn_if_degrees,
)
from poise.fusion.registry import available_filters, get_filter
from poise.rotation.frames import Frame, convert_orientation
from tests.fusion._imu_data import (
    align_sign,
    angle_deg,
    inclination_deg,
    irregular_periods,
    jittered_imu,
    noisy_imu,
    with_bad_samples,
    with_dropouts,
)

NAMES = available_filters()
MODES = [pytest.param(True, id="9d"), pytest.param(False, id="6d")]


def test_the_three_ahrs_filters_are_registered():
    assert {"complementary", "mahony", "madgwick"} <= set(NAMES)
    with pytest.raises(ValueError, match="available: "):
        get_filter("no-such-filter")
    for name in NAMES:
        cls = get_filter(name)
        assert issubclass(cls, AttitudeFilter) and cls.name == name


@pytest.fixture(scope="module")
def data():
    # a gyro bias of ~0.4 °/s, a consumer MEMS gyro after a turn-on calibration
    return noisy_imu(seed=11, duration=12.0, bias=(0.003, -0.005, 0.004))


def is_offline(name):
    """Offline smoothers (output uses later samples); "-smooth" names until they say so."""
    return bool(getattr(get_filter(name), "offline", False)) or name.endswith("-smooth")


def make(name, dt, **kw):
    cls = get_filter(name)
    return cls(cls.params_type(), dt, **kw)


@pytest.mark.parametrize("use_mag", MODES)
@pytest.mark.parametrize("name", NAMES)
def test_two_halves_with_the_state_handed_over_equal_one_run(data, name, use_mag):
    _, gyr, acc, mag, dt = data
    m = mag if use_mag else None
    full = make(name, dt).run(gyr, acc, m)
    k = 437
    a = make(name, dt)
    r1 = a.run(gyr[:k], acc[:k], None if m is None else m[:k])
    b = make(name, dt)  # a fresh instance takes the state over
    b.set_state(a.get_state())
    r2 = b.run(gyr[k:], acc[k:], None if m is None else m[k:])
    whole = make(name, dt)
    whole.run(gyr, acc, m)
    np.testing.assert_allclose(b.quat, whole.quat, rtol=0, atol=1e-12)  # the final state
    if is_offline(name):
        return  # a smoother's output uses later samples: only the final state hands over
    np.testing.assert_allclose(np.vstack([r1.quat, r2.quat]), full.quat, rtol=0, atol=1e-12)
    if full.bias is not None:
        np.testing.assert_allclose(np.vstack([r1.bias, r2.bias]), full.bias, rtol=0, atol=1e-12)
    for key, v in full.flags.items():
        np.testing.assert_array_equal(np.concatenate([r1.flags[key], r2.flags[key]]), v)
    # and the first instance, continued, too
    r3 = a.run(gyr[k:], acc[k:], None if m is None else m[k:])
    np.testing.assert_allclose(r3.quat, r2.quat, rtol=0, atol=1e-12)


@pytest.mark.parametrize("use_mag", MODES)
@pytest.mark.parametrize("name", NAMES)
def test_update_loop_equals_run(data, name, use_mag):
    if is_offline(name):
        pytest.skip("an offline smoother's run() is not a loop of update()")
    _, gyr, acc, mag, dt = data
    n = 300
    m = mag[:n] if use_mag else None
    res = make(name, dt).run(gyr[:n], acc[:n], m)
    f = make(name, dt)
    q = np.array([f.update(gyr[i], acc[i], None if m is None else m[i]) for i in range(n)])
    np.testing.assert_allclose(q, res.quat, rtol=0, atol=1e-12)
    np.testing.assert_allclose(f.quat, res.quat[-1], rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", NAMES)
def test_state_is_a_deep_copy_and_reset_forgets(data, name):
    _, gyr, acc, mag, dt = data
    f = make(name, dt)
    f.run(gyr[:200], acc[:200], mag[:200])
    s = f.get_state()
    q = f.quat.copy()
    f.run(gyr[200:400], acc[200:400], mag[200:400])
    assert not np.allclose(f.quat, q)
    f.set_state(s)
    np.testing.assert_array_equal(f.quat, q)
    f.run(gyr[200:210], acc[200:210], mag[200:210])  # the saved state stays valid
    f.set_state(s)
    np.testing.assert_array_equal(f.quat, q)
    with pytest.raises(TypeError, match="state must be"):
        f.set_state(object())
    f.reset()
    fresh = make(name, dt)
    np.testing.assert_array_equal(f.quat, fresh.quat)
    assert f.describe()["filter"] == name and f.describe()["dt"] == dt


@pytest.mark.parametrize("name", NAMES)
def test_output_frames_are_conversions_of_enu(data, name):
    _, gyr, acc, mag, dt = data
    enu = make(name, dt).run(gyr, acc, mag)
    assert enu.frame is Frame.ENU and enu.quat.shape == (len(gyr), 4)
    for frame in (Frame.NED, Frame.NWU):
        f = make(name, dt, frame=frame)
        res = f.run(gyr, acc, mag)
        assert res.frame is frame
        want = convert_orientation(enu.quat, Frame.ENU, frame)
        np.testing.assert_allclose(align_sign(res.quat, want), want, rtol=0, atol=1e-12)
        # the state is the forward filter's, which a smoother also reports (quat_forward, ENU)
        last = want[-1]
        if is_offline(name) and "quat_forward" in res.extra:
            last = convert_orientation(res.extra["quat_forward"][-1:], Frame.ENU, frame)[0]
        np.testing.assert_allclose(np.abs(f.quat @ last), 1.0, atol=1e-12)


@pytest.mark.parametrize("use_mag", MODES)
@pytest.mark.parametrize("name", NAMES)
def test_accuracy_on_noisy_synthetic_motion(data, name, use_mag):
    truth, gyr, acc, mag, dt = data
    res = make(name, dt).run(gyr, acc, mag if use_mag else None)
    settle = int(3.0 / dt)
    incl = inclination_deg(res.quat, truth)[settle:]
    assert np.sqrt(np.mean(incl**2)) < 1.5
    if use_mag:
        assert np.sqrt(np.mean(angle_deg(res.quat, truth)[settle:] ** 2)) < 2.5


@pytest.mark.parametrize("use_mag", MODES)
@pytest.mark.parametrize("name", NAMES)
def test_initialises_from_the_first_samples(name, use_mag):
    truth, gyr, acc, mag, dt = noisy_imu(seed=12, duration=1.0, gyr_std=0.0, acc_std=0.0,
                                         mag_std=0.0, bias=(0, 0, 0), translation=0.0)  # fmt: skip
    res = make(name, dt).run(gyr[:5], acc[:5], mag[:5] if use_mag else None)
    assert inclination_deg(res.quat[-1:], truth[4:5])[0] < 0.5
    if use_mag:
        assert angle_deg(res.quat[-1:], truth[4:5])[0] < 0.5


@pytest.mark.parametrize("use_mag", MODES)
@pytest.mark.parametrize("name", NAMES)
def test_bad_samples_are_flagged_and_the_output_stays_valid(data, name, use_mag):
    truth, gyr, acc, mag, dt = data
    rng = np.random.default_rng(5)
    g, a, m = with_bad_samples(rng, gyr, acc, mag)
    res = make(name, dt).run(g, a, m if use_mag else None)
    assert isinstance(res, FilterResult)
    assert np.isfinite(res.quat).all()
    np.testing.assert_allclose(np.linalg.norm(res.quat, axis=1), 1.0, atol=1e-12)
    assert set(res.flags) <= set(FLAG_NAMES)
    for v in res.flags.values():
        assert v.dtype == bool and v.shape == (len(g),)
    if "invalid_gyr" in res.flags:
        np.testing.assert_array_equal(res.flags["invalid_gyr"], ~np.isfinite(g).all(axis=1))
    if "invalid_acc" in res.flags:
        bad_acc = ~np.isfinite(a).all(axis=1) | (np.linalg.norm(a, axis=1) < 0.5)
        assert res.flags["invalid_acc"][bad_acc].all()
    if use_mag and "invalid_mag" in res.flags:
        bad_mag = ~np.isfinite(m).all(axis=1) | (np.linalg.norm(m, axis=1) == 0)
        assert res.flags["invalid_mag"][bad_mag].all()
    # the estimate still follows the motion around the bad samples
    ok = np.sqrt(np.mean(inclination_deg(res.quat, truth)[int(3 / dt) :] ** 2))
    assert ok < 3.0
    if res.bias is not None:
        assert np.isfinite(res.bias).all()


@pytest.mark.parametrize("name", NAMES)
def test_gyro_in_degrees_per_second_warns(data, name):
    _, gyr, acc, mag, dt = data
    with pytest.warns(UnitsWarning, match="°/s"):
        make(name, dt).run(np.degrees(gyr) * 30, acc, mag)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnitsWarning)
        make(name, dt).run(gyr, acc, mag)


def test_warn_if_degrees_threshold():
    assert not warn_if_degrees(np.full((3, 3), 30.0))
    with pytest.warns(UnitsWarning):
        assert warn_if_degrees(np.array([[np.nan, 0, 40.0]]))


@pytest.mark.parametrize("name", NAMES)
def test_input_errors(data, name):
    _, gyr, acc, mag, dt = data
    f = make(name, dt)
    with pytest.raises(InputShapeError, match=r"\(N, 3\)"):
        f.run(gyr[:, :2], acc)
    with pytest.raises(InputShapeError, match="lengths differ"):
        f.run(gyr, acc[:-1])
    with pytest.raises(InputShapeError, match="lengths differ"):
        f.run(gyr, acc, mag[:-1])
    with pytest.raises(InputShapeError, match=r"shape \(3,\)"):
        f.update(gyr[:2], acc[0])
    cls = get_filter(name)
    with pytest.raises(ValueError, match="dt"):
        cls(cls.params_type(), 0.0)
    with pytest.raises(TypeError, match="needs"):
        cls(object(), dt)
    with pytest.raises(TypeError, match="frame"):
        cls(cls.params_type(), dt, frame="ned")


# ------------------------------------------------------------------ time steps and dropouts
def _irregular(data, seed=3):
    """The fixture's data with jittered periods, two gaps and two gyro dropouts (one longer
    than gyr_hold_max, one across the hand-over point of the halves test)."""
    _, gyr, acc, mag, dt = data
    rng = np.random.default_rng(seed)
    d = irregular_periods(rng, len(gyr), dt, gaps=((300, 12.0), (700, 80.0)))
    g = with_dropouts(gyr, runs=((200, 4), (434, 6), (900, 30)))
    return g, acc, mag, d, dt


def test_flag_names_keep_their_positions():
    old = ("invalid_gyr", "invalid_acc", "invalid_mag", "acc_rejected", "mag_disturbed", "rest")
    assert FLAG_NAMES[: len(old)] == old and FLAG_NAMES[len(old)] == "gap"


@pytest.mark.parametrize("use_mag", MODES)
@pytest.mark.parametrize("name", NAMES)
def test_halves_with_periods_and_dropouts_equal_one_run(data, name, use_mag):
    g, acc, mag, d, dt = _irregular(data)
    m = mag if use_mag else None
    full = make(name, dt).run(g, acc, m, dt=d)
    k = 437  # inside a gyro dropout: the last valid rate must come with the state
    a = make(name, dt)
    r1 = a.run(g[:k], acc[:k], None if m is None else m[:k], dt=d[:k])
    b = make(name, dt)
    b.set_state(a.get_state())
    r2 = b.run(g[k:], acc[k:], None if m is None else m[k:], dt=d[k:])
    if is_offline(name):  # the state is the forward filter's (a smoother: quat_forward)
        last = full.extra.get("quat_forward", full.quat)[-1]
        np.testing.assert_allclose(align_sign(b.quat[None], last[None])[0], last, atol=1e-12)
        return
    np.testing.assert_allclose(b.quat, full.quat[-1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.vstack([r1.quat, r2.quat]), full.quat, rtol=0, atol=1e-12)
    for key, v in full.flags.items():
        np.testing.assert_array_equal(np.concatenate([r1.flags[key], r2.flags[key]]), v)
    np.testing.assert_array_equal(full.flags["gap"], np.isin(np.arange(len(g)), [300, 700]))
    np.testing.assert_array_equal(full.flags["invalid_gyr"], ~np.isfinite(g).all(axis=1))


@pytest.mark.parametrize("name", NAMES)
def test_update_with_periods_equals_run(data, name):
    if is_offline(name):
        pytest.skip("an offline smoother's run() is not a loop of update()")
    g, acc, mag, d, dt = _irregular(data)
    n = 320  # includes a dropout and a gap
    res = make(name, dt).run(g[:n], acc[:n], mag[:n], dt=d[:n])
    f = make(name, dt)
    q = np.array([f.update(g[i], acc[i], mag[i], dt=d[i]) for i in range(n)])
    np.testing.assert_allclose(q, res.quat, rtol=0, atol=1e-12)
    # a scalar dt for run() is that period for every sample; the default the constructor's
    np.testing.assert_allclose(
        make(name, dt).run(g[:n], acc[:n], mag[:n], dt=dt).quat,
        make(name, dt).run(g[:n], acc[:n], mag[:n]).quat,
        rtol=0,
        atol=0,
    )


@pytest.fixture(scope="module")
def jittered():
    return jittered_imu(seed=21, duration=20.0)


@pytest.mark.parametrize("name", NAMES)
def test_per_sample_periods_beat_the_fixed_period_on_jittered_timestamps(jittered, name):
    """Periods uniform in [0.5, 1.5] × nominal: integrating each sample over its own period is
    markedly more accurate than over the nominal one."""
    _, truth, gyr, acc, mag, d, dt = jittered
    assert d[1:].min() < 0.55 * dt and d.max() > 1.45 * dt  # really jittered
    fixed = make(name, dt).run(gyr, acc, mag)
    timed = make(name, dt).run(gyr, acc, mag, dt=d)
    settle = int(3.0 / dt)
    e_fixed = np.sqrt(np.mean(angle_deg(fixed.quat, truth)[settle:] ** 2))
    e_timed = np.sqrt(np.mean(angle_deg(timed.quat, truth)[settle:] ** 2))
    assert e_timed < 1.5
    assert e_timed < 0.4 * e_fixed
    assert not timed.flags["gap"].any()  # jitter up to 1.5 periods is no gap


def _constant_rate(n=600, dt=0.01, rate=(0.3, -0.2, 0.8)):
    """Exact IMU data of a rotation at a constant body rate (no noise): (q, gyr, acc, mag)."""
    from scipy.spatial.transform import Rotation

    w = np.asarray(rate)
    r0 = Rotation.from_euler("ZYX", [0.4, 0.2, -0.3])
    rot = r0 * Rotation.from_rotvec(np.outer(np.arange(n) * dt, w))
    q = rot.as_quat()[:, [3, 0, 1, 2]]
    acc = rot.inv().apply([0.0, 0.0, 9.80665])
    mag = rot.inv().apply([0.0, 20.0, -44.0])  # north and down, dip ≈ 66°
    return q, np.tile(w, (n, 1)), acc, mag


@pytest.mark.parametrize("name", NAMES)
def test_gyro_dropout_is_bridged_with_the_last_rate(name):
    q, gyr, acc, mag = _constant_rate()
    dt = 0.01
    clean = make(name, dt).run(gyr, acc, mag).quat
    g = gyr.copy()
    g[300:308] = np.nan  # 80 ms without gyroscope
    win = slice(300, 310)
    last = make(name, dt).run(g, acc, mag)
    held = make(name, dt, gyr_hold_max=0.0).run(g, acc, mag)
    assert last.flags["invalid_gyr"][300:308].all() and held.flags["invalid_gyr"].sum() == 8
    # deviation from the run without dropout: holding lags by up to |ω| · 80 ms ≈ 4.3°, the
    # constant rate is predicted exactly
    e_last = angle_deg(last.quat, clean)[win].max()
    e_held = angle_deg(held.quat, clean)[win].max()
    assert e_held > (1.5 if is_offline(name) else 3.0)
    assert e_last < 0.01 * e_held
    assert angle_deg(last.quat, q)[win].max() < angle_deg(clean, q)[win].max() + 0.05
    if is_offline(name):
        return
    # beyond gyr_hold_max (0.1 s) the attitude is held: a 0.3 s dropout lags ≈ |ω| · 0.2 s
    g[300:330] = np.nan
    lag = angle_deg(make(name, dt).run(g, acc, mag).quat, clean)[329]
    expect = np.degrees(np.linalg.norm(gyr[0]) * 0.2)
    assert 0.7 * expect < lag < 1.05 * expect


@pytest.fixture(scope="module")
def long_data():
    return noisy_imu(seed=11, duration=40.0, bias=(0.003, -0.005, 0.004))


@pytest.mark.parametrize("name", NAMES)
def test_a_gap_is_flagged_and_the_estimate_recovers(long_data, name):
    """1 s of samples missing in fast motion (≈ 3 rad/s): the rotation over the gap is not
    observed; the sample after it is flagged "gap" and the corrections bring the estimate
    back (the MEKF within 2 s: its covariance grew with the gap)."""
    truth, gyr, acc, mag, dt = long_data
    k = 1500
    keep = np.r_[0:k, k + 100 : len(gyr)]
    d = np.full(len(keep), dt)
    d[k] = 101 * dt
    tr = truth[keep]
    f = make(name, dt)
    res = f.run(gyr[keep], acc[keep], mag[keep], dt=d)
    assert f.max_gap == pytest.approx(5 * dt)
    np.testing.assert_array_equal(res.flags["gap"], np.arange(len(keep)) == k)
    assert np.isfinite(res.quat).all()
    np.testing.assert_allclose(np.linalg.norm(res.quat, axis=1), 1.0, atol=1e-12)
    err = angle_deg(res.quat, tr)
    assert np.sqrt(np.mean(err[int(3.0 / dt) : k] ** 2)) < 2.5
    if not is_offline(name):
        assert err[k + 1] > 20.0  # the motion during the gap was not observed …
    late = np.sqrt(np.mean(err[-200:] ** 2))
    assert late < 0.5 * err[k + 1 : k + 50].max() or late < 2.5  # … and is being corrected
    if name.startswith("mekf"):
        assert np.sqrt(np.mean(err[k + int(2.0 / dt) :] ** 2)) < 3.0


@pytest.mark.parametrize("name", NAMES)
def test_bad_periods_get_clear_errors(data, name):
    _, gyr, acc, mag, dt = data
    f = make(name, dt)
    n = 50
    d = np.full(n, dt)
    for bad, exc, msg in (
        (np.nan, NonFiniteInputError, r"dt\[17\] = nan.*finite and > 0"),
        (np.inf, NonFiniteInputError, r"dt\[17\] = inf"),
        (0.0, PoiseError, r"dt\[17\] = 0\.0.*> 0"),
        (-dt, PoiseError, r"dt\[17\] = -0\.0"),
    ):
        dd = d.copy()
        dd[17] = bad
        dd[30] = bad
        with pytest.raises(exc, match=msg):
            f.run(gyr[:n], acc[:n], mag[:n], dt=dd)
    with pytest.raises(InputShapeError, match=r"one per sample, shape \(50,\)"):
        f.run(gyr[:n], acc[:n], mag[:n], dt=d[:-1])
    with pytest.raises(PoiseError, match=r"dt\[0\] = 0\.0"):
        f.update(gyr[0], acc[0], mag[0], dt=0.0)
    assert f.get_state().__class__ is make(name, dt).get_state().__class__  # nothing ran
    cls = get_filter(name)
    with pytest.raises(ValueError, match="max_gap"):
        cls(cls.params_type(), dt, max_gap=0.5 * dt)
    with pytest.raises(ValueError, match="gyr_hold_max"):
        cls(cls.params_type(), dt, gyr_hold_max=-1.0)
    desc = cls(cls.params_type(), dt, max_gap=0.2).describe()
    assert desc["max_gap"] == 0.2 and desc["gyr_hold_max"] == 0.1


def test_sample_periods_from_timestamps():
    t = np.array([0.0, 0.01, 0.025, 0.03, 0.5])
    np.testing.assert_allclose(sample_periods(t), [0.0125, 0.01, 0.015, 0.005, 0.47])  # median
    np.testing.assert_allclose(sample_periods(t, first=0.002)[0], 0.002)
    with pytest.raises(PoiseError, match=r"t\[2\] = 0\.01 s after t\[1\] = 0\.01 s"):
        sample_periods([0.0, 0.01, 0.01])
    with pytest.raises(NonFiniteInputError, match=r"t\[1\]"):
        sample_periods([0.0, np.nan])
    with pytest.raises(PoiseError, match="first="):
        sample_periods([1.0])
