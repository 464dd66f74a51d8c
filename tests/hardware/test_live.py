"""LiveRig: the twin in real time with a device in the loop; commands and the safety rules."""

from __future__ import annotations

import math
import time

import pytest

from poise.hardware import DeviceTimeout, VirtualDevice
from poise.hardware.live import COMMANDS, LiveRig, RigCommandError
from poise.hardware.telemetry import TELEMETRY_COLUMNS


class FlakyDevice(VirtualDevice):
    """A virtual device whose SENSOR replies (and DISARM replies) can be made to time out."""

    fail_sensor = False
    fail_disarm = False

    def sensor(self, sample):
        if self.fail_sensor:
            raise DeviceTimeout("no reply (test)")
        return super().sensor(sample)

    def disarm(self):
        if self.fail_disarm:
            raise DeviceTimeout("no reply (test)")
        return super().disarm()


def wait_for(cond, timeout=3.0):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if cond():
            return True
        time.sleep(0.01)
    return cond()


@pytest.fixture
def rig():
    r = LiveRig(FlakyDevice(), name="virtual", grace=0.2).start()
    yield r
    r.stop()


def test_it_runs_in_real_time_disarmed_with_the_body_held(rig):
    assert rig.armed is False
    n0, t0 = rig.telemetry.count, time.monotonic()
    time.sleep(0.5)
    rate = (rig.telemetry.count - n0) / (time.monotonic() - t0)
    assert 30 < rate < 130  # 100 Hz; not faster, and with room for a loaded machine
    rows = rig.telemetry.last(20)
    col = dict(zip(TELEMETRY_COLUMNS, rows.T, strict=True))
    assert (col["armed"] == 0).all() and (col["u"] == 0).all() and (col["held"] == 1).all()
    assert col["theta"][-1] == pytest.approx(math.radians(3.0))
    assert abs(col["theta_hat"][-1] - col["theta"][-1]) < math.radians(1.0)  # converged
    st = rig.status()
    assert st["armed"] is False and st["held"] and st["mode"] == "kalman"
    assert st["lateness"]["count"] > 0 and st["link"]["matched"] > 0


def test_arming_needs_the_confirmation_and_a_client(rig):
    with pytest.raises(RigCommandError, match="confirm"):
        rig.call("arm")
    with pytest.raises(RigCommandError, match="confirm"):
        rig.call("arm", confirm="yes")
    with pytest.raises(RigCommandError, match="client"):
        rig.call("arm", confirm=True)
    assert rig.armed is False
    rig.attach_client()
    assert rig.call("arm", confirm=True) == {"armed": True}
    assert rig.armed is True


def test_armed_it_balances_the_released_body(rig):
    rig.attach_client()
    time.sleep(0.3)
    rig.call("arm", confirm=True)
    rig.call("release")
    time.sleep(1.5)
    rows = rig.telemetry.last(20)
    theta = rig.telemetry.column(rows, "theta")
    assert rig.armed is True and abs(theta).max() < math.radians(2.0)
    assert (rig.telemetry.column(rows, "held") == 0).all()


def test_the_last_client_leaving_disarms_after_the_grace_period(rig):
    rig.attach_client()
    rig.attach_client()
    rig.call("arm", confirm=True)
    rig.detach_client()
    time.sleep(0.4)
    assert rig.armed is True  # one client still watches
    rig.detach_client()
    t0 = time.monotonic()
    assert wait_for(lambda: rig.armed is False, 3.0)
    assert 0.15 < time.monotonic() - t0 < 2.0  # grace 0.2 s; a loaded machine adds latency
    assert any("no client" in text for _, text in rig.status()["events"])


def test_a_client_back_within_the_grace_period_keeps_it_armed(rig):
    rig.attach_client()
    rig.call("arm", confirm=True)
    rig.detach_client()
    rig.attach_client()  # a page reload
    time.sleep(0.4)
    assert rig.armed is True


