"""Software in the loop: the twin's plant and sensors with the firmware as estimator and LQR."""

from __future__ import annotations

import math

import numpy as np
import pytest

from poise.hardware import SimulatedDevice, StateFlag, VirtualDevice
from poise.hardware.sil import SIL_NAMES, run_sil

from .conftest import needs_toolchain


@pytest.mark.parametrize("mode", ["kalman", "complementary"])
def test_firmware_balances_from_3_degrees(device, mode: str) -> None:
    traj = run_sil(device, tilt_deg=3.0, duration=4.0, seed=0, mode=mode)
    assert not traj.info["fallen"]
    tilt = np.abs(traj.x[:, 0])
    assert tilt[traj.t >= 3.0].max() < math.radians(0.5)
    assert traj.armed.all()
    states = traj.info["device_states"]
    # the applied command is the firmware's (0 at the arming tick, PWM-quantised after)
    u_fw = traj.estimate[:, SIL_NAMES.index("u")]
    assert u_fw[0] == 0.0 and np.abs(u_fw[1:]).max() > 0.0
    # (the last tick ends the run: its command is never applied)
    np.testing.assert_allclose(traj.u[:-1], u_fw[:-1], atol=12.0 / 255)  # 8-bit PWM steps
    assert all(s.armed for s in states[-len(traj.t) + 1 :])


def test_firmware_disarms_when_the_body_falls(device) -> None:
    # 8° is beyond the capture region (≈ 5.6°): the body falls, the firmware cuts the motor
    traj = run_sil(device, tilt_deg=8.0, duration=3.0, seed=0)
    states = traj.info["device_states"]
    fell = [s for s in states if s.flags & StateFlag.FELL]
    assert fell and all(not s.armed and s.u == 0.0 for s in fell)
    assert abs(fell[0].theta) > math.radians(30.0)


@needs_toolchain
def test_sil_simavr_equals_virtual(firmware_build) -> None:
    with SimulatedDevice(firmware_build) as sim, VirtualDevice() as virt:
        a = run_sil(sim, tilt_deg=3.0, duration=2.0, seed=1)
        b = run_sil(virt, tilt_deg=3.0, duration=2.0, seed=1)
    np.testing.assert_allclose(a.x, b.x, atol=1e-3)
    np.testing.assert_allclose(a.u, b.u, atol=0.1)
