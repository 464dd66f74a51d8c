r"""A generic fixed-rate closed loop: plant, sampled sensors, estimator, controller, delays.

Time base. The sensors sample every ``h_s = 1/sensor_rate_hz``; the controller runs every
``ratio`` sensor samples (``control_dt = ratio · h_s``, ``ratio`` a positive integer). Between
two sensor samples the plant is advanced by ``substeps`` classical RK4 steps with the input
held (zero-order hold, as PWM does), one step at a time so that events (a tap) fall on step
boundaries and the time integral of the state over the sample period can be accumulated
(trapezoid over the steps) for integrating sensors such as a wheel encoder.

Sample ``j`` (time ``t_j = j h_s``), in this order:

1. the sensor reads the plant at ``t_j``: ``sensor.sample(t_j, x_j, ẋ_j, ∫x dt)`` with
   ``ẋ_j = f(x_j, u)`` for the input held over the period that *ends* at ``t_j`` (the left
   limit: the sample is taken before the controller acts on it);
2. the measurement enters a FIFO of ``sensing_delay`` samples; the estimator gets the
   measurement taken ``sensing_delay`` samples earlier (the rig may be ``hold``-ed at ``x0``
   before its release at ``t = 0``, the estimator running on those samples; without a hold
   the buffer starts full of the first measurement);
3. on control ticks (``j`` a multiple of ``ratio``) the controller maps the latest estimate
   to a command ``u_cmd`` — or, while disarmed (``t < arm_time``), the command is 0 and the
   controller is not run; it is reset at the first armed tick;
4. the command passes ``actuation_delay`` control ticks (zeros before the start: the motor
   was off) and the actuator map (e.g. PWM quantisation), and is held until the next tick;
5. events due in the next period (``(time, x ↦ x')`` pairs, e.g. an impulsive tap) are applied
   at the first integration-step boundary at or after their time.

With an ideal full-state sensor, a pass-through estimator, no delays and ``ratio = 1`` this
is exactly :func:`poise.plants.integrate.simulate` with the same controller (tested to 1e-12).
"""

from __future__ import annotations

import math
import numbers
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.plants.base import ParameterError, Plant, as_state
from poise.plants.integrate import _stepper

__all__ = [
    "Sensor",
    "Estimator",
    "Controller",
    "LoopTiming",
    "ClosedLoopTrajectory",
    "FullStateSensor",
    "PassThroughEstimator",
    "check_delay",
    "simulate_closed_loop",
]

Array = NDArray[np.float64]
Event = tuple[float, Callable[[Array], Array]]


@runtime_checkable
class Sensor(Protocol):
    """What the loop samples: ``sample(t, x, xdot, x_integral) -> measurement (p,)``."""

    names: tuple[str, ...]

    def reset(self, seed: int) -> None:
        """Start a new run (seeded noise)."""
        ...

    def sample(self, t: float, x: Array, xdot: Array, x_integral: Array) -> Array:
        """Measurement at time ``t`` (s) from the state, its derivative and ``∫x dt``."""
        ...


@runtime_checkable
class Estimator(Protocol):
    """``step(measurement) -> estimate (q,)`` once per sensor sample."""

    names: tuple[str, ...]

    def reset(self) -> None:
        """Forget all history."""
        ...

    def step(self, measurement: Array) -> Array:
        """Process one measurement; return the current estimate."""
        ...


@runtime_checkable
class Controller(Protocol):
    """``step(estimate) -> u`` once per control tick."""

    def reset(self) -> None:
        """Forget all history (called when the motor is armed)."""
        ...

    def step(self, estimate: Array) -> float:
        """One control period: the command for the next period."""
        ...


