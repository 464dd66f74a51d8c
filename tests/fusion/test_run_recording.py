"""``AttitudeFilter.run`` takes an ImuRecording; ``FilterResult.to_pandas``."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from poise.fusion.registry import get_filter
from poise.io.read import read_imu


def _rec(rng: np.random.Generator, n: int = 400, timestamps: bool = True):
    t = np.cumsum(rng.uniform(0.009, 0.011, n)) if timestamps else None
    data = {
        "gyr": rng.normal(0, 0.05, (n, 3)),
        "acc": rng.normal(0, 0.05, (n, 3)) + [0, 0, 9.81],
        "mag": rng.normal(0, 0.2, (n, 3)) + [20.0, 0, -40.0],
    }
    if t is not None:
        data["t"] = t
    return read_imu(data, rate_hz=None if timestamps else 100.0), data


@pytest.mark.parametrize("name", ["mekf", "mahony", "madgwick", "complementary", "mekf-smooth"])
def test_run_recording_equals_run_arrays(name: str, rng: np.random.Generator) -> None:
    rec, d = _rec(rng)
    cls = get_filter(name)
    a = cls(cls.params_type(), 0.01).run(rec)
    b = cls(cls.params_type(), 0.01).run(d["gyr"], d["acc"], d["mag"], dt=rec.periods)
    np.testing.assert_array_equal(a.quat, b.quat)


def test_run_recording_without_timestamps_uses_its_rate(rng: np.random.Generator) -> None:
    rec, d = _rec(rng, timestamps=False)
    cls = get_filter("mekf")
    a = cls(cls.params_type(), 0.01).run(rec)
    b = cls(cls.params_type(), 0.01).run(d["gyr"], d["acc"], d["mag"], dt=0.01)
    np.testing.assert_array_equal(a.quat, b.quat)
    c = cls(cls.params_type(), 0.02).run(rec)  # the recording's rate, not the constructor's
    e = cls(cls.params_type(), 0.02).run(d["gyr"], d["acc"], d["mag"], dt=0.01)
    np.testing.assert_array_equal(c.quat, e.quat)


def test_recording_units_are_checked_once(rng: np.random.Generator) -> None:
    n = 3000
    gyr = np.zeros((n, 3))
    gyr[:, 0] = 40.0 * np.sin(np.arange(n) / 50)  # 40 "rad/s": °/s read as rad/s
    with pytest.warns(UserWarning, match="°/s"):
        rec = read_imu({"gyr": gyr, "acc": np.tile([0, 0, 9.81], (n, 1))}, rate_hz=100.0)
    cls = get_filter("mahony")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cls(cls.params_type(), 0.01).run(rec)  # not a second time


def test_filter_result_to_pandas(rng: np.random.Generator) -> None:
    pytest.importorskip("pandas")
    rec, _ = _rec(rng)
    cls = get_filter("mekf")
    res = cls(cls.params_type(), 0.01).run(rec)
    df = res.to_pandas(rec.t)
    assert df.index.name == "t" and len(df) == len(rec)
    assert {"qw", "roll_deg", "yaw_deg", "flag_gap", "flag_rest", "bias_z_rad_s"} <= set(df)
    np.testing.assert_array_equal(df["qx"].to_numpy(), res.quat[:, 1])
    assert df.attrs["frame"] == "ENU"


def test_peak_check_ignores_impossible_samples() -> None:
    from poise._gyro_units_kernels import IMPOSSIBLE_RATE
    from poise.fusion.base import MAX_GYR_RATE

    assert IMPOSSIBLE_RATE == MAX_GYR_RATE
    n = 2000
    gyr = np.zeros((n, 3))
    gyr[100:110] = 1e308  # corrupt rows: invalid samples, not evidence of °/s
    cls = get_filter("mahony")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = cls(cls.params_type(), 0.01).run(gyr, np.tile([0, 0, 9.81], (n, 1)))
    assert res.flags["invalid_gyr"][100:110].all()
