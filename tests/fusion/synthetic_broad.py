"""Small BROAD-like trials for tests: a seeded synthetic motion with noisy IMU readings.

The file layout is what :func:`poise.io.broad.load_broad_trial` reads from ``.hdf5``:
``imu_gyr`` (rad/s), ``imu_acc`` (m/s²), ``imu_mag`` (µT), ``opt_quat`` (body → ENU),
``movement`` and the ``sampling_rate`` attribute.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from poise.sensors.motion import MotionSpec, synthetic_motion


def write_synthetic_trial(
    path: Path,
    seed: int = 0,
    *,
    duration: float = 12.0,
    rate_hz: float = 100.0,
    gyr_bias: tuple[float, float, float] = (0.004, -0.006, 0.003),
    settle_s: float = 2.0,
) -> Path:
    """Write a trial (no declination: magnetic north is the reference's north).

    ``movement`` is False for the first ``settle_s`` seconds (initial convergence).
    """
    m = synthetic_motion(
        MotionSpec(duration=duration, rate_hz=rate_hz, declination=0.0, max_frequency_hz=0.5),
        seed=seed,
    )
    rng = np.random.default_rng(seed + 1000)
    n = len(m.t)
    with h5py.File(path, "w") as h:
        h["imu_gyr"] = m.gyr + np.asarray(gyr_bias) + rng.normal(0, 0.004, (n, 3))
        h["imu_acc"] = m.acc + rng.normal(0, 0.05, (n, 3))
        h["imu_mag"] = m.mag + rng.normal(0, 0.4, (n, 3))
        h["opt_quat"] = m.q
        h["movement"] = m.t >= settle_s
        h.attrs["sampling_rate"] = rate_hz
    return path


def write_trial_dir(directory: Path, n: int = 2, **kw: float) -> list[Path]:
    """``n`` trials ``01_synthetic_a.hdf5``, ``02_synthetic_b.hdf5``, … in ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    return [
        write_synthetic_trial(directory / f"{i + 1:02d}_synthetic_{'abcdefgh'[i]}.hdf5", i, **kw)
        for i in range(n)
    ]
