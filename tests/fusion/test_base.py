"""Interface conformance of every registered 3-D filter (poise.fusion.base.AttitudeFilter):
state handover, update() against run(), frames, bad input, initialisation, errors."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from poise.errors import InputShapeError, UnitsWarning
from poise.fusion.base import FLAG_NAMES, AttitudeFilter, FilterResult, warn_if_degrees
from poise.fusion.registry import available_filters, get_filter
from poise.rotation.frames import Frame, convert_orientation
from tests.fusion._imu_data import (
    align_sign,
    angle_deg,
    inclination_deg,
    noisy_imu,
    with_bad_samples,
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
        np.testing.assert_allclose(np.abs(f.quat @ want[-1]), 1.0, atol=1e-12)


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
