"""Device behaviour, on the firmware under simavr and on the pure-Python VirtualDevice.

Every test runs on both (the simulated one is skipped without avr-gcc/simavr/libsimavr): the
estimates against poise.fusion's filters, the LQR law, arming rules and corrupt frames.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from poise.fusion.complementary1d import Complementary1D, Complementary1DParams
from poise.fusion.kalman1d import ThetaBiasKF, ThetaBiasKFParams
from poise.hardware import (
    DeviceError,
    DeviceGains,
    DeviceParams,
    ErrorCode,
    KalmanGain,
    Mode,
    MsgType,
    SensorSample,
    StateFlag,
    encode_frame,
    read_lqr_header,
)
from poise.measure.dual_accel import pendulum_angle_dual_accel

from .conftest import REPO_FIRMWARE

G = 9.81
K_HEADER = read_lqr_header(REPO_FIRMWARE / "generated" / "gains.h")


def _tilt_sample(theta: float, rate: float = 0.0, wheel: float = 0.0) -> SensorSample:
    """Readings of the two IMUs (d1 = 0.1251, d2 = 0.03 m) for a body at tilt θ, rate θ̇."""
    d1, d2 = 0.1251, 0.03
    ax = -G * math.sin(theta)
    az = G * math.cos(theta)
    return SensorSample(rate, ax, az - d1 * rate**2, ax, az - d2 * rate**2, wheel)


def _reference_tilt(samples: np.ndarray, mu: float) -> np.ndarray:
    th = pendulum_angle_dual_accel(samples[:, 1:3], samples[:, 3:5], mu).theta
    return (th - math.pi + math.pi) % (2 * math.pi) - math.pi  # tilt from the upright


def test_starts_disarmed_with_thesis_defaults(device) -> None:
    st = device.get_state()
    assert not st.armed and st.u == 0.0 and st.seq == 0 and st.mode == Mode.KALMAN
    p = device.get_params()
    ref = ThetaBiasKFParams.thesis(0.01)
    assert p.dt == pytest.approx(0.01, rel=1e-7)
    assert p.q_theta == pytest.approx((ref.gyro_noise_std * 0.01) ** 2, rel=1e-6)
    assert p.q_bias == pytest.approx(ref.bias_rw_std**2 * 0.01, rel=1e-6)
    assert p.r == pytest.approx(ref.accel_angle_std**2, rel=1e-6)
    assert p.comp_gain == pytest.approx(0.97, rel=1e-7)
    assert p.mu == pytest.approx(0.1251 / 0.03, rel=1e-7)


def test_kalman_matches_poise_fusion(device, twin_run) -> None:
    samples, _, _ = twin_run
    p = device.get_params()
    states = device.run(samples)
    assert [s.seq for s in states] == list(range(1, len(samples) + 1))
    z = _reference_tilt(samples, p.mu)
    theta_acc = np.array([s.theta_acc for s in states])
    np.testing.assert_allclose(theta_acc, z, atol=2e-6)
    kf = ThetaBiasKF(ThetaBiasKFParams.thesis(0.01), dt=0.01)
    ref = kf.run(samples[:, 0], z)
    theta = np.array([s.theta for s in states])
    bias = np.array([s.bias for s in states])
    np.testing.assert_allclose(theta, ref.angle, atol=1e-4)
    np.testing.assert_allclose(bias, ref.bias, atol=1e-4)
    # the filter really estimated the thesis gyro bias (−1.764 °/s, scaled by 1.0167)
    assert math.degrees(bias[-1]) == pytest.approx(-1.764, abs=0.3)
    np.testing.assert_allclose([s.rate for s in states], samples[:, 0] - bias, atol=1e-5)
    assert all(s.initialized and not s.armed and s.u == 0.0 for s in states)


def test_steady_state_kalman_joins_the_full_filter(device, twin_run) -> None:
    """Issue 12: the steady-state gain's angle within 1e-3 rad of the full filter once the
    full filter has converged (2 s here), from the same samples."""
    samples, _, _ = twin_run
    full = np.array([s.theta for s in device.run(samples)])
    device.reset()
    assert device.set_mode("kalman_ss").mode == Mode.KALMAN_SS
    ss = device.run(samples)
    theta = np.array([s.theta for s in ss])
    assert np.max(np.abs(theta[200:] - full[200:])) < 1e-3
    assert all(s.initialized and s.mode == Mode.KALMAN_SS for s in ss)
    # the gain in use is the Riccati solution of the device's parameters
    g, p = device.get_kf_gain(), device.get_params()
    want = KalmanGain.for_params(p)
    assert g.k_theta == pytest.approx(want.k_theta, rel=1e-6)
    assert g.k_bias == pytest.approx(want.k_bias, rel=1e-6)


def test_steady_state_gain_upload_checked_and_locked_while_armed(device) -> None:
    g = device.get_kf_gain()
    for bad in (KalmanGain(0.0, -0.1), KalmanGain(1.0, -0.1), KalmanGain(0.1, 101.0)):
        with pytest.raises(DeviceError, match="BAD_VALUE"):
            device.set_kf_gain(bad)
    assert device.get_kf_gain() == g
    new = KalmanGain(0.2, -0.5).as_float32()
    assert device.set_kf_gain(new) == new == device.get_kf_gain()
    device.set_mode("kalman-ss")
    device.sensor(_tilt_sample(0.0))
    device.arm()
    with pytest.raises(DeviceError, match="ARMED"):
        device.set_kf_gain(g)
    device.disarm()


def test_complementary_matches_poise_fusion(device, twin_run) -> None:
    samples, _, _ = twin_run
    assert device.set_mode("complementary").mode == Mode.COMPLEMENTARY
    states = device.run(samples)
    z = _reference_tilt(samples, device.get_params().mu)
    ref = Complementary1D(Complementary1DParams(gain=0.97), dt=0.01).run(samples[:, 0], z)
    np.testing.assert_allclose([s.theta for s in states], ref.angle, atol=1e-4)
    assert all(s.bias == 0.0 for s in states)
    np.testing.assert_allclose([s.rate for s in states], samples[:, 0], rtol=1e-6)


def test_lqr_output_is_minus_K_x_saturated(device, twin_run) -> None:
    samples, _, _ = twin_run
    device.sensor(samples[0])
    assert device.arm().armed
    # the recovery, then the wheel spun up far enough to saturate (−K₂ φ̇ > 12 V)
    spin = samples[-1:].repeat(20, axis=0)
    spin[:, 5] = np.linspace(-400.0, 400.0, 20)
    samples = np.vstack([samples, spin])
    states = device.run(samples[1:])
    K = K_HEADER["K"][0]
    u_max = K_HEADER["u_max"]
    x = np.array([[s.theta, s.rate, w] for s, w in zip(states, samples[1:, 5], strict=True)])
    u_ref = np.clip(-x @ K, -u_max, u_max)
    u = np.array([s.u for s in states])
    np.testing.assert_allclose(u, u_ref, atol=1e-4 * (1 + np.abs(x) @ np.abs(K)).max())
    sat = np.array([bool(s.flags & StateFlag.SATURATED) for s in states])
    np.testing.assert_array_equal(sat, np.abs(-x @ K) > u_max)
    assert sat.any() and not sat.all()  # both regimes exercised
    assert all(s.armed for s in states)


def test_disarmed_means_zero_output(device) -> None:
    big = _tilt_sample(0.1, rate=1.0, wheel=50.0)  # −K x far beyond the limit
    st = device.sensor(big)
    assert not st.armed and st.u == 0.0 and st.flags & StateFlag.SATURATED
    device.arm()
    assert abs(device.sensor(big).u) == pytest.approx(K_HEADER["u_max"])
    st = device.disarm()
    assert not st.armed and st.u == 0.0
    assert device.sensor(big).u == 0.0


def test_arm_refused_until_initialised_and_inside_fall_limit(device) -> None:
    with pytest.raises(DeviceError, match="ARM_REFUSED") as ei:
        device.arm()
    assert ei.value.report.code == ErrorCode.ARM_REFUSED
    device.run([_tilt_sample(math.radians(45.0))] * 3)
    with pytest.raises(DeviceError, match="ARM_REFUSED"):
        device.arm()
    assert not device.get_state().armed


def test_fall_limit_disarms(device) -> None:
    device.set_mode("complementary")  # follows the tilt within a few samples
    device.run([_tilt_sample(0.0)] * 5)
    device.arm()
    states = device.run([_tilt_sample(math.radians(40.0))] * 60)
    fell = [i for i, s in enumerate(states) if not s.armed]
    assert fell, "never disarmed"
    first = states[fell[0]]
    assert abs(first.theta) > device.get_params().fall_limit
    assert all(abs(s.theta) <= device.get_params().fall_limit for s in states[: fell[0]])
    assert first.flags & StateFlag.FELL and first.u == 0.0
    assert all(s.u == 0.0 and not s.armed for s in states[fell[0] :])


def test_mode_and_params_locked_while_armed(device) -> None:
    device.sensor(_tilt_sample(0.0))
    device.arm()
    with pytest.raises(DeviceError, match="ARMED"):
        device.set_mode(Mode.COMPLEMENTARY)
    with pytest.raises(DeviceError, match="ARMED"):
        device.set_params(device.get_params())
    assert device.get_state().mode == Mode.KALMAN


def test_set_params_validates_and_applies(device) -> None:
    p = device.get_params()
    bad = DeviceParams(p.dt, p.q_theta, p.q_bias, p.r, 1.0, p.mu, p.fall_limit)  # c must be < 1
    with pytest.raises(DeviceError, match="BAD_VALUE"):
        device.set_params(bad)
    new = DeviceParams(0.005, 1e-8, 1e-9, 1e-4, 0.9, 3.0, 0.3).as_float32()
    assert device.set_params(new) == new and device.get_params() == new
    device.set_mode("complementary")
    device.sensor(_tilt_sample(0.0))
    st = device.sensor(SensorSample(1.0, 0.0, G, 0.0, G, 0.0))  # θ = 0.9 (0 + 0.005·1)
    assert st.theta == pytest.approx(0.9 * 0.005, rel=1e-5)


def test_gains_start_as_the_header_and_can_be_replaced_disarmed(device) -> None:
    g = device.get_gains()
    np.testing.assert_allclose(g.K, np.asarray(K_HEADER["K"]).reshape(-1), rtol=1e-6)
    assert g.u_max == pytest.approx(K_HEADER["u_max"], rel=1e-7)
    for bad in (
        DeviceGains(1.0, 0.1, 0.01, g.u_max * 1.01),  # above the supply
        DeviceGains(1.0, 0.1, 0.01, 0.0),
        DeviceGains(1.0, 0.1, 0.01, -1.0),
    ):
        with pytest.raises(DeviceError, match="BAD_VALUE"):
            device.set_gains(bad)
    assert device.get_gains() == g  # a refused upload changes nothing
    new = DeviceGains(-50.0, -4.0, -0.05, 6.0).as_float32()
    assert device.set_gains(new) == new and device.get_gains() == new
    device.sensor(_tilt_sample(0.0))
    device.arm()
    st = device.sensor(_tilt_sample(0.01, rate=0.1, wheel=2.0))
    u = -(new.k_theta * st.theta + new.k_rate * st.rate + new.k_wheel * 2.0)
    assert st.u == pytest.approx(max(-6.0, min(6.0, u)), rel=1e-5, abs=1e-6)
    with pytest.raises(DeviceError, match="ARMED"):
        device.set_gains(g)
    device.disarm()
    device.run([_tilt_sample(0.3)] * 100)  # the estimate settles at 0.3 rad: -K x > 6 V
    device.arm()
    big = device.sensor(_tilt_sample(0.3))
    assert abs(big.u) == pytest.approx(6.0, rel=1e-6) and big.flags & StateFlag.SATURATED
    with pytest.raises(Exception, match="must be finite"):
        DeviceGains(float("nan"), 0.0, 0.0, 1.0).payload()


def test_non_finite_sensor_value_refused_and_disarms(device) -> None:
    device.sensor(_tilt_sample(0.0))
    device.arm()
    before = device.get_state()
    with pytest.raises(DeviceError, match="BAD_VALUE"):
        device.sensor(SensorSample(float("nan"), 0.0, G, 0.0, G, 0.0))
    after = device.get_state()
    assert not after.armed and after.u == 0.0
    assert (after.seq, after.theta, after.bias) == (before.seq, before.theta, before.bias)


@pytest.mark.parametrize(
    "values",
    [
        (3e38, 0.0, G, 0.0, G, 0.0),  # issue 12: a finite but absurd gyro corrupted the filter
        (-101.0, 0.0, G, 0.0, G, 0.0),
        (0.0, 2e3, G, 0.0, G, 0.0),
        (0.0, 0.0, G, 0.0, -1001.0, 0.0),
        (0.0, 0.0, G, 0.0, G, 1e5),
        (0.0, 0.0, G, 0.0, G, float("-inf")),
    ],
)
def test_out_of_range_sensor_value_refused_before_the_filter(device, values) -> None:
    device.run([_tilt_sample(0.02)] * 5)
    device.arm()
    before = device.get_state()
    with pytest.raises(DeviceError, match="BAD_VALUE"):
        device.sensor(SensorSample(*values))
    after = device.get_state()
    assert not after.armed and after.u == 0.0
    assert (after.seq, after.theta, after.bias) == (before.seq, before.theta, before.bias)
    st = device.sensor(_tilt_sample(0.02))  # the estimator goes on from where it was
    assert st.seq == before.seq + 1 and abs(st.theta - before.theta) < 0.01


def test_parameters_out_of_range_refused_at_the_limits_accepted(device) -> None:
    from poise.hardware.payloads import PARAM_LIMITS

    p = device.get_params()
    bad = {
        "fall_limit": [1e30, 1.58, 0.0, -0.1], "dt": [1e30, 0.1001, 9e-5, 0.0],
        "mu": [1.0005, 0.9995, 1e4, 1e-4], "q_theta": [1.5, -1e-9], "q_bias": [2.0],
        "r": [0.0, 1.01], "comp_gain": [1.0, -0.01],
    }  # fmt: skip
    for name, values in bad.items():
        for v in values:
            with pytest.raises(DeviceError, match="BAD_VALUE"):
                device.set_params(replace(p, **{name: v}))
    assert device.get_params() == p  # nothing changed
    edges = {
        "dt": PARAM_LIMITS["dt"], "mu": (1e-3, 1e3, 1.001, 0.9985),
        "q_theta": (0.0, 1.0), "q_bias": (0.0, 1.0), "r": (1e-12, 1.0), "comp_gain": (0.0,),
        "fall_limit": (1e-6, PARAM_LIMITS["fall_limit"][1]),
    }  # fmt: skip
    for name, values in edges.items():
        for v in values:
            q = replace(p, **{name: v}).as_float32()
            assert device.set_params(q) == q, (name, v)
    device.set_params(p)


def _corrupt_frames() -> list[tuple[bytes, ErrorCode, int]]:
    good = _tilt_sample(0.3, rate=2.0).encode()
    flipped = bytearray(good)
    flipped[9] ^= 0x08  # a payload bit
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    short = encode_frame(MsgType.SENSOR, good[4:24])  # good CRC, 20 bytes: wrong length
    oversize = bytes([0xA5, MsgType.SENSOR, 99])
    truncated = good[:15] + bytes(15)  # the rest lost; zeros complete the announced length
    return [
        (bytes(flipped), ErrorCode.BAD_CRC, MsgType.SENSOR),
        (bytes(bad_crc), ErrorCode.BAD_CRC, MsgType.SENSOR),
        (short, ErrorCode.BAD_LENGTH, MsgType.SENSOR),
        (oversize, ErrorCode.BAD_LENGTH, MsgType.SENSOR),
        (truncated, ErrorCode.BAD_CRC, MsgType.SENSOR),
        (encode_frame(0x42), ErrorCode.UNKNOWN_TYPE, 0x42),
    ]


def test_corrupt_frame_gets_error_and_leaves_state(device) -> None:
    device.run([_tilt_sample(0.02)] * 10)
    device.arm()
    device.sensor(_tilt_sample(0.02))
    before = device.get_state()
    for raw, code, detail in _corrupt_frames():
        device.write_raw(raw)
        ev = device.read_event()
        assert ev.type == MsgType.ERROR, (raw.hex(), ev)
        assert tuple(ev.payload) == (code, detail)
        assert device.get_state() == before
    # still working: the next good frame runs a cycle
    assert device.sensor(_tilt_sample(0.02)).seq == before.seq + 1


def test_reset(device) -> None:
    device.run([_tilt_sample(0.1)] * 4)
    device.arm()
    st = device.reset()
    assert (st.seq, st.armed, st.theta, st.u, int(st.flags)) == (0, False, 0.0, 0.0, 0)
