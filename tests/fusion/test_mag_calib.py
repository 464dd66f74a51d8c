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
    bx, by, bz, r, rel, spread, ok, *inv = MC.window_fit(w, 0.0, 0.0, 0.0)
    assert ok
    # the ridge (1 % of the mean eigenvalue), solved three times each towards the previous
    # solution, leaves ~1e-6 of the way to b0 = 0
    np.testing.assert_allclose([bx, by, bz], b, rtol=1e-4, atol=1e-3)
    # (C + εI)⁻¹: times C + εI it is the identity
    ux, uy, uz, cxx, cxy, cxz, cyy, cyz, czz, *_ = MC._central(w)
    eps = MC.RIDGE * (cxx + cyy + czz) / 3
    a = np.array([[cxx, cxy, cxz], [cxy, cyy, cyz], [cxz, cyz, czz]]) + eps * np.eye(3)
    i00, i01, i02, i11, i12, i22 = inv
    ai = np.array([[i00, i01, i02], [i01, i11, i12], [i02, i12, i22]])
    np.testing.assert_allclose(a @ ai, np.eye(3), atol=1e-9)
    assert r == pytest.approx(np.linalg.norm(EARTH), rel=0.01)
    assert spread > 0.5
    # with b0 at the truth the fit is exact and the residual vanishes
    bx, by, bz, r, rel, _, ok, *_ = MC.window_fit(w, *b)
    np.testing.assert_allclose([bx, by, bz], b, atol=1e-8)
    assert rel < 1e-6  # sqrt of the moments' cancellation error
    assert MC.window_residual(w, 0.0, 0.0, 0.0) > 0.2


def test_an_unexcited_axis_keeps_the_offset_in_use():
    rng = np.random.default_rng(2)
    b = np.array([5.0, 3.0, 10.0])
    m = _samples_on_sphere(rng, 2000, b, noise=0.3, axes=(0, 0, 1))  # turns about z only
    w = _means(m)
    b0 = np.array([0.0, 0.0, -2.0])
    bx, by, bz, r, rel, spread, ok, *_ = MC.window_fit(w, *b0)
    # z: not observable (the truth is 10); the plain least squares puts it where the noise
    # says, the ridge keeps it near b0, and the spread flags the fit below the default gate
    ux, uy, uz, cxx, cxy, cxz, cyy, cyz, czz, _, cx, cy, cz, _ = MC._central(w)
    ls = np.linalg.solve([[cxx, cxy, cxz], [cxy, cyy, cyz], [cxz, cyz, czz]], [cx, cy, cz]) / 2
    assert abs(ls[2] - b[2]) > 20.0
    assert abs(bz - b0[2]) < 0.25 * abs(ls[2] - b0[2])
    assert spread < MekfParams().mag_cal_min_spread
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


def test_an_offset_there_from_the_first_sample_is_calibrated_out():
    """An uncalibrated magnetometer: the offset is in every sample, so the field norm the MEKF
    learns at the start is no field norm; the fit is judged by the geomagnetic range until
    an offset explains the field (mc[C_REF_OK])."""
    q, gyr, acc, mag, dt = noisy_imu(seed=0, duration=80.0, rate_hz=100.0)
    offset = np.array([12.0, -8.0, 15.0])
    on = Mekf(MekfParams(), dt=dt).run(gyr, acc, mag + offset)
    off = Mekf(MekfParams(mag_calibration=False), dt=dt).run(gyr, acc, mag + offset)
    clean = Mekf(MekfParams(), dt=dt).run(gyr, acc, mag)
    np.testing.assert_allclose(on.extra["mag_offset"][-1], offset, atol=1.0)
    assert np.flatnonzero(np.abs(on.extra["mag_offset"][:, 0]) > 1.0)[0] * dt < 10.0
    late = np.arange(len(q)) >= int(40 / dt)
    rms = lambda r: np.sqrt(np.mean(angle_deg(r.quat, q)[late] ** 2))  # noqa: E731
    assert rms(on) <= rms(clean) + 1.0
    assert rms(on) < 0.5 * rms(off)
    assert on.flags["mag_disturbed"].mean() < 0.2 < 0.5 < off.flags["mag_disturbed"].mean()
    # a given offset is trusted from the start: nothing to learn
    f = Mekf(MekfParams(), dt=dt)
    f.set_mag_offset(offset)
    given = f.run(gyr, acc, mag + offset)
    assert rms(given) <= rms(clean) + 0.5


def test_a_board_fixed_magnet_is_calibrated_out():
    offset = np.array([12.0, -8.0, 15.0])  # |b| ≈ 21 µT: a magnet at a few cm
    q, on_res, on, f = _magnet_run(True, offset)
    _, off_res, _, _ = _magnet_run(False, offset)
    _, clean, _, _ = _magnet_run(True, np.zeros(3))
    moff = on_res.extra["mag_offset"]
    k = int(np.flatnonzero(on)[-1]) - 100  # late in the magnet phase
    np.testing.assert_allclose(moff[k], offset, atol=1.5)
    assert np.abs(moff[-1]).max() < 1.5  # removed again after the magnet went
    settled = on & (np.arange(len(q)) >= int(np.flatnonzero(on)[0]) + 2500)  # 25 s on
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
    # (with the calibration on, the kernel runs as compiled with the protections, whose
    # fast-math rounding may differ by ~1e-15)
    np.testing.assert_allclose(res.quat, ref.quat, rtol=0, atol=1e-12)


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
    assert np.abs(fwd.extra["mag_offset"][4000]).max() > 0.0
    np.testing.assert_array_equal(sm.extra["mag_offset"], fwd.extra["mag_offset"])
    assert "mag_offset" not in Mekf(dt=dt).run(gyr, acc).extra


