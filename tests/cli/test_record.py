"""``poise record`` and ``poise replay``: outputs, replay equality, the commands that read a
run file (fuse, calibrate, noise), the safety defaults, and the kill test (``kill -9`` of a
recording in progress loses at most 100 ms)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from poise.cli import main
from poise.io.run_file import read_run


def _run(*args: object):
    return CliRunner().invoke(main, [*map(str, args)], catch_exceptions=False)


@pytest.fixture(scope="module")
def run_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 2 s (+1 s hold) twin recovery recorded from the Python model."""
    p = tmp_path_factory.mktemp("record") / "twin.poiserun"
    r = _run("record", "virtual", "-o", p, "--duration", 2, "--seed", 4, "--json", "-")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["mode"] == "sil" and out["armed"] and not out["interrupted"]
    s = out["summary"]
    assert s["sensor_samples"] == s["imu_samples"] == 301 and s["dropped_bytes"] == 0
    return p


def test_record_summary_and_notes(run_path: Path) -> None:
    run = read_run(run_path)
    kinds = [n.kind for n in run.notes]
    assert kinds[:2] == ["attach", "sil"] and "stop" in kinds
    stop = next(n for n in run.notes if n.kind == "stop")
    assert stop.data["stats"]["sent"] > 300 and "latency" in stop.data
    assert run.meta["device"] == "virtual" and run.meta["imu_calibrated"] is False


def test_a_realtime_recording_holds_the_loop_lateness(tmp_path: Path) -> None:
    p = tmp_path / "rt.poiserun"
    r = _run("record", "virtual", "-o", p, "--duration", 0.3, "--realtime", "-q")
    assert r.exit_code == 0, r.output
    stop = next(n for n in read_run(p).notes if n.kind == "stop")
    late = stop.data["loop_lateness"]
    assert late["count"] == 131 and 0.0 <= late["p50_s"] < 0.01 and late["bins"]
    assert stop.data["stats"]["timeouts"] == 0 and stop.data["latency"]["count"] > 130


def test_replay_virtual_is_equal(run_path: Path, tmp_path: Path) -> None:
    out = tmp_path / "again.poiserun"
    r = _run("replay", run_path, "--speed", "max", "-o", out, "--json", "-")
    assert r.exit_code == 0, r.output
    res = json.loads(r.stdout)
    assert res["equal"] and res["device"] == "virtual" and res["missing"] == 0
    assert all(v == 0 for v in res["max_abs"].values())
    again = read_run(out)
    assert again.summary.frames["tx"] == read_run(run_path).summary.frames["tx"]
    text = _run("replay", run_path, "--speed", 0).output
    assert "EQUAL" in text and "theta" in text


def test_replay_speed_option(run_path: Path) -> None:
    r = CliRunner().invoke(main, ["replay", str(run_path), "--speed", "-2"])
    assert r.exit_code == 2 and "positive factor" in r.output


def test_fuse_calibrate_noise_read_a_run(run_path: Path, tmp_path: Path) -> None:
    o = tmp_path / "orient.csv"
    r = _run("fuse", run_path, "--filter", "complementary", "-o", o)
    assert r.exit_code == 0, r.output
    assert o.is_file() and sum(1 for line in o.open() if not line.startswith("#")) == 302
    cal = tmp_path / "cal.json"
    r = _run("calibrate", "gyro", run_path, "-o", cal, "--no-figures", "--min-static-s", 0.5)
    assert r.exit_code == 0, r.output
    bias_y = json.loads(cal.read_text())["sensors"]["gyr"]["bias"][1]
    assert bias_y == pytest.approx(-0.0308, abs=0.003)  # the twin's thesis bias, -1.764 deg/s
    r = _run("noise", run_path, "--no-figures", "--json", "-")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["samples"] > 50


