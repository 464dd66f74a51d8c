"""Tests of Madgwick's gradient-descent filter: the hand-derived gradient against finite
differences and complex-step derivatives of the objective, the factor-of-2 slip of the common
ports, the kernel against the NumPy reference sample by sample, and ahrs.filters.Madgwick
(NWU) to rounding."""

from __future__ import annotations

import math

import numpy as np
import pytest

from poise.fusion.madgwick import Madgwick, MadgwickParams, MadgwickState, madgwick_gradient
from poise.rotation.frames import Frame, convert_orientation
from poise.rotation.quaternion import quat_rotate_inverse
from tests.conftest import random_unit_quaternions
from tests.fusion._imu_data import (
    align_sign,
    angle_deg,
    irregular_periods,
    noisy_imu,
    with_bad_samples,
    with_dropouts,
)
from tests.fusion._reference_ahrs import BITS, Reference, madgwick_objective, objective_gradient

FLAGS = ("invalid_gyr", "invalid_acc", "invalid_mag", "acc_rejected", "gap")


def half_sq_norm(q, d, s):
    f = madgwick_objective(q, d, s)
    return 0.5 * float(f @ f)


def fd_gradient(q, d, s, h=1e-6):
    g = np.empty(4)
    for i in range(4):
        e = np.zeros(4)
        e[i] = h
        g[i] = (half_sq_norm(q + e, d, s) - half_sq_norm(q - e, d, s)) / (2 * h)
    return g


def test_gradient_matches_finite_differences_and_complex_step(rng):
    qs = random_unit_quaternions(rng, 20)
    for q in qs:
        d = rng.normal(size=3)
        s = rng.normal(size=3)
        g = madgwick_gradient(q, d, s)
        np.testing.assert_allclose(g, fd_gradient(q, d, s), rtol=0, atol=1e-7)
        np.testing.assert_allclose(g, objective_gradient(q, d, s), rtol=0, atol=1e-13)
    # batch form
    d, s = rng.normal(size=(20, 3)), rng.normal(size=(20, 3))
    gb = madgwick_gradient(qs, d, s)
    for i in range(20):
        np.testing.assert_allclose(gb[i], madgwick_gradient(qs[i], d[i], s[i]), atol=1e-15)


def tangential(q, g):
    return g - (g @ q) * q


def test_the_factor_of_two_slip_of_common_ports(rng):
    # ports write the field objective as 2b_x(½ − y² − z²) + 2b_z(xz − wy) − m_x, … but set the
    # variable "_2bx" to √(h_x² + h_y²) = b_x itself (and "_2bz" to h_z = b_z): the reference
    # they use is d/2
    for q in random_unit_quaternions(rng, 10):
        dip = rng.uniform(-1.3, 1.3)
        d = np.array([math.cos(dip), 0.0, -math.sin(dip)])  # (b_x, 0, b_z), eq. 46, x north
        s = quat_rotate_inverse(q, d)  # the exact unit measurement at attitude q
        # the true reference: zero residual and zero gradient at the true attitude
        assert np.abs(madgwick_objective(q, d, s)).max() < 1e-15
        assert np.abs(madgwick_gradient(q, d, s)).max() < 1e-14
        # the ported reference d/2: residual −s/2 at the true attitude …
        np.testing.assert_allclose(madgwick_objective(q, d / 2, s), -s / 2, atol=1e-15)
        # … and away from it the attitude-changing (tangential) part of its gradient is half
        # the true objective's; the finite-difference gradient of the true objective matches
        # poise's gradient, not the ported one
        q_off = q + 0.05 * rng.normal(size=4)
        q_off /= np.linalg.norm(q_off)
        g_fd = fd_gradient(q_off, d, s)
        g_true = madgwick_gradient(q_off, d, s)
        g_port = madgwick_gradient(q_off, d / 2, s)
        np.testing.assert_allclose(g_true, g_fd, rtol=0, atol=1e-7)
        assert np.abs(g_port - g_fd).max() > 1e-3
        np.testing.assert_allclose(
            tangential(q_off, g_port), 0.5 * tangential(q_off, g_true), rtol=0, atol=1e-12
        )


