"""Tests of Mahony's explicit complementary filter: the numba kernel against the NumPy reference
sample by sample, ahrs.filters.Mahony (first-order integration, so to O(|ω Δt|³)), and the
integral term's gyro-bias estimate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from poise.fusion.mahony import Mahony, MahonyParams, MahonyState
from poise.rotation.quaternion import quat_rotate_inverse
from tests.fusion._imu_data import (
    align_sign,
    angle_deg,
    irregular_periods,
    noisy_imu,
    with_bad_samples,
    with_dropouts,
)
from tests.fusion._reference_ahrs import BITS, Reference

FLAGS = ("invalid_gyr", "invalid_acc", "invalid_mag", "acc_rejected", "gap")


@pytest.mark.parametrize("timed", [False, True], ids=["fixed-dt", "periods-gaps-dropouts"])
@pytest.mark.parametrize("use_mag", [False, True])
@pytest.mark.parametrize("acc_reject", [math.inf, 2.0])
def test_kernel_matches_numpy_reference_sample_by_sample(rng, use_mag, acc_reject, timed):
    _, gyr, acc, mag, dt = noisy_imu(seed=4, duration=8.0)
    gyr, acc, mag = with_bad_samples(rng, gyr, acc, mag)
    m = mag if use_mag else None
    d, timing = None, {}
    if timed:  # jittered periods, gaps (flag "gap"), a short and a long gyro dropout
        d = irregular_periods(rng, len(gyr), dt, gaps=((300, 12.0), (500, 80.0), (600, 3.5)))
        gyr = with_dropouts(gyr, runs=((200, 4), (400, 30)))
        timing = {"max_gap": 4 * dt, "gyr_hold_max": 0.08}
    p = MahonyParams(kp=1.5, ki=0.05, mag_weight=0.8, acc_reject=acc_reject)
    f = Mahony(p, dt, **timing)
    res = f.run(gyr, acc, m, dt=d)
    ref = Reference("mahony", dt, max_gap=timing.get("max_gap"),
                    hold_max=timing.get("gyr_hold_max", 0.1), kp=1.5, ki=0.05, mag_weight=0.8,
                    acc_max=p.acc_max, acc_reject=acc_reject)  # fmt: skip
    q_ref, f_ref = ref.run(gyr, acc, m, d)
    np.testing.assert_allclose(align_sign(res.quat, q_ref), q_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.bias[-1], ref.bias, rtol=0, atol=1e-14)
    np.testing.assert_allclose(f.bias, ref.bias, rtol=0, atol=1e-14)
    for name in FLAGS:
        np.testing.assert_array_equal(res.flags[name], (f_ref & BITS[name]) != 0, err_msg=name)
    if timed:
        np.testing.assert_array_equal(np.flatnonzero(res.flags["gap"]), [300, 500])


@pytest.mark.parametrize("use_mag", [False, True])
def test_reference_matches_ahrs_mahony_and_the_kernel_differs_by_the_integration_only(use_mag):
    ahrs_filters = pytest.importorskip("ahrs.filters")
    _, gyr, acc, mag, dt = noisy_imu(seed=5, duration=3.0)
    kp, ki = 1.0, 0.3  # ahrs' defaults; its magnetometer weight is 1
    m = mag if use_mag else None
    f = Mahony(MahonyParams(kp=kp, ki=ki, mag_weight=1.0), dt)
    f.run(gyr[:1], acc[:1], None if m is None else m[:1])  # initialises from sample 0
    q0 = f.quat
    ours = f.run(gyr[1:], acc[1:], None if m is None else m[1:]).quat
    am = ahrs_filters.Mahony(frequency=1 / dt, k_P=kp, k_I=ki)
    am.b = np.zeros(3)
    q, theirs = q0.copy(), []
    for k in range(1, len(gyr)):
        q = am.updateIMU(q, gyr[k], acc[k]) if m is None else am.updateMARG(q, gyr[k], acc[k], m[k])
        theirs.append(q)
    theirs = np.array(theirs)  # ahrs' Mahony works in ENU (north = +y), as poise
    # the NumPy reference with ahrs' first-order step q + ½ q ⊗ ω Δt is ahrs, to rounding
    ref = Reference("mahony", dt, kp=kp, ki=ki, mag_weight=1.0, acc_max=np.inf,
                    acc_reject=np.inf, euler=True)  # fmt: skip
    ref.q, ref.init, ref.hinit = q0.copy(), True, use_mag
    q_ref, _ = ref.run(gyr[1:], acc[1:], None if m is None else m[1:])
    np.testing.assert_allclose(align_sign(q_ref, theirs), theirs, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ref.bias, am.b, atol=1e-14)  # ahrs: ω = ω_gyr − b + k_P e
    # poise integrates exactly: the Euler step under-rotates by ~|ω Δt|³/12 rad per sample,
    # which the feedback keeps bounded
    err = angle_deg(ours, theirs)
    assert 1e-6 < err.max() < 0.02


def test_integral_term_estimates_the_gyro_bias():
    # the bias loop's time constant is about kp / ki on the tilt axes (10× longer about the
    # vertical with the field's dip); the motion mixes the axes
    _, gyr, acc, mag, dt = noisy_imu(seed=6, duration=150.0, bias=(0.02, -0.03, 0.025),
                                     gyr_std=0.002)  # fmt: skip
    res = Mahony(MahonyParams(kp=0.6, ki=0.05, mag_weight=1.0), dt).run(gyr, acc, mag)
    np.testing.assert_allclose(res.bias[-3000:].mean(axis=0), [0.02, -0.03, 0.025], atol=3e-3)
    off = Mahony(MahonyParams(kp=0.6, ki=0.0), dt).run(gyr, acc, mag)
    np.testing.assert_array_equal(off.bias, 0.0)


def test_bias_about_the_vertical_is_unobservable_at_rest_without_magnetometer():
    dt, n = 0.01, 20000
    up = np.array([0.0, 0.0, 9.80665])
    acc = np.tile(up, (n, 1))
    gyr = np.tile([0.01, -0.02, 0.03], (n, 1))
    f = Mahony(MahonyParams(kp=1.0, ki=0.05), dt)
    res = f.run(gyr, acc)
    np.testing.assert_allclose(res.bias[-1, :2], [0.01, -0.02], atol=1e-4)  # tilt axes
    # the vertical component is never corrected: heading drifts at the bias rate
    assert abs(res.bias[-1, 2]) < 1e-6
    body_up = quat_rotate_inverse(res.quat[-1], [0.0, 0.0, 1.0])
    np.testing.assert_allclose(body_up, [0.0, 0.0, 1.0], atol=1e-3)


def test_state_holds_the_bias():
    _, gyr, acc, mag, dt = noisy_imu(seed=7, duration=5.0)
    f = Mahony(MahonyParams(ki=0.1), dt)
    f.run(gyr, acc, mag)
    s = f.get_state()
    assert isinstance(s, MahonyState)
    np.testing.assert_array_equal(s.bias, f.bias)
    s.bias[:] = 99.0  # a copy: the filter is unaffected
    assert (f.bias != 99.0).all()


def test_param_errors():
    with pytest.raises(ValueError, match="kp"):
        MahonyParams(kp=-1.0)
    with pytest.raises(ValueError, match="ki"):
        MahonyParams(ki=math.inf)
