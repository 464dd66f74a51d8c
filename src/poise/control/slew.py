r"""Slews: eigen-axis rest-to-rest references for the wheels, and the thesis's thruster slew.

**Eigen-axis slew** (:class:`EigenAxisSlew`). From rest at ``q₀`` to rest at ``q₁`` about the
fixed unit axis ``ê`` (body frame) of ``δq = q₀* ⊗ q₁`` through the angle
``θ_f = 2 atan2(|δq_v|, δq_w) ∈ [0, π]`` (the short way). The angle follows a trapezoidal
rate profile (:func:`poise.control._attitude_kernels.slew_profile_impl`) limited by the
acceleration ``a`` and the rate ``ω_max``:

.. math::

    T = \begin{cases} 2\sqrt{\theta_f / a} & \theta_f \le \omega_{max}^2 / a
        \ \text{(triangle)} \\ \theta_f/\omega_{max} + \omega_{max}/a & \text{(trapezoid)}
        \end{cases}

For a torque limit ``τ_max`` about the axis, ``a = τ_max / I_n`` with ``I_n = êᵀJê``, and the
triangle time is the bang–bang bound ``t* = 2√(θ_f I_n / τ_max)``: the least time of any
rest-to-rest rotation *about that axis* (the double integrator's time-optimal control; a
general three-axis time-optimal manoeuvre need not be an eigen-axis one and can be faster).
With a rate limit, the trapezoid time is the bound.

For wheels (:meth:`EigenAxisSlew.for_platform`): starting from rest with no stored momentum the
total momentum stays ``H = Jω + A I_w Ω = 0``, so ``ω × H = 0`` and the body needs
``τ_b = J_s ê θ̈`` (``J_s`` the inertia less the wheels' axial part): the acceleration limit is
the wheel array's torque envelope along ``J_s ê`` over ``|J_s ê|``, and the wheels hold
``A I_w Ω = −J ê θ̇``, so the rate limit is the momentum envelope along ``J ê`` over ``|J ê|``.
A margin (default 0.8 on torque, 0.8 on momentum) leaves the feedback room to act.

**Thruster slew** (:class:`ThrusterSlew`, thesis ch. 4): accelerate, coast, stop. With
impulsive firings the fuel is ``m_f = γ ΔL = γ I_n ω_max`` per impulse, ``γ · 2 I_n ω_max`` in
all, and the time ``α / ω_max``. Real thrusters have a finite torque ``τ_T``: bang–coast–bang
with burns of ``t_b = I_n ω_max / τ_T`` (the same angular impulse, hence the same fuel) and the
time ``α/ω_max + t_b``. Each burn is commanded through pulse-width modulation
(``Thrusters.pulse_width_modulate``): the mean torque of each PWM period, quantised by the
thrusters' minimum on-time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.control._attitude_kernels import slew_profile_impl, slew_reference_impl
from poise.errors import InputShapeError
from poise.plants.air_bearing import AirBearingPlatform
from poise.plants.base import ParameterError

__all__ = ["SlewReference", "EigenAxisSlew", "bang_bang_time", "trapezoid_time"]

Array = NDArray[np.float64]


def _unit_quat(q: ArrayLike, name: str) -> Array:
    qa = np.asarray(q, dtype=np.float64)
    if qa.shape != (4,) or not np.all(np.isfinite(qa)):
        raise InputShapeError(f"{name} must be a finite quaternion [w, x, y, z]; got {q!r}")
    nq = float(np.linalg.norm(qa))
    if abs(nq - 1.0) > 1e-6:
        raise InputShapeError(f"{name} must have unit norm; got {nq:.9g}")
    return qa / nq


def _positive(v: float, name: str, unit: str) -> float:
    if not (isinstance(v, (int, float, np.floating)) and math.isfinite(v) and v > 0):
        raise ParameterError(f"{name} must be a finite positive value in {unit}; got {v!r}")
    return float(v)


def bang_bang_time(angle: float, acc_max: float) -> float:
    """``2√(θ/a)`` s: the least rest-to-rest time about an axis for ``|θ̈| ≤ a`` (rad/s²)."""
    return 2.0 * math.sqrt(abs(angle) / _positive(acc_max, "acc_max", "rad/s²"))


def trapezoid_time(angle: float, acc_max: float, rate_max: float) -> float:
    """Least rest-to-rest time (s) with ``|θ̈| ≤ a`` and ``|θ̇| ≤ ω_max``."""
    a = _positive(acc_max, "acc_max", "rad/s²")
    w = _positive(rate_max, "rate_max", "rad/s")
    th = abs(angle)
    if th <= w * w / a:
        return 2.0 * math.sqrt(th / a)
    return th / w + w / a


@dataclass(frozen=True)
class SlewReference:
    """Sampled reference: ``t`` (N,) s, ``q`` (N, 4), ``w`` (N, 3) rad/s, ``wdot`` (N, 3)
    rad/s² (body = reference frame), ``angle`` (N,) rad turned so far."""

    t: Array
    q: Array
    w: Array
    wdot: Array
    angle: Array


class EigenAxisSlew:
    """Eigen-axis rest-to-rest slew from ``q0`` to ``q1`` (module notes).

    Parameters
    ----------
    q0, q1 : array_like, shape (4,)
        Start and end attitudes (unit, body to Earth).
    acc_max : float, optional
        Angular acceleration limit in rad/s². Or give ``torque_max`` and ``inertia``.
    rate_max : float
        Rate limit in rad/s (``inf`` for none). Default ``inf``.
    torque_max : float, optional
        Torque available about the eigen-axis in N·m (with ``inertia``).
    inertia : array_like, shape (3, 3) or (3,), optional
        Inertia in kg·m²; ``I_n = êᵀJê``.
    """

    def __init__(
        self,
        q0: ArrayLike,
        q1: ArrayLike,
        acc_max: float | None = None,
        rate_max: float = math.inf,
        *,
        torque_max: float | None = None,
        inertia: ArrayLike | None = None,
    ) -> None:
        self.q0 = _unit_quat(q0, "q0")
        self.q1 = _unit_quat(q1, "q1")
        w0, v0 = self.q0[0], self.q0[1:]
        w1, v1 = self.q1[0], self.q1[1:]
        dw = w0 * w1 + v0 @ v1
        dv = w0 * v1 - w1 * v0 - np.cross(v0, v1)
        if dw < 0.0:
            dw, dv = -dw, -dv
        vn = float(np.linalg.norm(dv))
        #: The turn in rad, in [0, π].
        self.angle = 2.0 * math.atan2(vn, dw)
        #: Unit eigen-axis (body frame); +z for a null turn.
        self.axis = dv / vn if vn > 1e-15 else np.array([0.0, 0.0, 1.0])
        self.inertia_axis: float | None = None
        if acc_max is None:
            if torque_max is None or inertia is None:
                raise ParameterError("give acc_max, or torque_max and inertia")
            j = np.asarray(inertia, dtype=np.float64)
            j = np.diag(j) if j.shape == (3,) else j
            if j.shape != (3, 3):
                raise InputShapeError(f"inertia must have shape (3, 3) or (3,); got {j.shape}")
            self.inertia_axis = float(self.axis @ j @ self.axis)
            acc_max = _positive(torque_max, "torque_max", "N·m") / self.inertia_axis
        elif torque_max is not None:
            raise ParameterError("give acc_max or torque_max, not both")
        self.acc_max = _positive(acc_max, "acc_max", "rad/s²")
        if not (rate_max > 0):
            raise ParameterError(f"rate_max must be > 0 rad/s; got {rate_max!r}")
        self.rate_max = float(rate_max)

    @classmethod
    def for_platform(
        cls,
        platform: AirBearingPlatform,
        q0: ArrayLike,
        q1: ArrayLike,
        torque_margin: float = 0.8,
        momentum_margin: float = 0.8,
        rate_max: float = math.inf,
    ) -> EigenAxisSlew:
        """Limits from the wheels: ``margin ×`` the torque and momentum envelopes (notes)."""
        for name, v in (("torque_margin", torque_margin), ("momentum_margin", momentum_margin)):
            if not (0.0 < v <= 1.0):
                raise ParameterError(f"{name} must be in (0, 1]; got {v!r}")
        probe = cls(q0, q1, 1.0)
        e = probe.axis
        p = platform.params
        js_e = p.reduced_inertia @ e
        j_e = p.inertia @ e
        acc = p.wheels.torque_envelope(js_e) / float(np.linalg.norm(js_e))
        rate = p.wheels.momentum_envelope(j_e) / float(np.linalg.norm(j_e))
        slew = cls(q0, q1, torque_margin * acc, min(rate_max, momentum_margin * rate))
        slew.inertia_axis = float(e @ p.inertia @ e)
        #: The unmargined limits (rad/s², rad/s), for the bounds.
        slew.envelope_acc = acc
        slew.envelope_rate = rate
        return slew

    # --------------------------------------------------------------- profile

    @property
    def peak_rate(self) -> float:
        """Largest rate of the profile in rad/s."""
        return min(self.rate_max, math.sqrt(self.acc_max * self.angle))

    @property
    def accel_time(self) -> float:
        """Duration of the acceleration (and of the deceleration) in s."""
        return self.peak_rate / self.acc_max if self.angle > 0 else 0.0

    @property
    def coast_time(self) -> float:
        """Duration of the coast at the peak rate in s (0 for a triangle)."""
        if self.angle == 0.0:
            return 0.0
        return max(0.0, self.angle / self.peak_rate - self.accel_time)

    @property
    def duration(self) -> float:
        """``T = 2 t_a + t_c`` in s."""
        return 2.0 * self.accel_time + self.coast_time

    def time_optimal_bound(
        self, acc_max: float | None = None, rate_max: float | None = None
    ) -> float:
        """Least rest-to-rest time about the eigen-axis (s) for the given limits.

        Defaults: the unmargined wheel envelopes when built by :meth:`for_platform`, else this
        slew's own limits. With ``rate_max = inf`` it is the bang–bang ``2√(θ/a)``.
        """
        a = acc_max if acc_max is not None else getattr(self, "envelope_acc", self.acc_max)
        w = rate_max if rate_max is not None else getattr(self, "envelope_rate", self.rate_max)
        if self.angle == 0.0:
            return 0.0
        return (
            trapezoid_time(self.angle, a, w) if math.isfinite(w) else bang_bang_time(self.angle, a)
        )

    def profile(self, t: float) -> tuple[float, float, float]:
        """``(θ, θ̇, θ̈)`` about the axis at ``t`` s (rad, rad/s, rad/s²)."""
        return slew_profile_impl(float(t), self.angle, self.acc_max, self.rate_max)

    def reference(self, t: float) -> tuple[Array, Array, Array]:
        """``(q_ref (4,), ω_ref (3,) rad/s, ω̇_ref (3,) rad/s²)`` at ``t`` s."""
        q = np.empty(4)
        w = np.empty(3)
        a = np.empty(3)
        slew_reference_impl(
            float(t), self.q0, self.axis, self.angle, self.acc_max, self.rate_max, q, w, a
        )
        return q, w, a

    def sample(self, t: ArrayLike) -> SlewReference:
        """The reference at the times ``t`` (s), shape (N,)."""
        ts = np.atleast_1d(np.asarray(t, dtype=np.float64))
        n = ts.shape[0]
        q, w, a, ang = np.empty((n, 4)), np.empty((n, 3)), np.empty((n, 3)), np.empty(n)
        for i, ti in enumerate(ts):
            q[i], w[i], a[i] = self.reference(ti)
            ang[i] = self.profile(ti)[0]
        return SlewReference(ts, q, w, a, ang)

    @property
    def kernel_args(self) -> tuple[Array, Array, float, float, float]:
        """``(q0, axis, angle, acc_max, rate_max)`` for ``slew_reference_impl``."""
        return self.q0, self.axis, self.angle, self.acc_max, self.rate_max
