"""``poise firmware build | bench | sil | fil | monitor``: help, outputs against the library, the
arming defaults, and errors. Serial ports are pseudo-terminals served by PtyFirmwareServer;
the simavr commands skip (with the reason) without the AVR toolchain."""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path

import pytest
from click.testing import CliRunner

from poise.cli import main
from poise.hardware import (
    ErrorCode,
    FrameDecoder,
    FrameError,
    MsgType,
    PtyFirmwareServer,
    SensorSample,
    VirtualDevice,
    toolchain_problem,
)
from poise.hardware.sil import run_sil
from poise.sim.comparison import run_metrics
from poise.sim.twin import recovery

pytest.importorskip("serial")

REPO_FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"
PROBLEM = toolchain_problem(REPO_FIRMWARE)
needs_toolchain = pytest.mark.skipif(
    PROBLEM is not None, reason=f"firmware toolchain unavailable: {PROBLEM}"
)
G = 9.81


def _run(*args: object):
    return CliRunner().invoke(main, ["firmware", *map(str, args)], catch_exceptions=False)


class Spy:
    """Record the frame types a server receives."""

    def __init__(self, srv: PtyFirmwareServer) -> None:
        self.types: list[int] = []
        dec, feed = FrameDecoder(), srv.model.feed

        def spy(data: bytes) -> bytes:
            self.types += [e.type for e in dec.feed(data) if not isinstance(e, FrameError)]
            return feed(data)

        srv.model.feed = spy  # type: ignore[method-assign]


@pytest.fixture
def server():
    with PtyFirmwareServer() as srv:
        yield srv


@pytest.mark.parametrize("sub", [[], ["build"], ["bench"], ["sil"], ["fil"], ["monitor"]])
def test_help(sub: list[str]) -> None:
    r = _run(*sub, "--help")
    assert r.exit_code == 0 and "Usage:" in r.output
    if sub == ["sil"]:
        assert "--no-arm" in r.output and "estimation only" in r.output


