"""Recording the twin in the loop and replaying it (poise.hardware.recording, .replay).

A run recorded from the Python model or the simavr firmware and replayed into a fresh device
of the same kind gives the same replies byte for byte (simavr skipped without the toolchain).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from poise.hardware import DeviceError, DeviceState, MsgType, SimulatedDevice, VirtualDevice
from poise.hardware.recording import link_snapshot, record_sil, sil_samples
from poise.hardware.replay import STATE_FIELDS, replay_run
from poise.io.run_file import Recorder, read_run


def _fresh(kind: str, request: pytest.FixtureRequest):
    if kind == "virtual":
        return VirtualDevice()
    return SimulatedDevice(request.getfixturevalue("firmware_build"))


@pytest.mark.parametrize("kind", ["virtual", "simavr"])
def test_replay_gives_the_same_estimates_bit_for_bit(
    kind: str, tmp_path: Path, request: pytest.FixtureRequest
) -> None:
    p = tmp_path / f"{kind}.poiserun"
    with _fresh(kind, request) as dev, Recorder(p, meta={"device": kind}) as rec:
        rec.attach(dev)
        traj = record_sil(dev, rec, duration=1.0, seed=3, arm=True)
        rec.note("stop", link_snapshot(dev))
    run = read_run(p)
    n = sil_samples(1.0)
    assert run.summary.sensor_samples == n == run.summary.imu_samples
    pairs = zip(run.requests(), run.replies(), strict=True)  # lock step
    replies = [DeviceState.from_payload(r.frame.payload) for q, r in pairs
               if q.frame.type == MsgType.SENSOR]  # fmt: skip
    assert replies == traj.info["device_states"]
    with _fresh(kind, request) as dev:
        res = replay_run(run, dev, speed=0)
    assert res.equal, res.as_dict()
    assert res.missing == 0 and res.paired == res.requests == res.identical
    assert all(res.max_abs[f] == 0.0 for f in STATE_FIELDS)
    assert not any(res.mismatches.values())
    assert res.replayed == run.states.states  # the estimates, bit for bit
    theta = np.array([s.theta for s in res.replayed])
    assert np.ptp(theta) > 0.01  # a real recovery, not a constant


def test_replay_reports_the_differences(tmp_path: Path) -> None:
    p = tmp_path / "r.poiserun"
    with VirtualDevice() as dev, Recorder(p, meta={"device": "virtual"}) as rec:
        rec.attach(dev)
        record_sil(dev, rec, duration=0.5, seed=1, mode="kalman")
    run = read_run(p)
    with VirtualDevice() as dev:  # the ARM frame skipped: u stays 0, the rest agrees
        res = replay_run(run, dev, speed=0, allow_arm=False, mode="frames")
    assert res.skipped_arm == 1 and not res.equal
    assert res.mismatches["armed"] > 0 and res.max_abs["u"] > 0
    assert res.max_abs["theta_acc"] == 0.0
    assert not any(s.armed for s in res.replayed)


def test_replay_paces_at_the_speed(tmp_path: Path) -> None:
    p = tmp_path / "s.poiserun"
    with VirtualDevice() as dev, Recorder(p) as rec:
        rec.attach(dev)
        record_sil(dev, rec, duration=0.05, realtime=True)  # 1.05 s of samples at 100 Hz
    run = read_run(p)
    assert run.summary.duration > 1.0
    with VirtualDevice() as dev:
        res = replay_run(run, dev, speed=4.0)
    assert res.recorded_duration / 4 <= res.elapsed < res.recorded_duration / 4 + 0.2
    assert res.equal


def test_replay_refuses_another_protocol(tmp_path: Path) -> None:
    from dataclasses import replace

    p = tmp_path / "v.poiserun"
    with VirtualDevice() as dev, Recorder(p) as rec:
        rec.attach(dev)
        dev.get_state()
    run = read_run(p)
    old = replace(run, header=replace(run.header, protocol_version=run.header.protocol_version + 7))
    with VirtualDevice() as dev, pytest.raises(DeviceError, match="protocol version"):
        replay_run(old, dev)
    with VirtualDevice() as dev, pytest.raises(ValueError, match="speed"):
        replay_run(run, dev, speed=-1)


def test_replay_to_a_serial_board_never_arms_it(tmp_path: Path) -> None:
    pytest.importorskip("serial")
    from poise.hardware import PtyFirmwareServer, SerialDevice

    p = tmp_path / "a.poiserun"
    with VirtualDevice() as dev, Recorder(p, meta={"device": "virtual"}) as rec:
        rec.attach(dev)
        record_sil(dev, rec, duration=0.2, arm=True)
    run = read_run(p)
    assert run.summary.frames["tx"]["ARM"] == 1
    q = tmp_path / "b.poiserun"
    with (
        PtyFirmwareServer() as srv,
        SerialDevice(srv.path, reset_delay=0) as dev,
        Recorder(q) as rec,
    ):
        rec.attach(dev)
        res = replay_run(run, dev, speed=0)  # allow_arm defaults to False on a board
    assert res.skipped_arm == 1 and res.missing == 0
    assert not any(s.armed for s in res.replayed)
    sent = read_run(q).frames("tx")
    assert sent and not any(e.frame.type == MsgType.ARM for e in sent)
