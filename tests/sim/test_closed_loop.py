"""The generic closed loop against the plant's own sampled simulation, delays and stops."""

from __future__ import annotations

import math

import numpy as np
import pytest

from poise.control.design import lqr_design_report
from poise.control.state_feedback import StateFeedbackController
from poise.plants.base import ParameterError
from poise.plants.integrate import simulate
from poise.plants.presets import get_preset
from poise.sim.closed_loop import (
    FullStateSensor,
    LoopTiming,
    PassThroughEstimator,
    check_delay,
    simulate_closed_loop,
)

PRESET = get_preset("thesis")
K = lqr_design_report("thesis", capture=False)["K"]


class _Feedback:
    def __init__(self) -> None:
        self.ctrl = StateFeedbackController(K, 0.01, u_min=-12.0, u_max=12.0)

    def reset(self) -> None:
        self.ctrl.reset()

    def step(self, est: np.ndarray) -> float:
        return float(self.ctrl.step(est[:3]))


class _Sequence:
    """Commands 0.5, 1.0, 1.5, … V regardless of the state (to watch the delays)."""

    def reset(self) -> None:
        self.k = 0

    def step(self, est: np.ndarray) -> float:
        self.k += 1
        return 0.5 * self.k


def _ideal(plant):
    return FullStateSensor(plant.state_names), PassThroughEstimator(plant.state_names)


