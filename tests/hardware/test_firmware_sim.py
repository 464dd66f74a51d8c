"""The AVR firmware itself on simavr: parity with VirtualDevice, cycle counts, the harness,
the size budget, and the generated gain header."""

from __future__ import annotations

import re
import subprocess

import numpy as np
import pytest

from poise.hardware import (
    MsgType,
    SimulatedDevice,
    StateFlag,
    VirtualDevice,
    decode_frame,
    encode_frame,
    read_lqr_header,
)
from poise.plants.presets import get_preset
from poise.sim.twin_control import lqr_gain

from .conftest import REPO_FIRMWARE, needs_toolchain


def test_committed_header_matches_lqr_design() -> None:
    h = read_lqr_header(REPO_FIRMWARE / "generated" / "gains.h")
    preset = get_preset("thesis")
    np.testing.assert_allclose(h["K"], lqr_gain(preset, preset.sample_time), rtol=1e-8)
    assert h["dt"] == preset.sample_time
    assert h["u_max"] == preset.plant().input_limit


@needs_toolchain
def test_firmware_equals_virtual_device(firmware_build, twin_run) -> None:
    samples, _, _ = twin_run
    with SimulatedDevice(firmware_build) as sim, VirtualDevice() as virt:
        for dev in (sim, virt):
            dev.sensor(samples[0])
            dev.arm()
        a, b = sim.run(samples[1:]), virt.run(samples[1:])
    for name in ("theta", "bias", "rate", "theta_acc", "u"):
        np.testing.assert_allclose(
            [getattr(s, name) for s in a], [getattr(s, name) for s in b], atol=1e-4, err_msg=name
        )
    assert [(s.seq, s.armed, s.mode, s.flags) for s in a] == [
        (s.seq, s.armed, s.mode, s.flags) for s in b
    ]


@needs_toolchain
def test_cycle_counts_reported(firmware_build, twin_run) -> None:
    samples, _, _ = twin_run
    with SimulatedDevice(firmware_build) as dev:
        kal = dev.run(samples[:50])
        dev.set_mode("complementary")
        comp = dev.run(samples[:50])
    for states in (kal, comp):
        for field in ("cycles_angle", "cycles_filter", "cycles_control"):
            c = np.array([getattr(s, field) for s in states])
            assert np.all((c > 0) & (c < 0xFFFF)), field
    # the same samples cost the same in the angle step, whichever filter follows
    assert [s.cycles_angle for s in kal] == [s.cycles_angle for s in comp]
    assert VirtualDevice().sensor(samples[0]).cycles_filter == 0  # no cost model there