def test_build_names_missing_toolchain(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("PATH", str(tmp_path))  # no make, no avr-gcc
    monkeypatch.setenv("POISE_FIRMWARE_DIR", str(REPO_FIRMWARE))
    r = _run("build", "--out", tmp_path / "b")
    assert r.exit_code == 1
    assert "missing tool(s)" in r.output and "avr-gcc" in r.output
    assert "gcc-avr" in r.output and "libsimavr-dev" in r.output  # the packages to install
    monkeypatch.setenv("POISE_FIRMWARE_DIR", str(tmp_path))
    r = _run("build")
    assert r.exit_code == 1 and "no firmware sources" in r.output


@needs_toolchain
def test_build_prints_sizes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from poise.hardware import firmware_size

    monkeypatch.setenv("POISE_FIRMWARE_DIR", str(REPO_FIRMWARE))
    r = _run("build", "--out", tmp_path)
    assert r.exit_code == 0, r.output
    assert (tmp_path / "poise.elf").is_file() and (tmp_path / "poise-simavr").is_file()
    size = firmware_size(tmp_path / "poise.elf")
    assert f"flash {size.text + size.data} B of 32256 B" in r.stdout
    assert f"RAM {size.data + size.bss} B of 2048 B" in r.stdout


@needs_toolchain
def test_bench_cycle_table(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("POISE_FIRMWARE_DIR", str(REPO_FIRMWARE))
    r = _run("bench", "--samples", 40, "--build-dir", tmp_path)
    assert r.exit_code == 0, r.output
    rows = dict(re.findall(r"^(\w[\w\- ]*?(?:filter|\(5\.5\)|saturation))\s+([\d.]+)", r.stdout,
                           re.M))  # fmt: skip
    kal, comp = float(rows["kalman filter"]), float(rows["complementary filter"])
    ratio = float(re.search(r"filter step only:\s+([\d.]+)", r.stdout).group(1))
    assert ratio == pytest.approx(kal / comp, abs=0.006)  # the printed ratio is of the means
    ss = float(rows["steady-state Kalman filter"])
    ss_ratio = float(re.search(r"steady-state Kalman / complementary.*:\s+([\d.]+)", r.stdout)[1])
    assert ss_ratio == pytest.approx(ss / comp, abs=0.006) and ss < 0.3 * kal  # issue 12, item 4
    assert "40 raw twin samples" in r.stdout and "thesis (Fig. 29" in r.stdout
    assert "running 40 samples" in r.stderr  # progress on stderr


def _metric(text: str, label: str) -> str:
    return re.search(rf"{label}\s+(.+)", text).group(1)


def test_sil_virtual_matches_library() -> None:
    r = _run("sil", "--device", "virtual", "--duration", 1.5, "--seed", 3)
    assert r.exit_code == 0, r.output
    with VirtualDevice() as dev:
        traj = run_sil(dev, tilt_deg=3.0, duration=1.5, seed=3)
    m = run_metrics(traj, recovery(3.0, 1.5))
    assert not m.fallen
    assert _metric(r.stdout, "overshoot:") == f"{m.overshoot_pct:.1f} % of the initial tilt"
    assert _metric(r.stdout, r"peak \|u\|:").startswith(f"{m.u_peak:.2f} V")
    settle = "not reached" if math.isnan(m.settling_5pct) else f"{m.settling_5pct:.3g} s"
    assert _metric(r.stdout, "settling time to 5 %:") == settle
    assert "device armed" in r.stdout and "not reported" in r.stdout


def test_sil_with_the_steady_state_kalman_filter(server) -> None:
    """--filter kalman-ss: the gain of the run's parameters is uploaded before the run."""
    spy = Spy(server)
    r = _run("sil", "--device", server.path, "--timeout", 10, "--duration", 1.0,
             "--reset-delay", 0, "--arm", "--filter", "kalman-ss")  # fmt: skip
    assert r.exit_code == 0, r.output
    assert "estimator:  firmware kalman-ss" in r.stdout
    i = spy.types.index(MsgType.SET_KF_GAIN)
    assert spy.types[i - 1] == MsgType.SET_PARAMS and MsgType.SENSOR in spy.types[i:]
    from poise.hardware import KalmanGain, Mode
    from poise.hardware.sil import sil_params
    from poise.sim.twin import DigitalTwin

    tw = DigitalTwin()
    want = KalmanGain.for_params(sil_params(tw.mu, tw.timing.sensor_dt).as_float32())
    assert server.model.kf_gain == want.as_float32() and server.model.mode == Mode.KALMAN_SS


def test_sil_serial_port_defaults_to_no_arm(server) -> None:
    spy = Spy(server)
    r = _run("sil", "--device", server.path, "--timeout", 10, "--duration", 0.5, "--reset-delay", 0)
    assert r.exit_code == 0, r.output
    assert MsgType.ARM not in spy.types and MsgType.SENSOR in spy.types
    assert "never armed" in r.stdout and "motor output stayed 0" in r.stdout
    assert "(serial port)" in r.stdout and not server.model.armed


def test_sil_serial_port_arms_only_when_asked(server) -> None:
    spy = Spy(server)
    r = _run(
        "sil",
        "--device",
        server.path,
        "--timeout",
        10,
        "--duration",
        0.5,
        "--reset-delay",
        0,
        "--arm",
    )
    assert r.exit_code == 0, r.output
    assert MsgType.ARM in spy.types
    assert "WARNING" in r.stderr and "motor" in r.stderr
    assert spy.types[-1] == MsgType.DISARM and not server.model.armed  # disarmed on close


@needs_toolchain
def test_sil_simavr_reports_cycles(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("POISE_FIRMWARE_DIR", str(REPO_FIRMWARE))
    r = _run("sil", "--device", "simavr", "--build-dir", tmp_path, "--duration", 0.5,
             "--filter", "complementary")  # fmt: skip
    assert r.exit_code == 0, r.output
    costs = re.findall(r"^  (dual-accel angle|complementary filter|LQR)\s+(\d+) cycles", r.stdout,
                       re.M)  # fmt: skip
    assert len(costs) == 3 and all(int(c) > 0 for _, c in costs)


def test_monitor_reads_states_to_csv(server, tmp_path: Path) -> None:
    # the board has run a few cycles: a tilted, turning body
    th = math.radians(5.0)
    s = SensorSample(0.2, -G * math.sin(th), G * math.cos(th), -G * math.sin(th),
                     G * math.cos(th), 1.5)  # fmt: skip
    for _ in range(3):
        server.model.feed(s.encode())
    want = server.model.state()
    out = tmp_path / "states.csv"
    r = _run("monitor", server.path, "--count", 4, "--rate", 200, "--csv", out,
             "--reset-delay", 0)  # fmt: skip
    assert r.exit_code == 0, r.output
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 4
    for row in rows:
        assert int(row["seq"]) == want.seq == 3
        assert float(row["theta_rad"]) == pytest.approx(want.theta, rel=1e-6)
        assert float(row["rate_rad_s"]) == pytest.approx(want.rate, rel=1e-6)
        assert row["armed"] == "0" and row["mode"] == "kalman"
    lines = [ln for ln in r.stdout.splitlines() if re.match(r"\s+\d+\.\d+\s+3\s", ln)]
    assert len(lines) == 4
    assert f"{math.degrees(want.theta):.3f}" in lines[0]
    assert "4 states read" in r.stderr


def test_monitor_errors(server) -> None:
    r = _run("monitor")
    assert r.exit_code == 2 and "PORT" in r.output
    r = _run("monitor", "/dev/poise-no-such-port", "--reset-delay", 0)
    assert r.exit_code == 1 and "no serial port '/dev/poise-no-such-port'" in r.output
    server.paused.set()
    r = _run("monitor", server.path, "--reset-delay", 0, "--timeout", 0.05, "--count", 1)
    assert r.exit_code == 1 and server.path in r.output and "GET_STATE" in r.output


def test_sil_json_and_checked_numbers(tmp_path: Path) -> None:
    js = tmp_path / "sil.json"
    r = _run("sil", "--device", "virtual", "--duration", 1.0, "--seed", 3, "--json", js)
    assert r.exit_code == 0, r.output
    d = json.loads(js.read_text())
    assert d["device"] == "virtual" and d["armed"] is True and d["seed"] == 3
    assert set(d["metrics"]) >= {"overshoot_pct", "u_peak", "est_rmse_deg"}
    assert f"wrote {js}" in r.stderr and "overshoot:" in r.stdout
    for opt, value in (("--duration", "nan"), ("--tilt-deg", "inf"), ("--timeout", "nan")):
        r = _run("sil", "--device", "virtual", opt, value)
        assert r.exit_code == 2 and f"Invalid value for '{opt}'" in r.output


@needs_toolchain
def test_fil_json_holds_the_metrics_faults_and_errors(tmp_path: Path) -> None:
    """fil --json: the recovery metrics, the loop's cycles, the faults injected and every ERROR
    frame, the same as the text; ``--json -`` puts the JSON on stdout instead of the text."""
    build, js = tmp_path / "b", tmp_path / "fil.json"
    r = _run("fil", "--duration", 0.4, "--fault", "dead@0.1:1", "--build-dir", build,
             "--json", js)  # fmt: skip
    assert r.exit_code == 0, r.output
    d = json.loads(js.read_text())
    assert f"wrote {js}" in r.stderr
    assert d["estimator"] == "kalman" and d["rate_hz"] == 100 and d["seed"] == 0
    assert d["faults"] == [{"kind": "dead", "at": 0.1, "imu": 1, "count": 1000}]
    errors = [(e["code"], e["detail"]) for e in d["errors"]]
    assert errors[:2] == [("I2C_NACK", 0x69), ("IMU_MISSING", 0x69)]
    text = re.findall(r"ERROR (\w+) \(detail 0x([0-9A-F]{2})\)", r.stdout)
    assert errors == [(c, int(x, 16)) for c, x in text]
    assert all(e["value"] == ErrorCode[e["code"]] for e in d["errors"])
    loop = d["loop"]
    worst = int(re.search(r"loop step worst (\d+) cycles of 160000", r.stdout).group(1))
    assert loop["period_cycles"] == 160_000 and loop["worst_step_cycles"] == worst
    assert 0 < worst < 160_000 and loop["worst_step_of_period"] == pytest.approx(worst / 160e3)
    assert set(d["metrics"]) >= {"fallen", "overshoot_pct", "u_peak", "est_rmse_deg"}
    assert d["pwm_hz"] == pytest.approx(16e6 / 510, rel=1e-3) and len(d["imu_reads"]) == 2

    r = _run("fil", "--duration", 0.4, "--build-dir", build, "--json")  # alone: stdout
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)  # the JSON only, no text
    assert d["faults"] == [] and d["errors"] == [] and d["loop"]["overruns"] == 0
    assert not d["metrics"]["fallen"] and d["loop"]["telemetry_frames"] >= 100


def test_monitor_quiet_with_csv_prints_nothing(server, tmp_path: Path) -> None:
    out = tmp_path / "s.csv"
    r = _run("monitor", server.path, "--count", 2, "--rate", 200, "--csv", out,
             "--reset-delay", 0, "-q")  # fmt: skip
    assert r.exit_code == 0, r.output
    assert r.stdout == "" and r.stderr == "" and len(list(csv.DictReader(out.open()))) == 2
    r = _run("monitor", server.path, "--count", 1, "--rate", "nan", "--reset-delay", 0)
    assert r.exit_code == 2 and "Invalid value for '--rate'" in r.output


def test_monitor_skips_a_malformed_reply(server, tmp_path: Path) -> None:
    """Issue 11: a CRC-valid STATE with an unknown mode byte printed a traceback."""
    import struct

    from poise.hardware.protocol import STATE_FMT, encode_frame

    sent = []

    def mangle(data: bytes) -> bytes:
        sent.append(data)
        if len(sent) == 2:  # the second reply: same length, mode byte 9, valid CRC
            v = list(struct.unpack(STATE_FMT, data[4:-2]))
            v[7] = 9
            return encode_frame(MsgType.STATE, struct.pack(STATE_FMT, *v), data[3])
        return data

    server.mangle = mangle
    out = tmp_path / "states.csv"
    r = _run("monitor", server.path, "--count", 4, "--rate", 200, "--csv", out,
             "--reset-delay", 0)  # fmt: skip
    assert r.exit_code == 0, r.output
    assert "skipped a reply: malformed STATE reply" in r.stderr and "mode byte 9" in r.stderr
    assert "3 states read" in r.stderr and "1 malformed reply skipped" in r.stderr
    assert len(list(csv.DictReader(out.open()))) == 3


def test_monitor_counts_lost_replies_and_reports_the_link(server, tmp_path: Path) -> None:
    """A lost or corrupt reply is a state unknown: skipped and counted, not a crash; the link's
    counters and latency histograms come out on stderr and in --json."""
    import json

    from poise.hardware.faults import FaultyLink, LinkFaults

    link = FaultyLink(LinkFaults(drop_rx=0.2, flip_rx=0.1), seed=3)
    server.mangle = link.to_host
    js = tmp_path / "link.json"
    r = _run("monitor", server.path, "--count", 40, "--rate", 500, "--timeout", 0.05,
             "--reset-delay", 0, "--json", js)  # fmt: skip
    assert r.exit_code == 0, r.output
    d = json.loads(js.read_text())
    lost = link.applied.get("drop_rx", 0) + link.applied.get("flip_rx", 0)
    assert d["lost"] >= 1 and d["states"] + d["lost"] == 40 == d["asked"]
    assert d["link"]["timeouts"] == d["lost"] and d["link"]["matched"] >= d["states"]
    assert lost >= d["lost"] and d["round_trip"]["count"] >= d["states"]
    assert d["poll_lateness"]["count"] == 40 and d["poll_period_s"] == pytest.approx(0.002)
    assert "lost (state unknown)" in r.stderr and "link: sent" in r.stderr
    assert "round trip: p50" in r.stderr and "loop lateness: p50" in r.stderr


def test_monitor_gives_up_when_the_board_stops_answering(server) -> None:
    seen = []

    def stop_after_two(data: bytes) -> bytes:  # the start-up probe, one poll, then silence
        seen.append(data)
        return data if len(seen) <= 2 else b""

    server.garble = stop_after_two
    from poise.hardware import DisarmUnconfirmedWarning

    with (
        pytest.warns(DisarmUnconfirmedWarning, match="could not confirm"),
        pytest.raises(Exception, match=r"3 replies in a row lost"),
    ):
        CliRunner().invoke(
            main, ["--debug", "firmware", "monitor", server.path, "--count", 10, "--timeout",
                   "0.05", "--reset-delay", "0", "--max-lost", "3"],
            catch_exceptions=False,
        )  # fmt: skip