@pytest.mark.parametrize("timed", [False, True], ids=["fixed-dt", "periods-gaps-dropouts"])
@pytest.mark.parametrize("use_mag", [False, True])
@pytest.mark.parametrize("acc_reject", [math.inf, 2.0])
def test_kernel_matches_numpy_reference_sample_by_sample(rng, use_mag, acc_reject, timed):
    _, gyr, acc, mag, dt = noisy_imu(seed=8, duration=8.0)
    gyr, acc, mag = with_bad_samples(rng, gyr, acc, mag)
    m = mag if use_mag else None
    d, timing = None, {}
    if timed:  # jittered periods, gaps (flag "gap"), a short and a long gyro dropout
        d = irregular_periods(rng, len(gyr), dt, gaps=((300, 12.0), (500, 80.0), (600, 3.5)))
        gyr = with_dropouts(gyr, runs=((200, 4), (400, 30)))
        timing = {"max_gap": 4 * dt, "gyr_hold_max": 0.08}
    p = MadgwickParams(beta=0.1, mag_weight=0.7, acc_reject=acc_reject)
    res = Madgwick(p, dt, **timing).run(gyr, acc, m, dt=d)
    ref = Reference("madgwick", dt, max_gap=timing.get("max_gap"),
                    hold_max=timing.get("gyr_hold_max", 0.1), beta=0.1, mag_weight=0.7,
                    acc_max=p.acc_max, acc_reject=acc_reject)  # fmt: skip
    q_ref, f_ref = ref.run(gyr, acc, m, d)
    np.testing.assert_allclose(align_sign(res.quat, q_ref), q_ref, rtol=0, atol=1e-12)
    for name in FLAGS:
        np.testing.assert_array_equal(res.flags[name], (f_ref & BITS[name]) != 0, err_msg=name)
    if timed:
        np.testing.assert_array_equal(np.flatnonzero(res.flags["gap"]), [300, 500])
    assert res.bias is None


@pytest.mark.parametrize("use_mag", [False, True])
def test_matches_ahrs_madgwick_sample_by_sample(use_mag):
    ahrs_filters = pytest.importorskip("ahrs.filters")
    _, gyr, acc, mag, dt = noisy_imu(seed=9, duration=4.0)
    beta = 0.041
    m = mag if use_mag else None
    f = Madgwick(MadgwickParams(beta=beta), dt)
    f.run(gyr[:1], acc[:1], None if m is None else m[:1])  # initialises from sample 0
    q = convert_orientation(f.quat, Frame.ENU, Frame.NWU)  # ahrs' Madgwick is x north (NWU)
    ours = f.run(gyr[1:], acc[1:], None if m is None else m[1:]).quat
    am = ahrs_filters.Madgwick(frequency=1 / dt, gain=beta)
    theirs = []
    for k in range(1, len(gyr)):
        q = am.updateIMU(q, gyr[k], acc[k]) if m is None else am.updateMARG(q, gyr[k], acc[k], m[k])
        theirs.append(q)
    theirs = convert_orientation(np.array(theirs), Frame.NWU, Frame.ENU)
    np.testing.assert_allclose(align_sign(ours, theirs), theirs, rtol=0, atol=1e-12)


def test_gradient_step_turns_at_most_two_beta():
    # the normalised gradient gives a correction rate of 2β |∇_t| / |∇| ≤ 2β rad/s, with ∇_t
    # the gradient's tangential (attitude-changing) part; its radial part only rescales
    dt, beta, n = 0.01, 0.05, 100
    acc = np.tile([0.0, 0.0, 9.80665], (n, 1))
    f = Madgwick(MadgwickParams(beta=beta), dt)
    e0 = math.radians(60)
    f.set_state(MadgwickState(quat=np.array([math.cos(e0 / 2), math.sin(e0 / 2), 0, 0]),
                              initialised=True))  # fmt: skip
    q = f.run(np.zeros((n, 3)), acc).quat
    err = np.radians(angle_deg(q, np.array([1.0, 0, 0, 0])))
    rate = -np.diff(err) / dt
    g = madgwick_gradient(q[:-1], np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]))
    gt = g - np.sum(g * q[:-1], axis=1, keepdims=True) * q[:-1]
    want = 2 * beta * np.linalg.norm(gt, axis=1) / np.linalg.norm(g, axis=1)
    np.testing.assert_allclose(rate, want, rtol=2e-3)
    assert (rate < 2 * beta).all() and (rate > 0.5 * beta).all()


def test_param_errors():
    with pytest.raises(ValueError, match="beta"):
        MadgwickParams(beta=-0.1)
    with pytest.raises(ValueError, match="mag_weight"):
        MadgwickParams(mag_weight=math.nan)
