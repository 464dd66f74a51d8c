"""Tests of the MEKF (``mekf``) and its RTS smoother (``mekf-smooth``)."""

from __future__ import annotations

import dataclasses
import math
import warnings
from functools import cache

import numpy as np
import pytest
from scipy.signal import butter

from poise.errors import InputShapeError, UnitsWarning
from poise.fusion import _mekf_kernels as K
from poise.fusion.mekf import Mekf, MekfParams, MekfSmoother, MekfState
from poise.fusion.metrics import broad_rmse, error_angles
from poise.fusion.registry import available_filters, get_filter
from poise.measure.vector_pair import attitude_from_accel_mag
from poise.rotation.frames import Frame, convert_orientation
from poise.rotation.quaternion import quat_rotate, quat_rotate_inverse
from poise.sensors.imu import simulate_imu
from poise.sensors.motion import MotionSpec, motion_from_synthetic
from poise.sensors.presets import consumer_mems_imu
from tests.conftest import BROAD_DIR
from tests.fusion._imu_data import irregular_periods, with_dropouts
from tests.fusion.mekf_reference import ReferenceMekf

DT = 0.01
BIAS = np.radians([0.5, -0.4, 0.3])  # rad/s, added to the simulated gyro


def _deg(x: float) -> float:
    return math.degrees(x)


@cache
def _recording(duration: float = 60.0, translation: float = 0.02, rest: float = 5.0, seed: int = 1):
    """(gyr, acc, mag, q_true, declination): ``rest`` s still, then synthetic motion.

    A consumer MEMS IMU model without fixed calibration errors (noise, drift, quantisation),
    plus a constant gyro bias :data:`BIAS`.
    """
    spec = MotionSpec(duration=duration, rate_hz=1.0 / DT, translation_amplitude=translation)
    imu = consumer_mems_imu(with_errors=False, gyro_range_deg_s=2000, accel_range_g=16)
    r = simulate_imu(motion_from_synthetic(spec, seed=seed), imu, seed=seed + 100)
    n_rest = int(round(rest / DT))
    rng = np.random.default_rng(seed)
    q0 = r.q_true[0]
    acc0 = quat_rotate_inverse(q0, [0.0, 0.0, 9.80665])
    mag0 = r.mag_true[0]
    gyr_r = rng.normal(0.0, 1e-3, (n_rest, 3))
    acc_r = acc0 + rng.normal(0.0, 0.02, (n_rest, 3))
    mag_r = mag0 + rng.normal(0.0, 0.3, (n_rest, 3))
    gyr = np.vstack([gyr_r, r.gyr]) + BIAS
    acc = np.vstack([acc_r, r.acc])
    mag = np.vstack([mag_r, r.mag])
    q = np.vstack([np.tile(q0, (n_rest, 1)), r.q_true])
    return gyr, acc, mag, q, imu.declination


def _params(**kw: float) -> MekfParams:
    return MekfParams(declination=_recording()[4], **kw)


# ------------------------------------------------------------------------------- parameters
def test_params_layout_matches_the_kernel_indices():
    names = [f.name for f in dataclasses.fields(MekfParams)]
    assert [getattr(K, n.upper()) for n in names] == list(range(K.N_PRM))
    assert np.array_equal(MekfParams().packed()[K.ACC_TAU], 3.0)


@pytest.mark.parametrize(
    ("field", "value"),
    [("gyr_noise", 0.0), ("acc_tau", -1.0), ("mag_noise", math.nan), ("declination", math.inf)],
)
def test_params_reject_bad_values(field, value):
    with pytest.raises(ValueError, match=field):
        MekfParams(**{field: value})


def test_registered_under_both_names():
    assert {"mekf", "mekf-smooth"} <= set(available_filters())
    assert get_filter("mekf") is Mekf
    assert get_filter("mekf-smooth") is MekfSmoother


def test_butterworth_coefficients_match_scipy():
    tau, dt = 3.0, 0.0035
    b0, b1, a1, a2 = K.butter2_coefficients(tau, dt)
    bb, aa = butter(2, math.sqrt(2) / (2 * math.pi * tau), fs=1 / dt)
    np.testing.assert_allclose([b0, b1, b0], bb / aa[0], rtol=1e-9)
    np.testing.assert_allclose([1.0, a1, a2], aa / aa[0], rtol=1e-12)


