r"""Thruster kernels of the platform twin: the thesis's slew and momentum desaturation (private).

The twin (:mod:`poise.sim._platform_kernels`) fires the cold-gas thrusters of
:class:`~poise.plants.actuators3d.Thrusters` with a PWM period ``P`` of ``m`` control periods
(``P = m Δt``; default 0.1 s = 10 ticks). At the first tick of each PWM period the on-times
``t_j`` (s, from the PWM period's start) come from
:func:`~poise.plants._actuator_kernels.pwm_on_times_impl` for a commanded torque ``τ_c``:

- **thruster slew** (:func:`thruster_slew_impulse_impl`, the kernel form of
  :meth:`ThrusterSlew._impulse <poise.control.thruster_slew.ThrusterSlew>`): the angular
  impulse that brings the rate to the reference's at the end of the period, with an attitude
  correction outside a dead band,
  ``h = J(ω_ref(t + P) − k_a δθ − ω) + P ω × Jω`` (per-axis impulses below one minimum
  impulse bit dropped), ``τ_c = h / P``;
- **desaturation** (:func:`desaturation_command_impl`, the kernel form of
  :meth:`ThrusterDesaturator.on_times <poise.control.momentum.ThrusterDesaturator.on_times>`):
  ``τ = k Δh`` with ``Δh = −H``, ``H = J ω_ref + h_w`` the stored momentum in the body frame
  (``h_w`` the wheels' from the encoders; with the attitude held ``H = h_w``, as
  :class:`~poise.control.momentum.ThrusterDesaturator` takes it, and during a slew the
  wheels' ``−J ω_ref`` is not taken for stored momentum; the reference rate, not the gyro's,
  keeps the gyro noise — ``J σ_ω`` is about one minimum impulse bit — out of the firing;
  limited to ``τ_max``), plus the impulse the last period's quantisation left out (first-order
  sigma-delta), ``τ_c = (τ P + c) / P``, and the new carry ``c = τ_c P − Σ_j τ_j t_j``.

Each control tick ``[s₀, s₀ + Δt]`` of the PWM period sees the on-times
``clip(t_j − s₀, 0, Δt)`` (:func:`tick_on_times_impl`); the tick is integrated segment by
segment (:func:`~poise.plants._actuator_kernels.thruster_segments_impl`), each segment of
length ``L`` with ``⌈L / h⌉`` RK4 steps (``h = Δt / substeps``), so the plant sees the PWM
torque exactly. Fuel is ``Σ_j ṁ_j t_j`` (kg).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from poise.control._attitude_kernels import desaturation_torque_impl, quat_error_impl

Array = NDArray[np.float64]

__all__ = [
    "carry_update_impl",
    "desaturation_want_impl",
    "segment_substeps",
    "thruster_slew_impulse_impl",
    "tick_on_times_impl",
]


@numba.njit(cache=True)
def segment_substeps(length: float, h: float) -> int:
    """RK4 steps for a segment of ``length`` s with the nominal step ``h`` s (at least 1)."""
    return max(1, int(math.ceil(length / h - 1e-9)))


@numba.njit(cache=True)
def thruster_slew_impulse_impl(
    q: Array, w: Array, q_now: Array, w_next: Array, jt: Array, period: float, gain: float,
    deadband: float, impulse_deadband: float, out: Array,
) -> None:  # fmt: skip
    """The thruster slew's angular impulse for the next PWM period (N·m·s, body, (3,)).

    ``q`` (4,) and ``w`` (3,, rad/s) the attitude and rate the controller uses; ``q_now`` the
    reference at the period's start, ``w_next`` (rad/s) the reference rate at its end;
    ``jt`` (3, 3) kg·m²; ``period`` s; ``gain`` ``k_a`` 1/s; ``deadband`` rad (attitude errors
    below it get no correction); ``impulse_deadband`` N·m·s (per-axis impulses below it are
    not fired). As :class:`~poise.control.thruster_slew.ThrusterSlew` (module docstring).
    """
    err = quat_error_impl(q, q_now)
    en = math.sqrt(err[0] * err[0] + err[1] * err[1] + err[2] * err[2])
    if en < deadband:
        err[0] = 0.0
        err[1] = 0.0
        err[2] = 0.0
    d = np.empty(3)
    jw = np.empty(3)
    for i in range(3):
        d[i] = w_next[i] - gain * err[i] - w[i]
        jw[i] = jt[i, 0] * w[0] + jt[i, 1] * w[1] + jt[i, 2] * w[2]
    gx = w[1] * jw[2] - w[2] * jw[1]
    gy = w[2] * jw[0] - w[0] * jw[2]
    gz = w[0] * jw[1] - w[1] * jw[0]
    for i in range(3):
        out[i] = jt[i, 0] * d[0] + jt[i, 1] * d[1] + jt[i, 2] * d[2]
    out[0] += period * gx
    out[1] += period * gy
    out[2] += period * gz
    for i in range(3):
        if abs(out[i]) < impulse_deadband:
            out[i] = 0.0


@numba.njit(cache=True)
def desaturation_want_impl(
    h_total: Array, gain: float, torque_max: float, period: float, carry: Array, out: Array
) -> None:
    """The desaturation's wanted impulse for the next PWM period (N·m·s, body, (3,)).

    ``h_total`` (3,) the momentum to unload (N·m·s, body frame; the target is zero);
    ``gain`` 1/s, ``torque_max`` N·m, ``period`` s; ``carry`` (3,) N·m·s the impulse the last
    period's quantisation left out: ``w = τ P + c`` with ``τ = k Δh`` limited to ``τ_max``.
    As :meth:`ThrusterDesaturator.on_times
    <poise.control.momentum.ThrusterDesaturator.on_times>` (module docstring); the on-times
    are then ``pwm_on_times_impl(w / P, P, ...)`` and the carry :func:`carry_update_impl`.
    """
    dh = np.empty(3)
    for i in range(3):
        dh[i] = -h_total[i]
    tau = np.empty(3)
    desaturation_torque_impl(dh, gain, torque_max, tau)
    for i in range(3):
        out[i] = tau[i] * period + carry[i]


@numba.njit(cache=True)
def carry_update_impl(want: Array, torque_matrix: Array, on: Array, carry: Array) -> None:
    """``c = w − Σ_j τ_j t_j`` (N·m·s): the impulse ``w`` less what the on-times (s) made."""
    for i in range(3):
        made = 0.0
        for j in range(on.shape[0]):
            made += torque_matrix[i, j] * on[j]
        carry[i] = want[i] - made


@numba.njit(cache=True)
def tick_on_times_impl(on: Array, since: float, dt: float, out: Array) -> None:
    """On-times (s) within the tick ``[s, s + Δt]`` of a PWM period: ``clip(t_j − s, 0, Δt)``."""
    for j in range(on.shape[0]):
        out[j] = min(max(on[j] - since, 0.0), dt)


# ------------------------------------------------------------------ Python side (set-up)


def check_thruster_config(cfg: object, dt: float) -> None:
    """Check the thruster fields of a :class:`~poise.sim.platform_twin.PlatformConfig`.

    ``dt`` is the control period in s (the PWM period must be a whole number of them).
    """
    from poise.plants.base import ParameterError

    c = cfg
    th = c.thrusters  # type: ignore[attr-defined]
    if th is not None:
        for attr in ("torque_matrix", "kernel_args", "mass_flow", "max_torque", "gamma"):
            if not hasattr(th, attr):
                raise ParameterError(f"thrusters must be a poise Thrusters (no {attr!r})")
    if c.actuator == "thrusters" and th is None:  # type: ignore[attr-defined]
        raise ParameterError("actuator='thrusters' needs thrusters (e.g. cubesat_thrusters())")
    for name in ("desat_gain",):
        v = getattr(c, name)
        if not (math.isfinite(v) and v >= 0):
            raise ParameterError(f"{name} must be finite and >= 0 (1/s); got {v!r}")
    for name in ("desat_torque_max", "thruster_period", "thruster_rate_max",
                 "thruster_attitude_gain"):  # fmt: skip
        v = getattr(c, name)
        if not (math.isfinite(v) and v > 0):
            raise ParameterError(f"{name} must be finite and > 0; got {v!r}")
    if not (0.0 < c.thruster_torque_margin <= 1.0):  # type: ignore[attr-defined]
        raise ParameterError(
            f"thruster_torque_margin must be in (0, 1]; got {c.thruster_torque_margin!r}"  # type: ignore[attr-defined]
        )
    if not (math.isfinite(c.thruster_deadband) and c.thruster_deadband >= 0):  # type: ignore[attr-defined]
        raise ParameterError(f"thruster_deadband must be >= 0 rad; got {c.thruster_deadband!r}")  # type: ignore[attr-defined]
    m = c.thruster_period / dt  # type: ignore[attr-defined]
    if abs(m - round(m)) > 1e-9 * max(1.0, m) or round(m) < 1:
        raise ParameterError(
            f"thruster_period must be a whole number of control periods ({dt:g} s); got "
            f"{c.thruster_period!r} s"  # type: ignore[attr-defined]
        )
    if c.actuator == "thrusters" and c.desat_gain > 0:  # type: ignore[attr-defined]
        raise ParameterError("thruster desaturation (desat_gain > 0) needs actuator='wheels'")


def make_thruster_slew(twin: object, angle: float, axis: Array):  # type: ignore[no-untyped-def]  # noqa: ANN201
    """The :class:`~poise.control.thruster_slew.ThrusterSlew` of ``twin``'s thruster slew.

    From ``q_start`` to ``q_start ⊗ exp(angle · axis / 2)`` (``axis`` unit, body frame;
    ``angle`` rad) with the configuration's thrusters, PWM period, coast rate, torque margin,
    attitude gain and dead band.
    """
    from poise.control.thruster_slew import ThrusterSlew
    from poise.rotation.quaternion import quat_multiply

    c = twin.config  # type: ignore[attr-defined]
    q0 = np.asarray(c.q_start, dtype=np.float64)
    half = 0.5 * angle
    q1 = quat_multiply(q0, np.r_[math.cos(half), math.sin(half) * np.asarray(axis)])
    return ThrusterSlew(
        twin.plant, c.thrusters, q0, q1, rate_max=c.thruster_rate_max,  # type: ignore[attr-defined]
        period=c.thruster_period, torque_margin=c.thruster_torque_margin,
        attitude_gain=c.thruster_attitude_gain, deadband=c.thruster_deadband,
    )  # fmt: skip


def thruster_profile(ts: object, angle: float) -> dict[str, float]:
    """:meth:`PlatformTwin.slew_profile <poise.sim.platform_twin.PlatformTwin.slew_profile>`
    of a thruster slew ``ts`` (a :class:`~poise.control.thruster_slew.ThrusterSlew`).

    ``acc_max``/``rate_max`` the profile's (``torque_margin`` of the thrusters' envelope along
    ``J ê``; the coast rate), ``acc_bound`` the envelope's, ``duration`` s; the bounds
    ``t_torque`` (bang–bang on the envelope) and ``t_torque_momentum`` (with the coast rate)
    in s; the thesis's ``impulsive_time = α/ω_p`` and ``ideal_fuel = γ · 2 I_n ω_p`` (kg),
    ``l1_fuel`` (kg, body-axis couples' least), ``gamma`` (kg/(N·m·s)), ``burn_time`` (s),
    ``torque_envelope`` (N·m), ``inertia_axis`` (``I_n``, kg·m²) and ``thruster_period`` (s).
    """
    sl = ts.slew  # type: ignore[attr-defined]
    je = ts.platform.params.inertia @ sl.axis  # type: ignore[attr-defined]
    acc_b = ts.torque_envelope / float(np.linalg.norm(je))  # type: ignore[attr-defined]
    th, w = abs(angle), sl.rate_max
    t_tau = 2.0 * math.sqrt(th / acc_b)
    t_h = th / w + w / acc_b if th > w * w / acc_b else t_tau
    return {
        "acc_max": sl.acc_max, "rate_max": sl.rate_max, "acc_bound": acc_b,
        "rate_bound": sl.rate_max, "duration": sl.duration, "t_torque": t_tau,
        "t_torque_momentum": t_h, "impulsive_time": ts.impulsive_time,  # type: ignore[attr-defined]
        "ideal_fuel": ts.ideal_fuel, "gamma": ts.gamma, "burn_time": ts.burn_time,  # type: ignore[attr-defined]
        "l1_fuel": ts.gamma * 2.0 * float(np.sum(np.abs(je))) * sl.peak_rate,  # type: ignore[attr-defined]
        "torque_envelope": ts.torque_envelope, "inertia_axis": ts.inertia_axis,  # type: ignore[attr-defined]
        "thruster_period": ts.period,  # type: ignore[attr-defined]
    }  # fmt: skip
