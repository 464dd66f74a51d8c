r"""The thesis's thruster slew (ch. 4): accelerate, coast, stop, with pulse-width modulation.

**Fuel and time.** A turn by ``α`` about ``n̂`` from rest to rest with two instantaneous
impulses, each changing the angular momentum by ``ΔL = I_n ω_max``, uses
``m_f = γ ΔL = γ I_n ω_max`` per impulse (thesis ch. 4), ``γ · 2 I_n ω_max`` in all, and takes
``α / ω_max``: faster costs fuel in proportion. Real thrusters have a finite torque ``τ_T``
about the axis, so the impulses become burns of ``t_b = I_n ω_max / τ_T``: bang–coast–bang, the
same angular impulse and hence the same fuel, and the time ``α/ω_max + t_b``
(:class:`~poise.control.slew.EigenAxisSlew` with ``a = τ_T / I_n`` gives the profile).

**Pulse-width modulation.** The thrusters are on/off. Every PWM period ``P`` the controller
asks for the angular impulse that brings the rate to the reference's rate at the end of the
period, with an attitude correction outside a dead band:

.. math::

    h = J\,(\omega_{ref}(t_{k+1}) - k_a\,\delta\theta - \omega) + P\,\omega \times J\omega,
    \qquad \tau_c = h / P,

and :meth:`Thrusters.pulse_width_modulate <poise.plants.actuators3d.Thrusters.pulse_width_modulate>`
turns ``τ_c`` into on-times: fuel-optimal over the couples, saturated at the period, quantised
to the minimum on-time (below half of it a couple stays off). The thrusters fire from the
start of the period; the plant integrates the piecewise-constant torque exactly per segment.

**What differs from ``γ · 2 I_n ω_max``.** The burns' last periods are partial and quantised
(each burn ends within one minimum impulse bit of the wanted momentum, corrected later at a
cost); the products of inertia put part of ``Jê ω`` on the other axes' couples (the fuel is
``γ`` times the *L1* norm of the angular impulse over the body axes for couples on the body
axes: ``‖Jê‖₁ / I_n`` more, 1.6 % on the preset about z); and the dead-band limit cycle at the
end spends a few minimum bits. :class:`ThrusterSlewRun` reports each.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.control._attitude_kernels import quat_error_impl
from poise.control.slew import EigenAxisSlew
from poise.plants.air_bearing import AirBearingPlatform
from poise.plants.base import ParameterError

__all__ = ["ThrusterSlew", "ThrusterSlewRun"]

Array = NDArray[np.float64]


def _pos(v: float, name: str, unit: str) -> float:
    if not (math.isfinite(v) and v > 0):
        raise ParameterError(f"{name} must be finite and > 0 ({unit}); got {v!r}")
    return float(v)


@dataclass(frozen=True)
class ThrusterSlewRun:
    """A simulated thruster slew (SI; ``_deg`` in degrees).

    Attributes
    ----------
    t : ndarray, shape (N + 1,)
        Period boundaries in s.
    x : ndarray, shape (N + 1, 7 + n)
        Plant states at those times.
    on_times : ndarray, shape (N, k)
        Each thruster's on-time per period, s.
    fuel : float
        Fuel used in kg (``Thrusters.fuel``).
    fuel_slew : float
        Fuel used until the turn's nominal end (``EigenAxisSlew.duration``) + 2 s, kg.
    fuel_burns : float
        Fuel of the periods that overlap the two burns (acceleration, deceleration), kg; the
        rest of ``fuel_slew`` is the coast's and the end's corrections.
    ideal_fuel : float
        ``γ · 2 I_n ω_p`` in kg (thesis), ``ω_p`` the profile's peak rate.
    l1_fuel : float
        ``γ · 2 ‖Jê‖₁ ω_p`` in kg: the least fuel of couples on the body axes for this
        eigen-axis turn.
    settling_time : float
        s until the error to ``q1`` stays within ``band_deg``.
    band_deg : float
    final_error_deg : float
    peak_rate : float
        Largest ``|ω|`` in rad/s.
    pulses : int
        Number of thruster firings (non-zero on-times).
    """

    t: Array
    x: Array
    on_times: Array
    fuel: float
    fuel_slew: float
    fuel_burns: float
    ideal_fuel: float
    l1_fuel: float
    settling_time: float
    band_deg: float
    final_error_deg: float
    peak_rate: float
    pulses: int

    @property
    def fuel_ratio(self) -> float:
        """``fuel_slew / ideal_fuel``."""
        return self.fuel_slew / self.ideal_fuel


class ThrusterSlew:
    """Bang–coast–bang eigen-axis slew by on/off thrusters with PWM (module notes).

    Parameters
    ----------
    platform : AirBearingPlatform
        The plant; its wheels are left idle (``τ_m = 0``).
    thrusters : poise.plants.actuators3d.Thrusters
        The thrusters (``torque_matrix``, ``pulse_width_modulate``, ``fuel``, ``gamma``,
        ``max_torque``, ``group_torque``, ``min_on_time``).
    q0, q1 : array_like, shape (4,)
        Start and end attitudes.
    rate_max : float
        Coast rate ``ω_max`` in rad/s.
    period : float
        PWM period ``P`` in s. Default 0.1 s.
    torque_margin : float
        Fraction of the thrusters' torque envelope along ``Jê`` used to accelerate, in (0, 1].
        Default 0.9 (room for the feedback).
    attitude_gain : float
        ``k_a`` in 1/s. Default 1 1/s: with the rate dead band of one bit the attitude is held
        within about ``h_bit / (k_a J_ii)`` (0.1° on the preset).
    deadband : float
        Attitude errors below it (rad) get no correction. Default 0.05°. Per-axis impulses
        below one minimum impulse bit are not fired (a rate dead band).
    """

    def __init__(
        self,
        platform: AirBearingPlatform,
        thrusters: object,
        q0: ArrayLike,
        q1: ArrayLike,
        rate_max: float,
        period: float = 0.1,
        torque_margin: float = 0.9,
        attitude_gain: float = 1.0,
        deadband: float = math.radians(0.05),
    ) -> None:
        if not isinstance(platform, AirBearingPlatform):
            raise TypeError(f"expected an AirBearingPlatform; got {type(platform).__name__}")
        for attr in ("torque_matrix", "pulse_width_modulate", "fuel", "gamma", "max_torque"):
            if not hasattr(thrusters, attr):
                raise TypeError(f"thrusters must be a Thrusters (no {attr!r})")
        if not (0.0 < torque_margin <= 1.0):
            raise ParameterError(f"torque_margin must be in (0, 1]; got {torque_margin!r}")
        self.platform = platform
        self.thrusters = thrusters
        self.period = _pos(period, "period", "s")
        self.attitude_gain = _pos(attitude_gain, "attitude_gain", "1/s")
        self.deadband = float(deadband)
        probe = EigenAxisSlew(q0, q1, 1.0)
        j = platform.params.inertia
        je = j @ probe.axis
        #: Thruster torque envelope along ``Jê`` (N·m).
        self.torque_envelope = float(thrusters.max_torque(je))  # type: ignore[attr-defined]
        acc = torque_margin * self.torque_envelope / float(np.linalg.norm(je))
        self.slew = EigenAxisSlew(q0, q1, acc, _pos(rate_max, "rate_max", "rad/s"))
        self.inertia_axis = float(probe.axis @ j @ probe.axis)
        self._j = j
        self._je_l1 = float(np.sum(np.abs(je)))
        grp = np.linalg.norm(thrusters.group_torque, axis=0)  # type: ignore[attr-defined]
        #: The smallest couple's minimum impulse bit (N·m·s): per-axis impulses below it are
        #: not fired (a rate dead band of one bit; without it the PWM chatters).
        self.impulse_deadband = float(np.min(grp)) * float(thrusters.min_on_time)  # type: ignore[attr-defined]

    @property
    def gamma(self) -> float:
        """The thesis's ``γ`` in kg/(N·m·s)."""
        return float(self.thrusters.gamma)  # type: ignore[attr-defined]

    @property
    def ideal_fuel(self) -> float:
        """``γ · 2 I_n ω_p`` in kg (two impulses of ``ΔL = I_n ω_p``)."""
        return self.gamma * 2.0 * self.inertia_axis * self.slew.peak_rate

    @property
    def impulsive_time(self) -> float:
        """``α / ω_p`` in s: the thesis's slew time with instantaneous impulses."""
        return self.slew.angle / self.slew.peak_rate

    @property
    def burn_time(self) -> float:
        """``t_b = ω_p / a`` in s, each burn's length; the slew takes ``α/ω_p + t_b``."""
        return self.slew.accel_time

    def _impulse(self, x: Array, t: float) -> Array:
        q_next, w_next, _ = self.slew.reference(t + self.period)
        q_now, _, _ = self.slew.reference(t)
        err = quat_error_impl(x[:4], q_now)
        if float(np.linalg.norm(err)) < self.deadband:
            err = np.zeros(3)
        w = x[4:7]
        target = w_next - self.attitude_gain * err
        h = self._j @ (target - w) + self.period * np.cross(w, self._j @ w)
        h[np.abs(h) < self.impulse_deadband] = 0.0
        return h

    def run(
        self,
        t_end: float | None = None,
        band: float = math.radians(0.1),
        max_segment: float = 0.02,
    ) -> ThrusterSlewRun:
        """Simulate the slew on the nonlinear plant; ``t_end`` defaults to duration + 20 s.

        Starts at rest at ``q0`` with the wheels stopped; every PWM period the impulse of the
        module notes is turned into on-times, and the plant is integrated over each interval
        of constant thrust.

        Parameters
        ----------
        t_end : float, optional
            Simulated time in s (> 0; rounded up to a whole number of periods). Default the
            slew's duration + 20 s.
        band : float
            Settling band on the error to ``q1`` in rad. Default 0.1°.
        max_segment : float
            Longest RK4 step in s within an interval of constant thrust (each interval gets
            ``ceil(length / max_segment)`` steps). Default 0.02 s.

        Returns
        -------
        ThrusterSlewRun
            The sampled run, its fuel and its figures.
        """
        p = self.period
        t_end = self.slew.duration + 20.0 if t_end is None else _pos(t_end, "t_end", "s")
        n = int(math.ceil(t_end / p))
        plat = self.platform
        tmat = self.thrusters.torque_matrix  # type: ignore[attr-defined]
        x = plat.initial_state(self.slew.q0)
        xs = np.empty((n + 1, x.size))
        on = np.zeros((n, tmat.shape[1]))
        xs[0] = x
        for k in range(n):
            h = self._impulse(x, k * p)
            u = self.thrusters.pulse_width_modulate(h / p, p)  # type: ignore[attr-defined]
            on[k] = u
            cuts = np.unique(np.concatenate([[0.0, p], u[(u > 0.0) & (u < p)]]))
            for a, b in zip(cuts[:-1], cuts[1:], strict=False):
                tau = tmat @ (u > a)
                m = max(1, int(math.ceil((b - a) / max_segment)))
                x = plat.step(x, b - a, tau_e=tau, substeps=m)
            xs[k + 1] = x
        t = np.arange(n + 1) * p
        err = np.array([np.linalg.norm(quat_error_impl(xi[:4], self.slew.q1)) for xi in xs])
        outside = np.nonzero(err > band)[0]
        if outside.size == 0:
            settle = 0.0
        elif outside[-1] == n:
            settle = math.inf
        else:
            settle = float(t[outside[-1] + 1])
        fuel = self.thrusters.fuel(on.sum(axis=0))  # type: ignore[attr-defined]
        k_slew = min(n, int(math.ceil((self.slew.duration + 2.0) / p)))
        fuel_slew = self.thrusters.fuel(on[:k_slew].sum(axis=0))  # type: ignore[attr-defined]
        ta, tc = self.slew.accel_time, self.slew.coast_time
        t_mid = t[:-1]
        burn = (t_mid < ta) | ((t_mid + p > ta + tc) & (t_mid < 2.0 * ta + tc))
        fuel_burns = self.thrusters.fuel(on[burn].sum(axis=0))  # type: ignore[attr-defined]
        return ThrusterSlewRun(
            t=t,
            x=xs,
            on_times=on,
            fuel=fuel,
            fuel_slew=fuel_slew,
            fuel_burns=fuel_burns,
            ideal_fuel=self.ideal_fuel,
            l1_fuel=self.gamma * 2.0 * self._je_l1 * self.slew.peak_rate,
            settling_time=settle,
            band_deg=math.degrees(band),
            final_error_deg=math.degrees(float(err[-1])),
            peak_rate=float(np.max(np.linalg.norm(xs[:, 4:7], axis=1))),
            pulses=int(np.count_nonzero(on)),
        )
