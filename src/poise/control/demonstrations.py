r"""The demonstrations of thesis ch. 4 as functions that return data (the report plots them).

- :func:`impulse_superposition` — Figs 11–13: the mass–spring–damper's response to
  ``f(t) = sin(10 t)`` on ``[0, π/ω']`` approximated by ``n`` scaled, shifted impulse responses
  (4.1–4.2), converging to the convolution as ``n`` grows.
- :func:`phase_portrait` — Figs 17–18: trajectories ``(θ, θ̇)`` of the inverted pendulum under
  P control (divergent saddle or constant-amplitude centre) and PD control (convergent).
- :func:`kd_sweep` — Fig 19: ``θ(t)`` for a fixed ``K_p`` and several ``K_d``, with the damping
  ratio and natural frequency of each loop (corrected 4.36).

Control law on the pendulum: ``τ = −K_p θ − K_d θ̇`` (the thesis's ``α = −K_p``,
``β = K_d``). Closed loop (corrected 4.35, reference ``r`` on θ):
``θ/r = (K_p + K_d s) / (m l² s² + (b + K_d) s + K_p − m g l)``; normalised (``m l² = 1``,
``b = 0``): ``ω_n² = K_p − g/l`` and ``ζ = K_d / (2 √(K_p − g/l))``, not the thesis's
``ζ = K_p √g / √(l(1 + K_d))``, ``ω_n² = l / (g (1 + K_d))``, which came from its slipped plant
``s/(s² + l/g)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

import numpy as np
from numpy.typing import ArrayLike, NDArray

import control
from poise.control.lti import Stability, classify_stability, state_transition_matrix
from poise.control.metrics import StepMetrics, recovery_metrics
from poise.plants.base import ParameterError
from poise.plants.integrate import simulate_ivp
from poise.plants.inverted_pendulum import InvertedPendulum, InvertedPendulumParams
from poise.plants.mass_spring_damper import MassSpringDamper, MassSpringDamperParams

__all__ = [
    "SuperpositionDemo",
    "impulse_superposition",
    "EquilibriumType",
    "classify_equilibrium",
    "PhasePortrait",
    "phase_portrait",
    "pd_closed_loop_tf",
    "KdSweep",
    "kd_sweep",
]


@dataclass(frozen=True)
class SuperpositionDemo:
    """Figs 11–13 as arrays.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Times in s.
    force : ndarray, shape (N,)
        ``f(t)`` in N (zero after the force ends).
    impulse_response : ndarray, shape (N,)
        ``h(t)`` in m per N·s (corrected 4.2).
    impulse_times, impulse_strengths : ndarray, shape (n,)
        Impulse instants (s, interval midpoints) and strengths ``f(t_k) Δ`` (N·s).
    partial_responses : ndarray, shape (n, N)
        Each impulse's response ``c_k h(t − t_k)`` in m.
    superposition : ndarray, shape (N,)
        Their sum in m.
    exact : ndarray, shape (N,)
        The true response (convolution 4.1, by ``control.forced_response``) in m.
    max_error : float
        ``max |superposition − exact|`` in m.
    """

    t: NDArray[np.float64]
    force: NDArray[np.float64]
    impulse_response: NDArray[np.float64]
    impulse_times: NDArray[np.float64]
    impulse_strengths: NDArray[np.float64]
    partial_responses: NDArray[np.float64]
    superposition: NDArray[np.float64]
    exact: NDArray[np.float64]
    max_error: float


def impulse_superposition(
    n: int,
    *,
    params: MassSpringDamperParams | None = None,
    force: Callable[[NDArray[np.float64]], NDArray[np.float64]] | None = None,
    force_duration: float | None = None,
    t_end: float | None = None,
    n_samples: int = 2001,
) -> SuperpositionDemo:
    """Approximate the response to ``f`` by ``n`` impulses (Figs 12–13: n = 5, 14).

    Parameters
    ----------
    n : int
        Number of impulses (≥ 1).
    params : MassSpringDamperParams, optional
        Default: ``m = 1 kg, b = 2 N·s/m, k = 101 N/m`` (ω' = 10 rad/s; the thesis does not
        give its values).
    force : callable, optional
        ``f(t)`` in N, vectorised; default ``sin(10 t)`` (the thesis's).
    force_duration : float, optional
        The force acts on ``[0, force_duration]`` s; default ``π/ω'``.
    t_end : float, optional
        End of the record in s; default ``3 π/ω'``.
    n_samples : int, default 2001
    """
    if int(n) < 1:
        raise ParameterError(f"n must be >= 1; got {n}")
    plant = MassSpringDamper(params)
    wd = plant.params.damped_frequency
    f = force if force is not None else (lambda t: np.sin(10.0 * t))
    tf_ = math.pi / wd if force_duration is None else float(force_duration)
    te = 3.0 * math.pi / wd if t_end is None else float(t_end)
    if not (tf_ > 0 and te > 0):
        raise ParameterError("force_duration and t_end must be > 0 s")
    t = np.linspace(0.0, te, int(n_samples))
    fv = np.where(t <= tf_, f(t), 0.0)
    delta = tf_ / n
    tk = (np.arange(n) + 0.5) * delta
    ck = f(tk) * delta
    partial = ck[:, None] * plant.impulse_response(t[None, :] - tk[:, None])
    num, den = plant.transfer_function_coefficients()
    exact = control.forced_response(control.tf(num, den), T=t, U=fv).outputs
    sup = partial.sum(axis=0)
    return SuperpositionDemo(
        t=t,
        force=fv,
        impulse_response=plant.impulse_response(t),
        impulse_times=tk,
        impulse_strengths=ck,
        partial_responses=partial,
        superposition=sup,
        exact=np.asarray(exact),
        max_error=float(np.max(np.abs(sup - exact))),
    )


class EquilibriumType(Enum):
    """Type of a planar linear equilibrium, from the eigenvalues."""

    SADDLE = "saddle"
    CENTER = "center"
    STABLE_FOCUS = "stable focus"
    STABLE_NODE = "stable node"
    UNSTABLE_FOCUS = "unstable focus"
    UNSTABLE_NODE = "unstable node"
    DEGENERATE = "degenerate"


def classify_equilibrium(eigenvalues: ArrayLike, tol: float = 1e-9) -> EquilibriumType:
    """Classify a 2-D linear equilibrium from its two eigenvalues.

    Parameters
    ----------
    eigenvalues : array_like, shape (2,)
        Eigenvalues of the planar system matrix, 1/s (real or complex).
    tol : float, default 1e-9
        Absolute tolerance in 1/s: an eigenvalue with ``|λ| ≤ tol`` is zero (degenerate),
        imaginary parts ``≤ tol`` count as real and real parts ``≤ tol`` as zero (centre).

    Returns
    -------
    EquilibriumType

    Raises
    ------
    ParameterError
        Not exactly two eigenvalues.
    """
    lam = np.asarray(eigenvalues, dtype=complex)
    if lam.shape != (2,):
        raise ParameterError(f"need the 2 eigenvalues of a planar system; got {lam.shape}")
    re, im = lam.real, lam.imag
    if np.any(np.abs(lam) <= tol):
        return EquilibriumType.DEGENERATE
    if np.all(np.abs(im) > tol):
        if np.all(np.abs(re) <= tol):
            return EquilibriumType.CENTER
        return EquilibriumType.STABLE_FOCUS if re[0] < 0 else EquilibriumType.UNSTABLE_FOCUS
    if re[0] * re[1] < 0:
        return EquilibriumType.SADDLE
    return EquilibriumType.STABLE_NODE if re[0] < 0 else EquilibriumType.UNSTABLE_NODE


@dataclass(frozen=True)
class PhasePortrait:
    """Figs 17–18 as arrays.

    Attributes
    ----------
    t : ndarray, shape (N,)
    trajectories : ndarray, shape (M, N, 2)
        ``(θ, θ̇)`` in (rad, rad/s) from each initial state.
    eigenvalues : ndarray, shape (2,)
        Of the linear closed loop.
    stability : Stability
    equilibrium : EquilibriumType
    grid_theta, grid_rate, field_theta, field_rate : ndarray, shape (G, G)
        A vector field ``(θ̇, θ̈)`` on a grid, for a quiver plot.
    kp, kd : float
    nonlinear : bool
    """

    t: NDArray[np.float64]
    trajectories: NDArray[np.float64]
    eigenvalues: NDArray[np.complex128]
    stability: Stability
    equilibrium: EquilibriumType
    grid_theta: NDArray[np.float64]
    grid_rate: NDArray[np.float64]
    field_theta: NDArray[np.float64]
    field_rate: NDArray[np.float64]
    kp: float
    kd: float
    nonlinear: bool


def phase_portrait(
    kp: float,
    kd: float = 0.0,
    *,
    params: InvertedPendulumParams | None = None,
    initial_states: ArrayLike | None = None,
    t_end: float = 2.0,
    n_samples: int = 201,
    nonlinear: bool = False,
    grid: int = 15,
    extent: tuple[float, float] = (0.3, 1.5),
) -> PhasePortrait:
    """Phase portrait of the inverted pendulum under ``τ = −K_p θ − K_d θ̇``.

    Parameters
    ----------
    kp : float
        Proportional gain in N·m/rad. With the default normalised plant (``m l² = 1``):
        ``K_p < g/l`` diverges (saddle, Fig 17 left), ``K_p > g/l`` with ``K_d = 0``
        oscillates at constant amplitude (centre, Fig 17 right).
    kd : float, default 0
        Derivative gain in N·m·s/rad; ``K_d > 0`` with ``K_p > g/l`` converges (Fig 18).
    params : InvertedPendulumParams, optional
        Default ``m = 1 kg, l = 1 m``, frictionless.
    initial_states : array_like, shape (M, 2), optional
        Default: eight states on an ellipse of half-axes ``extent``.
    t_end : float, default 2 s
    n_samples : int, default 201
    nonlinear : bool, default False
        Integrate the nonlinear pendulum (DOP853) instead of ``x(t) = Φ(t) x0``.
    grid : int, default 15
        Vector-field grid size.
    extent : (float, float), default (0.3 rad, 1.5 rad/s)
        Half-widths of the grid and of the default initial states.
    """
    plant = InvertedPendulum(params)
    A, B = plant.linearize()
    K = np.array([[float(kp), float(kd)]])
    Acl = A - B @ K
    t = np.linspace(0.0, float(t_end), int(n_samples))
    if initial_states is None:
        ang = np.linspace(0, 2 * np.pi, 8, endpoint=False)
        x0s = np.column_stack([extent[0] * np.cos(ang), extent[1] * np.sin(ang)])
    else:
        x0s = np.atleast_2d(np.asarray(initial_states, dtype=np.float64))
        if x0s.shape[1] != 2:
            raise ParameterError(f"initial_states must have shape (M, 2); got {x0s.shape}")
    if nonlinear:

        def law(_t: float, x: NDArray[np.float64]) -> float:
            return float(-K[0] @ x)

        trajs = np.array([simulate_ivp(plant, x0, t, law, rtol=1e-9, atol=1e-12).x for x0 in x0s])
    else:
        phis = state_transition_matrix(Acl, t)
        trajs = np.einsum("tij,mj->mti", phis, x0s)
    th = np.linspace(-extent[0], extent[0], grid)
    om = np.linspace(-extent[1], extent[1], grid)
    TH, OM = np.meshgrid(th, om)
    if nonlinear:
        acc = (plant.params.g_over_l * np.sin(TH) - plant.params.damping / plant.params.inertia * OM
               - (kp * TH + kd * OM) / plant.params.inertia)  # fmt: skip
    else:
        acc = Acl[1, 0] * TH + Acl[1, 1] * OM
    eig = np.linalg.eigvals(Acl)
    return PhasePortrait(
        t=t,
        trajectories=trajs,
        eigenvalues=eig,
        stability=classify_stability(Acl),
        equilibrium=classify_equilibrium(eig),
        grid_theta=TH,
        grid_rate=OM,
        field_theta=OM.copy(),
        field_rate=acc,
        kp=float(kp),
        kd=float(kd),
        nonlinear=bool(nonlinear),
    )


def pd_closed_loop_tf(
    kp: float, kd: float, params: InvertedPendulumParams | None = None
) -> control.TransferFunction:
    """``θ/r`` for PD error feedback on the pendulum, by (4.6) (corrected 4.35).

    ``C(s) = K_p + K_d s``, ``P(s) = 1/(m l² s² + b s − m g l)``, ``H = CP/(1 + CP)``.

    Parameters
    ----------
    kp : float
        Proportional gain ``K_p`` in N·m/rad.
    kd : float
        Derivative gain ``K_d`` in N·m·s/rad.
    params : InvertedPendulumParams, optional
        The pendulum (default: ``InvertedPendulumParams()``).

    Returns
    -------
    control.TransferFunction
        Closed loop ``θ/r`` (minimal realisation).
    """
    num, den = InvertedPendulum(params).transfer_function_coefficients()
    C = control.tf([kd, kp], [1.0])
    return control.minreal(control.feedback(C * control.tf(num, den), 1), verbose=False)


@dataclass(frozen=True)
class KdSweep:
    """Fig 19 as arrays.

    Attributes
    ----------
    t : ndarray, shape (N,)
    kp : float
    kds : ndarray, shape (K,)
    theta : ndarray, shape (K, N)
        Tilt in rad from ``θ(0) = theta0``, ``θ̇(0) = 0`` for each ``K_d``.
    omega_n : ndarray, shape (K,)
        Natural frequency in rad/s (corrected 4.36).
    zeta : ndarray, shape (K,)
        Damping ratio (corrected 4.36).
    poles : ndarray, shape (K, 2)
    metrics : list of StepMetrics
        Recovery metrics of each response (see :func:`poise.control.recovery_metrics`).
    """

    t: NDArray[np.float64]
    kp: float
    kds: NDArray[np.float64]
    theta: NDArray[np.float64]
    omega_n: NDArray[np.float64]
    zeta: NDArray[np.float64]
    poles: NDArray[np.complex128]
    metrics: list[StepMetrics]


def kd_sweep(
    kp: float,
    kds: ArrayLike,
    *,
    params: InvertedPendulumParams | None = None,
    theta0: float = 0.1,
    t_end: float = 5.0,
    n_samples: int = 1001,
) -> KdSweep:
    """Responses of the linearised pendulum under PD control for a fixed ``K_p`` (Fig 19).

    Parameters
    ----------
    kp : float
        N·m/rad; must exceed ``m g l`` (else no ``K_d`` stabilises).
    kds : array_like, shape (K,)
        N·m·s/rad.
    params : InvertedPendulumParams, optional
    theta0 : float, default 0.1 rad
    t_end : float, default 5 s
    n_samples : int, default 1001
    """
    plant = InvertedPendulum(params)
    p = plant.params
    stiffness = float(kp) - p.mass * p.gravity * p.length
    if stiffness <= 0:
        raise ParameterError(
            f"kp = {kp} N·m/rad does not exceed m g l = {p.mass * p.gravity * p.length:.6g}: "
            "the loop has a positive real pole for every K_d"
        )
    A, B = plant.linearize()
    t = np.linspace(0.0, float(t_end), int(n_samples))
    kd_arr = np.atleast_1d(np.asarray(kds, dtype=np.float64))
    thetas, poles_, metrics = [], [], []
    for kd in kd_arr:
        Acl = A - B @ np.array([[kp, kd]])
        th = np.einsum("tij,j->ti", state_transition_matrix(Acl, t), [theta0, 0.0])[:, 0]
        thetas.append(th)
        poles_.append(np.sort_complex(np.linalg.eigvals(Acl)))
        metrics.append(recovery_metrics(t, th))
    omega_n = np.full(kd_arr.shape, math.sqrt(stiffness / p.inertia))
    zeta = (kd_arr + p.damping) / (2.0 * math.sqrt(stiffness * p.inertia))
    return KdSweep(
        t=t,
        kp=float(kp),
        kds=kd_arr,
        theta=np.array(thetas),
        omega_n=omega_n,
        zeta=zeta,
        poles=np.array(poles_),
        metrics=metrics,
    )