def test_poll_mode_and_refusals(tmp_path: Path) -> None:
    p = tmp_path / "poll.poiserun"
    r = _run("record", "virtual", "-o", p, "--poll", 50, "--duration", 0.3, "--json", "-")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["mode"] == "poll" and 5 <= out["states_read"] <= 20
    assert out["summary"]["frames"]["tx"]["GET_STATE"] == out["states_read"]
    again = CliRunner().invoke(main, ["record", "virtual", "-o", str(p), "--poll", "5"])
    assert again.exit_code == 1 and "--force" in again.output
    both = CliRunner().invoke(main, ["record", "virtual", "-o", str(p), "--poll", "5", "--arm"])
    assert both.exit_code == 2 and "never arms" in both.output
    same = CliRunner().invoke(main, ["replay", str(p), "-o", str(p), "--force"])
    assert same.exit_code == 2 and "input" in same.output


def _kill_once(tmp_path: Path, after: float, sig: int = signal.SIGKILL) -> tuple[float, object]:
    p = tmp_path / f"kill-{after:g}-{time.monotonic_ns()}.poiserun"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "poise", "record", "virtual", "-o", str(p), "--realtime",
         "--duration", "60", "-q"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:  # until ~150 samples are in (steady state)
            if p.exists() and p.stat().st_size > 30_000:
                break
            if proc.poll() is not None:
                pytest.fail(f"poise record exited early: {proc.stderr.read().decode()}")
            time.sleep(0.02)
        time.sleep(after)
        t_kill = time.monotonic()  # CLOCK_MONOTONIC: the same clock in both processes
        os.kill(proc.pid, sig)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stderr.close()
    assert proc.returncode == (-signal.SIGKILL if sig == signal.SIGKILL else 0)
    run = read_run(p)  # readable: the torn tail (if any) is dropped
    last = run.meta["start_monotonic"] + max(c.t for c in run.chunks)
    return t_kill - last, run


def test_kill_9_loses_at_most_100_ms(tmp_path: Path) -> None:
    lost, run = _kill_once(tmp_path, 1.0)
    print(f"kill -9 after a 1 s realtime recording: {lost * 1e3:.1f} ms of data lost, "
          f"{run.summary.dropped_bytes} bytes of a torn tail dropped")  # fmt: skip
    assert 0 <= lost <= 0.100
    assert run.summary.sensor_samples > 50 and run.summary.imu_samples > 50
    rec = run.to_recording()
    assert len(rec) == run.summary.imu_samples


def test_a_serial_board_is_recorded_without_arming(tmp_path: Path) -> None:
    pytest.importorskip("serial")
    from poise.hardware import MsgType, PtyFirmwareServer

    p = tmp_path / "board.poiserun"
    with PtyFirmwareServer() as srv:
        r = _run("record", srv.path, "-o", p, "--duration", 0.3, "--reset-delay", 0,
                 "--json", "-")  # fmt: skip
        assert r.exit_code == 0, r.output
        assert json.loads(r.stdout)["armed"] is False
        run = read_run(p)
        tx = [e.frame.type for e in run.frames("tx")]
        assert MsgType.ARM not in tx and tx[-1] == MsgType.DISARM  # the close's DISARM
        assert run.meta["serial_port"] is True
        r = _run("replay", p, "--device", srv.path, "--speed", 0, "--reset-delay", 0,
                 "--json", "-")  # fmt: skip
        assert r.exit_code == 0, r.output
        res = json.loads(r.stdout)
        assert res["skipped_arm"] == 0 and res["missing"] == 0
        assert res["equal"] and res["paired"] == len(tx)  # frame by frame, in lock step


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_ctrl_c_and_sigterm_close_the_recording(tmp_path: Path, sig: int) -> None:
    _, run = _kill_once(tmp_path, 0.2, sig)
    assert run.summary.dropped_bytes == 0 and run.summary.tail_problem == ""
    stop = [n for n in run.notes if n.kind == "stop"]
    assert len(stop) == 1 and stop[0].data["interrupted"] is True
    assert run.notes[-1].kind == "detach"
