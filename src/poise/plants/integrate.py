"""Integrators for the plants: fixed-step RK4 with a sampled controller, and adaptive DOP853.

- :func:`simulate` runs a controller at a fixed rate: each period it reads the state, the
  policy returns the input, and the plant is advanced by ``substeps`` classical RK4 steps with
  the input held (zero-order hold, as a DAC or PWM does).
- :func:`simulate_ivp` integrates with scipy's 8th-order Dormand–Prince (``DOP853``) at tight
  tolerances (default ``rtol = 1e-11``): the reference for conservation tests and for checking
  the fixed-step results.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from poise.plants.base import ParameterError, Plant, as_state

__all__ = ["Trajectory", "rk4_step", "simulate", "simulate_ivp"]

Policy = Callable[[NDArray[np.float64]], float]


@dataclass(frozen=True)
class Trajectory:
    """A simulated run.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times in s.
    x : ndarray, shape (N, n_states)
        States at those times.
    u : ndarray, shape (N,)
        Input applied from each sample to the next (the last one repeats).
    stopped_early : bool
        True when the ``stop`` condition ended the run before ``t_end``.
    """

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    u: NDArray[np.float64]
    stopped_early: bool = False


def rk4_step(
    f: Callable[[NDArray[np.float64], float], NDArray[np.float64]],
    x: NDArray[np.float64],
    u: float,
    dt: float,
) -> NDArray[np.float64]:
    """One classical Runge–Kutta step of ``ẋ = f(x, u)`` with ``u`` held; error O(dt⁵).

    Parameters
    ----------
    f : callable
        ``f(x, u) -> ẋ``, returning an array of ``x``'s shape.
    x : ndarray, shape (n,)
        State at the start of the step (SI units).
    u : float
        Input, held over the step.
    dt : float
        Step in s.

    Returns
    -------
    ndarray, shape (n,)
        State after ``dt``.
    """
    k1 = f(x, u)
    k2 = f(x + 0.5 * dt * k1, u)
    k3 = f(x + 0.5 * dt * k2, u)
    k4 = f(x + dt * k3, u)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def _stepper(plant: Plant) -> Callable[[NDArray[np.float64], float, float, int], NDArray]:
    fast = getattr(plant, "_step_unchecked", None)
    if fast is not None:
        return fast  # type: ignore[no-any-return]

    def step(x: NDArray[np.float64], u: float, dt: float, substeps: int) -> NDArray[np.float64]:
        h = dt / substeps
        for _ in range(substeps):
            x = rk4_step(plant.dynamics, x, u, h)
        return x

    return step


def simulate(
    plant: Plant,
    x0: ArrayLike,
    t_end: float,
    dt: float,
    policy: Policy | float = 0.0,
    *,
    substeps: int = 1,
    stop: Callable[[NDArray[np.float64]], bool] | None = None,
) -> Trajectory:
    """Fixed-rate closed-loop (or open-loop) simulation with RK4 and a zero-order hold.

    Parameters
    ----------
    plant : Plant
        The plant.
    x0 : array_like, shape (n_states,)
        Initial state.
    t_end : float
        Duration in s.
    dt : float
        Controller period in s (> 0).
    policy : callable or float, default 0
        ``policy(x) -> u`` called once per period with the current state (a runtime
        controller's ``step`` wrapped in a closure), or a constant input.
    substeps : int, default 1
        RK4 steps per period (the plant integration step is ``dt / substeps``).
    stop : callable, optional
        ``stop(x) -> bool``; the run ends after the first sample for which it is true.

    Returns
    -------
    Trajectory
    """
    x = as_state(x0, plant.n_states, "x0").copy()
    if not (math.isfinite(dt) and dt > 0):
        raise ParameterError(f"dt must be a finite positive period in s; got {dt!r}")
    if not (math.isfinite(t_end) and t_end >= 0):
        raise ParameterError(f"t_end must be a finite non-negative time in s; got {t_end!r}")
    if int(substeps) < 1:
        raise ParameterError(f"substeps must be >= 1; got {substeps}")
    n = int(round(t_end / dt))
    step = _stepper(plant)
    const = None if callable(policy) else float(policy)
    xs = np.empty((n + 1, plant.n_states))
    us = np.empty(n + 1)
    xs[0] = x
    stopped = False
    count = n
    for k in range(n):
        u = const if const is not None else float(policy(x))  # type: ignore[operator]
        us[k] = u
        x = step(x, u, dt, int(substeps))
        xs[k + 1] = x
        if stop is not None and stop(x):
            stopped, count = True, k + 1
            break
    us[count] = us[count - 1] if count > 0 else (const if const is not None else 0.0)
    t = dt * np.arange(count + 1)
    return Trajectory(t=t, x=xs[: count + 1], u=us[: count + 1], stopped_early=stopped)


def simulate_ivp(
    plant: Plant,
    x0: ArrayLike,
    t_eval: ArrayLike,
    u: Callable[[float, NDArray[np.float64]], float] | float = 0.0,
    *,
    rtol: float = 1e-11,
    atol: float = 1e-12,
    method: str = "DOP853",
) -> Trajectory:
    """Adaptive high-order integration (scipy ``solve_ivp``, DOP853 by default).

    Parameters
    ----------
    plant : Plant
    x0 : array_like, shape (n_states,)
    t_eval : array_like, shape (N,)
        Increasing output times in s, starting at the initial time.
    u : callable or float, default 0
        Input as ``u(t, x)`` (continuous in time) or a constant.
    rtol, atol : float
        Integrator tolerances (relative, absolute in state units).
    method : str, default "DOP853"
        Any ``solve_ivp`` method.

    Returns
    -------
    Trajectory
    """
    x = as_state(x0, plant.n_states, "x0")
    te = np.asarray(t_eval, dtype=np.float64)
    if te.ndim != 1 or te.size < 2 or np.any(np.diff(te) <= 0):
        raise ParameterError("t_eval must be an increasing 1-D array of at least 2 times (s)")
    ufun = u if callable(u) else (lambda t, x, c=float(u): c)
    sol = solve_ivp(
        lambda t, y: plant.dynamics(y, ufun(t, y)),
        (te[0], te[-1]),
        x,
        method=method,
        t_eval=te,
        rtol=rtol,
        atol=atol,
    )
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    xs = sol.y.T
    us = np.array([ufun(ti, xi) for ti, xi in zip(te, xs, strict=True)])
    return Trajectory(t=te, x=xs, u=us)