def check_delay(value: object, name: str) -> int:
    """A delay in samples: a non-negative integer (``3.0`` is accepted, ``2.5`` is not).

    Parameters
    ----------
    value : object
        The delay, a real number with no fractional part (``bool`` is rejected).
    name : str
        Name of the parameter, used in the error message.

    Returns
    -------
    int
        ``value`` as an ``int`` (≥ 0).

    Raises
    ------
    ParameterError
        If ``value`` is not a real number, not finite, not whole, or negative.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{name} must be a whole number of samples; got {value!r}")
    v = float(value)
    if not (math.isfinite(v) and v == math.floor(v)):
        raise ParameterError(f"{name} must be a whole number of samples; got {value!r}")
    if v < 0:
        raise ParameterError(f"{name} must be >= 0 samples; got {value!r}")
    return int(v)


def _positive(value: float, name: str, unit: str) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise ParameterError(f"{name} must be a finite positive number in {unit}; got {value!r}")
    return v


@dataclass(frozen=True)
class LoopTiming:
    """Rates and delays of a loop.

    Attributes
    ----------
    sensor_rate_hz : float
        Sensor sample rate in Hz (> 0).
    ratio : int
        Sensor samples per control period (≥ 1): ``control_dt = ratio / sensor_rate_hz``.
    substeps : int
        RK4 steps per sensor period (≥ 1).
    sensing_delay : int
        Sensor samples between a measurement and its use by the estimator (≥ 0).
    actuation_delay : int
        Control ticks between a command and its application (≥ 0).
    """

    sensor_rate_hz: float
    ratio: int = 1
    substeps: int = 4
    sensing_delay: int = 0
    actuation_delay: int = 0

    def __post_init__(self) -> None:
        _positive(self.sensor_rate_hz, "sensor_rate_hz", "Hz")
        for name in ("ratio", "substeps"):
            v = check_delay(getattr(self, name), name)
            if v < 1:
                raise ParameterError(f"{name} must be an integer >= 1; got {v}")
            object.__setattr__(self, name, v)
        for name in ("sensing_delay", "actuation_delay"):
            object.__setattr__(self, name, check_delay(getattr(self, name), name))

    @classmethod
    def from_rates(
        cls,
        sensor_rate_hz: float,
        control_rate_hz: float,
        *,
        substeps: int = 4,
        sensing_delay: int = 0,
        actuation_delay: int = 0,
    ) -> LoopTiming:
        """Timing from two rates; the sensor rate must be an integer multiple of the control's.

        Parameters
        ----------
        sensor_rate_hz : float
            Sensor sample rate in Hz (finite, > 0).
        control_rate_hz : float
            Control rate in Hz (finite, > 0, dividing ``sensor_rate_hz``: the ratio must be a
            whole number ≥ 1 to a relative 1e-9).
        substeps : int, default 4
            RK4 steps per sensor period (≥ 1).
        sensing_delay : int, default 0
            Sensor samples between a measurement and its use by the estimator (≥ 0).
        actuation_delay : int, default 0
            Control ticks between a command and its application (≥ 0).

        Returns
        -------
        LoopTiming
            With ``ratio = round(sensor_rate_hz / control_rate_hz)``.

        Raises
        ------
        ParameterError
            If a rate is not a finite positive number, the sensor rate is not an integer
            multiple of the control rate, or a step count or delay is invalid.
        """
        fs = _positive(sensor_rate_hz, "sensor_rate_hz", "Hz")
        fc = _positive(control_rate_hz, "control_rate_hz", "Hz")
        r = fs / fc
        if abs(r - round(r)) > 1e-9 * r or round(r) < 1:
            raise ParameterError(
                f"the sensor rate ({fs:g} Hz) must be an integer multiple of the control rate "
                f"({fc:g} Hz); got a ratio of {r:.6g}"
            )
        return cls(fs, int(round(r)), substeps, sensing_delay, actuation_delay)

    @property
    def sensor_dt(self) -> float:
        """Sensor period in s."""
        return 1.0 / self.sensor_rate_hz

    @property
    def control_dt(self) -> float:
        """Control period in s."""
        return self.ratio / self.sensor_rate_hz


def _column(names: tuple[str, ...], name: str, what: str) -> int:
    if name not in names:
        raise ParameterError(f"no {what} column {name!r}; the columns are {names}")
    return names.index(name)


@dataclass(frozen=True)
class ClosedLoopTrajectory:
    """A closed-loop run.

    Control-tick arrays (``N + 1`` ticks, ``t[k] = k · control_dt``):

    Attributes
    ----------
    t : ndarray, shape (N + 1,)
        Tick times in s (after a ``stop`` the last entry is the time the run ended).
    x : ndarray, shape (N + 1, n_states)
        True plant state at the ticks.
    u : ndarray, shape (N + 1,)
        Input applied from tick ``k`` to ``k + 1`` (the last repeats), after delay and actuator.
    u_cmd : ndarray, shape (N + 1,)
        Controller command at tick ``k`` (0 while disarmed).
    armed : ndarray of bool, shape (N + 1,)
        Whether the motor was armed at tick ``k``.
    estimate : ndarray, shape (N + 1, q)
        Estimator output used by the controller at tick ``k``.
    t_sensor : ndarray, shape (M,)
        Sensor sample times in s.
    measurements : ndarray, shape (M, p)
        Sensor readings (``measurement_names`` label the columns).
    estimates : ndarray, shape (M, q)
        Estimator output after each sample (``estimate_names`` label the columns).
    x_sensor : ndarray, shape (M, n_states)
        True state at the sensor samples.
    stopped_early : bool
        True when ``stop`` ended the run (e.g. the body fell).
    timing : LoopTiming
    """

    t: Array
    x: Array
    u: Array
    u_cmd: Array
    armed: NDArray[np.bool_]
    estimate: Array
    t_sensor: Array
    measurements: Array
    estimates: Array
    x_sensor: Array
    stopped_early: bool
    timing: LoopTiming
    measurement_names: tuple[str, ...] = ()
    estimate_names: tuple[str, ...] = ()
    info: dict[str, object] = field(default_factory=dict)

    def measurement(self, name: str) -> Array:
        """The column of :attr:`measurements` called ``name``.

        Parameters
        ----------
        name : str
            One of :attr:`measurement_names`.

        Returns
        -------
        ndarray, shape (M,)
            That sensor reading at the sample times :attr:`t_sensor`, in its SI unit.

        Raises
        ------
        ParameterError
            If ``name`` is not in :attr:`measurement_names`.
        """
        return self.measurements[:, _column(self.measurement_names, name, "measurement")]

    def estimated(self, name: str) -> Array:
        """The column of :attr:`estimates` called ``name`` (sensor rate).

        Parameters
        ----------
        name : str
            One of :attr:`estimate_names`.

        Returns
        -------
        ndarray, shape (M,)
            That estimate after each sensor sample (times :attr:`t_sensor`), in its SI unit.

        Raises
        ------
        ParameterError
            If ``name`` is not in :attr:`estimate_names`.
        """
        return self.estimates[:, _column(self.estimate_names, name, "estimate")]


class FullStateSensor:
    """An ideal sensor: the measurement is the plant state itself.

    Parameters
    ----------
    names : sequence of str
        Labels of the measurement columns (normally the plant's ``state_names``), stored as
        the tuple :attr:`names`.
    """

    def __init__(self, names: Sequence[str]) -> None:
        self.names = tuple(names)

    def reset(self, seed: int) -> None:
        """Nothing to reset (no noise).

        Parameters
        ----------
        seed : int
            Ignored: the sensor is noise-free (accepted for the :class:`Sensor` protocol).
        """

    def sample(self, t: float, x: Array, xdot: Array, x_integral: Array) -> Array:
        """Return a copy of ``x``.

        Parameters
        ----------
        t : float
            Sample time in s (unused).
        x : array_like, shape (n_states,)
            Plant state at ``t`` (SI units of the plant).
        xdot : array_like, shape (n_states,)
            State derivative at ``t`` (unused).
        x_integral : array_like, shape (n_states,)
            ``∫x dt`` over the last sensor period (unused).

        Returns
        -------
        ndarray, shape (n_states,)
            ``x`` as a new float64 array.
        """
        return np.array(x, dtype=np.float64)


class PassThroughEstimator:
    """The estimate is the measurement (for full-state sensors and ideal-loop checks).

    Parameters
    ----------
    names : sequence of str
        Labels of the estimate columns (the sensor's), stored as the tuple :attr:`names`.
    """

    def __init__(self, names: Sequence[str]) -> None:
        self.names = tuple(names)

    def reset(self) -> None:
        """No state."""

    def step(self, measurement: Array) -> Array:
        """Return the measurement.

        Parameters
        ----------
        measurement : array_like, shape (p,)
            One sensor reading.

        Returns
        -------
        ndarray, shape (p,)
            ``measurement`` as float64 (not copied when it already is).
        """
        return np.asarray(measurement, dtype=np.float64)


def simulate_closed_loop(
    plant: Plant,
    x0: ArrayLike,
    t_end: float,
    timing: LoopTiming,
    sensor: Sensor,
    estimator: Estimator,
    controller: Controller,
    *,
    seed: int = 0,
    arm_time: float = 0.0,
    hold: float = 0.0,
    actuator: Callable[[float], float] | None = None,
    events: Sequence[Event] = (),
    stop: Callable[[Array], bool] | None = None,
) -> ClosedLoopTrajectory:
    """Run a plant in a sampled loop with sensor, estimator, controller and delays.

    Parameters
    ----------
    plant : Plant
        The nonlinear plant (its own drive limits apply).
    x0 : array_like, shape (n_states,)
        Initial state.
    t_end : float
        Duration in s (≥ 0), rounded to whole control periods.
    timing : LoopTiming
        Sensor rate, control ratio, integration substeps and delays.
    sensor, estimator, controller
        Objects with ``reset`` and ``sample``/``step`` (see the protocols of this module);
        they are reset at the start of the run (the sensor with ``seed``).
    seed : int, default 0
        Seed handed to ``sensor.reset``.
    arm_time : float, default 0
        Time in s from which the motor is armed (``math.inf``: never). Before it the command
        is 0 and the controller does not run.
    hold : float, default 0
        Time in s the rig is held still at ``x0`` before its release at ``t = 0``: the sensors
        sample the held state (``ẋ = 0``) at their rate and the estimator runs (it converges
        as it would on the bench), the controller does not. Not part of the record.
    actuator : callable, optional
        ``u_cmd -> u`` applied to every command (e.g. PWM quantisation); default identity.
    events : sequence of (float, callable)
        ``(time in s, x -> new x)`` applied at the first integration-step boundary at or
        after ``time``.
    stop : callable, optional
        ``stop(x) -> bool`` checked after each sensor period; the run ends when true.

    Returns
    -------
    ClosedLoopTrajectory
    """
    x = as_state(x0, plant.n_states, "x0").copy()
    if not (math.isfinite(t_end) and t_end >= 0):
        raise ParameterError(f"t_end must be a finite non-negative time in s; got {t_end!r}")
    if not isinstance(timing, LoopTiming):
        raise ParameterError(f"timing must be a LoopTiming; got {type(timing).__name__}")
    if math.isnan(arm_time):
        raise ParameterError("arm_time must be a time in s (or math.inf for never); got NaN")
    evs = sorted(((float(te), fn) for te, fn in events), key=lambda e: e[0])
    for te, _ in evs:
        if not math.isfinite(te):
            raise ParameterError(f"event times must be finite (s); got {te!r}")
    step = _stepper(plant)
    hs, ratio, sub = timing.sensor_dt, timing.ratio, timing.substeps
    h = hs / sub
    n_ticks = int(round(t_end / timing.control_dt))
    n_samples = n_ticks * ratio
    act = actuator if actuator is not None else (lambda v: v)

    sensor.reset(seed)
    estimator.reset()
    controller.reset()
    n = plant.n_states
    tick_t: list[float] = []
    tick_x: list[Array] = []
    tick_u: list[float] = []
    tick_cmd: list[float] = []
    tick_armed: list[bool] = []
    tick_est: list[Array] = []
    t_s: list[float] = []
    xs_s: list[Array] = []
    meas_rows: list[Array] = []
    est_rows: list[Array] = []

    meas_fifo: deque[Array] = deque()
    cmd_fifo: deque[float] = deque([0.0] * timing.actuation_delay)
    u_held, cmd = 0.0, 0.0
    integral = np.zeros(n)
    was_armed = False
    stopped = False
    ev_i = 0
    est = np.zeros(0)
    if not (math.isfinite(hold) and hold >= 0):
        raise ParameterError(f"hold must be a finite time >= 0 s; got {hold!r}")
    zeros = np.zeros(n)
    for i in range(int(round(hold / hs)), 0, -1):
        meas_fifo.append(np.asarray(sensor.sample(-i * hs, x.copy(), zeros, zeros), float))
        if len(meas_fifo) > timing.sensing_delay:
            estimator.step(meas_fifo.popleft())
    for j in range(n_samples + 1):
        t = j * hs
        xdot = np.asarray(plant.dynamics(x, u_held), dtype=np.float64)
        m = np.asarray(sensor.sample(t, x.copy(), xdot, integral), dtype=np.float64)
        meas_rows.append(m)
        t_s.append(t)
        xs_s.append(x)
        if not meas_fifo:
            meas_fifo.extend([m] * timing.sensing_delay)
        meas_fifo.append(m)
        est = np.asarray(estimator.step(meas_fifo.popleft()), dtype=np.float64)
        est_rows.append(est)
        if j % ratio == 0:
            is_armed = t >= arm_time
            if is_armed and not was_armed:
                controller.reset()
            was_armed = is_armed
            cmd = float(controller.step(est)) if is_armed else 0.0
            cmd_fifo.append(cmd)
            u_held = float(act(cmd_fifo.popleft()))
            tick_t.append(t)
            tick_x.append(x)
            tick_est.append(est)
            tick_armed.append(is_armed)
            tick_cmd.append(cmd)
            tick_u.append(u_held)
        if j == n_samples:
            break
        integral = np.zeros(n)
        for i in range(sub):
            t_sub = t + i * h
            while ev_i < len(evs) and evs[ev_i][0] <= t_sub + 1e-9 * h:
                x = as_state(evs[ev_i][1](x.copy()), n, "event result")
                ev_i += 1
            x_new = step(x, u_held, h, 1)
            integral += 0.5 * h * (x + x_new)
            x = x_new
        if stop is not None and stop(x):
            # close the record with the state where the run ended (input and estimate held)
            stopped = True
            tick_t.append((j + 1) * hs)
            tick_x.append(x)
            tick_est.append(est)
            tick_armed.append(tick_armed[-1])
            tick_cmd.append(cmd)
            tick_u.append(u_held)
            break
    if len(tick_u) > 1 and not stopped:
        tick_u[-1] = tick_u[-2]  # the input after the last tick is not applied: repeat
    return ClosedLoopTrajectory(
        t=np.array(tick_t),
        x=np.array(tick_x),
        u=np.array(tick_u),
        u_cmd=np.array(tick_cmd),
        armed=np.array(tick_armed, dtype=bool),
        estimate=np.array(tick_est),
        t_sensor=np.array(t_s),
        measurements=np.array(meas_rows),
        estimates=np.array(est_rows),
        x_sensor=np.array(xs_s),
        stopped_early=stopped,
        timing=timing,
        measurement_names=tuple(getattr(sensor, "names", ())),
        estimate_names=tuple(getattr(estimator, "names", ())),
    )