def test_ideal_loop_equals_plant_simulation() -> None:
    plant = PRESET.plant()
    x0 = [math.radians(2.0), 0.0, 0.0]
    sensor, est = _ideal(plant)
    tr = simulate_closed_loop(plant, x0, 3.0, LoopTiming(100.0, 1, 4), sensor, est, _Feedback())
    ctrl = StateFeedbackController(K, 0.01, u_min=-12.0, u_max=12.0)
    ref = simulate(plant, x0, 3.0, 0.01, lambda x: ctrl.step(x), substeps=4)
    assert tr.x.shape == ref.x.shape
    np.testing.assert_allclose(tr.x, ref.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(tr.u, ref.u, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(tr.t, ref.t)
    # the estimate the controller saw is the true state
    np.testing.assert_allclose(tr.estimate, tr.x, atol=0)


def test_sensor_faster_than_controller_is_the_same_loop() -> None:
    # 200 Hz sensor, controller every 2 samples, 2 RK4 steps per sample = the same 2.5 ms step
    plant = PRESET.plant()
    x0 = [math.radians(1.0), 0.1, 5.0]
    sensor, est = _ideal(plant)
    timing = LoopTiming.from_rates(200.0, 100.0, substeps=2)
    assert timing.ratio == 2 and timing.control_dt == pytest.approx(0.01)
    tr = simulate_closed_loop(plant, x0, 1.0, timing, sensor, est, _Feedback())
    ctrl = StateFeedbackController(K, 0.01, u_min=-12.0, u_max=12.0)
    ref = simulate(plant, x0, 1.0, 0.01, lambda x: ctrl.step(x), substeps=4)
    np.testing.assert_allclose(tr.x, ref.x, atol=1e-12)
    assert tr.t_sensor.size == 2 * (tr.t.size - 1) + 1
    np.testing.assert_allclose(tr.x_sensor[::2], tr.x, atol=0)


def test_actuation_delay_shifts_the_input_by_whole_ticks() -> None:
    plant = PRESET.plant()
    sensor, est = _ideal(plant)
    runs = {
        d: simulate_closed_loop(plant, np.zeros(3), 0.2, LoopTiming(100.0, actuation_delay=d),
                                sensor, est, _Sequence())
        for d in (0, 3)
    }  # fmt: skip
    u0, u3 = runs[0].u[:-1], runs[3].u[:-1]
    np.testing.assert_array_equal(u3[:3], 0.0)  # the motor was off before the start
    np.testing.assert_array_equal(u3[3:], u0[:-3])
    np.testing.assert_array_equal(runs[3].u_cmd, runs[0].u_cmd)
    # the delayed response is the undelayed one, three ticks late (the plant starts at rest)
    np.testing.assert_allclose(runs[3].x[3:], runs[0].x[:-3], atol=1e-12)


def test_sensing_delay_feeds_old_measurements() -> None:
    plant = PRESET.plant()
    sensor, est = _ideal(plant)
    x0 = [math.radians(2.0), 0.0, 0.0]
    tr = simulate_closed_loop(plant, x0, 0.5, LoopTiming(100.0, sensing_delay=2), sensor, est,
                              _Feedback())  # fmt: skip
    np.testing.assert_array_equal(tr.estimates[2:], tr.measurements[:-2])
    np.testing.assert_array_equal(tr.estimates[:2], np.tile(tr.measurements[0], (2, 1)))
    undelayed = simulate_closed_loop(plant, x0, 0.5, LoopTiming(100.0), sensor, est, _Feedback())
    # the first three commands all see the initial state; then the undelayed sequence follows
    np.testing.assert_array_equal(tr.u[:3], undelayed.u[0])
    assert tr.u[3] == pytest.approx(undelayed.u[1], abs=1e-12)
    # 50 ms of stale state makes the LQR (designed without delay) overshoot the upright
    late = simulate_closed_loop(plant, x0, 1.5, LoopTiming(100.0, sensing_delay=5), sensor, est,
                                _Feedback())  # fmt: skip
    assert late.x[:, 0].min() < -math.radians(0.5) < 0.0 < undelayed.x[:, 0].min()


def test_disarmed_motor_gives_zero_input_and_the_body_falls() -> None:
    plant = PRESET.plant()
    sensor, est = _ideal(plant)
    tr = simulate_closed_loop(
        plant, [math.radians(2.0), 0, 0], 5.0, LoopTiming(100.0), sensor, est, _Feedback(),
        arm_time=math.inf, stop=lambda x: abs(x[0]) >= math.pi / 2,
    )  # fmt: skip
    assert tr.stopped_early
    assert not tr.armed.any()
    np.testing.assert_array_equal(tr.u, 0.0)
    np.testing.assert_array_equal(tr.u_cmd, 0.0)
    assert abs(tr.x[-1, 0]) >= math.pi / 2
    # falling from 2° takes ~ln(2·90/2)/√(M/J) ≈ 0.45 s, not 5 s
    assert 0.3 < tr.t[-1] < 0.7


def test_arming_later_zeroes_the_input_until_then() -> None:
    plant = PRESET.plant()
    sensor, est = _ideal(plant)
    tr = simulate_closed_loop(plant, [math.radians(1.0), 0, 0], 2.0, LoopTiming(100.0), sensor,
                              est, _Feedback(), arm_time=0.1)  # fmt: skip
    before = tr.t < 0.1 - 1e-9
    np.testing.assert_array_equal(tr.u[before], 0.0)
    assert np.all(tr.armed[~before]) and not np.any(tr.armed[before])
    assert tr.x[before][-1, 0] > math.radians(1.0)  # it fell a little while disarmed
    assert abs(tr.x[-1, 0]) < math.radians(0.1)  # then the LQR caught it


def test_bad_timing_and_delays_are_clear_errors() -> None:
    with pytest.raises(ParameterError, match="sensor_rate_hz"):
        LoopTiming(-100.0)
    with pytest.raises(ParameterError, match="whole number"):
        LoopTiming(100.0, sensing_delay=1.5)
    with pytest.raises(ParameterError, match=">= 0"):
        LoopTiming(100.0, actuation_delay=-1)
    with pytest.raises(ParameterError, match="integer multiple"):
        LoopTiming.from_rates(150.0, 100.0)
    with pytest.raises(ParameterError, match="whole number"):
        check_delay(True, "d")
    assert check_delay(3.0, "d") == 3
    plant = PRESET.plant()
    sensor, est = _ideal(plant)
    with pytest.raises(ParameterError, match="t_end"):
        simulate_closed_loop(plant, np.zeros(3), -1.0, LoopTiming(100.0), sensor, est,
                             _Feedback())  # fmt: skip
    with pytest.raises(ParameterError, match="hold"):
        simulate_closed_loop(plant, np.zeros(3), 1.0, LoopTiming(100.0), sensor, est,
                             _Feedback(), hold=-1.0)  # fmt: skip


def test_columns_by_name() -> None:
    plant = PRESET.plant()
    sensor, est = _ideal(plant)
    tr = simulate_closed_loop(plant, [0.01, 0.0, 0.0], 0.1, LoopTiming(100.0), sensor, est,
                              _Feedback())  # fmt: skip
    name = plant.state_names[1]
    np.testing.assert_array_equal(tr.measurement(name), tr.measurements[:, 1])
    np.testing.assert_array_equal(tr.estimated(name), tr.x_sensor[:, 1])
    with pytest.raises(ParameterError, match="no estimate column 'tilt'"):
        tr.estimated("tilt")
    with pytest.raises(ParameterError, match="no measurement column"):
        tr.measurement("tilt")
