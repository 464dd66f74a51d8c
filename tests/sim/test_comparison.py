"""PID vs LQR and the estimators in the loop: the comparison's numbers are sane."""

from __future__ import annotations

import math

import numpy as np
import pytest

from poise.control.capture import physical_limit
from poise.plants.base import ParameterError
from poise.sim.comparison import (
    capture_angle,
    compare_controllers,
    compare_estimators,
    run_metrics,
)
from poise.sim.twin import DigitalTwin, TwinConfig, recovery, tap
from poise.sim.twin_control import design_cascade_pid


@pytest.fixture(scope="module")
def twin() -> DigitalTwin:
    return DigitalTwin()


def test_pid_vs_lqr_metrics_are_sane(twin: DigitalTwin) -> None:
    scen = [recovery(3.0, 3.0), tap(2e-3, 0.5, 3.0)]
    summ, trajs = compare_controllers(twin, scen, [0, 1], capture=False)
    assert [(s.label, s.scenario) for s in summ] == [
        ("pid", scen[0].name), ("pid", scen[1].name), ("lqr", scen[0].name), ("lqr", scen[1].name)
    ]  # fmt: skip
    for s in summ:
        assert s.n == s.n_up == 2
        m = s.mean
        assert 0.0 < m["u_rms"] <= m["u_peak"] <= twin.u_limit + 1e-12
        assert m["u_energy"] == pytest.approx(m["u_rms"] ** 2 * 3.0, rel=0.2)
        assert m["overshoot_pct"] >= 0.0
        assert m["residual_tilt_rms_deg"] < 0.5
    by = {(s.label, s.scenario): s for s in summ}
    rec = scen[0].name
    # the LQR (full state, Bryson weights) settles faster and overshoots less than the PID
    assert by["lqr", rec].mean["settling_5pct"] < by["pid", rec].mean["settling_5pct"]
    assert by["lqr", rec].mean["overshoot_pct"] < by["pid", rec].mean["overshoot_pct"]
    assert len(trajs["lqr/" + rec]) == 2
    # the tap metrics start at the peak tilt: Δθ̇ = P/J ≈ 0.72 rad/s gives about 2°
    assert 1.0 < by["lqr", scen[1].name].mean["peak_tilt_deg"] < 4.0


def test_run_metrics_of_a_fall(twin: DigitalTwin) -> None:
    sc = recovery(20.0, 2.0)  # far beyond the physical limit (5.6°)
    m = run_metrics(twin.run(sc), sc)
    assert m.fallen and math.isnan(m.settling_5pct)


def test_capture_region_is_below_the_physical_limit() -> None:
    quiet = DigitalTwin(TwinConfig(estimator="truth", pwm_bits=0))
    ang, lim = capture_angle(quiet, "lqr", resolution_deg=0.25)
    assert lim == pytest.approx(physical_limit(quiet.plant, fall_angle=math.pi / 2).angle)
    assert math.radians(3.0) < ang <= lim


def test_estimators_in_the_loop(twin: DigitalTwin) -> None:
    summ, trajs = compare_estimators(twin, recovery(3.0, 3.0), [0, 1])
    assert [s.label for s in summ] == ["kalman", "complementary", "adaptive"]
    for s in summ:
        assert s.n_up == 2
        # errors well below the dual-accelerometer angle's own noise (0.51° per sample)
        assert 0.0 < s.mean["est_rmse_deg"] < 0.25
        assert s.mean["est_max_deg"] < 1.0
        # the rate error is the gyro's noise, σ = √0.1166 °/s
        assert s.mean["rate_rmse_deg_s"] == pytest.approx(math.sqrt(0.1166), rel=0.2)
    assert set(trajs) == {"kalman", "complementary", "adaptive"}


def test_cascade_pid_design_is_stable_and_tilt_pd_is_not() -> None:
    g = design_cascade_pid(DigitalTwin().preset)
    assert np.max(np.abs(g.poles_z)) < 1.0
    assert g.k_w > 0
    tilt_only = DigitalTwin(TwinConfig(controller="pid-tilt", estimator="truth"))
    tr = tilt_only.run(recovery(2.0, 6.0))
    # the wheel-speed mode without feedback: it spins up and the tilt drifts away
    assert tr.info["fallen"] or abs(tr.x[-1, 2]) > 100.0


def test_bad_comparison_input(twin: DigitalTwin) -> None:
    with pytest.raises(ParameterError, match="seed"):
        compare_controllers(twin, [recovery()], [])
    with pytest.raises(ParameterError, match="resolution"):
        capture_angle(twin, "lqr", resolution_deg=0.0)
