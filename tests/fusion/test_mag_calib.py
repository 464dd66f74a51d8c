"""Online hard-iron calibration of the MEKF (poise.fusion._mag_calib_kernels)."""

from __future__ import annotations

import numpy as np
import pytest

from poise.fusion import _mag_calib_kernels as MC
from poise.fusion.mekf import Mekf, MekfParams, MekfSmoother
from poise.rotation.quaternion import quat_rotate_inverse
from tests.fusion._imu_data import angle_deg, noisy_imu

EARTH = np.array([0.0, 20.0, -40.0])  # µT, ENU (north, down-dipping)


def _samples_on_sphere(rng, n, offset, noise=0.0, axes=None):
    """Body-frame field of random orientations (or turns about ``axes`` only) plus offset."""
    if axes is None:
        v = rng.normal(size=(n, 4))
        q = v / np.linalg.norm(v, axis=1, keepdims=True)
    else:
        ang = rng.uniform(-np.pi, np.pi, n)
        ax = np.asarray(axes, float) / np.linalg.norm(axes)
        q = np.c_[np.cos(ang / 2), np.sin(ang / 2)[:, None] * ax]
    m = quat_rotate_inverse(q, EARTH) + offset
    return m + rng.normal(0, noise, m.shape) if noise else m


def _means(m):
    mc = np.zeros(MC.N_MCAL)
    for x in m:
        MC.block_add(mc, *x)
    mc[MC.RING : MC.RING + MC.NW] = mc[MC.CUR : MC.CUR + MC.NW]
    mc[MC.C_HEAD] = 1
    w = np.empty(MC.NW)
    assert MC.window_means(mc, 1, w)
    return w


def test_sphere_fit_recovers_the_offset_and_radius():
    rng = np.random.default_rng(1)
    b = np.array([7.0, -1.0, 58.0])
    w = _means(_samples_on_sphere(rng, 2000, b))
    bx, by, bz, r, rel, spread, ok = MC.window_fit(w, 0.0, 0.0, 0.0)
    assert ok
    # the ridge (1 % of the mean eigenvalue) pulls towards b0 = 0 by about 1 %
    np.testing.assert_allclose([bx, by, bz], b, rtol=0.02, atol=0.3)
    assert r == pytest.approx(np.linalg.norm(EARTH), rel=0.01)
    assert spread > 0.5
    # with b0 at the truth the fit is exact and the residual vanishes
    bx, by, bz, r, rel, _, ok = MC.window_fit(w, *b)
    np.testing.assert_allclose([bx, by, bz], b, atol=1e-8)
    assert rel < 1e-6  # sqrt of the moments' cancellation error
    assert MC.window_residual(w, 0.0, 0.0, 0.0) > 0.2


def test_an_unexcited_axis_keeps_the_offset_in_use():
    rng = np.random.default_rng(2)
    b = np.array([5.0, 3.0, 10.0])
    m = _samples_on_sphere(rng, 2000, b, noise=0.3, axes=(0, 0, 1))  # turns about z only
    w = _means(m)
    b0 = np.array([0.0, 0.0, -2.0])
    bx, by, bz, *_ = MC.window_fit(w, *b0)
    assert bz == pytest.approx(b0[2], abs=2.5)  # z: not observable, stays near b0 (truth: 10)
    assert bx == pytest.approx(b[0], abs=0.5)  # x, y: observed
    assert by == pytest.approx(b[1], abs=0.5)


def _magnet_run(calibrate, offset, seed=0):
    """Synthetic motion with a board-fixed field offset from 20 s to 60 s of 80 s."""
    q, gyr, acc, mag, dt = noisy_imu(seed=seed, duration=80.0, rate_hz=100.0)
    t = np.arange(len(q)) * dt
    on = (t >= 20.0) & (t < 60.0)
    mag = mag.copy()
    mag[on] += np.asarray(offset)
    f = Mekf(MekfParams(mag_calibration=calibrate), dt=dt)
    res = f.run(gyr, acc, mag)
    return q, res, on, f


