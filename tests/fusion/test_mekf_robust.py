"""Tests of the MEKF's bias protections (:mod:`poise.fusion._mekf_bias`) and of the heading
innovation's χ² test and gradual return (:mod:`poise.fusion._mekf_mag`)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from poise.fusion._mekf_bias import bound_bias_step
from poise.fusion._mekf_math import _scalar_update_schmidt
from poise.fusion.mekf import Mekf, MekfParams, MekfSmoother, MekfState
from poise.fusion.metrics import error_angles
from poise.fusion.synthetic import make_trial
from poise.rotation.axis_angle import quaternion_from_rotvec
from poise.rotation.quaternion import quat_rotate, quat_rotate_inverse
from poise.sensors.disturbances import sample_and_hold
from tests.fusion.mekf_reference import ReferenceMekf
from tests.fusion.test_mekf import DT, _events, _params, _recording

#: Every protection on, with thresholds low enough that each acts on the short test run.
ALL_ON = {
    "bias_step_k": 1.0,
    "acc_dyn_th": 0.3,
    "stale_max": 0.1,
    "mag_chi2": 1e-5,  # (the heading error of this run is a fraction of a degree)
    "mag_return_time": 0.5,
}
OFF = {"bias_step_k": math.inf, "stale_max": 0.0}


def _stale_events():
    gyr, acc, mag, q = _events()
    return sample_and_hold(gyr, 2, 1), sample_and_hold(acc, 4, 2), mag, q


@pytest.mark.parametrize("use_mag", [True, False])
def test_kernel_matches_numpy_reference_with_every_protection_on(use_mag):
    gyr, acc, mag, _ = _stale_events()
    p = _params(acc_range=150.0, mag_max_reject=1.5, **ALL_ON)
    m = mag if use_mag else None
    res = Mekf(p, DT).run(gyr, acc, m)
    q_ref, b_ref, fl_ref, pd_ref = ReferenceMekf(p, DT, use_mag).run(gyr, acc, m)
    np.testing.assert_allclose(res.quat, q_ref, atol=1e-9)
    np.testing.assert_allclose(res.bias, b_ref, atol=1e-11)
    np.testing.assert_allclose(res.extra["p_diag"], pd_ref, rtol=1e-8, atol=1e-16)
    bits = dict(zip(res.flags, (1, 2, 4, 8, 16, 32, 64, 128), strict=True))
    for name, arr in res.flags.items():
        np.testing.assert_array_equal(arr, (fl_ref & bits[name]) != 0, err_msg=name)
    off = Mekf(_params(acc_range=150.0, mag_max_reject=1.5, **OFF), DT).run(gyr, acc, m)
    assert np.abs(off.bias - res.bias).max() > 1e-5  # the protections acted
    if use_mag:  # the χ² test rejected samples the norm/dip tests accepted
        assert res.flags["mag_disturbed"].sum() > off.flags["mag_disturbed"].sum()


def test_schmidt_update_is_the_joseph_form_with_no_bias_gain():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(6, 6))
    p = a @ a.T + 0.1 * np.eye(6)
    for i in (0, 1):
        pf = p.copy().reshape(36)
        dx = tuple(rng.normal(size=6))
        new = _scalar_update_schmidt(pf, dx, i, 0.3, 0.05)
        h = np.zeros(6)
        h[i] = 1.0
        k = p @ h / (p[i, i] + 0.05)
        k[3:] = 0.0
        ikh = np.eye(6) - np.outer(k, h)
        want = ikh @ p @ ikh.T + 0.05 * np.outer(k, k)
        np.testing.assert_allclose(pf.reshape(6, 6), want, atol=1e-13)
        np.testing.assert_allclose(new, np.asarray(dx) + k * 0.3, atol=1e-15)
        np.testing.assert_array_equal(pf.reshape(6, 6)[3:, 3:], p[3:, 3:])


def test_bias_step_bound_is_k_sigma_of_the_correction():
    # the correction's variance is the covariance reduction; the random walk's step a floor
    assert bound_bias_step(1e-3, 4e-8, 3e-8, 1e-12, 25.0) == pytest.approx(5e-4)
    assert bound_bias_step(-1e-3, 4e-8, 3e-8, 1e-12, 25.0) == pytest.approx(-5e-4)
    assert bound_bias_step(1e-4, 4e-8, 3e-8, 1e-12, 25.0) == 1e-4
    assert bound_bias_step(1e-3, 3e-8, 3e-8, 1e-10, 25.0) == pytest.approx(5e-5)


def test_bias_bound_holds_on_every_sample():
    gyr, acc, mag, _ = _stale_events()
    p = _params(bias_step_k=2.0, bias_rw=1e-4)
    res = Mekf(p, DT).run(gyr, acc, mag)
    pd = res.extra["p_diag"][:, 3:]
    step = np.abs(np.diff(res.bias, axis=0))
    # prior variance ≤ previous posterior + q_b (caps aside): the bound with it
    lim = 2.0 * np.sqrt(np.maximum(pd[:-1] + p.bias_rw**2 * DT - pd[1:], p.bias_rw**2 * DT))
    assert np.all(step <= lim * (1 + 1e-9) + 1e-15)


@pytest.mark.parametrize("seed", [0, 5])
def test_dynamics_gate_keeps_the_bias_near_the_truth_on_a_swing(seed):
    """A pendulum (IMU 0.3–1 m from the pivot) started mid-swing, without the initial
    averaging: the bias absorbs the swing's acceleration (1.6–1.9 °/s off) unless the
    accelerometer's bias updates are gated (within 0.9 °/s)."""
    t = make_trial("pendulum", seed)
    k0 = int(np.argmax(t.movement))
    bias = np.array(t.meta["sensor"]["gyr"]["bias"])
    err = {}
    for name, th in (("gated", 2.0), ("open", math.inf)):
        p = MekfParams(acc_init_average=False, acc_dyn_th=th)
        r = Mekf(p, 1.0 / t.rate_hz).run(t.gyr[k0:], t.acc[k0:], t.mag[k0:])
        err[name] = math.degrees(np.abs(r.bias - bias).max())
    assert err["gated"] < 0.9 < 1.4 < err["open"]


