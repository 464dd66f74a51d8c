"""Seeded synthetic IMU data for the 3-D filter tests (truth from poise.sensors.motion)."""

from __future__ import annotations

import numpy as np

from poise.sensors.motion import MotionSpec, synthetic_motion


def noisy_imu(
    seed=0,
    duration=20.0,
    rate_hz=100.0,
    bias=(0.01, -0.02, 0.015),
    gyr_std=0.003,
    acc_std=0.05,
    mag_std=0.3,
    translation=0.01,
):
    """(truth quaternions (N, 4) body → ENU, gyr rad/s, acc m/s², mag µT, dt s).

    The gyro rate is taken half a sample earlier (the mean rate over each sample interval),
    plus a constant bias and white noise. The declination is zero: the filters reference
    magnetic north.
    """
    spec = MotionSpec(
        duration=duration, rate_hz=rate_hz, translation_amplitude=translation, declination=0.0
    )
    m = synthetic_motion(spec, seed=seed)
    mid = synthetic_motion(spec, seed=seed, time_offset=-0.5 / rate_hz)
    rng = np.random.default_rng(seed + 1000)
    n = len(m.t)
    gyr = mid.gyr + np.asarray(bias) + rng.normal(0, gyr_std, (n, 3))
    acc = m.acc + rng.normal(0, acc_std, (n, 3))
    mag = m.mag + rng.normal(0, mag_std, (n, 3))
    return m.q, gyr, acc, mag, m.dt


def with_bad_samples(rng, gyr, acc, mag):
    """Copies with NaN/Inf gyro and acc samples, zero and saturated acc, missing mag rows."""
    gyr, acc, mag = gyr.copy(), acc.copy(), mag.copy()
    n = len(gyr)
    pick = lambda k: rng.choice(np.arange(5, n), k, replace=False)  # noqa: E731
    gyr[pick(15), 1] = np.nan
    gyr[pick(3)] = np.inf
    acc[pick(15), 0] = np.nan
    acc[pick(5)] = 0.0  # free fall / dead sensor
    acc[pick(5)] *= 8.0  # beyond the 4 g saturation limit
    acc[pick(8)] *= 1.3  # dynamic, |a| ≈ 1.3 g
    mag[pick(30)] = np.nan  # missing magnetometer samples
    mag[pick(5)] = 0.0
    acc[0] = np.nan  # initialisation waits for a valid accelerometer sample
    mag[1] = np.nan  # ... and the heading for a valid magnetometer sample
    return gyr, acc, mag


def angle_deg(q, p):
    """Rotation angle between orientations, degrees, (N,)."""
    d = np.abs(np.sum(q * p, axis=-1))
    return np.degrees(2 * np.arccos(np.clip(d, 0, 1)))


def inclination_deg(q, p):
    """Angle between the two estimates of the body's up axis (heading ignored), degrees."""
    from poise.rotation.quaternion import quat_rotate_inverse

    u = quat_rotate_inverse(q, np.array([0.0, 0.0, 1.0]))
    v = quat_rotate_inverse(p, np.array([0.0, 0.0, 1.0]))
    return np.degrees(np.arccos(np.clip(np.sum(u * v, axis=-1), -1, 1)))


def align_sign(q, ref):
    """``q`` with each row's sign chosen to match ``ref`` (q and −q are one rotation)."""
    s = np.sign(np.sum(q * ref, axis=-1))
    s[s == 0] = 1.0
    return q * s[:, None]


def irregular_periods(rng, n, dt, gaps=((300, 12.0), (500, 80.0))):
    """Sample periods (N,) jittered uniformly in [0.5, 1.5] × ``dt``, with gaps: at each
    ``(index, factor)`` a period of ``factor × dt``."""
    d = dt * rng.uniform(0.5, 1.5, n)
    for k, factor in gaps:
        if k < n:
            d[k] = factor * dt
    return d


def with_dropouts(gyr, runs=((200, 4), (400, 30))):
    """A copy of ``gyr`` with NaN runs ``(start, length)`` (whole samples): gyro dropouts."""
    g = gyr.copy()
    for k, m in runs:
        g[k : k + m] = np.nan
    return g


def jittered_imu(seed=0, duration=20.0, rate_hz=100.0, spread=0.5, gyr_std=0.002, acc_std=0.03,
                 mag_std=0.3, translation=0.01, fine=20):  # fmt: skip
    """Synthetic motion sampled at jittered instants: periods uniform in
    ``[1 - spread, 1 + spread] / rate_hz`` (multiples of ``1 / (fine · rate_hz)``).

    Returns (t (N,), truth q (N, 4), gyr, acc, mag, periods dt (N,), nominal period). The gyro
    sample k is the mean rate over ``(t[k-1], t[k]]`` (the rotation vector of
    ``q[k-1]⁻¹ q[k]`` over the period), plus white noise; the first period is nominal.
    """
    from scipy.spatial.transform import Rotation

    spec = MotionSpec(duration=duration + 1.0, rate_hz=rate_hz * fine,
                      translation_amplitude=translation, declination=0.0)  # fmt: skip
    m = synthetic_motion(spec, seed=seed)
    rng = np.random.default_rng(seed + 2000)
    steps = rng.integers(round(fine * (1 - spread)), round(fine * (1 + spread)) + 1, 10 * int(
        duration * rate_hz))  # fmt: skip
    idx = np.concatenate(([fine], fine + np.cumsum(steps)))
    idx = idx[idx < round(duration * rate_hz * fine)]
    t = m.t[idx]
    q = m.q[idx]
    d = np.diff(t)
    rot = Rotation.from_quat(q[:, [1, 2, 3, 0]])
    rate = (rot[:-1].inv() * rot[1:]).as_rotvec() / d[:, None]
    gyr0 = m.gyr[idx[:1]]
    n = len(t)
    gyr = np.vstack([gyr0, rate]) + rng.normal(0, gyr_std, (n, 3))
    acc = m.acc[idx] + rng.normal(0, acc_std, (n, 3))
    mag = m.mag[idx] + rng.normal(0, mag_std, (n, 3))
    periods = np.concatenate(([1.0 / rate_hz], d))
    return t, q, gyr, acc, mag, periods, 1.0 / rate_hz
