"""Firmware in the loop: the unchanged firmware in standalone mode on simulated hardware
(I2C IMUs, encoder, PWM) balances the digital twin; injected faults end disarmed with the
right ERROR frame."""

from __future__ import annotations

import math

import numpy as np
import pytest

from poise.hardware import ErrorCode, StateFlag, VirtualDevice
from poise.hardware.fil import FilFault, run_fil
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


def test_fil_is_deterministic(fil_build) -> None:
    a = run_fil(fil_build, duration=0.5, seed=3)
    b = run_fil(fil_build, duration=0.5, seed=3)
    c = run_fil(fil_build, duration=0.5, seed=4)
    np.testing.assert_array_equal(a.trajectory.x, b.trajectory.x)
    assert [t.theta for t in a.telemetry] == [t.theta for t in b.telemetry]
    assert not np.array_equal(a.trajectory.x, c.trajectory.x)


@pytest.mark.parametrize(
    ("fault", "codes"),
    [
        (FilFault("nack", 0.3, imu=0, count=3), [(ErrorCode.I2C_NACK, 0x68)]),
        (FilFault("stuck", 0.3, count=0), [(ErrorCode.I2C_STUCK, 0x68)]),
        (FilFault("stuck", 0.3, count=5), [(ErrorCode.I2C_STUCK, 0x68)]),
        (FilFault("dead", 0.3, imu=1), [(ErrorCode.I2C_NACK, 0x69), (ErrorCode.IMU_MISSING, 0x69)]),
    ],
    ids=["nack", "stuck", "stuck-released", "dead-imu"],
)
def test_faults_end_disarmed_with_their_error(fil_build, fault, codes) -> None:
    run = run_fil(fil_build, duration=0.8, faults=(fault,))
    assert [(e.code, e.detail) for e in run.errors] == codes
    last = run.telemetry[-1]
    assert not last.armed and last.u == 0.0 and last.flags & StateFlag.SENSOR_FAULT
    traj = run.trajectory
    before = traj.t < fault.at
    assert traj.armed[1:][before[1:]].all()  # armed until the fault
    k = int(np.argmax(traj.t >= fault.at + 0.03))
    assert not traj.armed[k:].any() and np.all(traj.u[k:] == 0.0)  # then the motor is off
    if fault.kind in ("nack", "stuck") and fault.count:  # a transient fault: reads resume
        assert last.tick > 0.9 * len(run.telemetry) and last.last_error == codes[-1][0]


def test_encoder_noise_is_survived_and_counted(fil_build) -> None:
    """Noise pulses on the encoder lines: no crash, no disarm, no overrun; invalid transitions
    are counted, and pulses seen mid-way by the interrupt make the count drift a little."""
    run = run_fil(fil_build, duration=1.5, faults=(FilFault("encoder_noise", 0.2, count=40),))
    traj = run.trajectory
    assert not traj.info["fallen"] and traj.armed[1:].all() and run.errors == []
    last = run.telemetry[-1]
    assert last.encoder_errors > 1000 and last.overruns == 0
    assert run.noise_pulses > 4000
    drift = abs(last.encoder_count - run.encoder_at_tick[len(run.telemetry) - 1])
    assert drift < 0.2 * run.noise_pulses  # counts, not a runaway
    assert abs(math.degrees(traj.x[-1, 0])) < 1.0