# ------------------------------------------------------------------------ kernel vs NumPy
def _events(n: int = 1200):
    """A short recording (first ``n`` samples) with every branch: rest, NaN/Inf/zero samples,
    a late magnetometer, a magnetic disturbance that becomes the new reference."""
    gyr, acc, mag, q = (a[:1200].copy() for a in _recording()[:4])
    mag[:30] = np.nan  # heading initialised late
    acc[450:650] *= 1.3  # a sustained (elevator-like) push: the tilt update is skipped
    gyr[700] = [np.nan, 0.0, 0.0]
    acc[710] = np.inf
    acc[720] = 0.0
    mag[730] = np.nan
    acc[740] = [200.0, 0.0, 9.0]  # saturated (acc_range below)
    mag[800:1100] *= 1.4  # disturbance: norm +40 %
    return gyr[:n], acc[:n], mag[:n], q[:n]


@pytest.mark.parametrize("use_mag", [True, False])
def test_kernel_matches_numpy_reference_sample_by_sample(use_mag):
    gyr, acc, mag, _ = _events()
    p = _params(acc_range=150.0, mag_max_reject=1.5)
    m = mag if use_mag else None
    f = Mekf(p, DT)
    res = f.run(gyr, acc, m)
    q_ref, b_ref, fl_ref, pd_ref = ReferenceMekf(p, DT, use_mag).run(gyr, acc, m)
    # same hemisphere (both keep w continuous), then compare
    np.testing.assert_allclose(res.quat, q_ref, atol=1e-9)
    np.testing.assert_allclose(res.bias, b_ref, atol=1e-11)
    np.testing.assert_allclose(res.extra["p_diag"], pd_ref, rtol=1e-8, atol=1e-16)
    bits = {name: bit for name, bit in zip(res.flags, (1, 2, 4, 8, 16, 32, 64, 128), strict=True)}
    for name, arr in res.flags.items():
        np.testing.assert_array_equal(arr, (fl_ref & bits[name]) != 0, err_msg=name)
    # every branch was exercised
    fl = res.flags
    assert fl["rest"][:400].any()
    assert fl["invalid_gyr"][700] and fl["invalid_acc"][[710, 720, 740]].all()
    assert fl["acc_rejected"].any()
    if use_mag:
        assert fl["invalid_mag"][:30].all() and fl["invalid_mag"][730]
        assert fl["mag_disturbed"][800:900].any() and not fl["mag_disturbed"][1000:1100].any()


@pytest.mark.parametrize("use_mag", [True, False])
def test_kernel_matches_numpy_reference_with_periods_gaps_and_dropouts(use_mag):
    gyr, acc, mag, _ = _events()
    rng = np.random.default_rng(8)
    gaps = ((300, 12.0), (560, 80.0), (900, 3.5), (950, 6.0))  # 3.5 periods: no gap
    d = irregular_periods(rng, len(gyr), DT, gaps=gaps)
    g = with_dropouts(gyr, runs=((320, 5), (600, 25), (1000, 12)))
    # (the reference has no online magnetometer calibration)
    p = _params(acc_range=150.0, mag_max_reject=1.5, mag_calibration=False)
    m = mag if use_mag else None
    res = Mekf(p, DT, max_gap=4 * DT, gyr_hold_max=0.08).run(g, acc, m, dt=d)
    ref = ReferenceMekf(p, DT, use_mag, max_gap=4 * DT, hold_max=0.08)
    q_ref, b_ref, fl_ref, pd_ref = ref.run(g, acc, m, dt=d)
    np.testing.assert_allclose(res.quat, q_ref, atol=1e-9)
    np.testing.assert_allclose(res.bias, b_ref, atol=1e-11)
    np.testing.assert_allclose(res.extra["p_diag"], pd_ref, rtol=1e-8, atol=1e-16)
    bits = {name: bit for name, bit in zip(res.flags, (1, 2, 4, 8, 16, 32, 64, 128), strict=True)}
    for name, arr in res.flags.items():
        np.testing.assert_array_equal(arr, (fl_ref & bits[name]) != 0, err_msg=name)
    np.testing.assert_array_equal(np.flatnonzero(res.flags["gap"]), [300, 560, 950])
    assert res.flags["rest"].any() and res.flags["invalid_gyr"][600:625].all()


