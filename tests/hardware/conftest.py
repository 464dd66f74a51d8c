"""Fixtures of the hardware tests: one firmware build per session, twin sensor samples."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from poise.hardware import SimulatedDevice, VirtualDevice, build_firmware, toolchain_problem

#: The repository's firmware sources (tests read its committed gain header).
REPO_FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"
TOOLCHAIN_PROBLEM = toolchain_problem(REPO_FIRMWARE)
needs_toolchain = pytest.mark.skipif(
    TOOLCHAIN_PROBLEM is not None,
    reason=f"firmware toolchain unavailable: {TOOLCHAIN_PROBLEM}",
)


@pytest.fixture(scope="session")
def firmware_build(tmp_path_factory: pytest.TempPathFactory):
    """The firmware ELF and the simavr harness, built once into a temporary directory."""
    if TOOLCHAIN_PROBLEM is not None:
        pytest.skip(f"firmware toolchain unavailable: {TOOLCHAIN_PROBLEM}")
    return build_firmware(tmp_path_factory.mktemp("firmware-build"), fw_dir=REPO_FIRMWARE)


@pytest.fixture(params=["virtual", "simavr"])
def device(request: pytest.FixtureRequest):
    """A fresh device of each kind (the simulated one skipped without the toolchain)."""
    if request.param == "virtual":
        dev = VirtualDevice()
    else:
        dev = SimulatedDevice(request.getfixturevalue("firmware_build"))
    with dev:
        yield dev


@pytest.fixture(scope="session")
def twin_run():
    """3 s of the twin's raw sensor samples (100 Hz) during an LQR recovery from 3°, seed 0.

    Returns ``(samples (N, 6), trajectory, mu)``: columns gyro y, acc1 x, acc1 z, acc2 x,
    acc2 z, encoder wheel speed; uncalibrated (the Kalman filter sees the thesis gyro bias).
    """
    from poise.sim.twin import DigitalTwin, TwinConfig, recovery

    twin = DigitalTwin(TwinConfig(calibration="raw"))
    traj = twin.run(recovery(3.0, duration=3.0), seed=0)
    m = traj.measurements
    samples = np.column_stack([m[:, 7], m[:, 0], m[:, 2], m[:, 3], m[:, 5], m[:, 9]])
    assert np.all(np.isfinite(samples)) and math.isclose(twin.mu, 0.1251 / 0.03)
    return samples, traj, twin.mu


@pytest.fixture(scope="session")
def fil_build(tmp_path_factory: pytest.TempPathFactory):
    """The firmware built with the digital twin's IMU calibration (``calib.h``), and
    ``libpoise-fil.so``: firmware in the loop."""
    if TOOLCHAIN_PROBLEM is not None:
        pytest.skip(f"firmware toolchain unavailable: {TOOLCHAIN_PROBLEM}")
    from poise.hardware.fil import build_fil_firmware

    return build_fil_firmware(tmp_path_factory.mktemp("fil-build"))
