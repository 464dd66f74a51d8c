"""Run files (poise.io.run_file): round trip, torn tails, bad headers, threads, read_imu."""

from __future__ import annotations

import struct
import threading
import time
import zlib
from pathlib import Path

import numpy as np
import pytest

from poise.hardware import SensorSample, VirtualDevice, encode_frame
from poise.hardware.protocol import MsgType
from poise.io import read_imu
from poise.io.read import detect_format
from poise.io.run_file import (
    MAGIC,
    Recorder,
    RecordKind,
    RunFileError,
    pack_imu,
    read_run,
    unpack_imu,
)


def _samples(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    out = np.zeros((n, 6))
    out[:, 0] = 0.01 * rng.standard_normal(n)
    out[:, 1] = 0.1 * rng.standard_normal(n)
    out[:, 2] = 9.81 + 0.05 * rng.standard_normal(n)
    out[:, 3] = 0.1 * rng.standard_normal(n)
    out[:, 4] = 9.81 + 0.05 * rng.standard_normal(n)
    out[:, 5] = rng.uniform(-5, 5, n)
    return out


def _record(path: Path, n: int = 50, *, imu: bool = True, noise: bool = False) -> list:
    """A recording of n SENSOR frames on the Python model; returns the states."""
    data = _samples(n)
    states = []
    with VirtualDevice() as dev, Recorder(path, meta={"device": "virtual"}) as rec:
        rec.attach(dev)
        dev.get_params()
        for k, row in enumerate(data):
            if imu:
                rec.imu(t_sample=k * 0.01, gyr=[0.0, row[0], 0.0], acc=[row[1], 0.5, row[2]],
                        acc2=[row[3], -0.5, row[4]], wheel_speed=row[5])  # fmt: skip
            states.append(dev.sensor(SensorSample(*row)))
            if noise and k == n // 2:
                dev.write_raw(b"\x11\x22" + encode_frame(MsgType.GET_STATE, b"", 7)[:-1] + b"\x00")
                dev.read_event()  # the device's ERROR for the corrupt frame
        rec.note("gains", {"K": np.array([1.0, 2.0, 3.0])})
    return states


def test_round_trip(tmp_path: Path) -> None:
    p = tmp_path / "a.poiserun"
    states = _record(p, 40)
    run = read_run(p)
    s = run.summary
    assert s.dropped_bytes == 0 and s.tail_problem == ""
    assert s.frames["tx"] == {"GET_PARAMS": 1, "SENSOR": 40}
    assert s.frames["rx"] == {"PARAMS": 1, "STATE": 40}
    assert s.sensor_samples == 40 and s.states == 40 and s.imu_samples == 40
    np.testing.assert_array_equal(run.sensor.values, _samples(40).astype(np.float32))
    assert run.states.states == states
    assert np.all(np.diff(run.states.t) >= 0) and np.all(np.diff(run.sensor.t) >= 0)
    assert run.params is not None and run.sensor.dt[0] == run.params.dt
    kinds = [n.kind for n in run.notes]
    assert kinds == ["attach", "gains", "detach"]
    assert run.notes[1].data == {"K": [1.0, 2.0, 3.0]}
    assert run.meta["device"] == "virtual" and run.meta["poise_version"]
    assert run.header.protocol_version >= 1 and "start_monotonic" in run.meta
    np.testing.assert_array_equal(run.imu.sensors["acc"][:, 1], 0.5)


def test_noise_and_corrupt_frames_are_recorded(tmp_path: Path) -> None:
    p = tmp_path / "n.poiserun"
    _record(p, 10, noise=True)
    run = read_run(p)
    assert run.summary.skipped_bytes["tx"] >= 2
    assert run.summary.corrupt["tx"] == 1 and len(run.corrupt("tx")) == 1
    assert run.summary.frames["rx"]["ERROR"] == 1


def test_imu_payload_round_trip() -> None:
    b = pack_imu(t_sample=1.5, wheel_speed=2.0, gyr=[1, 2, 3], mag2=[4, 5, 6])
    t, w, d = unpack_imu(b)
    assert (t, w) == (1.5, 2.0) and sorted(d) == ["gyr", "mag2"]
    np.testing.assert_array_equal(d["mag2"], [4, 5, 6])
    with pytest.raises(ValueError, match="unknown IMU sensor"):
        pack_imu(gyro=[1, 2, 3])
    with pytest.raises(ValueError, match="3 values"):
        pack_imu(acc=[1, 2])
    with pytest.raises(ValueError, match="does not match"):
        unpack_imu(b[:-8])


@pytest.mark.parametrize("cut", [1, 4, 9, 13, 20])
def test_torn_tail_is_dropped_and_counted(tmp_path: Path, cut: int) -> None:
    p = tmp_path / "t.poiserun"
    _record(p, 20)
    full = read_run(p)
    data = p.read_bytes()
    p.write_bytes(data[:-cut])
    run = read_run(p)
    assert run.summary.records == full.summary.records - 1
    assert run.summary.tail_problem == "cut short"
    assert run.summary.dropped_bytes == _last_len(data) - cut


def _last_len(data: bytes) -> int:
    """Bytes of the file's last record (walk the records from the header)."""
    (n,) = struct.unpack_from("<I", data, 12)
    pos = 16 + n + 4
    last = 0
    while pos < len(data):
        (m,) = struct.unpack_from("<I", data, pos)
        last = m + 8
        pos += last
    return last


def test_bad_crc_in_the_last_record(tmp_path: Path) -> None:
    p = tmp_path / "c.poiserun"
    _record(p, 5)
    data = bytearray(p.read_bytes())
    data[-6] ^= 0xFF
    p.write_bytes(bytes(data))
    run = read_run(p)
    assert run.summary.tail_problem == "bad CRC" and run.summary.dropped_bytes == _last_len(data)


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (b"", "not a poise run file"),
        (b"time,gyr_x\n1,2\n", "not a poise run file"),
        (MAGIC + b"\x01\x00", "cut short"),
        (MAGIC + struct.pack("<HHI", 1, 2, 50) + b"{}", "cut short"),
        (MAGIC + struct.pack("<HHI", 99, 2, 2) + b"{}" + b"\0" * 4, "format version 99"),
    ],
)
def test_bad_header_names_the_file(tmp_path: Path, content: bytes, match: str) -> None:
    p = tmp_path / "bad.poiserun"
    p.write_bytes(content)
    with pytest.raises(RunFileError, match=match) as ei:
        read_run(p)
    assert str(p) in str(ei.value)


