"""Tests of the quaternion complementary filter: the numba kernel against the NumPy reference
sample by sample, the time constants (closed-form decay and steady state), and the
separation of tilt and heading corrections."""

from __future__ import annotations

import math

import numpy as np
import pytest

from poise.fusion.complementary3d import (
    Complementary3D,
    ComplementaryParams,
    ComplementaryState,
    correction_fraction,
)
from poise.rotation.euler import euler_from_quaternion, quaternion_from_euler
from tests.fusion._imu_data import (
    align_sign,
    inclination_deg,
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
    _, gyr, acc, mag, dt = noisy_imu(seed=3, duration=8.0)
    gyr, acc, mag = with_bad_samples(rng, gyr, acc, mag)
    m = mag if use_mag else None
    d, timing = None, {}
    if timed:  # jittered periods, gaps (flag "gap"), a short and a long gyro dropout
        d = irregular_periods(rng, len(gyr), dt, gaps=((300, 12.0), (500, 80.0), (600, 3.5)))
        gyr = with_dropouts(gyr, runs=((200, 4), (400, 30)))
        timing = {"max_gap": 4 * dt, "gyr_hold_max": 0.08}
    p = ComplementaryParams(tau_acc=0.7, tau_mag=2.0, acc_reject=acc_reject)
    res = Complementary3D(p, dt, **timing).run(gyr, acc, m, dt=d)
    ref = Reference("complementary", dt, max_gap=timing.get("max_gap"),
                    hold_max=timing.get("gyr_hold_max", 0.1), tau_acc=0.7, tau_mag=2.0,
                    acc_max=p.acc_max, acc_reject=acc_reject)  # fmt: skip
    q_ref, f_ref = ref.run(gyr, acc, m, d)
    np.testing.assert_allclose(align_sign(res.quat, q_ref), q_ref, rtol=0, atol=1e-12)
    for name in FLAGS:
        np.testing.assert_array_equal(res.flags[name], (f_ref & BITS[name]) != 0, err_msg=name)
    if timed:
        np.testing.assert_array_equal(np.flatnonzero(res.flags["gap"]), [300, 500])
    assert res.bias is None


def test_correction_fraction_is_the_1d_gain_relation():
    dt = 0.01
    assert correction_fraction(3.0, dt) == pytest.approx(1 - 3.0 / 3.01, rel=1e-13)  # 1 - c
    assert correction_fraction(math.inf, dt) == 0.0
    assert correction_fraction(0.0, dt) == 1.0


def rest(n, q, mag_ref=(0.0, 20.0, -40.0)):
    from poise.rotation.quaternion import quat_rotate_inverse

    mag_ref = np.asarray(mag_ref)
    acc = np.tile(quat_rotate_inverse(q, [0.0, 0.0, 9.80665]), (n, 1))
    mag = np.tile(quat_rotate_inverse(q, mag_ref), (n, 1))
    return acc, mag


def test_tilt_error_decays_with_the_time_constant():
    # start 10° off in roll at rest, gyro silent: e_k = (1 − k_a)^k e_0 exactly (one axis)
    dt, tau, n = 0.01, 0.5, 300
    truth = np.array([1.0, 0.0, 0.0, 0.0])
    acc, _ = rest(n, truth)
    f = Complementary3D(ComplementaryParams(tau_acc=tau), dt)
    e0 = math.radians(10.0)
    f.set_state(ComplementaryState(quat=np.array([math.cos(e0 / 2), math.sin(e0 / 2), 0, 0]),
                                   initialised=True))  # fmt: skip
    q = f.run(np.zeros((n, 3)), acc).quat
    roll = euler_from_quaternion(q, "ZYX")[:, 2]
    k = np.arange(1, n + 1)
    np.testing.assert_allclose(roll, e0 * (tau / (tau + dt)) ** k, rtol=1e-9, atol=1e-13)
    # after one time constant the error is about e^-1 of the start
    assert roll[int(tau / dt) - 1] / e0 == pytest.approx(math.exp(-1), rel=0.01)


def test_steady_tilt_error_from_a_gyro_bias_is_tau_times_bias():
    dt, tau, b, n = 0.01, 0.4, 0.02, 3000
    acc, _ = rest(n, np.array([1.0, 0.0, 0.0, 0.0]))
    gyr = np.tile([b, 0.0, 0.0], (n, 1))
    q = Complementary3D(ComplementaryParams(tau_acc=tau), dt).run(gyr, acc).quat
    roll = euler_from_quaternion(q, "ZYX")[-1, 2]
    c = tau / (tau + dt)
    assert roll == pytest.approx(c * b * dt / (1 - c), rel=1e-6)  # = τ b, as in 1-D (3.39)
    assert roll == pytest.approx(tau * b, rel=1e-6)


def test_tilt_correction_keeps_heading_and_heading_correction_keeps_tilt():
    dt = 0.01
    truth = quaternion_from_euler(np.array([0.7, -0.2, 0.3]), "ZYX")
    acc, mag = rest(1, truth)
    # a tilt error only: one correction leaves the ZYX yaw's heading of the body x axis alone
    off = quaternion_from_euler(np.array([0.7, -0.1, 0.45]), "ZYX")
    f = Complementary3D(ComplementaryParams(tau_acc=0.2, tau_mag=math.inf), dt)
    f.set_state(ComplementaryState(quat=off, initialised=True, heading_initialised=True))
    q1 = f.update(np.zeros(3), acc[0])
    ang_before = inclination_deg(off[None], truth[None])[0]
    ang_after = inclination_deg(q1[None], truth[None])[0]
    assert ang_after == pytest.approx(ang_before * (1 - dt / 0.21), rel=1e-3)
    # a heading error only: the magnetometer correction turns about up, tilt unchanged
    off = quaternion_from_euler(np.array([1.2, -0.2, 0.3]), "ZYX")
    f = Complementary3D(ComplementaryParams(tau_acc=math.inf, tau_mag=0.5), dt)
    f.set_state(ComplementaryState(quat=off, initialised=True, heading_initialised=True))
    q2 = f.update(np.zeros(3), acc[0], mag[0])
    e2 = euler_from_quaternion(q2[None], "ZYX")[0]
    np.testing.assert_allclose(e2[1:], [-0.2, 0.3], atol=1e-12)
    assert e2[0] == pytest.approx(1.2 - (1.2 - 0.7) * dt / 0.51, abs=1e-9)


def test_the_field_dip_does_not_tilt_the_estimate():
    # a steep, disturbed field (vertical part changes) must not move roll and pitch
    dt, n = 0.01, 500
    truth = quaternion_from_euler(np.array([0.3, 0.1, -0.2]), "ZYX")
    acc, mag = rest(n, truth)
    _, mag2 = rest(n, truth, mag_ref=(0.0, 20.0, -80.0))
    a = Complementary3D(ComplementaryParams(tau_mag=0.3), dt).run(np.zeros((n, 3)), acc, mag)
    b = Complementary3D(ComplementaryParams(tau_mag=0.3), dt).run(np.zeros((n, 3)), acc, mag2)
    np.testing.assert_allclose(align_sign(b.quat, a.quat), a.quat, atol=1e-12)


def test_tau_inf_switches_corrections_off():
    _, gyr, acc, mag, dt = noisy_imu(seed=2, duration=2.0)
    p = ComplementaryParams(tau_acc=math.inf, tau_mag=math.inf)
    f = Complementary3D(p, dt)
    q = f.run(gyr, acc, mag).quat
    # pure gyro integration after the first (initialising) sample
    g = Complementary3D(p, dt)
    g.run(gyr[:1], acc[:1], mag[:1])
    np.testing.assert_allclose(g.run(gyr[1:], np.full_like(acc[1:], np.nan)).quat, q[1:],
                               atol=1e-13)  # fmt: skip


def test_param_errors():
    with pytest.raises(ValueError, match="tau_acc"):
        ComplementaryParams(tau_acc=-1.0)
    with pytest.raises(ValueError, match="acc_reject"):
        ComplementaryParams(acc_reject=float("nan"))
