"""Firmware in the loop, injected faults: a NACK, a stuck bus, a dead IMU each end disarmed
with the right ERROR frame; encoder noise is survived (and counted)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from poise.hardware import ErrorCode, StateFlag
from poise.hardware.fil import FilFault, run_fil

from .conftest import needs_toolchain

pytestmark = needs_toolchain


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
    run = run_fil(fil_build, duration=0.8, faults=(fault,), hold=0.3)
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
    else:  # a lasting one: no step completes after it
        assert last.tick < len(run.telemetry) - 20


def test_encoder_noise_is_survived_and_counted(fil_build) -> None:
    """Noise pulses on the encoder lines: no crash, no disarm, no overrun; invalid transitions
    are counted, and pulses seen mid-way by the interrupt make the count drift a little."""
    noise = FilFault("encoder_noise", 0.2, count=40)
    run = run_fil(fil_build, duration=1.0, faults=(noise,), hold=0.3)
    traj = run.trajectory
    assert not traj.info["fallen"] and traj.armed[1:].all() and run.errors == []
    last = run.telemetry[-1]
    assert last.encoder_errors > 500 and last.overruns == 0
    assert run.noise_pulses > 2500
    drift = abs(last.encoder_count - run.encoder_at_tick[len(run.telemetry) - 1])
    assert drift < 0.2 * run.noise_pulses  # counts, not a runaway
    assert abs(math.degrees(traj.x[-1, 0])) < 1.0


def test_cli_fil_reports_the_fault(tmp_path) -> None:
    import re

    from click.testing import CliRunner

    from poise.cli import main

    args = ["firmware", "fil", "--duration", "0.4", "--fault", "dead@0.1:1",
            "--build-dir", str(tmp_path / "b")]  # fmt: skip
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    assert "ERROR I2C_NACK (detail 0x69)" in res.output and "IMU_MISSING" in res.output
    m = re.search(r"loop step worst (\d+) cycles of 160000", res.output)
    assert m and 0 < int(m.group(1)) < 160_000
    bad = CliRunner().invoke(main, ["firmware", "fil", "--fault", "melt@1"])
    assert bad.exit_code == 2 and "KIND@TIME" in bad.output
