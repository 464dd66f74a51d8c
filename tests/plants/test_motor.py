"""DC motor and drive limits."""

from __future__ import annotations

import pytest

from poise.plants import (
    DCMotorParams,
    DriveMode,
    ParameterError,
    current_rate,
    motor_current,
    speed_limited_torque,
)

MOTOR = DCMotorParams(
    torque_constant=0.02, resistance=2.0, current_limit=3.0, voltage_limit=12.0, speed_limit=500.0
)


def test_derived_quantities() -> None:
    assert MOTOR.k_e == 0.02
    assert MOTOR.stall_current == 3.0
    assert MOTOR.stall_torque == pytest.approx(0.06)
    assert MOTOR.no_load_speed == pytest.approx(600.0)
    weak = DCMotorParams(0.02, 10.0, 3.0, 12.0, 500.0, back_emf_constant=0.03)
    assert weak.stall_current == pytest.approx(1.2) and weak.k_e == 0.03


def test_current_and_voltage_drive() -> None:
    assert motor_current(MOTOR, DriveMode.CURRENT, 1.0, 0.0) == 1.0
    assert motor_current(MOTOR, DriveMode.CURRENT, 9.0, 0.0) == 3.0
    # back-EMF 10 V at 500 rad/s leaves (12 − 10)/2 = 1 A
    assert motor_current(MOTOR, DriveMode.CURRENT, 3.0, 500.0) == pytest.approx(1.0)
    assert motor_current(MOTOR, DriveMode.VOLTAGE, 6.0, 100.0) == pytest.approx((6 - 2) / 2)
    assert motor_current(MOTOR, DriveMode.VOLTAGE, 100.0, 0.0) == 3.0


def test_current_rate_and_speed_cut() -> None:
    m = DCMotorParams(0.02, 2.0, 3.0, 12.0, 500.0, inductance=1e-3)
    assert current_rate(m, 6.0, 1.0, 100.0) == pytest.approx((6 - 2 - 2) / 1e-3)
    assert current_rate(m, 12.0, 3.0, 0.0) == 0.0
    with pytest.raises(ParameterError, match="inductance"):
        current_rate(MOTOR, 1.0, 0.0, 0.0)
    assert speed_limited_torque(MOTOR, 0.05, 500.0) == 0.0
    assert speed_limited_torque(MOTOR, -0.05, 500.0) == -0.05


def test_parse_and_bad_parameters() -> None:
    assert DriveMode.parse("Voltage") is DriveMode.VOLTAGE
    with pytest.raises(ParameterError, match="unknown drive mode"):
        DriveMode.parse("pwm")
    with pytest.raises(ParameterError, match="resistance"):
        DCMotorParams(0.02, 0.0, 3.0, 12.0, 500.0)
    with pytest.raises(ParameterError, match="back_emf_constant"):
        DCMotorParams(0.02, 1.0, 3.0, 12.0, 500.0, back_emf_constant=-1.0)
