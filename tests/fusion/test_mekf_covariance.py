"""The MEKF's per-sample attitude covariance: layout, frames, and honesty (NEES)."""

from __future__ import annotations

import numpy as np
import pytest

from poise.fusion.base import FilterResult
from poise.fusion.mekf import Mekf, MekfParams, MekfSmoother, attitude_covariance
from poise.rotation.axis_angle import rotvec_from_quaternion
from poise.rotation.frames import Frame
from poise.rotation.quaternion import quat_conjugate, quat_multiply
from tests.fusion._imu_data import noisy_imu

GYR_STD, ACC_STD, MAG_STD = 0.003, 0.05, 0.3  # per sample, rad/s, m/s², µT


def _matched(seed, acc_tau=0.3):
    """A run whose tuning is the simulated noise (white, per-sample σ → densities)."""
    q, gyr, acc, mag, dt = noisy_imu(
        seed=seed, duration=60.0, gyr_std=GYR_STD, acc_std=ACC_STD, mag_std=MAG_STD,
        translation=0.0,
    )  # fmt: skip
    h_field = 49.0 * np.cos(1.15)  # horizontal part of the synthetic field, µT
    p = MekfParams(
        gyr_noise=GYR_STD * np.sqrt(dt),
        gyr_rate_noise=0.0,
        bias_rw=1e-6,
        acc_tau=acc_tau,
        acc_noise=ACC_STD / 9.81 * np.sqrt(dt),
        mag_noise=MAG_STD / h_field * np.sqrt(dt),
    )
    return q, Mekf(p, dt=dt).run(gyr, acc, mag), (p, gyr, acc, mag, dt)


def _nees(q_true, res):
    e = rotvec_from_quaternion(quat_multiply(q_true, quat_conjugate(res.quat)))
    c = attitude_covariance(res)
    x = np.linalg.solve(c, e[..., None])[..., 0]
    return np.sum(e * x, axis=1) / 3.0  # per degree of freedom


def test_covariance_is_symmetric_positive_definite_and_matches_p_diag():
    _, res, _ = _matched(0)
    c = attitude_covariance(res)
    assert c.shape == (len(res.quat), 3, 3)
    np.testing.assert_array_equal(c, np.swapaxes(c, 1, 2))
    assert np.all(np.linalg.eigvalsh(c) > 0)
    np.testing.assert_array_equal(np.diagonal(c, axis1=1, axis2=2), res.extra["p_diag"][:, :3])


def test_mean_nees_is_near_one_where_the_noise_matches_the_model():
    """Honest covariance: with white noise of the tuned densities, mean NEES per axis within
    [0.8, 1.25] over seeds (after the first 20 s of convergence). The measured value at the
    default 3 s accelerometer low-pass is far above (its lag is not in the model) — see the
    issue notes; this pins the consistent case."""
    v = [_nees(q, res)[2000:].mean() for q, res, _ in (_matched(s) for s in range(3))]
    assert 0.8 <= np.mean(v) <= 1.25, v


def test_smoother_covariance_is_below_the_filters():
    q, fwd, (p, gyr, acc, mag, dt) = _matched(1)
    sm = MekfSmoother(p, dt=dt).run(gyr, acc, mag)
    tf = np.trace(attitude_covariance(fwd), axis1=1, axis2=2)
    ts = np.trace(attitude_covariance(sm), axis1=1, axis2=2)
    assert np.all(ts <= tf * (1 + 1e-9))
    assert np.mean(ts[100:-100]) < 0.8 * np.mean(tf[100:-100])
    np.testing.assert_allclose(ts[-1], tf[-1], rtol=1e-9)


def test_covariance_follows_the_output_frame():
    q, gyr, acc, mag, dt = noisy_imu(seed=2, duration=5.0)
    enu = Mekf(dt=dt).run(gyr, acc, mag)
    ned = Mekf(dt=dt, frame=Frame.NED).run(gyr, acc, mag)
    ce, cn = attitude_covariance(enu), attitude_covariance(ned)
    # NED: x North (ENU y), y East (ENU x), z Down (−ENU z)
    np.testing.assert_allclose(cn[:, 0, 0], ce[:, 1, 1])
    np.testing.assert_allclose(cn[:, 1, 1], ce[:, 0, 0])
    np.testing.assert_allclose(cn[:, 2, 2], ce[:, 2, 2])
    np.testing.assert_allclose(cn[:, 0, 2], -ce[:, 1, 2])


def test_a_result_without_covariance_is_refused():
    with pytest.raises(ValueError, match="no MEKF covariance"):
        attitude_covariance(FilterResult(np.tile([1.0, 0, 0, 0], (3, 1))))
