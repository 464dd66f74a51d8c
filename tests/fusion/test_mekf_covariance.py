"""The MEKF's per-sample attitude covariance: layout, frames, and honesty (NEES).

The honest covariance (``Mekf(covariance=True)``, :mod:`poise.fusion._mekf_consistent`) is
checked where the simulated noise is the filter's model: white gyro, accelerometer and
magnetometer noise of the tuned densities and a constant gyro bias drawn from the filter's
prior (``bias_init``). Mean NEES per axis over seeds, after the first 20 s, at the default
``acc_tau`` = 3 s and at 0.3 s. Measured with more seeds than the tests use (seeds 0–399,
60 s, NEES over 20–60 s): 1.022, 1.023, 1.029 (x, y, z) at 3 s, where the filter's own P
gives 32, 32, 49; seeds 0–199 at 0.3 s: 1.000, 1.052, 0.980 (own P 1.1, 1.2, 1.6). Disjoint
blocks of 40 seeds at 3 s scatter with a standard deviation of 0.15–0.2 (the filter's slow
bias and heading modes give each 60 s run few independent errors), hence the tests' 64.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from poise.fusion.base import FilterResult
from poise.fusion.mekf import Mekf, MekfParams, MekfSmoother, attitude_covariance
from poise.rotation.axis_angle import rotvec_from_quaternion
from poise.rotation.frames import Frame
from poise.rotation.quaternion import quat_conjugate, quat_multiply
from tests.fusion._imu_data import noisy_imu, with_bad_samples

GYR_STD, ACC_STD, MAG_STD = 0.003, 0.05, 0.3  # per sample, rad/s, m/s², µT
FIELD = 49.0  # the synthetic field's norm, µT
BIAS_STD = 0.002  # the gyro bias prior (bias_init), rad/s
SKIP = 2000  # samples (20 s at 100 Hz) of start transient left out of the NEES
N_SEEDS_DEFAULT = 64


def _matched_params(dt, acc_tau):
    """Tuning = the simulated noise: per-sample σ → densities (σ √dt); the magnetometer's as
    the filter defines it (a heading density of white field noise σ_m |m| per axis)."""
    return MekfParams(
        gyr_noise=GYR_STD * np.sqrt(dt),
        gyr_rate_noise=0.0,
        bias_rw=1e-6,
        bias_init=BIAS_STD,
        acc_tau=acc_tau,
        acc_noise=ACC_STD / 9.81 * np.sqrt(dt),
        mag_noise=MAG_STD / FIELD * np.sqrt(dt),
    )


@functools.cache
def _data(seed, duration=60.0):
    bias = np.random.default_rng(1000 + seed).normal(0.0, BIAS_STD, 3)  # from the prior
    return noisy_imu(
        seed=seed, duration=duration, gyr_std=GYR_STD, acc_std=ACC_STD, mag_std=MAG_STD,
        translation=0.0, bias=bias,
    )  # fmt: skip


def _matched(seed, acc_tau=3.0, cls=Mekf, covariance=True):
    """(truth, result, (params, gyr, acc, mag, dt)) of a run whose tuning is the noise."""
    q, gyr, acc, mag, dt = _data(seed)
    p = _matched_params(dt, acc_tau)
    res = cls(p, dt=dt, covariance=covariance).run(gyr, acc, mag)
    return q, res, (p, gyr, acc, mag, dt)


def _own(res):
    """The filter's own P (its state) as a result holding only it."""
    ext = {k: res.extra[k] for k in ("p_diag", "p_att_offdiag")}
    return FilterResult(res.quat, extra=ext)


def _nees_axes(q_true, res):
    """Per-axis NEES e_i² / C_ii (Earth-frame error), after the start transient, shape (3,)."""
    e = rotvec_from_quaternion(quat_multiply(q_true, quat_conjugate(res.quat)))[SKIP:]
    c = attitude_covariance(res)[SKIP:]
    return np.mean(e**2 / np.diagonal(c, axis1=1, axis2=2), axis=0)


@functools.cache
def _nees_over_seeds(acc_tau, n):
    """Mean per-axis NEES over seeds 0..n-1: (honest, the filter's own P), each shape (3,)."""
    honest, own = [], []
    for s in range(n):
        q, res, _ = _matched(s, acc_tau)
        honest.append(_nees_axes(q, res))
        own.append(_nees_axes(q, _own(res)))
    return np.mean(honest, axis=0), np.mean(own, axis=0)


def test_covariance_is_symmetric_positive_definite():
    _, res, _ = _matched(0)
    c = attitude_covariance(res)
    assert c.shape == (len(res.quat), 3, 3)
    np.testing.assert_array_equal(c, np.swapaxes(c, 1, 2))
    assert np.all(np.linalg.eigvalsh(c) > 0)
    a = res.extra["att_cov"]
    np.testing.assert_array_equal(np.diagonal(c, axis1=1, axis2=2), a[:, :3])
    np.testing.assert_array_equal(c[:, 0, 1], a[:, 3])
    # without the request: no honest covariance, and attitude_covariance is the filter's P
    _, own, _ = _matched(0, covariance=False)
    assert "att_cov" not in own.extra
    np.testing.assert_array_equal(
        np.diagonal(attitude_covariance(own), axis1=1, axis2=2), own.extra["p_diag"][:, :3]
    )


def test_mean_nees_is_near_one_at_the_default_low_pass():
    """The issue's demand at the default acc_tau = 3 s, per axis."""
    honest, _ = _nees_over_seeds(3.0, N_SEEDS_DEFAULT)
    assert np.all((honest >= 0.8) & (honest <= 1.25)), honest