def test_a_link_failure_disarms_and_an_unconfirmed_disarm_is_unknown(rig):
    dev = rig.device
    rig.attach_client()
    rig.call("arm", confirm=True)
    dev.fail_sensor = True
    assert wait_for(lambda: rig.status()["link_errors"] > 0)
    assert wait_for(lambda: rig.armed is False)
    dev.fail_sensor = False
    rig.call("arm", confirm=True)
    dev.fail_sensor = dev.fail_disarm = True
    assert wait_for(lambda: rig.armed is None)
    assert any("NOT CONFIRMED" in text for _, text in rig.status()["events"])
    n = rig.telemetry.count
    assert wait_for(lambda: rig.telemetry.count >= n + 5)
    rows = rig.telemetry.since(n)[1]
    assert all(math.isnan(v) for v in rig.telemetry.column(rows, "armed"))
    assert (rig.telemetry.column(rows, "u") == 0).all()  # no command: the plant gets 0 V
    dev.fail_sensor = dev.fail_disarm = False
    rig.call("disarm")
    assert rig.armed is False


def test_stop_disarms(rig):
    rig.attach_client()
    rig.call("arm", confirm=True)
    rig.stop()
    assert not rig.running and rig.armed is False
    assert rig.device.get_state().armed is False
    with pytest.raises(RigCommandError, match="not running"):
        rig.submit("disarm")


def test_mode_and_parameters_only_disarmed(rig):
    rig.attach_client()
    rig.call("arm", confirm=True)
    with pytest.raises(RigCommandError, match="disarmed"):
        rig.call("set_params", r=1e-3)
    with pytest.raises(RigCommandError, match="disarmed"):
        rig.call("set_mode", mode="complementary")
    rig.call("disarm")
    out = rig.call("set_params", r=1e-3, comp_gain=0.9)
    assert out["r"] == pytest.approx(1e-3) and out["comp_gain"] == pytest.approx(0.9)
    assert rig.device.get_params().r == pytest.approx(1e-3)
    with pytest.raises(RigCommandError, match="dt"):
        rig.call("set_params", dt=0.02)
    with pytest.raises(RigCommandError, match="refused"):
        rig.call("set_params", comp_gain=1.5)
    assert rig.call("set_mode", mode="complementary") == {"mode": "complementary"}
    with pytest.raises(RigCommandError, match="kalman"):
        rig.call("set_mode", mode="magic")


def test_gain_upload_only_disarmed_and_checked(rig):
    k0, u0 = list(rig.status()["K"]), rig.status()["u_max"]
    rig.attach_client()
    rig.call("arm", confirm=True)
    with pytest.raises(RigCommandError, match="disarmed"):
        rig.call("set_gains", k_theta=-40.0)
    rig.call("disarm")
    out = rig.call("set_gains", k_theta=-40.0, u_max=6.0)
    assert out["k_theta"] == pytest.approx(-40.0) and out["u_max"] == pytest.approx(6.0)
    assert out["k_rate"] == pytest.approx(k0[1], rel=1e-6)  # the others kept
    g = rig.device.get_gains()
    assert g.k_theta == pytest.approx(-40.0) and g.u_max == pytest.approx(6.0)
    assert rig.status()["K"][0] == pytest.approx(-40.0) and rig.status()["u_max"] == 6.0
    with pytest.raises(RigCommandError, match="refused"):
        rig.call("set_gains", u_max=u0 * 2)  # above the firmware's supply limit
    with pytest.raises(RigCommandError, match="finite"):
        rig.call("set_gains", k_wheel=float("inf"))
    assert rig.device.get_gains() == g


def test_commands_and_arguments_are_checked_at_once(rig):
    with pytest.raises(RigCommandError, match="unknown command"):
        rig.submit("launch")
    with pytest.raises(RigCommandError, match="takes"):
        rig.submit("disarm", now=True)
    with pytest.raises(RigCommandError, match="tilt_deg"):
        rig.call("place", tilt_deg=200)
    assert set(COMMANDS) >= {"arm", "disarm", "place", "tap", "set_params", "record_start"}
    rig.call("place", tilt_deg=-4.0)
    time.sleep(0.05)
    assert rig.plant.x[0] == pytest.approx(math.radians(-4.0))


