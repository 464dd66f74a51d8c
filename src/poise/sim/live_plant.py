"""The digital twin's body on the bench, one sensor period at a time: held, released, tapped.

:class:`LivePlant` is the plant and sensors of a :class:`~poise.sim.twin.DigitalTwin` stepped
by a caller that owns the clock (a real-time loop, :class:`poise.hardware.live.LiveRig`):
:meth:`LivePlant.sample` reads the sensors at the current time, :meth:`LivePlant.advance`
integrates the plant over one sensor period with a held input (``substeps`` RK4 steps, the
encoder's ``∫x dt`` accumulated, as :func:`poise.sim.closed_loop.simulate_closed_loop` does).

What a hand does on the bench: :meth:`LivePlant.place` puts the body at a tilt and holds it
(``θ`` fixed, ``θ̇ = 0``; the wheel still turns under the motor; the sensors read the held
body), :meth:`LivePlant.release` lets go, :meth:`LivePlant.tap` gives it a torque impulse
(:meth:`~poise.sim.twin.DigitalTwin.tap_event`). A body that falls comes to rest on the stop
at the preset's fall angle (``θ̇`` outwards set to 0) instead of ending the run.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from poise.plants.base import ParameterError

__all__ = ["LivePlant", "MAX_TAP"]

Array = NDArray[np.float64]

#: Largest tap in N·m·s (10× the twin's default tap).
MAX_TAP = 0.02


class LivePlant:
    """A twin's plant and sensors advanced one sensor period per call.

    Parameters
    ----------
    twin : DigitalTwin
        Plant, sensors, timing, actuator.
    seed : int, default 0
        Sensor-noise seed.
    tilt_deg : float, default 3.0
        The body starts held at this tilt (degrees), at rest.

    Raises
    ------
    ParameterError
        If ``tilt_deg`` is not finite or not within the fall angle.
    """

    def __init__(self, twin: Any, seed: int = 0, tilt_deg: float = 3.0) -> None:
        from poise.plants.integrate import _stepper
        from poise.sim.twin_sensors import TwinSensors

        self.twin = twin
        self.dt = twin.timing.sensor_dt
        self.fall_angle = float(twin.preset.fall_angle)
        self.sensors = TwinSensors(twin.sensor_spec, twin.preset.params.gravity)
        self.sensors.reset(int(seed))
        n = twin.plant.n_states
        self._step = _stepper(twin.plant)
        self._step(np.zeros(n), 0.0, self.dt, 1)  # compile the kernel now, not in a tick
        self._x = np.zeros(n)
        self._integral = np.zeros(n)
        self._hold_until: float | None = None
        #: Simulated time in s.
        self.t = 0.0
        #: Input in V applied over the last period (after the actuator).
        self.u = 0.0
        self.place(tilt_deg)

    @property
    def x(self) -> Array:
        """The true state ``[θ, θ̇, φ̇]`` (rad, rad/s, rad/s), a copy."""
        return self._x.copy()

    @property
    def held(self) -> bool:
        """Whether the body is held now."""
        return self._hold_until is not None and self.t < self._hold_until - 1e-9 * self.dt

    def check_tilt(self, tilt_deg: float) -> float:
        """``tilt_deg`` in rad, if finite and within the fall angle.

        Parameters
        ----------
        tilt_deg : float
            A tilt in degrees.

        Returns
        -------
        float
            The tilt in rad.

        Raises
        ------
        ParameterError
            Otherwise.
        """
        v = float(tilt_deg)
        limit = math.degrees(self.fall_angle)
        if not (math.isfinite(v) and abs(v) < limit):
            raise ParameterError(f"tilt_deg must be finite and within +-{limit:g} deg; got {v!r}")
        return math.radians(v)

    def place(self, tilt_deg: float, hold_s: float | None = None) -> None:
        """Put the body at ``tilt_deg`` at rest and hold it (the wheel keeps its speed).

        Parameters
        ----------
        tilt_deg : float
            Tilt in degrees, within the fall angle.
        hold_s : float, optional
            Let go after this many seconds of simulated time (default: hold until
            :meth:`release`).

        Raises
        ------
        ParameterError
            For a tilt beyond the fall angle, or a negative or non-finite ``hold_s``.
        """
        theta = self.check_tilt(tilt_deg)
        if hold_s is not None and not (math.isfinite(float(hold_s)) and float(hold_s) >= 0):
            raise ParameterError(f"hold_s must be a time >= 0 s or None; got {hold_s!r}")
        self._x[0], self._x[1] = theta, 0.0
        self._hold_until = math.inf if hold_s is None else self.t + float(hold_s)

    def release(self) -> None:
        """Let go of the body."""
        self._hold_until = None

    def tap(self, impulse: float) -> None:
        """A torque impulse on the body (N·m·s, signed as the tilt); lets go of it first.

        Parameters
        ----------
        impulse : float
            Within ±:data:`MAX_TAP`.

        Raises
        ------
        ParameterError
            If ``impulse`` is not finite or too large.
        """
        p = float(impulse)
        if not (math.isfinite(p) and abs(p) <= MAX_TAP):
            raise ParameterError(f"impulse must be a finite N*m*s within +-{MAX_TAP}; got {p!r}")
        self.release()
        self._x = np.asarray(self.twin.tap_event(p)(self._x), dtype=np.float64)

    def sample(self) -> Array:
        """The sensors at :attr:`t`: ``[acc1 (3), acc2 (3), gyr (3), encoder speed]``.

        Returns
        -------
        ndarray, shape (10,)
            :data:`poise.sim.twin_sensors.MEASUREMENT_NAMES` (m/s², rad/s), with errors.
        """
        if self._hold_until is not None and not self.held:
            self._hold_until = None
        xdot = np.asarray(self.twin.plant.dynamics(self._x, self.u), dtype=np.float64)
        if self.held:
            xdot[:2] = 0.0
        return self.sensors.sample(self.t, self._x.copy(), xdot, self._integral)

    def advance(self, u_cmd: float) -> None:
        """Integrate over one sensor period with ``u_cmd`` (through the twin's actuator) held.

        Parameters
        ----------
        u_cmd : float
            Motor command in V.
        """
        self.u = float(self.twin.actuator(float(u_cmd)))
        held = self.held
        sub = self.twin.timing.substeps
        h = self.dt / sub
        x = self._x
        integral = np.zeros_like(x)
        for _ in range(sub):
            x_new = np.asarray(self._step(x, self.u, h, 1), dtype=np.float64)
            if held:
                x_new[0], x_new[1] = x[0], 0.0
            elif abs(x_new[0]) >= self.fall_angle:  # at rest on the stop
                x_new[0] = math.copysign(self.fall_angle, x_new[0])
                x_new[1] = 0.0 if x_new[1] * x_new[0] > 0 else x_new[1]
            integral += 0.5 * h * (x + x_new)
            x = x_new
        self._x, self._integral = x, integral
        self.t += self.dt
