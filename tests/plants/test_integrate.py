"""Integrators: RK4 order, zero-order hold, early stop, DOP853 reference."""

from __future__ import annotations

import numpy as np
import pytest

from poise.plants import (
    MassSpringDamper,
    ParameterError,
    get_preset,
    rk4_step,
    simulate,
    simulate_ivp,
    to_nonlinear_iosystem,
)


def test_rk4_is_fourth_order() -> None:
    plant = MassSpringDamper()
    t_end = 1.0
    exact = plant.impulse_response(np.array([t_end]))[0]
    errs = []
    for dt in (0.02, 0.01):
        x = np.array([0.0, 1.0])  # impulse 1 N·s on 1 kg
        for _ in range(int(round(t_end / dt))):
            x = rk4_step(plant.dynamics, x, 0.0, dt)
        errs.append(abs(x[0] - exact))
    assert 12 < errs[0] / errs[1] < 20  # 2⁴ = 16


def test_simulate_zero_order_hold_and_policy() -> None:
    plant = MassSpringDamper()
    calls = []

    def policy(x: np.ndarray) -> float:
        calls.append(x.copy())
        return 1.0

    tr = simulate(plant, [0.0, 0.0], 0.5, 0.01, policy, substeps=4)
    assert tr.x.shape == (51, 2) and tr.t[-1] == pytest.approx(0.5) and len(calls) == 50
    ref = simulate_ivp(plant, [0.0, 0.0], tr.t, 1.0)
    np.testing.assert_allclose(tr.x, ref.x, atol=1e-9)
    np.testing.assert_array_equal(tr.u, np.ones(51))


def test_simulate_stop_condition_and_fast_path() -> None:
    plant = get_preset("cubli").plant()
    tr = simulate(plant, [0.2, 0.0, 0.0], 5.0, 0.005, 0.0, stop=lambda x: abs(x[0]) > 0.5)
    assert tr.stopped_early and abs(tr.x[-1, 0]) > 0.5 and abs(tr.x[-2, 0]) <= 0.5
    assert tr.t.shape == tr.u.shape == (tr.x.shape[0],)
    ref = simulate_ivp(plant, [0.2, 0.0, 0.0], tr.t, 0.0)
    np.testing.assert_allclose(tr.x, ref.x, rtol=1e-6, atol=1e-8)


def test_matches_python_control_nonlinear_simulation() -> None:
    import control

    plant = get_preset("thesis").plant()
    t = np.linspace(0, 0.3, 31)
    resp = control.input_output_response(
        to_nonlinear_iosystem(plant), t, np.full_like(t, 2.0), [0.05, 0.0, 0.0],
        solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12},
    )  # fmt: skip
    ours = simulate_ivp(plant, [0.05, 0.0, 0.0], t, 2.0)
    np.testing.assert_allclose(ours.x.T, resp.states, rtol=1e-6, atol=1e-8)


def test_bad_arguments() -> None:
    plant = MassSpringDamper()
    with pytest.raises(ParameterError, match="dt"):
        simulate(plant, [0, 0], 1.0, 0.0)
    with pytest.raises(ParameterError, match="substeps"):
        simulate(plant, [0, 0], 1.0, 0.1, substeps=0)
    with pytest.raises(ParameterError, match="t_eval"):
        simulate_ivp(plant, [0, 0], [1.0, 0.5])