def test_header_crc_and_json(tmp_path: Path) -> None:
    p = tmp_path / "h.poiserun"
    head = MAGIC + struct.pack("<HHI", 1, 2, 2) + b"{}"
    p.write_bytes(head + struct.pack("<I", zlib.crc32(head) ^ 1))
    with pytest.raises(RunFileError, match="CRC"):
        read_run(p)
    head = MAGIC + struct.pack("<HHI", 1, 2, 2) + b"[]"
    p.write_bytes(head + struct.pack("<I", zlib.crc32(head)))
    with pytest.raises(RunFileError, match="not a JSON object"):
        read_run(p)
    with pytest.raises(FileNotFoundError, match="missing"):
        read_run(tmp_path / "missing.poiserun")


def test_recorder_refuses_an_existing_file_and_closed_use(tmp_path: Path) -> None:
    p = tmp_path / "x.poiserun"
    with Recorder(p) as rec:
        rec.note("hello")
    with pytest.raises(FileExistsError):
        Recorder(p)
    Recorder(p, overwrite=True).close()
    assert rec.closed
    with pytest.raises(RunFileError, match="closed"):
        rec.note("late")
    rec.tap("tx", time.monotonic(), b"ignored")  # a tap after close: ignored, no error
    with pytest.raises(ValueError, match="kind"):
        Recorder(tmp_path / "y.poiserun").note("")


def test_records_reach_the_os_within_the_flush_interval(tmp_path: Path) -> None:
    p = tmp_path / "f.poiserun"
    rec = Recorder(p, flush_interval=0.05)
    try:
        size0 = p.stat().st_size
        rec.note("one")  # the first flush was at creation: this one may wait for the timer
        deadline = time.monotonic() + 0.5
        while p.stat().st_size == size0 and time.monotonic() < deadline:
            time.sleep(0.005)
        waited = 0.5 - (deadline - time.monotonic())
        assert p.stat().st_size > size0 and waited < 0.2
        assert [n.kind for n in read_run(p).notes] == ["one"]  # readable while open
    finally:
        rec.close()


