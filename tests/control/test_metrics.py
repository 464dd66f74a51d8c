"""Step metrics equal python-control's step_info; effort metrics; recovery metrics."""

from __future__ import annotations

import math

import numpy as np
import pytest

import control
from poise.control import control_effort, recovery_metrics, step_metrics
from poise.errors import DegenerateInputError, InputShapeError

s = control.tf("s")
SYSTEMS = [
    4 / (s**2 + 1.2 * s + 4),  # underdamped
    1 / (0.5 * s + 1),  # first order
    (-s + 1) / (s**2 + s + 1),  # non-minimum phase: undershoot
    -3 / (s**2 + 2 * s + 3),  # negative gain
    (s + 5) / (s**2 + 0.3 * s + 2) * 0.4,  # zero, light damping
]
KEYS = {
    "RiseTime": "rise_time",
    "SettlingTime": "settling_time_2pct",
    "Overshoot": "overshoot",
    "Undershoot": "undershoot",
    "Peak": "peak",
    "PeakTime": "peak_time",
    "SettlingMin": "settling_min",
    "SettlingMax": "settling_max",
    "SteadyStateValue": "final_value",
}


@pytest.mark.parametrize("sys", SYSTEMS)
def test_equal_to_step_info_on_arrays(sys: control.TransferFunction) -> None:
    t = np.linspace(0, 30, 6001)
    resp = control.step_response(sys, t)
    y = resp.outputs
    ours = step_metrics(t, y).as_dict()
    for key, value in control.step_info(y, t).items():
        assert ours[KEYS[key]] == pytest.approx(value, rel=1e-12, abs=1e-15), key
    five = control.step_info(y, t, SettlingTimeThreshold=0.05)["SettlingTime"]
    assert ours["settling_time_5pct"] == pytest.approx(five, rel=1e-12)


@pytest.mark.parametrize("sys", SYSTEMS[:3])
def test_equal_to_step_info_on_systems(sys: control.TransferFunction) -> None:
    t = np.linspace(0, 30, 6001)
    y = control.step_response(sys, t).outputs
    ours = step_metrics(t, y, final_value=float(sys.dcgain())).as_dict()
    for key, value in control.step_info(sys, t).items():
        assert ours[KEYS[key]] == pytest.approx(value, rel=1e-9, abs=1e-12), key


def test_first_order_closed_forms() -> None:
    tau = 0.5
    t = np.linspace(0, 10, 200001)
    m = step_metrics(t, 1 - np.exp(-t / tau), setpoint=1.0)
    assert m.rise_time == pytest.approx(tau * math.log(9), abs=1e-4)
    assert m.settling_time_2pct == pytest.approx(tau * math.log(50), abs=1e-4)
    assert m.settling_time_5pct == pytest.approx(tau * math.log(20), abs=1e-4)
    assert m.overshoot == 0.0 and m.steady_state_error == pytest.approx(math.exp(-20))


def test_second_order_overshoot_closed_form() -> None:
    zeta = 0.3
    t = np.linspace(0, 40, 40001)
    y = control.step_response(1 / (s**2 + 2 * zeta * s + 1), t).outputs
    m = step_metrics(t, y, final_value=1.0)
    assert m.overshoot == pytest.approx(
        100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), rel=1e-5
    )
    assert m.peak_time == pytest.approx(math.pi / math.sqrt(1 - zeta**2), abs=2e-3)


def test_control_effort() -> None:
    t = np.linspace(0, 2, 2001)
    peak, rms, energy = control_effort(t, np.full_like(t, -3.0))
    assert (peak, rms, energy) == pytest.approx((3.0, 3.0, 18.0))
    u = np.sin(2 * np.pi * t)
    assert control_effort(t, u)[2] == pytest.approx(1.0, rel=1e-5)  # ∫ sin² over 2 periods
    td = np.arange(0, 1.01, 0.1)
    ud = np.where(td < 0.5, 2.0, 0.0)
    assert control_effort(td, ud, zero_order_hold=True)[2] == pytest.approx(4.0 * 0.5)
    m = step_metrics(t, 1 - np.exp(-t), u, setpoint=1.0)
    assert m.u_energy == pytest.approx(1.0, rel=1e-5)


def test_recovery_metrics() -> None:
    t = np.linspace(0, 10, 10001)
    y = 0.2 * np.exp(-t) * np.cos(3 * t)
    m = recovery_metrics(t, y)
    ref = step_metrics(t, 1 - y / 0.2, final_value=1.0)
    assert m.settling_time_2pct == ref.settling_time_2pct and m.overshoot == ref.overshoot
    assert m.overshoot > 0 and m.steady_state_error == pytest.approx(y[-1] / 0.2)


def test_bad_input() -> None:
    t = np.linspace(0, 1, 11)
    with pytest.raises(DegenerateInputError, match="final value"):
        step_metrics(t, np.zeros(11))
    with pytest.raises(InputShapeError, match="equal length"):
        step_metrics(t, np.ones(10))
    with pytest.raises(InputShapeError, match="increasing"):
        step_metrics(t[::-1], np.ones(11))
    with pytest.raises(DegenerateInputError, match="non-zero initial"):
        recovery_metrics(t, np.zeros(11))