def test_gap_covariance_grows_with_the_unintegrated_rotation():
    """6-D (no heading update): at a gap the heading variance grows by |ω − b|² (Δt − h)² / 3
    (the rotation the rate would have produced over the time not integrated); the smoother
    uses the same step as the filter."""
    gyr, acc, _, _ = _events(900)
    d = np.full(len(gyr), DT)
    k = 800
    d[k] = 0.5
    f = Mekf(_params(), DT)
    res = f.run(gyr, acc, dt=d)
    pd = res.extra["p_diag"][:, 2]
    w = gyr[k] - res.bias[k - 1]
    expect = (w @ w) * (0.5 - 5 * DT) ** 2 / 3.0
    assert 0.95 * expect < pd[k] - pd[k - 1] < 1.05 * expect + 1e-6
    assert res.flags["gap"][k] and res.flags["gap"].sum() == 1
    sm = MekfSmoother(_params(), DT).run(gyr, acc, dt=d)
    np.testing.assert_allclose(sm.extra["quat_forward"], res.quat, atol=1e-15)
    np.testing.assert_array_equal(sm.flags["gap"], res.flags["gap"])


# ----------------------------------------------------------------------- state and interface
@pytest.mark.parametrize("cls", [Mekf, MekfSmoother])
def test_two_halves_with_state_handed_over_equal_one_run(cls):
    gyr, acc, mag, _ = _events()
    p = _params()
    full = Mekf(p, DT).run(gyr, acc, mag)
    f1 = cls(p, DT)
    a = f1.run(gyr[:777], acc[:777], mag[:777])
    f2 = cls(p, DT)
    f2.set_state(f1.get_state())
    b = f2.run(gyr[777:], acc[777:], mag[777:])
    if cls is Mekf:
        np.testing.assert_allclose(np.vstack([a.quat, b.quat]), full.quat, rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.vstack([a.bias, b.bias]), full.bias, rtol=0, atol=1e-12)
    # the forward state after both halves is the one-run state
    f3 = Mekf(p, DT)
    f3.run(gyr, acc, mag)
    s2, s3 = f2.get_state(), f3.get_state()
    for fld in dataclasses.fields(MekfState):
        np.testing.assert_allclose(getattr(s2, fld.name), getattr(s3, fld.name), atol=1e-12)


def test_single_sample_updates_equal_the_batch():
    gyr, acc, mag, _ = _events(300)
    p = _params()
    batch = Mekf(p, DT).run(gyr, acc, mag)
    f = Mekf(p, DT)
    one = np.array([f.update(gyr[k], acc[k], mag[k]) for k in range(len(gyr))])
    np.testing.assert_allclose(one, batch.quat, atol=1e-14)
    np.testing.assert_allclose(f.bias, batch.bias[-1], atol=1e-15)


def test_reset_and_output_frame():
    gyr, acc, mag, _ = _events(200)
    f = Mekf(_params(), DT, frame=Frame.NED)
    q_ned = f.run(gyr, acc, mag).quat
    f.reset()
    assert not f.get_state().initialised
    q_enu = Mekf(_params(), DT).run(gyr, acc, mag).quat
    np.testing.assert_allclose(q_ned, convert_orientation(q_enu, Frame.ENU, Frame.NED), atol=1e-12)
    with pytest.raises(TypeError):
        f.set_state(object())
    with pytest.raises(InputShapeError):
        f.run(gyr[:, :2], acc, mag)


def test_initialisation_from_the_first_sample_is_the_triad_attitude():
    gyr, acc, mag, _, decl = _recording()
    q9 = Mekf(_params(), DT).run(gyr[:1], acc[:1], mag[:1]).quat[0]
    expect = attitude_from_accel_mag(acc[0], mag[0], declination=decl)
    assert min(np.abs(q9 - expect).max(), np.abs(q9 + expect).max()) < 1e-12
    # 6-D: the accelerometer tilt (measured up onto Earth up) with zero yaw
    q6 = Mekf(_params(), DT).run(gyr[:1], acc[:1]).quat
    up = quat_rotate(q6[0], acc[0] / np.linalg.norm(acc[0]))
    np.testing.assert_allclose(up, [0.0, 0.0, 1.0], atol=1e-12)
    w, x, y, z = q6[0]
    assert abs(math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))) < 1e-12  # Z-Y-X yaw


# ---------------------------------------------------------------------------- accuracy
def _scored(res_q, q_true, skip_s: float = 10.0):
    k = int(skip_s / DT)
    return broad_rmse(res_q[k:], q_true[k:])