@needs_toolchain
def test_harness_bridges_stdin_stdout_and_exits_on_eof(firmware_build) -> None:
    frames = encode_frame(MsgType.GET_STATE) + b"\x00\x01\x02" + encode_frame(MsgType.GET_PARAMS)
    res = subprocess.run(
        [str(firmware_build.harness), "--cycles", "--quiet", str(firmware_build.elf)],
        input=frames, capture_output=True, timeout=30, check=False,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    out = res.stdout
    f1, n1 = decode_frame(out)
    f2, n2 = decode_frame(out[n1:])
    assert (f1.type, f2.type) == (MsgType.STATE, MsgType.PARAMS) and n1 + n2 == len(out)
    m = re.search(rb"(\d+) cycles, ([0-9.]+) s simulated at 16000000 Hz", res.stderr)
    assert m and int(m.group(1)) > 0
    assert float(m.group(2)) == pytest.approx(int(m.group(1)) / 16e6, rel=1e-5)
    empty = subprocess.run(
        [str(firmware_build.harness), "--quiet", str(firmware_build.elf)],
        input=b"", capture_output=True, timeout=30, check=False,
    )  # fmt: skip
    assert empty.returncode == 0 and empty.stdout == b""


@needs_toolchain
def test_firmware_fits_the_atmega328p(firmware_build) -> None:
    res = subprocess.run(
        ["avr-size", "-A", str(firmware_build.elf)], capture_output=True, text=True, check=True
    )
    sizes = {m[0]: int(m[1]) for m in re.findall(r"^\.(\w+)\s+(\d+)", res.stdout, re.M)}
    flash = sizes["text"] + sizes.get("data", 0)
    ram = sizes.get("data", 0) + sizes.get("bss", 0)
    assert flash < 32 * 1024 - 512  # 32 KB minus the UNO's Optiboot bootloader
    assert ram < 2048 - 512  # leave the stack at least 512 of the 2 KB
    assert firmware_build.elf.with_suffix(".hex").is_file()


def test_toolchain_problem_names_the_missing_tool(monkeypatch: pytest.MonkeyPatch) -> None:
    import shutil

    from poise.hardware import build as build_mod

    real = shutil.which
    monkeypatch.setattr(build_mod.shutil, "which", lambda t: None if t == "avr-gcc" else real(t))
    msg = build_mod.toolchain_problem(REPO_FIRMWARE)
    assert msg is not None and "avr-gcc" in msg and "apt-get install gcc-avr" in msg
    with pytest.raises(build_mod.ToolchainMissingError, match="avr-gcc"):
        build_mod.build_firmware(fw_dir=REPO_FIRMWARE)


def test_link_watchdog_disarms_when_the_host_goes_quiet(firmware_build, twin_run) -> None:
    """Armed, then no SENSOR frame for longer than the ~64 ms watchdog: the motor is cut."""
    import time

    samples, _, _ = twin_run
    with SimulatedDevice(firmware_build, idle_realtime=True) as dev:
        for s in samples[:3]:
            dev.sensor(s)
        assert dev.arm().armed
        time.sleep(0.3)  # the host stops sending (simulated time passes with wall time)
        st = dev.get_state()
        assert not st.armed and st.u == 0.0 and st.flags & StateFlag.TIMEOUT
        st = dev.sensor(samples[8])  # still disarmed, the flag kept until ARM
        assert not st.armed and st.u == 0.0 and st.flags & StateFlag.TIMEOUT
        st = dev.arm()
        assert st.armed and not st.flags & StateFlag.TIMEOUT


def test_link_watchdog_fires_again_after_an_earlier_timeout(firmware_build, twin_run) -> None:
    """Issue 12's fuzzing find: the watchdog fired once per run (the interrupt clears WDIE on
    simavr before 1.8, so a second silence while armed was never caught)."""
    import time

    samples, _, _ = twin_run
    with SimulatedDevice(firmware_build, idle_realtime=True) as dev:
        for s in samples[:3]:
            dev.sensor(s)
        for attempt in range(3):
            assert dev.arm().armed, attempt
            for s in samples[3:6]:  # SENSOR frames restart the watchdog (a loaded host may
                dev.sensor(s)  # be slower than its 64 ms: then it fires here, also fine)
            time.sleep(0.3)
            st = dev.get_state()
            assert not st.armed and st.u == 0.0 and st.flags & StateFlag.TIMEOUT, attempt


def test_simulated_time_is_frozen_while_idle_by_default(firmware_build, twin_run) -> None:
    """Without --idle-realtime the runs are deterministic: waiting on the host costs nothing."""
    import time

    samples, _, _ = twin_run
    with SimulatedDevice(firmware_build) as dev:
        for s in samples[:3]:
            dev.sensor(s)
        dev.arm()
        time.sleep(0.2)
        assert dev.get_state().armed


@needs_toolchain
def test_steady_state_kalman_costs_at_most_1_5_complementary(firmware_build, twin_run) -> None:
    """Issue 12's target: the steady-state Kalman step at most 1.5x the complementary filter's
    cycles (the thesis's full filter: 3.24x), on the same raw twin samples."""
    from poise.hardware.cycles import measure_cycles

    samples, _, _ = twin_run
    with SimulatedDevice(firmware_build) as dev:
        rep = measure_cycles(dev, samples[:150])
    assert rep.steady_state_ratio <= 1.5
    assert rep.steps["kalman_ss"].mean < rep.steps["kalman"].mean / 4