def test_the_offset_held_before_a_magnet_comes_back_when_it_goes():
    offset = np.array([12.0, -8.0, 15.0])
    q, res, on, f = _magnet_run(True, offset)
    moff = res.extra["mag_offset"]
    gone = int(np.flatnonzero(on)[-1]) + 1
    # back to the offset in use before (zero, trusted) exactly, within seconds of turning,
    # instead of a new fit a few tenths of a µT off; its covariance is the trusted zero
    back = np.flatnonzero(np.all(moff[gone:] == 0.0, axis=1))
    assert len(back) and back[0] < 800
    assert np.all(moff[gone + back[0] :] == 0.0)
    np.testing.assert_array_equal(f._state.mag_cal[MC.C_COV : MC.C_COV + 6], 0.0)
    assert np.all(f._state.mag_cal[MC.C_PCOV : MC.C_PCOV + 6][[0, 3, 5]] > 0.0)


def test_the_offset_error_seen_in_the_heading():
    from poise.fusion._mekf_mag import mag_offset_heading_var
    from poise.rotation.dcm import matrix_from_quaternion

    rng = np.random.default_rng(5)
    v = rng.normal(size=4)
    rot = matrix_from_quaternion(v / np.linalg.norm(v))
    m = rng.normal(size=3) * 30.0

    def heading(b):
        e = rot @ (m - b)
        return np.arctan2(e[0], e[1])

    e = rot @ m
    hh = np.hypot(e[0], e[1])
    jac = np.array([(heading(d * 1e-6) - heading(-d * 1e-6)) / 2e-6 for d in np.eye(3)])
    a = rng.normal(size=(3, 3))
    cov = a @ a.T
    got = mag_offset_heading_var(
        cov[0, 0], cov[0, 1], cov[0, 2], cov[1, 1], cov[1, 2], cov[2, 2],
        *rot[0], *rot[1], e[0], e[1], hh,
    )  # fmt: skip
    assert got == pytest.approx(jac @ cov @ jac, rel=1e-6)


def test_an_uncertain_fit_is_trusted_less_in_the_heading():
    """With the fit's covariance in the heading update (``mag_cal_corr_time``) the first fits
    after a magnet appears, a few µT off (soft iron, little turning), turn the heading less
    than when taken as exact (the synthetic suite's attached magnet, one seed)."""
    from poise.fusion.synthetic import make_trial

    tr = make_trial("attached_magnet", 7)
    err = {}
    for tc in (0.0, 50.0):
        p = MekfParams(mag_calibration=True, mag_cal_corr_time=tc)
        r = Mekf(p, dt=1.0 / tr.rate_hz).run(tr.gyr, tr.acc, tr.mag)
        err[tc] = np.sqrt(np.mean(angle_deg(r.quat, tr.quat_ref)[tr.movement] ** 2))
    assert err[50.0] < 0.7 * err[0.0]


def test_a_small_magnet_the_norm_test_misses_is_rejected():
    """A 7 µT board magnet (the synthetic suite's attached magnet, seed 1) moves the norm by
    less than ``mag_norm_th`` and is too little turned to be fitted; tested against the
    offset in use on each second of turning, the field is rejected instead of used."""
    from poise.fusion.synthetic import make_trial

    tr = make_trial("attached_magnet", 1)
    t = np.arange(len(tr.gyr)) / tr.rate_hz
    on = (t > tr.meta["present_s"][0] + 2.0) & (t < tr.meta["present_s"][1])
    out = {}
    for th in (0.05, np.inf):
        p = MekfParams(mag_calibration=True, mag_cal_reject_th=th)
        r = Mekf(p, dt=1.0 / tr.rate_hz).run(tr.gyr, tr.acc, tr.mag)
        err = np.sqrt(np.mean(angle_deg(r.quat, tr.quat_ref)[tr.movement] ** 2))
        out[th] = (err, r.flags["mag_disturbed"][on].mean())
    assert out[0.05][1] > out[np.inf][1] + 0.3
    assert out[0.05][0] < 0.7 * out[np.inf][0]
    with pytest.raises(ValueError, match="mag_cal_reject_th"):
        MekfParams(mag_cal_reject_th=0.0)


def test_the_rejection_holds_through_a_short_rest_only():
    """Set while turning near a small board magnet, the rejection outlasts a rest by
    ``mag_cal_reject_hold`` s, then the norm and dip tests alone decide again."""
    from poise.fusion.synthetic import make_trial

    tr = make_trial("attached_magnet", 1)
    dt = 1.0 / tr.rate_hz
    p = MekfParams(mag_calibration=True)
    r = Mekf(p, dt=dt).run(tr.gyr, tr.acc, tr.mag)
    t = np.arange(len(tr.gyr)) * dt
    turning = np.linalg.norm(tr.gyr, axis=1) > 0.5
    cand = np.flatnonzero(r.flags["mag_disturbed"] & turning & (t < tr.meta["present_s"][1]))
    for k in cand[::-20]:  # the last turning sample rejected by the test, the magnet on
        g = Mekf(p, dt=dt)
        g.run(tr.gyr[: k + 1], tr.acc[: k + 1], tr.mag[: k + 1])
        if g._state.mag_cal[MC.C_SUSPECT] == 1.0:
            break
    assert g._state.mag_cal[MC.C_SUSPECT] == 1.0
    n = int(6.0 * tr.rate_hz)  # 6 s still, the last sample's readings
    rest = g.run(
        np.zeros((n, 3)) + g.bias,
        np.repeat(tr.acc[k : k + 1], n, 0),
        np.repeat(tr.mag[k : k + 1], n, 0),
    )
    t = np.arange(n) * dt
    assert rest.flags["mag_disturbed"][t < 2.9].all()
    assert g._state.mag_cal[MC.C_SUSPECT] == 0.0