def test_converges_and_estimates_the_bias_on_synthetic_motion():
    gyr, acc, mag, q, _ = _recording()
    res = Mekf(_params(), DT).run(gyr, acc, mag)
    e = _scored(res.quat, q)
    assert e.inclination_rmse_deg < 0.8
    assert e.heading_rmse_deg < 2.0
    # rest at the start pins the bias: after 5 s it is within 0.05 °/s
    np.testing.assert_allclose(res.bias[int(4.9 / DT)], BIAS, atol=math.radians(0.05))
    assert res.flags["rest"][int(2 / DT) : int(4.5 / DT)].all()
    assert not res.flags["rest"][int(7 / DT) :].any()


def test_6d_mode_keeps_the_tilt_and_reports_an_unobserved_heading():
    gyr, acc, _, q, _ = _recording()
    res = Mekf(_params(), DT).run(gyr, acc)
    e = _scored(res.quat, q)
    assert e.inclination_rmse_deg < 0.8
    pd = res.extra["p_diag"]
    assert pd[-1, 2] > 10 * pd[-1, 0]  # heading variance grows, tilt stays bounded


def test_dynamic_acceleration_is_averaged_out():
    """Strong translation (≈ 5 m/s² rms): the inertial-frame low-pass keeps the tilt."""
    gyr, acc, mag, q, _ = _recording(translation=0.15, seed=2)
    lin = acc - quat_rotate_inverse(q, [0.0, 0.0, 9.80665])
    assert np.sqrt(np.mean(np.sum(lin**2, axis=1))) > 3.0  # the test case is really dynamic
    res = Mekf(_params(), DT).run(gyr, acc, mag)
    assert _scored(res.quat, q).inclination_rmse_deg < 1.5


def test_magnetic_disturbance_is_detected_and_rejected():
    gyr, acc, mag, q, _ = _recording()
    bad = mag.copy()
    k0, k1 = int(20 / DT), int(35 / DT)
    # a magnet fixed in the room, near the sensor's path: +20 µT east, −10 µT up
    bad[k0:k1] += quat_rotate_inverse(q[k0:k1], [20.0, 0.0, -10.0])
    p = _params()
    clean = Mekf(p, DT).run(gyr, acc, mag)
    dist = Mekf(p, DT).run(gyr, acc, bad)
    assert dist.flags["mag_disturbed"][k0 + 50 : k1].mean() > 0.9
    # free again 1.5 s after (the online calibration tests the field on 0.5 s blocks of the
    # last 1 s of turning: 0.75 s here)
    assert not dist.flags["mag_disturbed"][k1 + 150 :].any()
    _, h_clean, _ = error_angles(clean.quat[k0:k1], q[k0:k1])
    _, h_dist, _ = error_angles(dist.quat[k0:k1], q[k0:k1])
    assert _deg(h_dist.max()) < _deg(h_clean.max()) + 2.0  # the heading was held
    # the same disturbance without detection (huge thresholds, no calibration) wrecks the
    # heading
    nodet = dataclasses.replace(p, mag_norm_th=1e9, mag_dip_th=1e9)
    blind = Mekf(dataclasses.replace(nodet, mag_calibration=False), DT).run(gyr, acc, bad)
    _, h_blind, _ = error_angles(blind.quat[k0:k1], q[k0:k1])
    assert _deg(h_blind.max()) > _deg(h_dist.max()) + 5.0
    # without the norm and dip tests the online calibration still rejects it: the offset in
    # use does not explain the field (mag_cal_reject_th)
    cal = Mekf(nodet, DT).run(gyr, acc, bad)
    _, h_cal, _ = error_angles(cal.quat[k0:k1], q[k0:k1])
    assert _deg(h_cal.max()) < _deg(h_clean.max()) + 2.0


def test_bad_samples_are_flagged_and_the_output_stays_valid():
    gyr, acc, mag, q, _ = _recording()
    g, a, m = gyr.copy(), acc.copy(), mag.copy()
    rng = np.random.default_rng(5)
    idx = rng.choice(np.arange(1000, len(g)), 300, replace=False)
    a[idx[60:120]] = np.nan
    a[idx[120:150]] = 0.0
    a[idx[150:180], 2] = 160.0  # saturated at ±16 g
    m[idx[180:300]] = np.nan
    p = _params(acc_range=156.0)
    clean = Mekf(p, DT).run(gyr, acc, mag)
    res = Mekf(p, DT).run(g, a, m)
    assert res.flags["invalid_acc"][idx[60:180]].all()
    assert res.flags["invalid_acc"].sum() == 120
    assert res.flags["invalid_mag"][idx[180:300]].all()
    assert not res.flags["invalid_gyr"].any()
    # skipped corrections cost (almost) nothing
    assert _scored(res.quat, q).total_rmse_deg < _scored(clean.quat, q).total_rmse_deg + 0.1
    # gyro dropouts: isolated samples, predicted with the last valid rate; the output stays
    # finite and the corrections bring it back
    g[idx[:60], 0] = np.nan
    g[idx[:5]] = np.inf
    res = Mekf(p, DT).run(g, a, m)
    assert np.all(np.isfinite(res.quat)) and np.all(np.isfinite(res.bias))
    assert res.flags["invalid_gyr"][idx[:60]].all() and res.flags["invalid_gyr"].sum() == 60
    k = max(idx) + int(20 / DT)
    if k < len(g):
        tot, _, _ = error_angles(res.quat[k:], q[k:])
        assert _deg(tot.max()) < 3.0