def test_threads_write_whole_records(tmp_path: Path) -> None:
    p = tmp_path / "th.poiserun"
    rec = Recorder(p, flush_interval=0.01)

    def worker(i: int) -> None:
        for k in range(200):
            if k % 2:
                rec.note("w", {"i": i, "k": k})
            else:
                rec.tap("rx", time.monotonic(), bytes([i, k % 256]))

    threads = [threading.Thread(target=worker, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    rec.close()
    run = read_run(p)
    assert run.summary.records == 800 and run.summary.dropped_bytes == 0
    assert sum(1 for c in run.chunks if c.kind == RecordKind.RX) == 400
    assert sorted((n.data["i"], n.data["k"]) for n in run.notes) == sorted(
        (i, k) for i in range(4) for k in range(1, 200, 2)
    )


def test_read_imu_prefers_the_imu_records(tmp_path: Path) -> None:
    p = tmp_path / "i.poiserun"
    _record(p, 30)
    rec = read_imu(p)
    assert rec.source["format"] == "poise-run" and rec.source["samples"] == "imu-records"
    assert rec.has_timestamps and rec.rate_hz == pytest.approx(100.0)
    np.testing.assert_array_equal(rec.acc[:, 1], 0.5)  # the full 3 axes as recorded
    np.testing.assert_array_equal(rec.acc2[:, 1], -0.5)
    assert len(rec.extra["wheel_speed_rad_s"]) == 30


def test_read_imu_from_sensor_frames(tmp_path: Path) -> None:
    p = tmp_path / "s.run"  # any suffix: recognised by its magic
    _record(p, 30, imu=False)
    assert detect_format(p) == "poise-run"
    rec = read_imu(p)
    v = _samples(30).astype(np.float32).astype(np.float64)
    assert rec.source["samples"] == "sensor-frames" and "missing_axes" in rec.source
    assert not rec.has_timestamps and rec.rate_hz == pytest.approx(100.0, rel=1e-6)
    np.testing.assert_array_equal(rec.gyr, np.column_stack([0 * v[:, 0], v[:, 0], 0 * v[:, 0]]))
    np.testing.assert_array_equal(rec.acc[:, [0, 2]], v[:, [1, 2]])
    np.testing.assert_array_equal(rec.acc2[:, [0, 2]], v[:, [3, 4]])
    assert np.all(rec.acc[:, 1] == 0) and np.all(rec.acc2[:, 1] == 0)
    np.testing.assert_array_equal(rec.extra["wheel_speed_rad_s"], v[:, 5])
    assert len(rec.extra["host_t_s"]) == 30
    assert read_imu(p, rate_hz=50.0).rate_hz == 50.0
    assert read_imu(p, format="poise-run").source["samples"] == "sensor-frames"


def test_a_run_without_samples(tmp_path: Path) -> None:
    p = tmp_path / "e.poiserun"
    with VirtualDevice() as dev, Recorder(p) as rec:
        rec.attach(dev)
        dev.get_state()
    with pytest.raises(RunFileError, match="no sensor samples"):
        read_imu(p)


_WRITER = """
import sys, time
from poise.io.run_file import Recorder
rec = Recorder(sys.argv[1])
k = 0
while True:
    rec.note("tick", {"k": k})
    print(k, rec.now(), flush=True)  # the witness: this record was handed to the recorder
    k += 1
    time.sleep(0.002)
"""


def test_kill_9_of_a_writer_loses_at_most_100_ms(tmp_path: Path) -> None:
    """What the recorder was given but the file lacks after ``kill -9`` spans <= 100 ms."""
    import os
    import signal
    import subprocess
    import sys

    p = tmp_path / "w.poiserun"
    proc = subprocess.Popen([sys.executable, "-c", _WRITER, str(p)], stdout=subprocess.PIPE)
    try:
        assert proc.stdout is not None
        lines = [proc.stdout.readline() for _ in range(200)]  # ~0.5 s of records
        assert all(lines)
        time.sleep(0.3)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        rest = proc.stdout.read().split(b"\n")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        if proc.stdout is not None:
            proc.stdout.close()
    given = [ln for ln in lines + rest if ln.strip()]
    k_given, t_given = int(given[-1].split()[0]), float(given[-1].split()[1])
    run = read_run(p)
    ticks = [n for n in run.notes if n.kind == "tick"]
    assert [n.data["k"] for n in ticks] == list(range(len(ticks)))  # a prefix, in order
    lost = t_given - ticks[-1].t
    print(f"writer killed: {k_given + 1 - len(ticks)} of {k_given + 1} records lost, "
          f"spanning {lost * 1e3:.1f} ms; torn tail {run.summary.dropped_bytes} B")  # fmt: skip
    assert 0 <= lost <= 0.100 and len(ticks) >= 200