def test_the_filters_own_covariance_fails_at_the_default_low_pass():
    """What the honest covariance replaces: the filter's P counts the low-passed (correlated)
    accelerometer as independent measurements, so its NEES is an order of magnitude out."""
    _, own = _nees_over_seeds(3.0, N_SEEDS_DEFAULT)
    assert np.all(own > 10.0), own


def test_mean_nees_is_near_one_with_a_short_low_pass():
    honest, own = _nees_over_seeds(0.3, 20)
    assert np.all((honest >= 0.8) & (honest <= 1.25)), honest
    assert np.all(own < 2.0), own  # short low-pass: the filter's P is close already


def test_estimates_are_bit_identical_with_and_without_the_covariance():
    """Asking for the covariance changes nothing else: q, bias and flags bit for bit (the
    defaults, 9-D and 6-D, bad samples, the smoother), on matched and default runs."""
    q, gyr, acc, mag, dt = noisy_imu(seed=3, duration=20.0)
    gyr, acc, mag = with_bad_samples(np.random.default_rng(3), gyr, acc, mag)
    _, _, (p, mgyr, macc, mmag, mdt) = _matched(0)
    cases = [
        (Mekf, None, dt, gyr, acc, mag), (Mekf, None, dt, gyr, acc, None),
        (MekfSmoother, None, dt, gyr, acc, mag), (Mekf, p, mdt, mgyr, macc, mmag),
        (Mekf, MekfParams(bias_step_k=5.0, stale_max=0.1), dt, gyr, acc, mag),
    ]  # fmt: skip
    for cls, prm, h, g, a, m in cases:
        off = cls(prm, dt=h).run(g, a, m)
        on = cls(prm, dt=h, covariance=True).run(g, a, m)
        np.testing.assert_array_equal(on.quat, off.quat)
        np.testing.assert_array_equal(on.bias, off.bias)
        for k in off.flags:
            np.testing.assert_array_equal(on.flags[k], off.flags[k])
        np.testing.assert_array_equal(on.extra["p_diag"], off.extra["p_diag"])
        assert np.all(np.isfinite(on.extra["att_cov"]))


def test_state_hand_over_carries_the_honest_covariance():
    _, _, (p, gyr, acc, mag, dt) = _matched(1)
    whole = Mekf(p, dt=dt, covariance=True).run(gyr, acc, mag)
    f = Mekf(p, dt=dt, covariance=True)
    first = f.run(gyr[:2500], acc[:2500], mag[:2500])
    g = Mekf(p, dt=dt, covariance=True)
    g.set_state(f.get_state())
    second = g.run(gyr[2500:], acc[2500:], mag[2500:])
    np.testing.assert_array_equal(np.r_[first.quat, second.quat], whole.quat)
    got = np.r_[first.extra["att_cov"], second.extra["att_cov"]]
    # (the covariance's own pass restarts from the handed-over state: rounding-level changes)
    np.testing.assert_allclose(got, whole.extra["att_cov"], rtol=1e-9, atol=1e-15)
    # one sample at a time follows the batch
    h = Mekf(p, dt=dt, covariance=True)
    h.set_state(f.get_state())
    h.update(gyr[2500], acc[2500], mag[2500])
    c = h.get_state().hcov[:256].reshape(16, 16)[:3, :3]
    np.testing.assert_allclose(np.diag(c), second.extra["att_cov"][0, :3], rtol=1e-12)


def test_smoother_covariance_is_below_the_filters():
    for tau in (3.0, 0.3):
        q, fwd, (p, gyr, acc, mag, dt) = _matched(1, tau)
        sm = MekfSmoother(p, dt=dt, covariance=True).run(gyr, acc, mag)
        tf = np.trace(attitude_covariance(fwd), axis1=1, axis2=2)
        ts = np.trace(attitude_covariance(sm), axis1=1, axis2=2)
        assert np.all(ts <= tf * (1 + 1e-9))
        assert np.mean(ts[100:-100]) < 0.8 * np.mean(tf[100:-100])
        np.testing.assert_allclose(ts[-1], tf[-1], rtol=1e-9)
        # its own P, likewise (without the request)
        sm_own = MekfSmoother(p, dt=dt).run(gyr, acc, mag)
        fo = np.trace(attitude_covariance(_own(fwd)), axis1=1, axis2=2)
        so = np.trace(attitude_covariance(sm_own), axis1=1, axis2=2)
        assert np.all(so <= fo * (1 + 1e-9))


def test_covariance_follows_the_output_frame():
    q, gyr, acc, mag, dt = noisy_imu(seed=2, duration=5.0)
    enu = Mekf(dt=dt, covariance=True).run(gyr, acc, mag)
    ned = Mekf(dt=dt, frame=Frame.NED, covariance=True).run(gyr, acc, mag)
    ce, cn = attitude_covariance(enu), attitude_covariance(ned)
    # NED: x North (ENU y), y East (ENU x), z Down (−ENU z)
    np.testing.assert_allclose(cn[:, 0, 0], ce[:, 1, 1])
    np.testing.assert_allclose(cn[:, 1, 1], ce[:, 0, 0])
    np.testing.assert_allclose(cn[:, 2, 2], ce[:, 2, 2])
    np.testing.assert_allclose(cn[:, 0, 2], -ce[:, 1, 2])


def test_a_result_without_covariance_is_refused():
    with pytest.raises(ValueError, match="no MEKF covariance"):
        attitude_covariance(FilterResult(np.tile([1.0, 0, 0, 0], (3, 1))))