def test_repeated_accelerometer_samples_get_no_update():
    gyr, acc, mag, _, _ = _recording()
    n = 1500
    held = sample_and_hold(acc[:n], 4, 0)
    p = _params(stale_max=0.1, acc_init_average=False)
    pd = Mekf(p, DT).run(gyr[:n], held, mag[:n]).extra["p_diag"][:, 0]
    k = np.arange(600, n)
    fresh = k % 4 == 0
    assert np.all(np.diff(pd)[k[~fresh] - 1] > 0)  # repeated: the tilt variance only grows
    assert np.all(np.diff(pd)[k[fresh] - 1] < 0)  # a new sample: updated
    # a reading that never changes is a measurement again every stale_max s
    const = np.tile(acc[0], (n, 1))
    pd = Mekf(p, DT).run(gyr[:n] * 0, const, mag[:n]).extra["p_diag"][:, 0]
    drops = np.flatnonzero(np.diff(pd) < 0) + 1
    assert 10 <= np.diff(drops[drops > 400]).min() <= 11


def test_chi2_rejects_a_field_turned_without_a_change_of_norm_or_dip():
    """An Earth-fixed disturbance that turns the horizontal field by 60° (norm and dip as
    before) for 10 s: the χ² test of the heading innovation rejects it."""
    gyr, acc, mag, q, decl = _recording()
    m = mag.copy()
    sl = slice(2500, 3500)
    turn = quaternion_from_rotvec(np.array([0.0, 0.0, math.radians(60.0)]))
    m_e = quat_rotate(q[sl], mag[sl])
    m[sl] = quat_rotate_inverse(q[sl], quat_rotate(turn, m_e))
    err = {}
    for name, th in (("chi2", 10.83), ("off", math.inf)):
        # at the mag_noise the option was made for (0.128: the statistic is the low-passed
        # innovation against the model's heading variance, which mag_noise sets)
        r = Mekf(_params(mag_chi2=th, mag_noise=0.128), DT).run(gyr, acc, m)
        head = np.abs(error_angles(r.quat, q)[1])[sl]
        err[name] = (math.degrees(head.max()), r.flags["mag_disturbed"][sl].mean())
    assert err["off"][1] < 0.1 < 0.5 < err["chi2"][1]
    assert err["chi2"][0] < 0.5 * err["off"][0]


@pytest.mark.parametrize("cls", [Mekf, MekfSmoother])
def test_two_halves_with_every_protection_on_equal_one_run(cls):
    gyr, acc, mag, _ = _stale_events()
    p = _params(**ALL_ON)
    full = Mekf(p, DT).run(gyr, acc, mag)
    f1 = cls(p, DT)
    a = f1.run(gyr[:777], acc[:777], mag[:777])
    f2 = cls(p, DT)
    f2.set_state(f1.get_state())
    b = f2.run(gyr[777:], acc[777:], mag[777:])
    if cls is Mekf:
        np.testing.assert_allclose(np.vstack([a.quat, b.quat]), full.quat, rtol=0, atol=1e-12)
    f3 = Mekf(p, DT)
    f3.run(gyr, acc, mag)
    s2, s3 = f2.get_state(), f3.get_state()
    for fld in dataclasses.fields(MekfState):
        np.testing.assert_allclose(getattr(s2, fld.name), getattr(s3, fld.name), atol=1e-12)


def test_every_protection_switches_to_the_kernel_compiled_with_them():
    from poise.fusion import _mekf_kernels as K

    off = MekfParams(mag_calibration=False)  # every protection off: compiled without them
    assert not K.protections_on(off.packed())
    assert Mekf(off, DT)._prot is None
    assert K.protections_on(MekfParams().packed())  # the defaults calibrate the magnetometer
    for name, v in ALL_ON.items():
        p = dataclasses.replace(off, **{name: v})
        assert K.protections_on(p.packed()), name
        assert Mekf(p, DT)._prot is not None, name


@pytest.mark.parametrize("on", [False, True])
def test_numba_entry_point_matches_the_filter(on):
    """``mekf_batch_impl`` (the numba callers' entry, which chooses the specialisation itself)
    equals :class:`Mekf` (which chooses it in Python) to rounding."""
    from poise.fusion import _mekf_kernels as K

    gyr, acc, mag, _ = _stale_events()
    p = _params(acc_range=150.0, mag_max_reject=1.5, **(ALL_ON if on else {}))
    ref = Mekf(p, DT).run(gyr, acc, mag)
    f = Mekf(p, DT)
    s, n = f._state, len(gyr)
    out_q, out_b, bits = np.empty((n, 4)), np.empty((n, 3)), np.empty(n, dtype=np.uint8)
    e6, e3, e0, e4, e21 = (
        np.empty((0, 6)),
        np.empty((0, 3)),
        np.empty(0),
        np.empty((0, 4)),
        np.empty((0, 21)),
    )
    K.mekf_batch_impl(
        gyr, acc, mag, True, np.array([DT]), f.dt, f.max_gap, f.gyr_hold_max, f._prm, s.q,
        s.bias, s.P, s.aux, s.mag_cal, out_q, out_b, bits, e6, e3, e3, e0, e4, e21, e21,
    )  # fmt: skip
    np.testing.assert_allclose(out_q, ref.quat, atol=1e-12)
    np.testing.assert_allclose(out_b, ref.bias, atol=1e-12)