def test_a_board_fixed_magnet_is_calibrated_out():
    offset = np.array([12.0, -8.0, 15.0])  # |b| ≈ 21 µT: a magnet at a few cm
    q, on_res, on, f = _magnet_run(True, offset)
    _, off_res, _, _ = _magnet_run(False, offset)
    _, clean, _, _ = _magnet_run(True, np.zeros(3))
    moff = on_res.extra["mag_offset"]
    k = int(np.flatnonzero(on)[-1]) - 100  # late in the magnet phase
    np.testing.assert_allclose(moff[k], offset, atol=1.5)
    assert np.abs(moff[-1]).max() < 1.5  # removed again after the magnet went
    settled = on & (np.arange(len(q)) >= int(np.flatnonzero(on)[0]) + 1500)  # 15 s on
    rms = lambda r, m=on: np.sqrt(np.mean(angle_deg(r.quat, q)[m] ** 2))  # noqa: E731
    # calibrated: once the fit is in, the heading is referenced as without the magnet;
    # rejected, it coasts on the gyro
    assert rms(on_res, settled) <= rms(clean, settled) + 1.0
    assert rms(on_res) < 0.5 * rms(off_res)
    assert on_res.flags["mag_disturbed"][on].mean() < off_res.flags["mag_disturbed"][on].mean()
    np.testing.assert_allclose(f.mag_offset, moff[-1])


def test_no_offset_is_adopted_on_a_clean_field():
    q, gyr, acc, mag, dt = noisy_imu(seed=3, duration=60.0)
    res = Mekf(MekfParams(mag_calibration=True), dt=dt).run(gyr, acc, mag)
    assert np.abs(res.extra["mag_offset"]).max() == 0.0
    ref = Mekf(MekfParams(mag_calibration=False), dt=dt).run(gyr, acc, mag)
    np.testing.assert_array_equal(res.quat, ref.quat)


def test_a_given_offset_is_used_from_the_start_and_handed_over():
    offset = np.array([10.0, 4.0, -6.0])
    q, gyr, acc, mag, dt = noisy_imu(seed=4, duration=30.0)
    mag = mag + offset
    f = Mekf(dt=dt)
    f.set_mag_offset(offset)
    full = f.run(gyr, acc, mag)
    ref = Mekf(dt=dt).run(gyr, acc, mag - offset)
    np.testing.assert_allclose(full.quat, ref.quat, atol=1e-12)
    # two halves with the state handed over equal one run, calibration included
    on = MekfParams(mag_calibration=True)
    g = Mekf(on, dt=dt)
    g.set_mag_offset(offset)
    a = g.run(gyr[:1500], acc[:1500], mag[:1500])
    h = Mekf(on, dt=dt)
    h.set_state(g.get_state())
    b = h.run(gyr[1500:], acc[1500:], mag[1500:])
    g2 = Mekf(on, dt=dt)
    g2.set_mag_offset(offset)
    np.testing.assert_array_equal(np.vstack([a.quat, b.quat]), g2.run(gyr, acc, mag).quat)
    with pytest.raises(ValueError, match="mag offset"):
        f.set_mag_offset([1.0, np.nan, 0.0])
    with pytest.raises(ValueError, match="mag_cal_window"):
        MekfParams(mag_cal_window=1e3)


def test_the_smoother_reports_the_forward_offset():
    offset = np.array([12.0, -8.0, 15.0])
    q, gyr, acc, mag, dt = noisy_imu(seed=0, duration=80.0)
    mag = mag.copy()
    mag[2000:6000] += offset
    on = MekfParams(mag_calibration=True)
    fwd = Mekf(on, dt=dt).run(gyr, acc, mag)
    sm = MekfSmoother(on, dt=dt).run(gyr, acc, mag)
    assert np.abs(fwd.extra["mag_offset"][-1]).max() > 0.0
    np.testing.assert_array_equal(sm.extra["mag_offset"], fwd.extra["mag_offset"])
    assert "mag_offset" not in Mekf(dt=dt).run(gyr, acc).extra