class FakeRecorder:
    def __init__(self, path, meta):
        self.path, self.meta, self.calls = path, meta, []

    def attach(self, device):
        self.calls.append("attach")

    def detach(self):
        self.calls.append("detach")

    def note(self, kind, data):
        self.calls.append(kind)

    def imu(self, **kw):
        self.calls.append("imu")

    def close(self):
        self.calls.append("close")


def test_recording_start_stop_through_the_recorder_interface(tmp_path):
    made = []

    def factory(path, meta):
        made.append(FakeRecorder(path, meta))
        return made[-1]

    with LiveRig(VirtualDevice(), record_dir=tmp_path, recorder=factory) as rig:
        for bad in ("", "../x", "a/b", ".hidden"):
            with pytest.raises(RigCommandError, match="plain file name"):
                rig.call("record_start", name=bad)
        assert rig.call("record_start", name="r.poiserun") == {"path": str(tmp_path / "r.poiserun")}
        with pytest.raises(RigCommandError, match="already"):
            rig.call("record_start", name="s.poiserun")
        time.sleep(0.1)
        assert rig.status()["recording"] == str(tmp_path / "r.poiserun")
        rig.call("record_stop")
        with pytest.raises(RigCommandError, match="not recording"):
            rig.call("record_stop")
    rec = made[0]
    assert rec.meta["device"] == "device" and "twin" in rec.meta
    assert rec.calls[0] == "attach" and rec.calls[-2:] == ["detach", "close"]
    assert "imu" in rec.calls and "twin" in rec.calls and "link" in rec.calls


def test_a_real_recording_reads_back_as_imu_samples(tmp_path):
    from poise.io import read_imu

    with LiveRig(VirtualDevice(), record_dir=tmp_path, require_client=False) as rig:
        n0 = rig.telemetry.count
        rig.call("record_start", name="run.poiserun")
        rig.call("arm", confirm=True)
        time.sleep(0.5)
        rig.call("record_stop")
        n1 = rig.telemetry.count
    rec = read_imu(tmp_path / "run.poiserun")
    assert 10 <= len(rec) <= n1 - n0  # one IMU record per tick while recording
    with (
        pytest.raises(RigCommandError, match="exists"),
        LiveRig(VirtualDevice(), record_dir=tmp_path) as rig,
    ):
        rig.call("record_start", name="run.poiserun")


def test_bad_construction_is_refused():
    with pytest.raises(ValueError, match="grace"):
        LiveRig(VirtualDevice(), grace=5.0)
    with pytest.raises(RigCommandError, match="tilt_deg"):
        LiveRig(VirtualDevice(), tilt_deg=math.inf)


def test_over_a_serial_port_a_board_that_stops_answering_leaves_the_state_unknown():
    """Hardware in the loop over a pty: the rig runs, arms on request; when the board goes
    quiet the SENSOR requests time out, no DISARM is confirmed: armed is unknown (None)."""
    pytest.importorskip("serial")
    from poise.hardware import PtyFirmwareServer, SerialDevice

    with (
        PtyFirmwareServer() as srv,
        SerialDevice(srv.path, reset_delay=0.0, timeout=0.05) as dev,
        LiveRig(dev, name=srv.path, require_client=False) as rig,
    ):
        time.sleep(0.3)
        assert rig.status()["link"]["matched"] > 10
        rig.call("arm", confirm=True)
        srv.paused.set()
        assert wait_for(lambda: rig.armed is None, 5.0)
        assert wait_for(lambda: rig.status()["link_errors"] > 0)
        srv.paused.clear()
        assert wait_for(lambda: rig.armed is False, 5.0)  # the next disarm attempt is confirmed
