"""Firmware in the loop: the unchanged firmware in standalone mode on simulated hardware
(I2C IMUs, encoder, PWM) balances the digital twin; injected faults end disarmed with the
right ERROR frame."""

from __future__ import annotations

import math

import numpy as np
import pytest

from poise.hardware import StateFlag, VirtualDevice
from poise.hardware.fil import run_fil
from poise.hardware.sil import run_sil
from poise.sim.comparison import run_metrics
from poise.sim.twin import recovery

from .conftest import needs_toolchain

pytestmark = needs_toolchain


@pytest.fixture(scope="module")
def recovery_run(fil_build):
    return run_fil(fil_build, tilt_deg=3.0, duration=3.0, seed=0)


def test_fil_balances_the_twin_from_3_degrees(recovery_run) -> None:
    run = recovery_run
    traj = run.trajectory
    m = run_metrics(traj, recovery(3.0, 3.0))
    assert not m.fallen and traj.armed[1:].all()
    assert m.settling_5pct < 2.5  # s
    assert m.overshoot_pct < 25.0  # % of the 3 deg
    assert m.residual_tilt_rms_deg < 0.3
    assert m.est_rmse_deg < 0.2  # the firmware's own estimate against the twin's truth
    # the software-in-the-loop run of the same scenario (the firmware's Python model, the twin's
    # calibrated SENSOR frames) recovers alike
    with VirtualDevice() as dev:
        sil = run_metrics(run_sil(dev, tilt_deg=3.0, duration=3.0, seed=0), recovery(3.0, 3.0))
    assert m.settling_5pct == pytest.approx(sil.settling_5pct, abs=0.5)
    assert m.u_peak == pytest.approx(sil.u_peak, rel=0.1)


def test_fil_reads_its_sensors_every_period(recovery_run) -> None:
    run = recovery_run
    n = len(run.telemetry)  # one TELEMETRY per 10 ms step: 1 s hold + 3 s
    assert 395 <= n <= 401
    assert min(run.imu_reads) >= n and max(run.imu_reads) <= n + 2
    assert all(t.flags & StateFlag.STANDALONE for t in run.telemetry)
    assert run.errors == [] and run.telemetry[-1].overruns == 0
    assert run.pwm_hz == pytest.approx(16e6 / 510)
    counts = np.array([t.encoder_count for t in run.telemetry])
    hw = run.encoder_at_tick[: len(counts)]
    np.testing.assert_array_equal(counts, hw)  # the firmware's count is the encoder's
    assert abs(counts[-1]) > 1000
    worst = max(t.cycles_loop_max for t in run.telemetry)
    assert worst < 0.3 * 160_000  # the 100 Hz period


@pytest.mark.parametrize("mode", ["kalman_ss", "kalman"])
def test_fil_at_500_hz_with_both_imus(fil_build, mode: str) -> None:
    """The loop at 500 Hz (2 ms = 32 000 cycles): both IMUs read over 400 kHz I2C each period
    (in the background, before the tick), no overrun, and the twin recovers."""
    from poise.sim.twin import DigitalTwin, TwinConfig

    tw = DigitalTwin(TwinConfig(imu_rate_hz=500.0))  # 500 Hz sensors: the loop's dt = 2 ms
    # (the same IMU error models as the default twin's, so fil_build's calib.h fits)
    run = run_fil(fil_build, twin=tw, duration=1.0, mode=mode, telemetry_div=5)
    m = run_metrics(run.trajectory, recovery(3.0, 1.0))
    assert not m.fallen and run.errors == []
    last = run.telemetry[-1]
    assert last.overruns == 0 and len(run.telemetry) == pytest.approx(1000 / 5, abs=2)
    assert last.cycles_loop_max < 0.75 * 32_000
    assert 12_240 < max(t.cycles_imu for t in run.telemetry) < 17_000  # both bursts' bus time
    assert abs(math.degrees(run.trajectory.x[-1, 0])) < 0.5


def test_fil_is_deterministic(fil_build) -> None:
    a = run_fil(fil_build, duration=0.3, seed=3, hold=0.2)
    b = run_fil(fil_build, duration=0.3, seed=3, hold=0.2)
    c = run_fil(fil_build, duration=0.3, seed=4, hold=0.2)
    np.testing.assert_array_equal(a.trajectory.x, b.trajectory.x)
    assert [t.theta for t in a.telemetry] == [t.theta for t in b.telemetry]
    assert not np.array_equal(a.trajectory.x, c.trajectory.x)