def test_gyro_in_degrees_warns():
    gyr, acc, mag, _, _ = _recording()
    with pytest.warns(UnitsWarning, match="°/s"):
        Mekf(_params(), DT).run(np.degrees(gyr[:2000]), acc[:2000], mag[:2000])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Mekf(_params(), DT).run(gyr[:200], acc[:200], mag[:200])


def test_timestamp_jitter_is_tolerated():
    spec = MotionSpec(duration=40.0, rate_hz=1000.0, translation_amplitude=0.02)
    imu = dataclasses.replace(
        consumer_mems_imu(with_errors=False, gyro_range_deg_s=2000, accel_range_g=16),
        jitter_s=1e-3,
    )
    r = simulate_imu(motion_from_synthetic(spec, seed=3), imu, seed=4)
    res = Mekf(MekfParams(declination=imu.declination), 1.0 / imu.rate_hz).run(r.gyr, r.acc, r.mag)
    e = _scored(res.quat, r.q_true)
    assert e.inclination_rmse_deg < 1.0 and e.heading_rmse_deg < 3.0


# ------------------------------------------------------------------------------ smoother
def test_smoother_beats_the_filter_and_agrees_at_the_end():
    gyr, acc, mag, q, _ = _recording(rest=0.0, seed=4)
    p = _params()
    fwd = Mekf(p, DT).run(gyr, acc, mag)
    sm = MekfSmoother(p, DT).run(gyr, acc, mag)
    np.testing.assert_allclose(sm.extra["quat_forward"], fwd.quat, atol=1e-15)
    # the RTS pass ends on the forward estimate; the zero-phase tilt (smooth_tilt) near it
    np.testing.assert_allclose(sm.extra["quat_rts"][-1], fwd.quat[-1], atol=1e-15)
    assert _deg(error_angles(sm.quat[-1:], fwd.quat[-1:])[0][0]) < 0.5
    rts = MekfSmoother(dataclasses.replace(p, smooth_tilt=0), DT).run(gyr, acc, mag)
    np.testing.assert_allclose(rts.quat, sm.extra["quat_rts"], atol=1e-15)
    np.testing.assert_allclose(rts.quat[-1], fwd.quat[-1], atol=1e-15)
    e_f = broad_rmse(fwd.quat, q)
    e_s = broad_rmse(sm.quat, q)
    assert e_s.total_rmse_deg < 0.8 * e_f.total_rmse_deg
    assert e_s.inclination_rmse_deg < e_f.inclination_rmse_deg
    # the smoothed covariance is never larger than the filtered one
    assert np.all(sm.extra["p_diag"] <= fwd.extra["p_diag"] * (1 + 1e-9))


# ------------------------------------------------------------------------- BROAD (opt-in)
@pytest.mark.skipif(not BROAD_DIR.is_dir(), reason="BROAD data not available")
def test_broad_fast_translation_trial_against_vqf():
    vqf = pytest.importorskip("vqf")
    from poise.io.broad import load_broad_trial

    files = sorted(BROAD_DIR.glob("15_*"))
    if not files:
        pytest.skip("trial 15 not in the BROAD directory")
    t = load_broad_trial(files[0])
    q = Mekf(MekfParams(), t.dt).run(t.gyr, t.acc, t.mag).quat
    qv = np.asarray(vqf.VQF(t.dt).updateBatch(t.gyr, t.acc, t.mag)["quat9D"])
    e = broad_rmse(q, t.quat_ref, t.movement)
    ev = broad_rmse(qv, t.quat_ref, t.movement)
    assert e.inclination_rmse_deg < 2.0 * ev.inclination_rmse_deg + 0.5
    assert e.total_rmse_deg < ev.total_rmse_deg + 1.0
