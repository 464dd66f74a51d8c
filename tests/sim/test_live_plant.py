"""LivePlant: the twin's body held, released onto its stop, tapped; one period per call."""

from __future__ import annotations

import math

import numpy as np
import pytest

from poise.plants.base import ParameterError
from poise.sim.live_plant import MAX_TAP, LivePlant
from poise.sim.twin import DigitalTwin


@pytest.fixture(scope="module")
def twin():
    return DigitalTwin()


def test_a_held_body_stays_put_and_its_sensors_read_it(twin):
    p = LivePlant(twin, seed=1, tilt_deg=5.0)
    assert p.held
    for _ in range(50):
        m = p.sample()
        p.advance(0.0)
    assert p.x[0] == pytest.approx(math.radians(5.0)) and p.x[1] == 0.0
    assert p.t == pytest.approx(50 * p.dt)
    assert m.shape == (10,)
    # at rest the accelerometers read gravity only (with their bias and scale errors)
    assert np.linalg.norm(m[0:3]) == pytest.approx(9.81, rel=0.05)
    assert np.linalg.norm(m[3:6]) == pytest.approx(9.81, rel=0.05)


def test_released_it_falls_onto_the_stop_and_rests_there(twin):
    p = LivePlant(twin, tilt_deg=3.0)
    p.release()
    for _ in range(300):
        p.sample()
        p.advance(0.0)
    assert p.x[0] == pytest.approx(p.fall_angle) and p.x[1] == 0.0


def test_a_timed_hold_lets_go_by_itself(twin):
    p = LivePlant(twin, tilt_deg=2.0)
    p.place(2.0, hold_s=0.1)
    for _ in range(10):
        p.sample()
        p.advance(0.0)
    p.sample()
    assert not p.held
    p.advance(0.0)
    assert p.x[1] > 0  # falling towards the tilt's side


def test_a_tap_changes_the_body_rate_by_impulse_over_inertia(twin):
    p = LivePlant(twin, tilt_deg=0.0)
    p.tap(2e-3)
    J = twin.preset.params.pivot_inertia
    assert not p.held
    assert p.x[1] == pytest.approx(2e-3 / J) and p.x[2] == pytest.approx(-2e-3 / J)


def test_the_motor_spins_the_wheel_of_a_held_body(twin):
    p = LivePlant(twin, tilt_deg=0.0)
    for _ in range(20):
        p.sample()
        p.advance(6.0)
    assert p.x[2] > 1.0 and p.x[0] == 0.0
    assert p.u == pytest.approx(6.0, abs=twin.actuator.step_size)


def test_bad_input_is_refused(twin):
    p = LivePlant(twin)
    for bad in (math.nan, 90.0, -120.0):
        with pytest.raises(ParameterError, match="tilt_deg"):
            p.place(bad)
    with pytest.raises(ParameterError, match="hold_s"):
        p.place(1.0, hold_s=-1.0)
    with pytest.raises(ParameterError, match="impulse"):
        p.tap(2 * MAX_TAP)
    with pytest.raises(ParameterError, match="impulse"):
        p.tap(np.inf)
