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

**Thruster slew**: :mod:`poise.control.thruster_slew` (the thesis's bang–coast–bang slew).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.control._attitude_kernels import (
    quat_error_impl,
    slew_profile_impl,
    slew_reference_impl,
)
from poise.errors import InputShapeError
from poise.plants.air_bearing import AirBearingPlatform
from poise.plants.base import ParameterError

__all__ = [
    "SlewReference",
    "EigenAxisSlew",
    "bang_bang_time",
    "trapezoid_time",
    "SlewMetrics",
    "SlewRun",
    "slew_metrics",
    "simulate_slew",
]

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
    """``2√(θ/a)`` s: the least rest-to-rest time about an axis for ``|θ̈| ≤ a`` (rad/s²).

    Parameters
    ----------
    angle : float
        Turn ``θ`` in rad (its absolute value is used).
    acc_max : float
        Angular acceleration limit ``a`` in rad/s² (finite, > 0).

    Returns
    -------
    float
        The bang–bang time in s.
    """
    return 2.0 * math.sqrt(abs(angle) / _positive(acc_max, "acc_max", "rad/s²"))


def trapezoid_time(angle: float, acc_max: float, rate_max: float) -> float:
    """Least rest-to-rest time (s) with ``|θ̈| ≤ a`` and ``|θ̇| ≤ ω_max``.

    ``2√(θ/a)`` (triangle) when ``θ ≤ ω_max²/a``, else ``θ/ω_max + ω_max/a`` (module notes).

    Parameters
    ----------
    angle : float
        Turn ``θ`` in rad (its absolute value is used).
    acc_max : float
        Angular acceleration limit ``a`` in rad/s² (finite, > 0).
    rate_max : float
        Rate limit ``ω_max`` in rad/s (finite, > 0; for no rate limit use
        :func:`bang_bang_time`).

    Returns
    -------
    float
        The time in s.
    """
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
        """Limits from the wheels: ``margin ×`` the torque and momentum envelopes (notes).

        The unmargined limits are kept as ``envelope_acc`` (rad/s²) and ``envelope_rate``
        (rad/s) for :meth:`time_optimal_bound`.

        Parameters
        ----------
        platform : AirBearingPlatform
            The plant: its inertia, reduced inertia and wheel array's torque and momentum
            envelopes set the limits.
        q0, q1 : array_like, shape (4,)
            Start and end attitudes, unit quaternions ``[w, x, y, z]`` (body to Earth).
        torque_margin : float
            Fraction of the torque envelope along ``J_s ê`` used to accelerate, in (0, 1].
            Default 0.8.
        momentum_margin : float
            Fraction of the momentum envelope along ``J ê`` the wheels may take at the peak
            rate, in (0, 1]. Default 0.8.
        rate_max : float
            A further rate limit in rad/s (the smaller of it and the margined momentum limit
            is used). Default ``inf`` (none).

        Returns
        -------
        EigenAxisSlew
            The slew, with ``inertia_axis = êᵀJê`` in kg·m² set.
        """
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

        Parameters
        ----------
        acc_max : float, optional
            Angular acceleration limit in rad/s² (> 0).
        rate_max : float, optional
            Rate limit in rad/s (> 0, or ``inf`` for none).

        Returns
        -------
        float
            The least time in s (0 for a null turn).
        """
        a = acc_max if acc_max is not None else getattr(self, "envelope_acc", self.acc_max)
        w = rate_max if rate_max is not None else getattr(self, "envelope_rate", self.rate_max)
        if self.angle == 0.0:
            return 0.0
        return (
            trapezoid_time(self.angle, a, w) if math.isfinite(w) else bang_bang_time(self.angle, a)
        )

    def profile(self, t: float) -> tuple[float, float, float]:
        """``(θ, θ̇, θ̈)`` about the axis at ``t`` s (rad, rad/s, rad/s²).

        Parameters
        ----------
        t : float
            Time in s from the start of the slew. Before 0 the profile is at rest at 0, after
            :attr:`duration` at rest at :attr:`angle`.

        Returns
        -------
        angle, rate, acceleration : float
            ``θ`` in rad, ``θ̇`` in rad/s and ``θ̈`` in rad/s² about :attr:`axis`.
        """
        return slew_profile_impl(float(t), self.angle, self.acc_max, self.rate_max)

    def reference(self, t: float) -> tuple[Array, Array, Array]:
        """``(q_ref (4,), ω_ref (3,) rad/s, ω̇_ref (3,) rad/s²)`` at ``t`` s.

        ``q_ref = q0 ⊗ exp(ê θ/2)``, ``ω_ref = ê θ̇``, ``ω̇_ref = ê θ̈`` (:meth:`profile`).

        Parameters
        ----------
        t : float
            Time in s from the start of the slew (at rest at ``q0`` before 0, at ``q1`` after
            :attr:`duration`).

        Returns
        -------
        q_ref : ndarray, shape (4,)
            Reference attitude, unit quaternion ``[w, x, y, z]``.
        w_ref : ndarray, shape (3,)
            Reference body rate in rad/s, body (= reference) frame.
        wdot_ref : ndarray, shape (3,)
            Reference angular acceleration in rad/s², body (= reference) frame.
        """
        q = np.empty(4)
        w = np.empty(3)
        a = np.empty(3)
        slew_reference_impl(
            float(t), self.q0, self.axis, self.angle, self.acc_max, self.rate_max, q, w, a
        )
        return q, w, a

    def sample(self, t: ArrayLike) -> SlewReference:
        """The reference at the times ``t`` (s), shape (N,).

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Times in s from the start of the slew.

        Returns
        -------
        SlewReference
            :meth:`reference` and the angle of :meth:`profile` at each time.
        """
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


# ---------------------------------------------------------------------- closed-loop metrics


@dataclass(frozen=True)
class SlewMetrics:
    """Figures of a closed-loop slew (SI; ``_deg`` fields in degrees).

    Attributes
    ----------
    settling_time : float
        s from the start until the error to ``q1`` stays within ``band`` (``inf`` if never).
    settling_time_2pct : float
        The same for a band of 2 % of the turn (1.8° for 90°: loose for pointing; shown for
        comparison with step-response conventions).
    band_deg : float
        The settling band in degrees (default 0.1°).
    overshoot_deg : float
        Largest turn past the target about the eigen-axis, ≥ 0.
    overshoot_pct : float
        ``overshoot_deg`` in % of the turn.
    peak_wheel_speed : float
        Largest ``|Ω_i|`` over the run in rad/s.
    final_error_deg : float
        Error to ``q1`` at the end of the run.
    """

    settling_time: float
    settling_time_2pct: float
    band_deg: float
    overshoot_deg: float
    overshoot_pct: float
    peak_wheel_speed: float
    final_error_deg: float


def _settling(t: Array, err: Array, band: float) -> float:
    out = np.nonzero(err > band)[0]
    if out.size == 0:
        return float(t[0])
    if out[-1] == err.size - 1:
        return math.inf
    return float(t[out[-1] + 1])


def slew_metrics(
    t: ArrayLike,
    q: ArrayLike,
    wheel_speed: ArrayLike,
    slew: EigenAxisSlew,
    band: float = math.radians(0.1),
) -> SlewMetrics:
    """Settling, overshoot and peak wheel speed of a recorded slew.

    Parameters
    ----------
    t : array_like, shape (N,)
        Times in s from the slew's start.
    q : array_like, shape (N, 4)
        Attitudes, unit quaternions ``[w, x, y, z]``.
    wheel_speed : array_like, shape (N, n)
        Wheel speeds in rad/s.
    slew : EigenAxisSlew
        The commanded slew (its ``q0``, ``q1``, axis and angle).
    band : float
        Settling band in rad. Default 0.1°.
    """
    ts = np.asarray(t, dtype=np.float64)
    qs = np.asarray(q, dtype=np.float64)
    sp = np.asarray(wheel_speed, dtype=np.float64)
    if qs.shape != (ts.size, 4) or sp.shape[0] != ts.size:
        raise InputShapeError(f"q must be ({ts.size}, 4) and wheel_speed ({ts.size}, n)")
    err = np.array([np.linalg.norm(quat_error_impl(qi, slew.q1)) for qi in qs])
    turned = np.array([quat_error_impl(qi, slew.q0) @ slew.axis for qi in qs])
    over = max(0.0, float(np.max(turned)) - slew.angle)
    turn = max(slew.angle, 1e-300)
    return SlewMetrics(
        settling_time=_settling(ts, err, band),
        settling_time_2pct=_settling(ts, err, 0.02 * slew.angle),
        band_deg=math.degrees(band),
        overshoot_deg=math.degrees(over),
        overshoot_pct=100.0 * over / turn,
        peak_wheel_speed=float(np.max(np.abs(sp))),
        final_error_deg=math.degrees(float(err[-1])),
    )


@dataclass(frozen=True)
class SlewRun:
    """A simulated slew: ``t`` (N,) s, states ``x`` (N, 7 + n), applied wheel torques
    ``tau_m`` (N, n) N·m, and its :class:`SlewMetrics`."""

    t: Array
    x: Array
    tau_m: Array
    metrics: SlewMetrics


def simulate_slew(
    platform: AirBearingPlatform,
    controller: object,
    slew: EigenAxisSlew,
    dt: float = 0.01,
    t_end: float | None = None,
    substeps: int = 1,
    x0: ArrayLike | None = None,
) -> SlewRun:
    """Close ``controller`` round the nonlinear plant along ``slew`` (plain Python loop).

    ``controller.command(x, q_ref, w_ref, wdot_ref)`` (a :class:`~poise.control.attitude3d.
    QuaternionPD` or :class:`~poise.control.attitude3d.AttitudeLqr`) runs every ``dt`` s with
    the true state (the compiled twin in :mod:`poise.sim` closes it through the IMU and the
    MEKF); the wheel torques are held between samples. ``t_end`` defaults to the slew's
    duration + 15 s.

    Parameters
    ----------
    platform : AirBearingPlatform
        The nonlinear plant.
    controller : QuaternionPD or AttitudeLqr
        Any object with ``command(x, q_ref, w_ref, wdot_ref)`` returning an
        :class:`~poise.control.attitude3d.AttitudeCommand`.
    slew : EigenAxisSlew
        The reference followed (and scored by :func:`slew_metrics`).
    dt : float
        Control period in s (> 0). Default 0.01 s.
    t_end : float, optional
        Simulated time in s (> 0; rounded up to a whole number of ``dt``). Default
        ``slew.duration`` + 15 s.
    substeps : int
        RK4 steps of the plant per ``dt`` (≥ 1). Default 1.
    x0 : array_like, shape (7 + n,), optional
        Initial plant state ``[q (4), ω (3) in rad/s, Ω (n) in rad/s]``. Default at rest at
        ``slew.q0`` with the wheels stopped.

    Returns
    -------
    SlewRun
        The sampled run and its metrics.
    """
    dt = _positive(dt, "dt", "s")
    t_end = slew.duration + 15.0 if t_end is None else _positive(t_end, "t_end", "s")
    n_steps = int(math.ceil(t_end / dt))
    x = platform.initial_state(slew.q0) if x0 is None else np.asarray(x0, dtype=np.float64)
    xs = np.empty((n_steps + 1, x.size))
    taus = np.zeros((n_steps + 1, platform.n_wheels))
    xs[0] = x
    for k in range(n_steps):
        q_ref, w_ref, a_ref = slew.reference(k * dt)
        cmd = controller.command(x, q_ref, w_ref, a_ref)  # type: ignore[attr-defined]
        x = platform.step(x, dt, cmd.wheel_torque, substeps=substeps)
        xs[k + 1] = x
        taus[k] = cmd.wheel_torque
    t = np.arange(n_steps + 1) * dt
    return SlewRun(t, xs, taus, slew_metrics(t, xs[:, :4], xs[:, 7:], slew))
