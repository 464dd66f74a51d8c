"""Tests of the smoother's zero-phase tilt (:mod:`poise.fusion._mekf_offline`)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from poise.fusion.mekf import MekfParams, MekfSmoother
from poise.fusion.metrics import broad_rmse, error_angles
from poise.rotation.quaternion import quat_multiply, quat_rotate_inverse
from tests.fusion.test_mekf import DT, _recording


def _conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


@pytest.mark.parametrize("mode", [1, 2])
def test_zero_phase_tilt_beats_the_rts_tilt_and_keeps_its_heading(mode):
    gyr, acc, _, q, _ = _recording(rest=0.0, seed=4)
    p = MekfParams(smooth_tilt=mode)
    sm = MekfSmoother(p, DT).run(gyr, acc, None)
    rts = sm.extra["quat_rts"]
    e_zp = broad_rmse(sm.quat, q).inclination_rmse_deg
    e_rts = broad_rmse(rts, q).inclination_rmse_deg
    assert e_zp < 0.8 * e_rts, (e_zp, e_rts)
    # the output differs from the RTS estimate by a rotation about a horizontal axis only
    d = quat_multiply(sm.quat, _conj(rts))
    assert np.max(np.abs(d[:, 3])) < 1e-9
    np.testing.assert_allclose(np.linalg.norm(sm.quat, axis=1), 1.0, atol=1e-12)


def test_still_sensor_gets_the_accelerometer_tilt():
    q0 = np.array([math.cos(0.2), math.sin(0.2), 0.0, 0.0])  # 23° roll
    n = 2000
    rng = np.random.default_rng(3)
    acc = quat_rotate_inverse(q0, [0.0, 0.0, 9.80665]) + rng.normal(0.0, 0.02, (n, 3))
    gyr = rng.normal(0.0, 1e-3, (n, 3))
    res = MekfSmoother(MekfParams(), DT).run(gyr, acc, None)
    _, _, inc = error_angles(res.quat, np.tile(q0, (n, 1)))
    assert math.degrees(inc.max()) < 0.05


def test_invalid_samples_gaps_and_off_switch():
    gyr, acc, mag, q, decl = _recording(rest=0.0, seed=4)
    gyr, acc, mag = gyr.copy(), acc.copy(), mag.copy()
    acc[100:400] = np.nan  # the first 3 s without an accelerometer, then dropouts
    acc[2000:2050] = np.nan
    gyr[3000:3010] = np.nan
    dt = np.full(len(gyr), DT)
    dt[4000] = 2.0  # a gap: nothing is filtered across it
    p = MekfParams(declination=decl)
    for m in (None, mag):
        res = MekfSmoother(p, DT).run(gyr, acc, m, dt=dt)
        assert np.all(np.isfinite(res.quat))
        np.testing.assert_allclose(np.linalg.norm(res.quat, axis=1), 1.0, atol=1e-12)
        e = broad_rmse(res.quat, q)
        e_rts = broad_rmse(res.extra["quat_rts"], q)
        assert e.inclination_rmse_deg < e_rts.inclination_rmse_deg
    off = MekfSmoother(dataclasses.replace(p, smooth_tilt=0), DT).run(gyr, acc, mag, dt=dt)
    assert "quat_rts" not in off.extra


def test_smooth_tilt_is_0_1_or_2():
    with pytest.raises(ValueError, match="smooth_tilt"):
        MekfParams(smooth_tilt=3)
