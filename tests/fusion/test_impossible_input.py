"""Impossible input (issue 9): finite samples no sensor can produce are invalid samples, flagged
and skipped exactly like NaN ones; huge and tiny periods keep the state finite; and no
registered filter ever reports a NaN or non-unit quaternion (a corrupted state restarts)."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from poise.fusion.base import (
    FLAG_NAMES,
    MAX_GYR_RATE,
    MAX_MAG_FIELD,
    MAX_SPECIFIC_FORCE,
    AttitudeFilter,
)
from poise.fusion.registry import available_filters, get_filter
from tests.fusion._imu_data import angle_deg, inclination_deg, noisy_imu

# the unit heuristic may remark on 1e308 rad/s; these samples are invalid whatever it says
pytestmark = pytest.mark.filterwarnings("ignore::poise.errors.UnitsWarning")

NAMES = available_filters()
MODES = [pytest.param(True, id="9d"), pytest.param(False, id="6d")]
K = 500  # first bad sample (5 s in)


@pytest.fixture(scope="module")
def data():
    return noisy_imu(seed=31, duration=20.0, bias=(0.003, -0.005, 0.004))


def make(name, dt, **kw):
    cls = get_filter(name)
    return cls(cls.params_type(), dt, **kw)


def assert_valid(res):
    """Finite unit quaternions, finite bias, boolean flags from FLAG_NAMES."""
    assert np.isfinite(res.quat).all()
    np.testing.assert_allclose(np.linalg.norm(res.quat, axis=1), 1.0, rtol=0, atol=1e-9)
    if res.bias is not None:
        assert np.isfinite(res.bias).all()
    assert set(res.flags) <= set(FLAG_NAMES)


def assert_recovers(q, clean, truth):
    """After the bad samples at ``K``: the tilt back to a clean run's accuracy within 3 s, and
    the deviation from that run (the heading, which converges at each filter's own pace)
    shrinking to under 3/4 of what it was right after them by the end."""
    later = slice(K + 300, None)
    incl = np.sqrt(np.mean(inclination_deg(q, truth)[later] ** 2))
    assert incl < np.sqrt(np.mean(inclination_deg(clean, truth)[later] ** 2)) + 1.5
    dev = angle_deg(q, clean)
    assert dev[-100:].max() < max(0.75 * dev[K : K + 50].max(), 0.5)


def assert_same(a, b):
    np.testing.assert_array_equal(a.quat, b.quat)
    if a.bias is not None:
        np.testing.assert_array_equal(a.bias, b.bias)
    assert set(a.flags) == set(b.flags)
    for key in a.flags:
        np.testing.assert_array_equal(a.flags[key], b.flags[key], err_msg=key)


def _rows(sensor, value, rows=slice(K, K + 10), component=None):
    """(sensor, edit) setting ``rows`` (all components, or one) of that sensor to ``value``."""

    def edit(x):
        x = x.copy()
        if component is None:
            x[rows] = value
        else:
            x[rows, component] = value
        return x

    return sensor, edit


# the reported defect (ten rows of 1e308, one 1e154 sample) and values just beyond the bounds
CASES = {
    "gyr_1e308_rows": _rows("gyr", 1e308),
    "acc_1e308_rows": _rows("acc", 1e308),
    "mag_1e308_rows": _rows("mag", 1e308),
    "gyr_1e154_sample": _rows("gyr", 1e154, rows=K),
    "gyr_component_1e154": _rows("gyr", -1e154, rows=K, component=1),
    "gyr_beyond_bound": _rows("gyr", 1.5 * MAX_GYR_RATE, component=2),
    "acc_beyond_bound": _rows("acc", -1.5 * MAX_SPECIFIC_FORCE, component=0),
    "mag_beyond_bound": _rows("mag", 1.5 * MAX_MAG_FIELD),
    "mag_component_1e200": _rows("mag", 1e200, component=0),
}
FLAG_OF = {"gyr": "invalid_gyr", "acc": "invalid_acc", "mag": "invalid_mag"}
BOUND_OF = {"gyr": MAX_GYR_RATE, "acc": MAX_SPECIFIC_FORCE, "mag": MAX_MAG_FIELD}


def _apply(data, case, use_mag=True, value=None):
    """(gyr, acc, mag) with the case's rows set to their value (or to ``value``, e.g. NaN)."""
    _, gyr, acc, mag, _ = data
    sensor, edit = CASES[case]
    arrs = {"gyr": gyr, "acc": acc, "mag": mag}
    if value is not None:
        bad = edit(np.zeros_like(arrs[sensor])) != 0.0
        out = arrs[sensor].copy()
        out[bad] = value
        arrs[sensor] = out
    else:
        arrs[sensor] = edit(arrs[sensor])
    return arrs["gyr"], arrs["acc"], arrs["mag"] if use_mag else None


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("use_mag", MODES)
@pytest.mark.parametrize("name", NAMES)
def test_impossible_samples_behave_exactly_like_nan_samples(data, name, use_mag, case):
    sensor = CASES[case][0]
    if sensor == "mag" and not use_mag:
        pytest.skip("6-D: no magnetometer")
    _, gyr, acc, mag, dt = data
    g, a, m = _apply(data, case, use_mag)
    res = make(name, dt).run(g, a, m)
    assert_valid(res)
    # the very same output as with those samples NaN (flags, bridging, skipping and all)
    assert_same(res, make(name, dt).run(*_apply(data, case, use_mag, value=np.nan)))
    bad = ~(np.abs({"gyr": g, "acc": a, "mag": m}[sensor]) <= BOUND_OF[sensor]).all(axis=1)
    assert bad.sum() in (1, 10)
    assert res.flags[FLAG_OF[sensor]][bad].all()
    assert not res.flags["reset"].any()
    if not get_filter(name).offline:  # the samples before are untouched
        clean = make(name, dt).run(gyr, acc, mag if use_mag else None)
        np.testing.assert_array_equal(res.quat[:K], clean.quat[:K])


@pytest.mark.parametrize("sensor", ["gyr", "acc", "mag"])
@pytest.mark.parametrize("name", NAMES)
def test_the_estimate_recovers_after_ten_rows_of_1e308(data, name, sensor):
    """The reported defect: ten rows of 1e308 made 2,000 of 3,000 rows NaN (mekf-smooth: all of
    them, madgwick: zero quaternions). Now the estimate stays close to a clean run's and
    converges back to the truth (the gyro rows are bridged with the last rate: 0.1 s of fast
    motion extrapolated)."""
    truth, gyr, acc, mag, dt = data
    res = make(name, dt).run(*_apply(data, f"{sensor}_1e308_rows"))
    assert_valid(res)
    clean = make(name, dt).run(gyr, acc, mag)
    assert_recovers(res.quat, clean.quat, truth)
    if sensor != "gyr":  # a skipped correction or two hardly matter
        assert angle_deg(res.quat, clean.quat).max() < 0.5
    if get_filter(name).offline:  # the smoother's samples before use the later ones: close
        # (gyro rows bridged in fast motion: 2.25° with mag_noise 0.181, 1.99° with 0.128 —
        # the heading follows the magnetometer more slowly, and the backward pass carries it)
        assert angle_deg(res.quat, clean.quat)[: K - 200].max() < 2.5


@pytest.mark.parametrize("name", NAMES)
def test_update_treats_impossible_samples_like_nan(data, name):
    _, gyr, acc, mag, dt = data
    f, ref = make(name, dt), make(name, dt)
    for i in range(300):
        g, a, m = gyr[i], acc[i], mag[i]
        gn, an, mn = g, a, m
        if i % 50 == 10:
            g, gn = np.array([1e154, 0.0, 0.0]), np.full(3, np.nan)
        if i % 50 == 20:
            a, an = np.array([0.0, 1e308, 0.0]), np.full(3, np.nan)
        if i % 50 == 30:
            m, mn = np.array([2 * MAX_MAG_FIELD, 1.0, 1.0]), np.full(3, np.nan)
        q = f.update(g, a, m)
        assert np.isfinite(q).all() and abs(np.linalg.norm(q) - 1.0) < 1e-9
        np.testing.assert_array_equal(q, ref.update(gn, an, mn))


def test_values_inside_the_bounds_are_measurements(data):
    """A rate of 0.9 MAX_GYR_RATE or a field of 0.9 MAX_MAG_FIELD is used, not flagged invalid
    (they are far outside any real sensor's range, but the bounds only catch the impossible)."""
    _, gyr, acc, mag, dt = data
    g, m = gyr.copy(), mag.copy()
    g[K, 2] = 0.9 * MAX_GYR_RATE
    m[K + 50] = 0.9 * MAX_MAG_FIELD / np.sqrt(3)
    for name in NAMES:
        res = make(name, dt).run(g, acc, m)  # (it looks like °/s: a UnitsWarning, ignored)
        assert_valid(res)
        assert not res.flags["invalid_gyr"][K] and not res.flags["invalid_mag"][K + 50]


def test_the_bounds_are_far_above_sensors_and_far_below_overflow():
    rate, force, field = MAX_GYR_RATE, MAX_SPECIFIC_FORCE, MAX_MAG_FIELD
    assert rate >= 100 * np.radians(4000.0)  # the widest MEMS gyro range
    assert force >= 10 * 400 * 9.80665  # the widest MEMS accelerometer range
    assert field >= 1e3 * 1e9  # 1,000 T in nT
    headroom = 1e-100 * sys.float_info.max
    assert rate**2 * 1e9**2 < headroom  # |ω|² Δt² over the MEKF's longest noise period
    assert force**2 < headroom
    assert (3 * field**2) ** 2 * 1e8 < headroom  # Σ|m|⁴ of the hard-iron fit


# ------------------------------------------------------------------------------ periods
PERIODS = [
    pytest.param(1e155, id="1e155s"),
    pytest.param(1e300, id="1e300s"),
    pytest.param(sys.float_info.max, id="max_float"),
    pytest.param(5e-324, id="smallest_subnormal"),
]


@pytest.mark.parametrize("period", PERIODS)
@pytest.mark.parametrize("use_mag", MODES)
@pytest.mark.parametrize("name", NAMES)
def test_huge_and_tiny_periods_keep_the_state_finite(data, name, use_mag, period):
    """One period of 1e155 s made the MEKF's process noise overflow (|ω|² Δt² = inf) and every
    later row NaN; now it is a gap like any other and the estimate recovers."""
    truth, gyr, acc, mag, dt = data
    m = mag if use_mag else None
    d = np.full(len(gyr), dt)
    d[K] = period
    f = make(name, dt)
    res = f.run(gyr, acc, m, dt=d)
    assert_valid(res)
    np.testing.assert_array_equal(res.flags["gap"], (np.arange(len(gyr)) == K) & (period > 1))
    assert not res.flags["reset"].any()
    for v in res.extra.values():
        assert np.isfinite(v).all()
    clean = make(name, dt).run(gyr, acc, m)
    if get_filter(name).offline:
        assert angle_deg(res.quat, clean.quat)[: K - 200].max() < 2.0
    else:
        np.testing.assert_array_equal(res.quat[:K], clean.quat[:K])
    later = slice(K + 300, None)
    incl = np.sqrt(np.mean(inclination_deg(res.quat, truth)[later] ** 2))
    assert incl < np.sqrt(np.mean(inclination_deg(clean.quat, truth)[later] ** 2)) + 1.0
    if use_mag:
        assert np.sqrt(np.mean(angle_deg(res.quat, truth)[-300:] ** 2)) < 4.0
    # and the filter goes on from a finite state
    assert_valid(f.run(gyr[:100], acc[:100], None if m is None else m[:100]))


@pytest.mark.parametrize("name", [n for n in NAMES if n.startswith("mekf")])
def test_the_mekf_covariance_stays_bounded_over_a_huge_gap(data, name):
    _, gyr, acc, mag, dt = data
    d = np.full(len(gyr), dt)
    d[K] = 1e155
    res = make(name, dt).run(gyr, acc, mag, dt=d)
    pd = res.extra["p_diag"]
    assert np.isfinite(pd).all() and (pd >= 0).all()
    assert pd[:, :3].max() <= np.pi**2 * (1 + 1e-12)
    p = get_filter(name).params_type()
    assert pd[:, 3:].max() <= max(p.bias_init, p.bias_clip) ** 2 * (1 + 1e-12)


# ------------------------------------------------------------------ the guard: never NaN
def _corrupt(state, what):
    q = state.quat if hasattr(state, "quat") else state.q
    if what == "nan_quat":
        q[:] = np.nan
    elif what == "zero_quat":
        q[:] = 0.0
    elif what == "nan_covariance":
        state.P[0, 0] = np.nan
    elif what == "inf_bias":
        state.bias[1] = np.inf


GUARD_CASES = ["nan_quat", "zero_quat", "nan_covariance", "inf_bias"]


@pytest.mark.parametrize("what", GUARD_CASES)
@pytest.mark.parametrize("name", NAMES)
def test_a_corrupted_state_restarts_instead_of_writing_nan(data, name, what):
    truth, gyr, acc, mag, dt = data
    f = make(name, dt)
    f.run(gyr[:K], acc[:K], mag[:K])
    s = f.get_state()
    if what == "nan_covariance" and not hasattr(s, "P"):
        pytest.skip("no covariance")
    if what == "inf_bias" and not (name.startswith("mekf") or name == "mahony"):
        pytest.skip("no bias estimate in the state")
    _corrupt(s, what)
    f.set_state(s)
    res = f.run(gyr[K:], acc[K:], mag[K:])
    assert_valid(res)
    assert res.flags["reset"][0] and not res.flags["reset"][1:].any()
    assert f.get_state().initialised  # initialised again from the next samples ...
    err = angle_deg(res.quat, truth[K:])
    assert np.sqrt(np.mean(err[300:] ** 2)) < 4.0  # ... and converged
    assert_valid(f.run(gyr[:50], acc[:50], mag[:50]))


@pytest.mark.parametrize("name", NAMES)
def test_the_kernels_themselves_treat_impossible_samples_like_nan(data, name):
    """The bounds are tested in the kernels, in place of their finiteness tests: no caller
    can bypass them (here the batch method called directly)."""
    _, gyr, acc, mag, dt = data
    g, a, m = gyr.copy(), acc.copy(), mag.copy()
    g[K : K + 10], a[K + 20], m[K + 30, 2] = 1e308, -1e200, 3 * MAX_MAG_FIELD
    gn, an, mn = gyr.copy(), acc.copy(), mag.copy()
    gn[K : K + 10], an[K + 20], mn[K + 30, 2] = np.nan, np.nan, np.nan
    res = make(name, dt)._run_batch(g, a, m, np.array([dt]))
    assert_valid(res)
    assert not res.flags["reset"].any()
    assert_same(res, make(name, dt)._run_batch(gn, an, mn, np.array([dt])))


@pytest.mark.parametrize("name", NAMES)
def test_a_step_that_overflows_restarts_instead_of_writing_nan(data, name):
    """The guard behind the bounds: with ``max_gap`` set to an absurd (but finite, accepted)
    1e300 s, a period of 1e300 s is integrated in full and the rotation (or the covariance)
    overflows; the sample holds the last orientation, is flagged ``reset``, and the filter
    initialises again from the next samples (madgwick wrote zero quaternions, the others NaN)."""
    truth, gyr, acc, mag, dt = data
    d = np.full(len(gyr), dt)
    d[K] = 1e300
    res = make(name, dt, max_gap=1e300).run(gyr, acc, mag, dt=d)
    assert_valid(res)
    np.testing.assert_array_equal(res.flags["reset"], np.arange(len(gyr)) == K)
    fwd = res.extra.get("quat_forward", res.quat)  # a smoother's forward pass holds it
    np.testing.assert_array_equal(fwd[K], fwd[K - 1])  # the last orientation held
    assert not res.flags["gap"].any()  # 1e300 s is no gap for this max_gap
    clean = make(name, dt, max_gap=1e300).run(gyr, acc, mag)
    assert_recovers(res.quat, clean.quat, truth)


def test_nan_rows_are_flagged_and_skipped(data):
    truth, gyr, acc, mag, dt = data
    g, a, m = gyr.copy(), acc.copy(), mag.copy()
    g[K : K + 10] = np.nan
    a[K + 20 : K + 30] = np.nan
    m[K + 40 : K + 50] = np.nan
    for name in NAMES:
        res = make(name, dt).run(g, a, m)
        assert_valid(res)
        assert res.flags["invalid_gyr"][K : K + 10].all()
        assert res.flags["invalid_acc"][K + 20 : K + 30].all()
        assert res.flags["invalid_mag"][K + 40 : K + 50].all()


def test_offline_is_declared_by_the_filter_classes():
    assert AttitudeFilter.offline is False
    for name in NAMES:
        cls = get_filter(name)
        assert isinstance(cls.offline, bool)
        assert cls.offline is name.endswith("-smooth")
    assert get_filter("mekf-smooth").offline and not get_filter("mekf").offline
