"""Static-segment detection."""

from __future__ import annotations

import numpy as np
import pytest

from poise.calibrate import detect_static, moving_drift, moving_std
from poise.errors import DegenerateInputError
from poise.rotation import quaternion_from_euler
from poise.sensors import (
    RigidBodyMotion,
    concatenate_motions,
    consumer_mems_imu,
    simulate_imu,
    six_face_rotation,
    smooth_turn,
    static_poses,
    thesis_prototype_imu,
)


def test_moving_std_matches_direct() -> None:
    x = np.random.default_rng(0).normal(size=(40, 3))
    s = moving_std(x, 5)
    np.testing.assert_allclose(s[10], x[8:13].std(axis=0, ddof=1), rtol=1e-10)
    assert np.isinf(s[:2]).all() and np.isinf(s[-2:]).all() and np.isfinite(s[2:-2]).all()
    # even window: centred on k covers k-1 … k+2
    np.testing.assert_allclose(moving_std(x, 4)[10], x[9:13].std(axis=0, ddof=1), rtol=1e-10)
    sh = moving_std(x, 5, edges="shrink")
    np.testing.assert_allclose(sh[2:-2], s[2:-2], rtol=1e-12)
    np.testing.assert_allclose(sh[0], x[0:3].std(axis=0, ddof=1), rtol=1e-10)
    np.testing.assert_allclose(sh[-1], x[-3:].std(axis=0, ddof=1), rtol=1e-10)
    assert moving_std(x[:, 0], 5).shape == (40,)


def test_finds_the_rests_between_turns() -> None:
    poses = quaternion_from_euler(np.deg2rad([[0, 0, 0], [0, 40, 0], [30, 0, -60]]), "ZYX")
    m, holds = static_poses(poses, 3.0, 2.0, 100.0)
    r = simulate_imu(m, consumer_mems_imu(), seed=1)
    st = detect_static(r.gyr, r.acc, 100.0)
    assert len(st.segments) == 3
    w = 50  # the 0.5 s window: at most one window is lost at an end that borders motion
    for (s, e), (hs, he) in zip(st.segments, holds, strict=True):
        assert hs - 5 <= s <= hs + w and he - w <= e <= he + 5
    # the record's own start and end are rest, not motion: no erosion there
    assert st.segments[0][0] == 0 and st.segments[-1][1] == len(r.t)
    assert st.mask.sum() == sum(e - s for s, e in st.segments)


def test_rest_ends_before_the_turn_starts() -> None:
    fs = 100.0
    q0 = np.array([1.0, 0, 0, 0])
    turn = smooth_turn(q0, [0, 0, 1], np.pi / 2, 2.0, fs)
    m = concatenate_motions(
        [RigidBodyMotion.static(q0, 4.0, fs), turn, RigidBodyMotion.static(turn.q[-1], 4.0, fs)],
        fs,
    )
    r = simulate_imu(m, consumer_mems_imu(), seed=2)
    st = detect_static(r.gyr, None, fs)
    assert [s for s, _ in st.segments] == [0, st.segments[1][0]]
    assert st.segments[0][1] <= 400 and st.segments[1][0] >= 600  # never inside the turn
    assert st.segments[0][1] >= 340 and st.segments[1][0] <= 660


def test_slow_rotation_is_not_static() -> None:
    r = simulate_imu(six_face_rotation(), consumer_mems_imu(), seed=0)
    with pytest.raises(DegenerateInputError, match="no static segment found"):
        detect_static(r.gyr, r.acc, 100.0)
    assert detect_static(r.gyr, r.acc, 100.0, require=False).segments == []
    with pytest.raises(DegenerateInputError, match=r"smallest seen: gyr .*acc"):
        detect_static(r.gyr, r.acc, 100.0)


def test_moving_drift_of_a_ramp_and_of_noise() -> None:
    k = np.arange(100.0)
    x = np.column_stack([0.3 * k, -0.1 * k + 5.0])
    d = moving_drift(x, 7)
    np.testing.assert_allclose(d[3:-3], [[0.3 * 6, 0.1 * 6]] * 94, rtol=1e-9)
    assert np.isinf(d[:3]).all() and np.isinf(d[-3:]).all()
    sh = moving_drift(x, 7, edges="shrink")
    np.testing.assert_allclose(sh[0], [0.3 * 3, 0.1 * 3], rtol=1e-9)  # 4 samples at the start
    noise = np.random.default_rng(1).normal(size=(200_000, 1))
    # white noise: the fitted change has σ = √(12/(w (w² − 1))) (w − 1) ≈ √(12/w)
    w = 50
    sd = np.sqrt(np.mean(moving_drift(noise, w)[w:-w] ** 2))
    assert abs(sd / (np.sqrt(12 / (w * (w * w - 1))) * (w - 1)) - 1) < 0.02


def test_slow_tumble_is_not_taken_for_rests() -> None:
    # at 5 °/s the accelerometer's window std (≈ 0.12 m/s²) is below the threshold; its
    # change across the window (≈ 0.43 m/s²) is not
    r = simulate_imu(six_face_rotation(100.0, np.deg2rad(5.0)), thesis_prototype_imu(1), seed=3)
    assert detect_static(r.gyr, r.acc, 100.0, require=False).segments == []
