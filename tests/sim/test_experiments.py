"""The demo experiment's figures behave as the theory says they must."""

from __future__ import annotations

import numpy as np

from poise.sensors.motion import MotionSpec
from poise.sim.experiments import SensorNoise, run_measurement_experiment


def test_error_ordering_and_noise_free_single_sample() -> None:
    spec = MotionSpec(duration=10.0, translation_amplitude=0.0)
    res = run_measurement_experiment(spec, SensorNoise(0.0, 0.0, 0.0, 0.0), seed=1)
    # at rest-like motion (no translation) and no noise, accel+mag attitude is exact
    assert res.single_sample[0].total_max_deg < 1e-6
    ideal = {r.name.split(" (")[0]: r.total_rmse_deg for r in res.gyro_ideal}
    # the naive Euler increments are wrong by degrees; exact integration by far less;
    # first-order methods in between
    assert ideal["naive Euler increments"] > 1.0
    assert (
        ideal["quaternion exact"]
        < ideal["quaternion first order"]
        < ideal["naive Euler increments"]
    )
    assert ideal["quaternion exact"] < 0.05


def test_reproducible_and_noise_matters() -> None:
    spec = MotionSpec(duration=5.0)
    a = run_measurement_experiment(spec, seed=7)
    b = run_measurement_experiment(spec, seed=7)
    assert a.gyro_noisy[-1].total_rmse_deg == b.gyro_noisy[-1].total_rmse_deg
    assert a.gyro_noisy[-1].total_rmse_deg > a.gyro_ideal[-1].total_rmse_deg
    assert np.isfinite([r.total_rmse_deg for r in a.gyro_noisy]).all()


def test_twin_demo_reports_progress() -> None:
    from poise.sim.experiments import run_twin_demo

    seen: list[tuple[int, int, str]] = []
    run_twin_demo(
        n_seeds=1, duration=1.5, capture=False, progress=lambda d, t, s: seen.append((d, t, s))
    )
    total = 2 * 2 + 3  # (pid, lqr) × (recovery, tap) + three estimators, one seed, no capture
    assert [d for d, _, _ in seen] == list(range(1, total + 1))
    assert {t for _, t, _ in seen} == {total}
    assert seen[0][2].startswith("pid/") and seen[-1][2] == "adaptive seed 0"
