"""Gyro calibration: bias/noise at rest and scale, reproducing the thesis's 5.1 figures."""

from __future__ import annotations

import numpy as np
import pytest

from poise.calibrate import (
    detect_static,
    gyro_bias_from_rest,
    gyro_scale_from_rotation,
    gyro_scale_from_rotations,
)
from poise.errors import DegenerateInputError
from poise.sensors import (
    ImuModel,
    RigidBodyMotion,
    TriadErrorModel,
    concatenate_motions,
    simulate_imu,
    smooth_turn,
    thesis_prototype_imu,
)

FS = 100.0


def _rest_turn_rest(axis: list[float], angle: float) -> RigidBodyMotion:
    q0 = np.array([1.0, 0, 0, 0])
    turn = smooth_turn(q0, axis, angle, 3.0, FS)
    return concatenate_motions(
        [RigidBodyMotion.static(q0, 30.0, FS), turn, RigidBodyMotion.static(turn.q[-1], 5.0, FS)],
        FS,
    )


def test_thesis_gyro_procedure_reproduces_5_1() -> None:
    r = simulate_imu(_rest_turn_rest([0, 1, 0], np.pi / 2), thesis_prototype_imu(1), seed=11)
    st = detect_static(r.gyr, r.acc, FS)
    gb = gyro_bias_from_rest(r.gyr, st.mask)
    # °/s; the mean of ≈ 3400 rest samples has σ = 0.34/√n ≈ 0.006 °/s: 4σ
    assert abs(np.rad2deg(gb.bias[1]) - (-1.764)) < 4 * np.rad2deg(gb.bias_std_error[1]) < 0.03
    assert abs(np.rad2deg(gb.std[1]) ** 2 / 0.1166 - 1) < 0.1  # (°/s)²
    turn = slice(st.segments[0][1], st.segments[-1][0])  # integrate between the rests
    sc = gyro_scale_from_rotation(r.gyr[turn], 1 / FS, np.pi / 2, bias=gb.bias)
    assert sc.calibrated.tolist() == [False, True, False]
    # the thesis's 91.5°: integrating the white noise over the turn and the eroded rest ends
    # (n ≈ 350 samples) gives σ = 0.34 °/s · 0.01 s · √n ≈ 0.065°; 4σ tolerance
    n_int = turn.stop - turn.start
    sigma = np.sqrt(0.1166) / FS * np.sqrt(n_int)
    assert abs(np.rad2deg(sc.measured[0, 1]) - 91.5) < 4 * sigma < 0.3
    assert abs(sc.scale[1] - 1.0167) < 4 * sigma / 90


def test_several_turns_give_per_axis_scale_and_matrix() -> None:
    t = np.diag([1.01, 0.98, 1.03])
    t[1, 0] = 0.004
    imu = ImuModel(gyr=TriadErrorModel(bias=[0.01, -0.02, 0.005], noise_density=0.002), rate_hz=FS)
    segs, rots = [], []
    imu = ImuModel(
        gyr=TriadErrorModel(
            bias=[0.01, -0.02, 0.005],
            scale=np.diag(t),
            misalignment=t / np.diag(t)[:, None],
            noise_density=0.002,
        ),
        rate_hz=FS,
    )
    bias = None
    for k, axis in enumerate(np.eye(3)):
        for ang in (np.pi / 2, -np.pi):
            r = simulate_imu(_rest_turn_rest(list(axis), ang), imu, seed=k)
            if bias is None:
                bias = gyro_bias_from_rest(r.gyr[:2900]).bias
            segs.append(r.gyr[2950:3350])  # the turn, from rest to rest
            rots.append(axis * ang)
    sc = gyro_scale_from_rotations(segs, rots, 1 / FS, bias)
    np.testing.assert_allclose(sc.scale, np.diag(t), atol=0.002)
    np.testing.assert_allclose(sc.matrix, t, atol=0.002)


def test_degenerate_gyro_input() -> None:
    with pytest.raises(DegenerateInputError, match="too few samples at rest"):
        gyro_bias_from_rest(np.zeros((5, 3)))
    with pytest.raises(DegenerateInputError, match="no axis turned"):
        gyro_scale_from_rotations([np.zeros((10, 3))], [[0.01, 0, 0]], 0.01)
    with pytest.raises(DegenerateInputError, match="turns only"):
        gyro_scale_from_rotation(np.zeros((100, 3)), 0.01, np.pi / 2, axis=1)
    with pytest.raises(DegenerateInputError, match="too small"):
        gyro_scale_from_rotation(np.zeros((100, 3)), 0.01, 0.01)
