r"""Capture region of a balancing controller, and the physical limit it is measured against.

**Capture region.** The largest initial tilt ``θ0`` (body and wheel at rest) from which a
controller brings the reaction-wheel pendulum back upright, simulated on the *nonlinear*
plant with its current, voltage and wheel-speed limits and the controller running at its
own fixed rate. A run succeeds when after ``t_end`` the tilt and rate are within tolerance,
the body never reached the fall angle, and the wheel is not pinned at its speed limit.
The region is found by bisection on ``θ0``, which assumes success is monotone in ``θ0``
(true for the controllers here; a controller with a non-interval capture set would be
under-reported, never over-reported, since every reported tilt was simulated).

**Physical limit.** The largest ``θ0`` from which *any* admissible input can bring the body
upright. Derivation: with ``J θ̈ = M sin θ − τ + f_w − f_b`` and the drive's bounds, the input
that accelerates the body toward the upright hardest at every instant is the extreme input
("max push", ``u = ±u_max`` with the sign that makes ``τ`` oppose gravity). The time-optimal
recovery of this torque-bounded second-order system is bang–bang with one switch: push, then
brake (the opposite extreme) so that ``θ`` and ``θ̇`` reach 0 together. Braking adds
``+τ/J`` to ``θ̈``, so the brake phase lies above the push trajectory (comparison theorem for
``θ̈ = g(θ, t)`` with ``g`` increasing in ``θ``): *if the max-push trajectory never reaches
θ = 0 (it turns back, or falls), no switching sequence does*. Conversely, if the max-push
trajectory reaches θ = 0 at ``t_c``, switching at ``t_s = 0`` stops short and switching at
``t_c`` overshoots, so by continuity some ``t_s`` stops exactly upright — recovery is
possible (:func:`bang_bang_recovery` finds it). Hence

    θ_phys = sup { θ0 : the max-push trajectory from (θ0, 0, 0) reaches θ = 0 }.

Two closed-form bounds explain it. The *static* bound: the push can only start the body
moving upright if the stall torque exceeds gravity, ``θ_phys ≤ arcsin(τ_stall / M)`` with
``τ_stall = K_t min(i_max, V_max/R)``. The *momentum* bound: the wheel absorbs the angular
momentum that gravity injects, ``I_w |φ̇| ≤ I_w ω_max``, so recoveries that take long (near
the static bound the net torque is small) run out of wheel speed; back-EMF (voltage limit)
lowers the torque available at speed. The comparison argument is exact for a constant torque
bound; with the speed- and back-EMF-dependent bounds the max-push criterion is the natural
definition (pushing less never buys more torque later in these drives except through the
speed limit, which binds only near the static bound).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from poise.control.pid import PID, PIDParams
from poise.control.state_feedback import StateFeedbackController
from poise.plants.base import ParameterError, Plant
from poise.plants.integrate import Trajectory, _stepper, simulate

__all__ = [
    "CaptureSettings",
    "CaptureResult",
    "PhysicalLimit",
    "state_feedback_policy",
    "pid_policy",
    "recovers",
    "capture_region",
    "physical_limit",
    "bang_bang_recovery",
]

PolicyFactory = Callable[[], Callable[[NDArray[np.float64]], float]]


@dataclass(frozen=True)
class CaptureSettings:
    """Settings of the capture-region search (SI units).

    Attributes
    ----------
    t_end : float
        Simulated time per trial in s. Default 3 s.
    dt : float
        Controller period in s. Default 5 ms.
    substeps : int
        RK4 steps per period. Default 4.
    angle_tol, rate_tol : float
        Success: ``|θ| ≤ angle_tol`` (rad) and ``|θ̇| ≤ rate_tol`` (rad/s) at ``t_end``.
        Defaults 1° and 0.1 rad/s.
    fall_angle : float
        A trial fails as soon as ``|θ|`` reaches it (rad). Default π/2.
    resolution : float
        Bisection stops when the bracket is narrower (rad). Default 0.05°.
    """

    t_end: float = 3.0
    dt: float = 0.005
    substeps: int = 4
    angle_tol: float = math.radians(1.0)
    rate_tol: float = 0.1
    fall_angle: float = math.pi / 2
    resolution: float = math.radians(0.05)

    def __post_init__(self) -> None:
        for name in ("t_end", "dt", "angle_tol", "rate_tol", "fall_angle", "resolution"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"CaptureSettings.{name} must be > 0; got {v!r}")
        if self.substeps < 1:
            raise ParameterError(f"CaptureSettings.substeps must be >= 1; got {self.substeps}")


@dataclass(frozen=True)
class CaptureResult:
    """Largest recovered tilt ``angle`` (rad) within ``bracket = (recovered, failed)``.

    ``failed`` is ``math.inf`` when even ``search_max`` was recovered.
    """

    angle: float
    bracket: tuple[float, float]
    evaluations: int
    search_max: float

    @property
    def angle_deg(self) -> float:
        """The capture angle in degrees."""
        return math.degrees(self.angle)


@dataclass(frozen=True)
class PhysicalLimit:
    """The physical limit and its closed-form bounds (rad).

    Attributes
    ----------
    angle : float
        Largest tilt from which the max-push trajectory reaches the upright.
    static_bound : float
        ``arcsin(min(1, τ_stall / M))``.
    push_input : float
        The extreme input used (A or V, sign included).
    """

    angle: float
    static_bound: float
    push_input: float

    @property
    def angle_deg(self) -> float:
        """The physical limit in degrees."""
        return math.degrees(self.angle)


def state_feedback_policy(K: NDArray[np.float64], dt: float, u_limit: float) -> PolicyFactory:
    """A factory of fresh ``u = −K x`` policies (saturated to ``±u_limit``) for the search.

    Parameters
    ----------
    K : ndarray, shape (1, n)
        State-feedback gain on the full plant state (see :class:`StateFeedbackController`).
    dt : float
        Controller period in s.
    u_limit : float
        Output saturation in the plant's input unit (A or V), > 0.

    Returns
    -------
    callable
        ``make() -> policy``, with ``policy(x) -> u`` a new :class:`StateFeedbackController`.
    """

    def make() -> Callable[[NDArray[np.float64]], float]:
        ctrl = StateFeedbackController(K, dt, u_min=-u_limit, u_max=u_limit)
        return lambda x: float(ctrl.step(x))

    return make


def pid_policy(params: PIDParams) -> PolicyFactory:
    """A factory of fresh PID policies regulating θ (state index 0) to 0.

    Parameters
    ----------
    params : PIDParams
        PID gains and limits, with ``dt`` the controller period.

    Returns
    -------
    callable
        ``make() -> policy``, with ``policy(x) -> u`` a new :class:`PID` fed ``x[0]``.
    """

    def make() -> Callable[[NDArray[np.float64]], float]:
        pid = PID(params)
        return lambda x: pid.step(0.0, float(x[0]))

    return make


def _speed_limit(plant: Plant) -> float:
    params = getattr(plant, "params", None)
    motor = getattr(params, "motor", None)
    return float(getattr(motor, "speed_limit", math.inf))


def _initial_state(plant: Plant, theta0: float) -> NDArray[np.float64]:
    x0 = np.zeros(plant.n_states)
    x0[0] = theta0
    return x0


def recovers(
    plant: Plant, make_policy: PolicyFactory, theta0: float, settings: CaptureSettings
) -> bool:
    """True when a fresh policy recovers the plant from tilt ``theta0`` (rad) at rest.

    Parameters
    ----------
    plant : Plant
        Nonlinear plant (its drive limits apply).
    make_policy : callable
        Returns a fresh ``policy(x) -> u`` (see :func:`state_feedback_policy`).
    theta0 : float
        Initial tilt in rad; every other state starts at 0.
    settings : CaptureSettings
        Duration, period, tolerances and fall angle of the trial.

    Returns
    -------
    bool
        The body never reached the fall angle (and the state stayed finite), ``|θ|`` and
        ``|θ̇|`` end within tolerance, and the wheel is not at its speed limit.
    """
    fall = settings.fall_angle
    traj = simulate(
        plant,
        _initial_state(plant, theta0),
        settings.t_end,
        settings.dt,
        make_policy(),
        substeps=settings.substeps,
        stop=lambda x: abs(x[0]) >= fall or not np.all(np.isfinite(x)),
    )
    if traj.stopped_early:
        return False
    x = traj.x[-1]
    wheel_ok = plant.n_states < 3 or abs(x[2]) < 0.999 * _speed_limit(plant)
    return abs(x[0]) <= settings.angle_tol and abs(x[1]) <= settings.rate_tol and wheel_ok


def capture_region(
    plant: Plant,
    make_policy: PolicyFactory,
    settings: CaptureSettings | None = None,
    *,
    search_max: float | None = None,
) -> CaptureResult:
    """Largest initial tilt (rad, at rest) the policy recovers from, by bisection.

    Parameters
    ----------
    plant : Plant
        Nonlinear plant (its drive limits apply).
    make_policy : callable
        Returns a fresh ``policy(x) -> u`` per trial (see :func:`state_feedback_policy`,
        :func:`pid_policy`).
    settings : CaptureSettings, optional
    search_max : float, optional
        Upper end of the search in rad (default ``settings.fall_angle``).
    """
    st = settings if settings is not None else CaptureSettings()
    hi = st.fall_angle if search_max is None else float(search_max)
    evals = 1
    if recovers(plant, make_policy, hi, st):
        return CaptureResult(angle=hi, bracket=(hi, math.inf), evaluations=evals, search_max=hi)
    lo = 0.0
    while hi - lo > st.resolution:
        mid = 0.5 * (lo + hi)
        evals += 1
        if recovers(plant, make_policy, mid, st):
            lo = mid
        else:
            hi = mid
    return CaptureResult(angle=lo, bracket=(lo, hi), evaluations=evals, search_max=st.fall_angle)


def _push_input(plant: Plant) -> float:
    limit = getattr(plant, "input_limit", None)
    if limit is None:
        raise ParameterError("the plant has no input_limit: the physical limit is undefined")
    _, B = plant.linearize()
    # The push makes θ̈ negative for θ > 0: opposite sign to ∂θ̈/∂u.
    return -math.copysign(float(limit), float(B[1, 0]))


def _push_reaches_upright(
    plant: Plant, theta0: float, push: float, fall: float, dt: float, t_max: float
) -> bool:
    traj = simulate(
        plant,
        _initial_state(plant, theta0),
        t_max,
        dt,
        push,
        stop=lambda x: x[0] <= 0.0 or x[0] >= fall or x[1] >= 0.0,
    )
    return bool(traj.x[-1, 0] <= 0.0)


def physical_limit(
    plant: Plant,
    *,
    fall_angle: float = math.pi / 2,
    dt: float = 1e-3,
    t_max: float = 20.0,
    resolution: float = 1e-4,
) -> PhysicalLimit:
    """The largest tilt (rad, at rest) from which any admissible input recovers the body.

    Computed by bisection on the max-push criterion of the module docstring, on the nonlinear
    plant with all its limits and friction.

    Parameters
    ----------
    plant : ReactionWheelPendulum
    fall_angle : float, default π/2
        Tilt (rad) counted as fallen.
    dt : float, default 1 ms
        Integration step in s.
    t_max : float, default 20 s
        Longest push considered.
    resolution : float, default 1e-4 rad
    """
    push = _push_input(plant)
    params = plant.params  # type: ignore[attr-defined]
    static = math.asin(min(1.0, params.motor.stall_torque / params.gravity_torque))
    lo, hi = 0.0, min(fall_angle, static + 1e-9)
    if _push_reaches_upright(plant, hi, push, fall_angle, dt, t_max):
        return PhysicalLimit(angle=hi, static_bound=static, push_input=push)
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        if _push_reaches_upright(plant, mid, push, fall_angle, dt, t_max):
            lo = mid
        else:
            hi = mid
    return PhysicalLimit(angle=lo, static_bound=static, push_input=push)


def _push_then_brake(
    plant: Plant, x0: NDArray[np.float64], t_switch: float, push: float, dt: float, t_max: float
) -> Trajectory:
    """Push until ``t_switch`` (exactly, with a partial step), then brake until θ̇ ≥ 0 or θ ≤ 0."""
    step = _stepper(plant)
    n1 = int(t_switch // dt)
    xs, us, ts = [x0], [], [0.0]
    x = x0
    for k in range(n1):
        x = step(x, push, dt, 1)
        xs.append(x)
        us.append(push)
        ts.append((k + 1) * dt)
    rest = t_switch - n1 * dt
    if rest > 1e-12:
        x = step(x, push, rest, 1)
        xs.append(x)
        us.append(push)
        ts.append(t_switch)
    brake = simulate(plant, x, max(t_max - t_switch, dt), dt, -push,
                     stop=lambda y: y[0] <= 0.0 or y[1] >= 0.0)  # fmt: skip
    return Trajectory(
        t=np.concatenate([ts, ts[-1] + brake.t[1:]]),
        x=np.vstack([np.array(xs), brake.x[1:]]),
        u=np.concatenate([us, brake.u]),
        stopped_early=brake.stopped_early,
    )


def bang_bang_recovery(
    plant: Plant,
    theta0: float,
    *,
    dt: float = 1e-3,
    t_max: float = 20.0,
    iterations: int = 60,
) -> tuple[float, Trajectory]:
    """The push–brake input that brings the body from ``theta0`` (at rest) upright at rest.

    Finds the switch time by bisection (an early switch stops short of the upright, a late
    one overshoots it); the switch falls between integration steps exactly.

    Parameters
    ----------
    plant : ReactionWheelPendulum
        Nonlinear plant with an ``input_limit``.
    theta0 : float
        Initial tilt in rad (body and wheel at rest), ≤ :func:`physical_limit`.
    dt : float, default 1 ms
        Integration step in s.
    t_max : float, default 20 s
        Longest push considered.
    iterations : int, default 60
        Most bisection steps on the switch time (stops earlier at 1 ns).

    Returns
    -------
    t_switch : float
        Switch time in s.
    trajectory : Trajectory
        The run with that switch, ending when ``θ̇`` reaches 0 or ``θ`` crosses 0.

    Raises
    ------
    ParameterError
        The plant has no ``input_limit``, or ``theta0`` is beyond the physical limit.
    """
    push = _push_input(plant)
    x0 = _initial_state(plant, theta0)
    probe = simulate(plant, x0, t_max, dt, push, stop=lambda x: x[0] <= 0.0 or x[1] >= 0.0)
    if probe.x[-1, 0] > 0.0:
        raise ParameterError(f"theta0 = {theta0:.6g} rad is beyond the physical limit")
    lo, hi = 0.0, float(probe.t[-1])
    best = probe
    for _ in range(iterations):
        ts = 0.5 * (lo + hi)
        best = _push_then_brake(plant, x0, ts, push, dt, t_max)
        if best.x[-1, 0] <= 0.0:
            hi = ts  # overshot: switch earlier
        else:
            lo = ts  # stopped short: switch later
        if hi - lo < 1e-9:
            break
    return 0.5 * (lo + hi), best
