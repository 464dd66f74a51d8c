r"""On/off cold-gas thrusters (and magnetorquers) for the air-bearing platform (3-D, body frame).

Magnetorquers (:class:`~poise.plants.magnetorquers.Magnetorquers`,
:func:`~poise.plants.magnetorquers.cubesat_magnetorquers`) live in
:mod:`poise.plants.magnetorquers` and are importable from here too.

Thrusters
---------
``k`` on/off thrusters at positions ``r_j`` (m, body frame, from the bearing's centre) with
unit force directions ``d_j`` and force ``F`` (N) each. While on, thruster ``j`` pushes the body
with the torque about the bearing's centre (the columns of :attr:`Thrusters.torque_matrix`)

.. math::

    \tau_j = r_j \times F d_j ,

and the force ``F d_j``, which the bearing takes (the platform cannot translate;
:meth:`Thrusters.net_force`). Thrusters are grouped in *couples*: two thrusters at ``±r`` that
fire in opposite directions always together make a pure torque ``2 F ℓ`` (ℓ the moment arm
``|r × d|``) and no net force. The allocation works over the groups (a group of one thruster is
allowed).

Fuel. A cold-gas thruster of specific impulse ``I_sp`` (s) uses mass at
``ṁ = F / (I_sp g₀)`` (kg/s, ``g₀ = 9.80665 m/s²``, the definition of ``I_sp``), so on-times
``t_j`` use ``m_f = Σ_j ṁ_j t_j``. The thesis (ch. 4, the thruster slew) writes fuel per
*angular* impulse, ``m_f = γ ΔL``. For a thruster of arm ``ℓ_j`` the angular impulse is
``F ℓ_j t_j``, so

.. math::

    \gamma_j = \frac{\dot m_j}{F \ell_j} = \frac{1}{I_{sp}\, g_0\, \ell_j}
        \quad (\text{kg/(N·m·s)}),

the same for a couple (twice the flow, twice the torque). :class:`Thrusters` takes either
``isp`` (then ``γ_j`` follows from each arm) or ``gamma`` (then ``ṁ_j = γ F ℓ_j``, i.e. an
``I_sp`` per thruster of ``1 / (γ g₀ ℓ_j)``), or both if they agree to 1 %.

Pulse-width modulation (:meth:`Thrusters.pulse_width_modulate`). A commanded body torque
``τ_c`` held over a control period ``P`` asks for the angular impulse ``h = τ_c P``. The groups'
on-times ``u ≥ 0`` are the fuel-optimal non-negative least-squares allocation of ``h`` (exact,
by enumeration of the vertices; :func:`~poise.plants._actuator_kernels.allocate_groups_impl`);
if a group would stay on longer than ``P`` all on-times are scaled by ``P / max u`` (the
realised torque keeps its direction); then each on-time is quantised to the minimum impulse
bit ``t_min``: below ``t_min / 2`` the group stays off, between ``t_min / 2`` and ``t_min`` it
fires for ``t_min``. The thrusters fire from the start of the period. The kernels in
:mod:`poise.plants._actuator_kernels` (``pwm_on_times_impl(τ_c, P, *thrusters.kernel_args,
out)``, ``thruster_torque_at_impl``, ``thruster_segments_impl``, ``thruster_impulse_impl``,
``thruster_fuel_impl``) do the same inside compiled loops; :meth:`Thrusters.segments` splits a
period into the intervals of constant torque, so a plant integrated per segment sees the PWM
torque exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.errors import ParameterError
from poise.plants._actuator_kernels import (
    allocate_groups_impl,
    pwm_on_times_impl,
    thruster_fuel_impl,
    thruster_impulse_impl,
    thruster_segments_impl,
)
from poise.plants._checks import param_array as _param_array
from poise.plants._checks import positive_scalar as _positive_scalar
from poise.plants._checks import vec as _vec

# re-exported (documented in poise.plants.magnetorquers; not in __all__, so the docs hold
# them once)
from poise.plants.magnetorquers import Magnetorquers, cubesat_magnetorquers  # noqa: F401

__all__ = ["STANDARD_GRAVITY", "Thrusters", "cubesat_thrusters"]

Array = NDArray[np.float64]

STANDARD_GRAVITY = 9.80665
"""``g₀`` in m/s², the standard gravity in the definition of the specific impulse."""


# ---------------------------------------------------------------------------------- thrusters


@dataclass(frozen=True, init=False, eq=False)
class Thrusters:
    """``k`` on/off thrusters, grouped in couples that fire together.

    Parameters
    ----------
    positions : array_like, shape (3, k)
        ``r_j`` in m from the bearing's centre, body frame.
    directions : array_like, shape (3, k)
        The force directions ``d_j`` (normalised here).
    force : float
        ``F`` in N, each thruster's thrust while on (> 0).
    min_on_time : float
        The minimum impulse bit as a valve on-time ``t_min`` in s (> 0).
    gamma : float, optional
        The thesis's ``γ`` in kg/(N·m·s): fuel per angular impulse.
    isp : float, optional
        Specific impulse in s. Give ``isp`` or ``gamma`` (or both, agreeing to 1 % for every
        thruster); see the module notes for how one follows from the other.
    couples : array_like of int, shape (k,), optional
        The group of each thruster (labels 0 … G−1; thrusters of a group fire together).
        Default: every thruster its own group.

    Attributes
    ----------
    positions, directions : ndarray, shape (3, k)
    force, min_on_time : float
    groups : ndarray of int64, shape (k,)
    mass_flow : ndarray, shape (k,)
        ``ṁ_j`` in kg/s while on.
    """

    positions: Array
    directions: Array
    force: float
    min_on_time: float
    groups: NDArray[np.int64]
    mass_flow: Array
    _kernel: tuple[Array, Array, Array] = field(repr=False, compare=False)

    def __init__(
        self,
        positions: ArrayLike,
        directions: ArrayLike,
        force: float,
        min_on_time: float,
        gamma: float | None = None,
        isp: float | None = None,
        couples: ArrayLike | None = None,
    ) -> None:
        r = _param_array(positions, "Thrusters.positions", "m")
        d = _param_array(directions, "Thrusters.directions", "1")
        if r.ndim != 2 or r.shape[0] != 3 or r.shape[1] < 1:
            raise ParameterError(f"Thrusters.positions must have shape (3, k); got {r.shape}")
        if d.shape != r.shape:
            raise ParameterError(
                f"Thrusters.directions must have the positions' shape {r.shape}; got {d.shape}"
            )
        if np.any(np.linalg.norm(r, axis=0) > 10.0):
            raise ParameterError(
                "Thrusters.positions has a thruster over 10 m from the bearing's centre: "
                "positions are in m, not mm"
            )
        nd = np.linalg.norm(d, axis=0)
        if np.any(nd < 1e-12):
            raise ParameterError("Thrusters.directions has a zero column")
        d = d / nd
        f = _positive_scalar(force, "Thrusters.force", "N")
        tmin = _positive_scalar(min_on_time, "Thrusters.min_on_time", "s")
        if f > 100.0:
            raise ParameterError(f"Thrusters.force {f} N is not a lab cold-gas thruster (unit N)")
        if tmin > 1.0:
            raise ParameterError(f"Thrusters.min_on_time {tmin} s is over 1 s (unit s)")
        k = r.shape[1]
        arms = np.linalg.norm(np.cross(r.T, d.T), axis=1)
        if np.any(arms <= 1e-9):
            raise ParameterError(
                "Thrusters: a thruster's line of action passes through the bearing's centre "
                f"(moment arms {arms} m): it makes no torque"
            )
        if gamma is None and isp is None:
            raise ParameterError("Thrusters needs isp (s) or gamma (kg/(N·m·s)) for the fuel")
        flow_isp = flow_gamma = None
        if isp is not None:
            isp_v = _positive_scalar(isp, "Thrusters.isp", "s")
            flow_isp = np.full(k, f / (isp_v * STANDARD_GRAVITY))
        if gamma is not None:
            g_v = _positive_scalar(gamma, "Thrusters.gamma", "kg/(N·m·s)")
            flow_gamma = g_v * f * arms
        if (
            flow_isp is not None
            and flow_gamma is not None
            and np.any(np.abs(flow_isp - flow_gamma) > 0.01 * flow_isp)
        ):
            implied = 1.0 / (isp_v * STANDARD_GRAVITY * arms)
            raise ParameterError(
                f"Thrusters: gamma {gamma} kg/(N·m·s) and isp {isp} s disagree for arms "
                f"{arms} m (gamma = 1 / (isp g0 arm) = {implied})"
            )
        flow = flow_isp if flow_isp is not None else flow_gamma
        if couples is None:
            grp = np.arange(k, dtype=np.int64)
        else:
            c = np.asarray(couples)
            if c.shape != (k,) or not np.issubdtype(c.dtype, np.integer):
                raise ParameterError(
                    f"Thrusters.couples must be {k} integer group labels; got {couples!r}"
                )
            labels = np.unique(c)
            if not np.array_equal(labels, np.arange(labels.size)):
                raise ParameterError(
                    f"Thrusters.couples must use the labels 0 … G−1 without gaps; got {labels}"
                )
            grp = c.astype(np.int64)
        object.__setattr__(self, "positions", np.ascontiguousarray(r))
        object.__setattr__(self, "directions", np.ascontiguousarray(d))
        object.__setattr__(self, "force", f)
        object.__setattr__(self, "min_on_time", tmin)
        object.__setattr__(self, "groups", np.ascontiguousarray(grp))
        object.__setattr__(self, "mass_flow", np.ascontiguousarray(flow))
        ng = int(grp.max()) + 1
        tmat = np.ascontiguousarray(np.cross(r.T, f * d.T).T)
        gt = np.zeros((3, ng))
        np.add.at(gt.T, grp, tmat.T)
        gc = np.zeros(ng)
        np.add.at(gc, grp, flow)
        object.__setattr__(self, "_kernel", (tmat, gt, gc))

    # ------------------------------------------------------------ geometry

    @property
    def n(self) -> int:
        """Number of thrusters ``k``."""
        return int(self.positions.shape[1])

    @property
    def n_groups(self) -> int:
        """Number of groups (couples) ``G``."""
        return int(self.groups.max()) + 1

    @property
    def torque_matrix(self) -> Array:
        """``τ_j = r_j × F d_j`` per thruster while on, N·m, shape (3, k)."""
        return self._kernel[0].copy()

    @property
    def force_matrix(self) -> Array:
        """``F d_j`` per thruster while on, N, shape (3, k)."""
        return self.force * self.directions

    @property
    def moment_arms(self) -> Array:
        """``ℓ_j = |r_j × d_j|`` in m, shape (k,)."""
        return np.linalg.norm(np.cross(self.positions.T, self.directions.T), axis=1)

    @property
    def group_torque(self) -> Array:
        """Torque of each group while on (N·m), shape (3, G)."""
        return self._kernel[1].copy()

    @property
    def group_cost(self) -> Array:
        """Fuel flow of each group while on (kg/s), shape (G,)."""
        return self._kernel[2].copy()

    @property
    def gammas(self) -> Array:
        """``γ_j = ṁ_j / (F ℓ_j)`` in kg/(N·m·s), shape (k,)."""
        return self.mass_flow / (self.force * self.moment_arms)

    @property
    def gamma(self) -> float:
        """The thesis's ``γ`` (kg/(N·m·s)): fuel per angular impulse, the mean of :attr:`gammas`.

        Exact for every allocation when all thrusters share one arm (the presets).
        """
        return float(np.mean(self.gammas))

    @property
    def isp(self) -> Array:
        """Specific impulse per thruster in s, ``F / (ṁ g₀)``, shape (k,)."""
        return self.force / (self.mass_flow * STANDARD_GRAVITY)

    @property
    def kernel_args(self) -> tuple[Array, Array, NDArray[np.int64], float]:
        """``(group_torque, group_cost, groups, min_on_time)`` for ``pwm_on_times_impl``."""
        return self._kernel[1], self._kernel[2], self.groups, self.min_on_time

    # ------------------------------------------------------------ use

    def _on(self, on: ArrayLike, name: str, unit: str) -> Array:
        a = _vec(on, (self.n,), name, unit)
        if np.any(a < 0.0):
            raise ParameterError(f"{name} must be >= 0 ({unit}); got {a}")
        return a

    def body_torque(self, on_fraction: ArrayLike) -> Array:
        """The mean body torque (N·m, shape (3,)) for duty cycles ``on_fraction`` in [0, 1] (k,).

        ``τ = Σ_j τ_j u_j``: pass 0/1 for the torque with those thrusters on.

        Parameters
        ----------
        on_fraction : array_like, shape (k,)
            Each thruster's duty cycle ``u_j`` over the averaging interval, dimensionless, in
            [0, 1] (1: on throughout).

        Returns
        -------
        ndarray, shape (3,)
            The mean torque about the bearing's centre in N·m, body frame.

        Raises
        ------
        ParameterError
            A duty cycle outside [0, 1].
        """
        u = self._on(on_fraction, "on_fraction", "1")
        if np.any(u > 1.0):
            raise ParameterError(f"on_fraction must be in [0, 1]; got {u}")
        return self.torque_matrix @ u

    def net_force(self, on_fraction: ArrayLike) -> Array:
        """The net force ``Σ_j F d_j u_j`` (N, shape (3,)) that the bearing takes; 0 for couples.

        Parameters
        ----------
        on_fraction : array_like, shape (k,)
            Each thruster's duty cycle ``u_j``, dimensionless, ≥ 0 (1: on throughout; pass
            0/1 for the force with those thrusters on).

        Returns
        -------
        ndarray, shape (3,)
            The mean net force in N, body frame.

        Raises
        ------
        ParameterError
            A negative duty cycle.
        """
        u = self._on(on_fraction, "on_fraction", "1")
        return self.force_matrix @ u

    def impulse(self, on_time: ArrayLike) -> Array:
        """The angular impulse ``Σ_j τ_j t_j`` (N·m·s, shape (3,)) of on-times (s, shape (k,)).

        Parameters
        ----------
        on_time : array_like, shape (k,)
            Each thruster's on-time ``t_j`` in s (≥ 0), e.g. from :meth:`allocate` or
            :meth:`pulse_width_modulate`.

        Returns
        -------
        ndarray, shape (3,)
            The angular impulse about the bearing's centre in N·m·s, body frame.

        Raises
        ------
        ParameterError
            A negative on-time.
        """
        t = self._on(on_time, "on_time", "s")
        out = np.empty(3)
        thruster_impulse_impl(t, self._kernel[0], out)
        return out

    def fuel(self, on_time: ArrayLike) -> float:
        """Fuel used (kg) by on-times ``t_j`` (s, shape (k,)): ``Σ_j ṁ_j t_j``.

        Parameters
        ----------
        on_time : array_like, shape (k,)
            Each thruster's on-time ``t_j`` in s (≥ 0).

        Returns
        -------
        float
            The gas mass used in kg, with the mass flows :attr:`mass_flow` (kg/s).

        Raises
        ------
        ParameterError
            A negative on-time.
        """
        return float(thruster_fuel_impl(self._on(on_time, "on_time", "s"), self.mass_flow))

    def allocate(self, impulse: ArrayLike) -> Array:
        """Per-thruster on-times (s, shape (k,)) for an angular impulse (N·m·s, shape (3,)).

        The fuel-optimal non-negative least-squares allocation over the groups, with no
        period limit and no quantisation (see the module notes).

        Parameters
        ----------
        impulse : array_like, shape (3,)
            The wanted angular impulse ``h`` in N·m·s, body frame.

        Returns
        -------
        ndarray, shape (k,)
            On-times in s (≥ 0); the thrusters of a group get the group's on-time. When ``h``
            is out of reach of the groups' torques the result is the least-squares closest.
        """
        h = _vec(impulse, (3,), "impulse", "N·m·s")
        u = np.empty(self.n_groups)
        allocate_groups_impl(h, self._kernel[1], self._kernel[2], u)
        return u[self.groups]

    def pulse_width_modulate(self, command_torque: ArrayLike, period: float) -> Array:
        """On-times (s, shape (k,)) that realise ``command_torque`` (N·m) over ``period`` (s).

        Allocation, saturation at the period and quantisation to :attr:`min_on_time` as in
        the module notes; the realised impulse is :meth:`impulse` of the result.

        Parameters
        ----------
        command_torque : array_like, shape (3,)
            The commanded body torque ``τ_c`` in N·m, body frame, held over the period.
        period : float
            The control (PWM) period ``P`` in s (> 0).

        Returns
        -------
        ndarray, shape (k,)
            On-times in s from the start of the period: each is 0 or at least
            :attr:`min_on_time`, and all are capped at ``period``.

        Raises
        ------
        ParameterError
            ``period`` is not a finite positive number.
        """
        tc = _vec(command_torque, (3,), "command_torque", "N·m")
        p = _positive_scalar(period, "period", "s")
        out = np.empty(self.n)
        pwm_on_times_impl(tc, p, *self.kernel_args, out)
        return out

    def segments(self, on_time: ArrayLike, period: float) -> tuple[Array, Array]:
        """The intervals of a period over which the firing set, and so the torque, is constant.

        Parameters
        ----------
        on_time : array_like, shape (k,)
            On-times in s from the start of the period (e.g. :meth:`pulse_width_modulate`).
        period : float
            The period in s.

        Returns
        -------
        durations : ndarray, shape (s,)
            Segment lengths in s (summing to ``period``).
        torques : ndarray, shape (s, 3)
            The body torque over each segment, N·m.
        """
        t = self._on(on_time, "on_time", "s")
        p = _positive_scalar(period, "period", "s")
        ends = np.empty(self.n + 1)
        tq = np.empty((3, self.n + 1))
        s = thruster_segments_impl(t, p, self._kernel[0], ends, tq)
        return np.diff(np.concatenate([[0.0], ends[:s]])), tq[:, :s].T.copy()

    def max_torque(self, direction: ArrayLike) -> float:
        """The largest mean torque (N·m) along ``direction`` with every group on at most 100 %.

        Found by linear programming over the groups' duty cycles (scipy ``linprog``).

        Parameters
        ----------
        direction : array_like, shape (3,)
            Direction in the body frame (non-zero; normalised here, so only its direction
            matters).

        Returns
        -------
        float
            The largest mean torque magnitude in N·m along ``direction`` (0 when no mix of
            the groups makes a torque along it).

        Raises
        ------
        ParameterError
            ``direction`` is the zero vector.
        """
        from scipy.optimize import linprog

        dv = _vec(direction, (3,), "direction", "1")
        nrm = float(np.linalg.norm(dv))
        if nrm == 0.0:
            raise ParameterError("direction is the zero vector")
        dv = dv / nrm
        c_mat = self.group_torque
        ng = c_mat.shape[1]
        cost = np.zeros(ng + 1)
        cost[-1] = -1.0
        res = linprog(
            cost,
            A_eq=np.hstack([c_mat, -dv[:, None]]),
            b_eq=np.zeros(3),
            bounds=[(0.0, 1.0)] * ng + [(0.0, None)],
            method="highs",
        )
        return float(res.x[-1]) if res.success else 0.0


def cubesat_thrusters(
    force: float = 0.05, arm: float = 0.15, min_on_time: float = 0.010, isp: float = 60.0
) -> Thrusters:
    """Twelve cold-gas thrusters in six couples, ``±`` about each body axis.

    Couple ``+x``: thrusters at ``(0, ±ℓ, 0)`` firing ``±z`` (torque ``+2 F ℓ`` about x, no
    net force); ``−x`` the same pair of positions firing the other way; likewise ``±y`` at
    ``(0, 0, ±ℓ)`` firing ``±x`` and ``±z`` at ``(±ℓ, 0, 0)`` firing ``±y``. Group labels 0…5
    are ``+x, −x, +y, −y, +z, −z``.

    Parameters
    ----------
    force : float
        Thrust per thruster in N. Default 0.05 N (50 mN: a small solenoid valve and nozzle on
        a few bar of N₂ or CO₂, the class lab air-bearing platforms use).
    arm : float
        Moment arm ``ℓ`` in m. Default 0.15 m (thrusters at the edge of a 0.30 m frame).
    min_on_time : float
        Minimum valve on-time in s. Default 0.010 s (a 10 ms solenoid valve).
    isp : float
        Specific impulse in s. Default 60 s (cold N₂ ideally ~73 s, CO₂ ~ 61 s; real nozzles
        lose some). Then ``γ = 1/(I_sp g₀ ℓ) ≈ 0.0113 kg/(N·m·s)``
        (11 g of gas per N·m·s of angular impulse).

    Notes
    -----
    A couple makes ``2 F ℓ = 15 mN·m`` (nearly 4 × a preset wheel's 4 mN·m); the minimum
    impulse bit of a couple is ``2 F ℓ t_min = 1.5e-4 N·m·s``, a rate step of ~1.5 mrad/s on
    the preset's 0.1 kg·m².
    """
    ell = _positive_scalar(arm, "arm", "m")
    ex, ey, ez = np.eye(3)
    cols_r, cols_d = [], []
    # (position axis, force axis) so that pos × force is along +axis
    for pos, fdir in ((ey, ez), (ez, ex), (ex, ey)):
        for sign in (1.0, -1.0):
            cols_r += [ell * pos, -ell * pos]
            cols_d += [sign * fdir, -sign * fdir]
    return Thrusters(
        np.array(cols_r).T + 0.0,  # + 0.0: no negative zeros
        np.array(cols_d).T + 0.0,
        force=force,
        min_on_time=min_on_time,
        isp=isp,
        couples=np.repeat(np.arange(6), 2),
    )
