"""Demonstrations of ch. 4: superposition (Figs 11–13), phase portraits (17–18), K_d sweep (19)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import control
from poise.control import (
    EquilibriumType,
    Stability,
    classify_equilibrium,
    impulse_superposition,
    kd_sweep,
    pd_closed_loop_tf,
    phase_portrait,
)
from poise.plants import InvertedPendulumParams, ParameterError

G = 9.80665


def test_superposition_converges_to_convolution() -> None:
    errs = {n: impulse_superposition(n).max_error for n in (5, 14, 50, 100)}
    assert errs[5] > errs[14] > errs[50] > errs[100]
    assert errs[50] / errs[100] == pytest.approx(4.0, rel=0.05)  # midpoint rule: O(1/n²)
    demo = impulse_superposition(14)
    assert errs[100] < 1e-4 * np.abs(demo.exact).max()
    assert demo.partial_responses.shape == (14, demo.t.size)
    np.testing.assert_allclose(demo.partial_responses.sum(axis=0), demo.superposition)
    # Fig 11: the thesis's input is one positive half-wave of sin(10 t) (ω' = 10 rad/s).
    assert demo.force.max() == pytest.approx(1.0, abs=1e-4) and demo.force.min() >= -1e-12


def test_exact_response_is_the_convolution_integral() -> None:
    demo = impulse_superposition(5, n_samples=4001)
    dt = demo.t[1] - demo.t[0]
    conv = np.convolve(demo.force, demo.impulse_response)[: demo.t.size] * dt  # (4.1)
    np.testing.assert_allclose(conv, demo.exact, atol=2e-3 * np.abs(demo.exact).max())


@pytest.mark.parametrize(
    ("kp", "kd", "eq", "stab"),
    [
        (0.5 * G, 0.0, EquilibriumType.SADDLE, Stability.UNSTABLE),  # Fig 17, divergent
        (2.0 * G, 0.0, EquilibriumType.CENTER, Stability.MARGINAL),  # Fig 17, constant
        (2.0 * G, 3.0, EquilibriumType.STABLE_FOCUS, Stability.ASYMPTOTIC),  # Fig 18
        (2.0 * G, 10.0, EquilibriumType.STABLE_NODE, Stability.ASYMPTOTIC),
    ],
)
def test_phase_portraits(kp: float, kd: float, eq: EquilibriumType, stab: Stability) -> None:
    pp = phase_portrait(kp, kd, t_end=4.0)
    assert pp.equilibrium is eq and pp.stability is stab
    r0 = np.linalg.norm(pp.trajectories[:, 0], axis=1)
    r1 = np.linalg.norm(pp.trajectories[:, -1], axis=1)
    if stab is Stability.ASYMPTOTIC:
        assert np.all(r1 < 0.1 * r0)
    if eq is EquilibriumType.CENTER:  # energy of the oscillator is conserved
        w2 = kp - G
        e = w2 * pp.trajectories[..., 0] ** 2 + pp.trajectories[..., 1] ** 2
        np.testing.assert_allclose(e, e[:, :1] * np.ones_like(e), rtol=1e-10)
    if eq is EquilibriumType.SADDLE:
        assert np.max(r1) > 10 * np.max(r0)


def test_nonlinear_portrait_agrees_near_the_top() -> None:
    lin = phase_portrait(2.0 * G, 3.0, extent=(0.02, 0.1))
    nl = phase_portrait(2.0 * G, 3.0, extent=(0.02, 0.1), nonlinear=True)
    np.testing.assert_allclose(nl.trajectories, lin.trajectories, atol=1e-5)
    assert nl.field_rate.shape == (15, 15)


def test_pd_closed_loop_tf_corrected_4_35() -> None:
    kp, kd = 2.5 * G, 4.0
    H = pd_closed_loop_tf(kp, kd)
    for s in (0.5j, 1.0 + 1.0j, 3.0):
        assert H(s) == pytest.approx((kp + kd * s) / (s**2 + kd * s + kp - G), rel=1e-10)
        thesis = s * (kp + s * kd) / (s**2 * (1 + kd) + s * kp + 1 / G)  # (4.35) as printed
        assert abs(H(s) - thesis) > 1e-3


def test_kd_sweep_zeta_and_omega_n() -> None:
    p = InvertedPendulumParams(mass=0.5, length=0.4, damping=0.02)
    kp = 3.0 * p.mass * G * p.length
    sw = kd_sweep(kp, [0.05, 0.2, 0.6], params=p)
    for poles, wn, z in zip(sw.poles, sw.omega_n, sw.zeta, strict=True):
        np.testing.assert_allclose(np.abs(poles), [wn, wn], rtol=1e-10) if z < 1 else None
        np.testing.assert_allclose(np.prod(poles).real, wn**2, rtol=1e-10)
        np.testing.assert_allclose(-np.sum(poles).real, 2 * z * wn, rtol=1e-10)
    assert sw.theta.shape == (3, sw.t.size) and np.all(sw.theta[:, 0] == 0.1)
    # (4.36) as printed, ζ = K_p √g / √(l (1 + K_d)), is not the loop's damping ratio.
    unit = kd_sweep(2.0 * G, [2.0])
    thesis_zeta = 2.0 * G * math.sqrt(G) / math.sqrt(1.0 * (1 + 2.0))
    assert unit.zeta[0] == pytest.approx(2.0 / (2 * math.sqrt(G)))
    assert abs(thesis_zeta - unit.zeta[0]) > 1.0
    over = [m.overshoot for m in sw.metrics]
    assert over[0] > over[1] > over[2]  # more K_d, less overshoot (Fig 19)
    # The response equals python-control's initial response of the same loop.
    resp = control.initial_response(control.ss([[0, 1], [-(kp - p.mass * G * p.length) / p.inertia,
        -(0.05 + p.damping) / p.inertia]], [[0], [1]], [[1, 0]], 0), sw.t, [0.1, 0.0])  # fmt: skip
    np.testing.assert_allclose(sw.theta[0], resp.outputs, atol=1e-9)


def test_errors() -> None:
    with pytest.raises(ParameterError, match="does not exceed m g l"):
        kd_sweep(0.5 * G, [1.0])
    with pytest.raises(ParameterError, match="n must be"):
        impulse_superposition(0)
    with pytest.raises(ParameterError, match="2 eigenvalues"):
        classify_equilibrium([1.0])
