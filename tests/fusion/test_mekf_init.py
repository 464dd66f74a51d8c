"""The MEKF's initial averaging phase: a first sample taken in motion is only a start."""

from __future__ import annotations

import numpy as np
import pytest

from poise.fusion.mekf import Mekf, MekfParams, MekfSmoother
from poise.fusion.metrics import error_angles
from poise.fusion.synthetic import make_trial
from tests.fusion.mekf_reference import ReferenceMekf


@pytest.fixture(scope="module")
def swing():
    """A synthetic pendulum (IMU 0.3–1 m from the pivot) cut to start mid-swing."""
    t = make_trial("pendulum", 3, duration_s=30.0)
    k0 = int(np.argmax(t.movement))
    return t, slice(k0, None)


def _inclination_deg(q, ref):
    return np.degrees(np.abs(error_angles(q, ref)[2]))


def test_a_swinging_start_is_averaged_out(swing):
    t, sl = swing
    g, a, m, ref = t.gyr[sl], t.acc[sl], t.mag[sl], t.quat_ref[sl]
    tau = MekfParams().acc_tau
    after = np.arange(len(g)) * t.dt > tau + 1.0
    on = Mekf(dt=t.dt).run(g, a, m)
    off = Mekf(MekfParams(acc_init_average=False), dt=t.dt).run(g, a, m)
    inc_on, inc_off = _inclination_deg(on.quat, ref), _inclination_deg(off.quat, ref)
    assert np.nanmax(inc_on[:5]) > 20.0  # the first sample's tilt is far off
    assert np.nanmax(inc_on[after]) < 5.0  # after the phase the tilt holds
    assert np.nanmax(inc_off[after]) > 15.0  # without it the filter converges slowly ...
    bias = np.array(t.meta["sensor"]["gyr"]["bias"])
    # ... and the bias absorbs the error; with the phase it stays near the truth
    assert np.degrees(np.abs(on.bias[after] - bias).max()) < 1.5
    sm = MekfSmoother(dt=t.dt).run(g, a, m)
    assert np.nanmax(_inclination_deg(sm.quat, ref)[after]) < 5.0


def test_the_phase_matches_the_numpy_reference_through_a_reset(swing):
    t, sl = swing
    n = 1200  # 6 s at 200 Hz: the reset at 3 s is inside
    g, a, m = t.gyr[sl][:n], t.acc[sl][:n], t.mag[sl][:n]
    p = MekfParams()
    res = Mekf(p, t.dt).run(g, a, m)
    q_ref, b_ref, _, pd_ref = ReferenceMekf(p, t.dt, True).run(g, a, m)
    np.testing.assert_allclose(res.quat, q_ref, atol=1e-9)
    np.testing.assert_allclose(res.bias, b_ref, atol=1e-11)
    np.testing.assert_allclose(res.extra["p_diag"], pd_ref, rtol=1e-8, atol=1e-16)
    # the reset happened: the attitude covariance went back to its initial value
    k = int(round(p.acc_tau / t.dt))
    pd = res.extra["p_diag"][k - 3 : k + 3, 0]
    assert pd[0] > 1.1 * p.tilt_init**2  # grown over the phase (no tilt update in it)
    assert np.any(np.isclose(pd, p.tilt_init**2, rtol=1e-9, atol=0.0))


def test_a_still_start_keeps_its_filter():
    """At rest the mean agrees with the estimate: no reset, only the phase's own tilt."""
    rng = np.random.default_rng(0)
    n, dt = 1500, 0.01
    g = rng.normal(0, 0.002, (n, 3))
    a = np.array([0.3, -0.2, 9.8]) + rng.normal(0, 0.05, (n, 3))
    m = np.array([0.0, 20.0, -40.0]) + rng.normal(0, 0.3, (n, 3))
    res = Mekf(dt=dt).run(g, a, m)
    old = Mekf(MekfParams(acc_init_average=False), dt=dt).run(g, a, m)
    pd = res.extra["p_diag"][:, 0]
    k = int(round(MekfParams().acc_tau / dt))
    assert pd[k] != pytest.approx(MekfParams().tilt_init ** 2, rel=1e-3)  # no reset
    assert pd[k + 200] < pd[k]  # the Kalman updates take over after the phase
    err = np.degrees(np.abs(error_angles(res.quat, old.quat)[2]))
    assert err[k:].max() < 0.5  # and both agree on the tilt (the mean's is not worse) ...
    assert err[-100:].max() < 0.05  # ... and converge to the same
