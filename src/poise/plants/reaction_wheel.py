r"""The reaction-wheel inverted pendulum (the thesis's prototype, ch. 5; the Cubli's 1-D module).

Derivation (Lagrange)
---------------------
Coordinates: θ, the body angle from the upright (rad); φ, the wheel angle *relative to the
body* (rad), so the wheel's absolute angle is θ + φ. State ``x = [θ, θ̇, φ̇]``.

Assumptions: planar motion about a fixed pivot; the body (frame, motor stator, electronics)
has mass ``m_b``, centre of mass at ``l_b`` from the pivot and inertia ``I_b`` **about the
pivot, without the wheel**; the wheel (with the motor rotor) has mass ``m_w``, its axis at
``l_w`` from the pivot, and inertia ``I_w`` **about its own axis**; both centres of mass lie on
the body's axis through the pivot. Then

.. math::

    T &= \tfrac12 I_b \dot\theta^2 + \tfrac12 m_w l_w^2 \dot\theta^2
         + \tfrac12 I_w (\dot\theta + \dot\varphi)^2, \\
    V &= (m_b l_b + m_w l_w)\, g \cos\theta .

Write ``J = I_b + m_w l_w²`` (the inertia about the pivot of everything except the wheel's spin
inertia) and ``M = (m_b l_b + m_w l_w) g``. The motor torque ``τ`` acts on the wheel and reacts
(−τ) on the body, so its virtual work is ``τ δ(θ+φ) − τ δθ = τ δφ``: it is a generalised force
on φ only. The same holds for the wheel-bearing friction ``f_w(φ̇) = c_w φ̇ + F_w sgn φ̇``
(a torque between wheel and body); the pivot friction ``f_b(θ̇) = c_b θ̇ + F_b sgn θ̇`` acts on θ.
Lagrange's equations give

.. math::

    (J + I_w)\ddot\theta + I_w \ddot\varphi &= M \sin\theta - f_b(\dot\theta) \\
    I_w (\ddot\theta + \ddot\varphi) &= \tau - f_w(\dot\varphi)

and subtracting the second from the first,

.. math::

    J \ddot\theta &= M \sin\theta - \tau + f_w(\dot\varphi) - f_b(\dot\theta) \\
    \ddot\varphi &= \frac{\tau - f_w(\dot\varphi)}{I_w} - \ddot\theta .

This has the structure of the 1-D Cubli model of Gajamohan et al. (2012), with ``J`` the
combined inertia about the pivot of body and wheel mass. Note that ``I_w`` does not appear in
the body equation: the wheel's spin inertia is carried by the wheel equation. Checks built on
it: the total angular momentum about the pivot ``H = (J + I_w) θ̇ + I_w φ̇`` obeys
``Ḣ = M sin θ − f_b`` (motor and wheel friction are internal); the energy
``E = ½ J θ̇² + ½ I_w (θ̇+φ̇)² + M cos θ`` obeys ``Ė = τ φ̇ − f_b θ̇ − f_w φ̇``
and is conserved without friction and torque.

Linearised about the top with a current drive (``τ = K_t i``) and viscous friction only, the
open-loop characteristic polynomial is

.. math::

    s^3 + \Big(\frac{c_b}{J} + \frac{c_w}{I_w} + \frac{c_w}{J}\Big) s^2
        + \Big(\frac{c_b c_w}{J I_w} - \frac{M}{J}\Big) s - \frac{M c_w}{J I_w}

(a voltage drive with ``L = 0`` adds ``K_t K_e / R`` to ``c_w``). Without friction its roots
are ``0, ±√(M/J)``: the unstable pole is ``√(M/J)``.

Coulomb friction is smoothed as ``F tanh(ω/ω_c)`` (``ω_c`` = ``coulomb_speed``) so that the
fixed-step integrator sees a Lipschitz right-hand side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.conventions import GRAVITY
from poise.plants._rw_kernels import (
    _CB,
    _CW,
    _FB,
    _FW,
    _IMAX,
    _IW,
    _J,
    _KE,
    _KT,
    _L,
    _M,
    _R,
    _VMAX,
    _WC,
    _WMAX,
    _motor_impl,
    _rhs_impl,
    _rk4_impl,
)
from poise.plants.base import (
    ParameterError,
    as_input,
    as_state,
    check_nonnegative,
    check_positive,
    unit_field,
)
from poise.plants.motor import DCMotorParams, DriveMode

__all__ = ["ReactionWheelParams", "ReactionWheelPendulum"]


@dataclass(frozen=True)
class ReactionWheelParams:
    """Parameters of the reaction-wheel inverted pendulum (SI units).

    Attributes
    ----------
    body_mass : float
        ``m_b`` in kg (> 0): everything that tilts except the wheel and rotor.
    body_inertia : float
        ``I_b`` in kg·m² about the pivot, without the wheel (> 0, ≥ ``m_b l_b²``).
    body_com_distance : float
        ``l_b`` in m, pivot to the body's centre of mass (≥ 0).
    wheel_mass : float
        ``m_w`` in kg (> 0), wheel and rotor.
    wheel_inertia : float
        ``I_w`` in kg·m² about the wheel axis, rotor included (> 0).
    wheel_distance : float
        ``l_w`` in m, pivot to the wheel axis (≥ 0).
    motor : DCMotorParams
        Motor and drive limits.
    drive : DriveMode
        Meaning of the input (``CURRENT`` in A or ``VOLTAGE`` in V). Default ``CURRENT``.
    pivot_viscous, wheel_viscous : float
        Viscous friction ``c_b``, ``c_w`` in N·m·s/rad = kg·m²/s (≥ 0). Default 0.
    pivot_coulomb, wheel_coulomb : float
        Coulomb friction ``F_b``, ``F_w`` in N·m (≥ 0). Default 0.
    coulomb_speed : float
        Smoothing speed ``ω_c`` of the Coulomb friction in rad/s (> 0). Default 0.01 rad/s.
    gravity : float
        ``g`` in m/s² (> 0). Default :data:`poise.conventions.GRAVITY`.
    """

    body_mass: float = unit_field("kg", doc="body mass m_b (without wheel)")
    body_inertia: float = unit_field("kg·m²", doc="body inertia about the pivot I_b")
    body_com_distance: float = unit_field("m", doc="pivot to body centre of mass l_b")
    wheel_mass: float = unit_field("kg", doc="wheel mass m_w (with rotor)")
    wheel_inertia: float = unit_field("kg·m²", doc="wheel inertia about its axis I_w")
    wheel_distance: float = unit_field("m", doc="pivot to wheel axis l_w")
    motor: DCMotorParams = field(metadata={"unit": "", "doc": "DC motor and drive"})
    drive: DriveMode = field(default=DriveMode.CURRENT, metadata={"unit": "", "doc": "input"})
    pivot_viscous: float = unit_field("N·m·s/rad", 0.0, "pivot viscous friction c_b")
    wheel_viscous: float = unit_field("N·m·s/rad", 0.0, "wheel viscous friction c_w")
    pivot_coulomb: float = unit_field("N·m", 0.0, "pivot Coulomb friction F_b")
    wheel_coulomb: float = unit_field("N·m", 0.0, "wheel Coulomb friction F_w")
    coulomb_speed: float = unit_field("rad/s", 0.01, "Coulomb smoothing speed ω_c")
    gravity: float = unit_field("m/s²", GRAVITY, "gravitational acceleration g")

    def __post_init__(self) -> None:
        check_positive(
            self,
            "body_mass",
            "body_inertia",
            "wheel_mass",
            "wheel_inertia",
            "coulomb_speed",
            "gravity",
        )
        check_nonnegative(
            self,
            "body_com_distance",
            "wheel_distance",
            "pivot_viscous",
            "wheel_viscous",
            "pivot_coulomb",
            "wheel_coulomb",
        )
        if not isinstance(self.motor, DCMotorParams):
            raise ParameterError(
                f"ReactionWheelParams.motor must be DCMotorParams; got {type(self.motor)}"
            )
        if not isinstance(self.drive, DriveMode):
            raise ParameterError(
                f"ReactionWheelParams.drive must be a DriveMode; got {self.drive!r}"
            )
        point_mass = self.body_mass * self.body_com_distance**2
        if self.body_inertia < point_mass * (1.0 - 1e-12):
            raise ParameterError(
                "ReactionWheelParams.body_inertia is about the pivot, so by the parallel-axis "
                f"theorem it must be >= m_b l_b² = {point_mass:.6g} kg·m²; got "
                f"{self.body_inertia:.6g} kg·m²"
            )

    @property
    def pivot_inertia(self) -> float:
        """``J = I_b + m_w l_w²`` in kg·m²: the inertia in the body equation."""
        return self.body_inertia + self.wheel_mass * self.wheel_distance**2

    @property
    def gravity_torque(self) -> float:
        """``M = (m_b l_b + m_w l_w) g`` in N·m: the gravity torque at θ = 90°."""
        return (self.body_mass * self.body_com_distance + self.wheel_mass * self.wheel_distance) * (
            self.gravity
        )

    @property
    def has_current_state(self) -> bool:
        """True when the armature current is a state (voltage drive with ``L > 0``)."""
        return self.drive is DriveMode.VOLTAGE and self.motor.inductance > 0


def _pack(p: ReactionWheelParams) -> NDArray[np.float64]:
    m = p.motor
    return np.array(
        [
            p.pivot_inertia,
            p.wheel_inertia,
            p.gravity_torque,
            p.pivot_viscous,
            p.wheel_viscous,
            p.pivot_coulomb,
            p.wheel_coulomb,
            p.coulomb_speed,
            m.torque_constant,
            m.k_e,
            m.resistance,
            m.inductance if p.drive is DriveMode.VOLTAGE else 0.0,
            m.current_limit,
            m.voltage_limit,
            m.speed_limit,
            0.0 if p.drive is DriveMode.CURRENT else 1.0,
        ]
    )


# ---------------------------------------------------------------- plant


class ReactionWheelPendulum:
    """Reaction-wheel inverted pendulum; state ``[θ, θ̇, φ̇]`` (+ current ``i`` if ``L > 0``).

    Parameters
    ----------
    params : ReactionWheelParams
        Physical parameters; see :mod:`poise.plants.presets` for the Cubli module and the
        thesis prototype.
    """

    def __init__(self, params: ReactionWheelParams) -> None:
        if not isinstance(params, ReactionWheelParams):
            raise ParameterError(f"params must be ReactionWheelParams; got {type(params)}")
        self.params = params
        self._p = _pack(params)
        self.n_states = 4 if params.has_current_state else 3
        names = ("theta", "theta_dot", "wheel_speed")
        units = ("rad", "rad/s", "rad/s")
        self.state_names = (*names, "current") if params.has_current_state else names
        self.state_units = (*units, "A") if params.has_current_state else units
        self.input_name = "current" if params.drive is DriveMode.CURRENT else "voltage"
        self.input_unit = "A" if params.drive is DriveMode.CURRENT else "V"

    @property
    def input_limit(self) -> float:
        """Largest input magnitude the drive accepts (``i_max`` in A or ``V_max`` in V)."""
        m = self.params.motor
        return m.current_limit if self.params.drive is DriveMode.CURRENT else m.voltage_limit

    def dynamics(self, x: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
        """State derivative, with the drive's current, voltage and speed limits applied.

        Parameters
        ----------
        x : array_like, shape (n_states,)
            ``[θ (rad), θ̇ (rad/s), φ̇ (rad/s)]`` (+ ``i`` in A for a voltage drive with L > 0).
        u : float
            Commanded current in A (``CURRENT`` drive) or terminal voltage in V (``VOLTAGE``).

        Returns
        -------
        ndarray, shape (n_states,)
        """
        return _rhs_impl(as_state(x, self.n_states), as_input(u), self._p)

    def step(self, x: ArrayLike, u: float, dt: float, substeps: int = 1) -> NDArray[np.float64]:
        """Advance the state by ``dt`` seconds with the input held, by ``substeps`` RK4 steps.

        Parameters
        ----------
        x : array_like, shape (n_states,)
            ``[θ (rad), θ̇ (rad/s), φ̇ (rad/s)]`` (+ ``i`` in A for a voltage drive with L > 0).
        u : float
            Input held over the step: current in A or voltage in V (see :meth:`dynamics`).
        dt : float
            Time step in s (finite, > 0).
        substeps : int, default 1
            Number of RK4 steps of ``dt / substeps`` each (≥ 1).

        Returns
        -------
        ndarray, shape (n_states,)
            State after ``dt``.

        Raises
        ------
        ParameterError
            ``dt`` not finite and positive, or ``substeps < 1``.
        """
        if not (dt > 0 and math.isfinite(dt)):
            raise ParameterError(f"dt must be a finite positive time step in s; got {dt!r}")
        if substeps < 1:
            raise ParameterError(f"substeps must be >= 1; got {substeps}")
        return _rk4_impl(as_state(x, self.n_states), as_input(u), self._p, float(dt), int(substeps))

    def _step_unchecked(
        self, x: NDArray[np.float64], u: float, dt: float, substeps: int
    ) -> NDArray[np.float64]:
        return _rk4_impl(x, u, self._p, dt, substeps)

    def motor_torque(self, x: ArrayLike, u: float) -> float:
        """Torque (N·m) the motor applies to the wheel at state ``x`` for input ``u``.

        Parameters
        ----------
        x : array_like, shape (n_states,)
            ``[θ (rad), θ̇ (rad/s), φ̇ (rad/s)]`` (+ ``i`` in A for a voltage drive with L > 0).
        u : float
            Current in A or voltage in V (see :meth:`dynamics`).

        Returns
        -------
        float
            Motor torque in N·m after the drive's current, voltage and speed limits.
        """
        xv = as_state(x, self.n_states)
        i_state = xv[3] if self.n_states > 3 else 0.0
        return float(_motor_impl(as_input(u), xv[2], i_state, self._p)[0])

    def linearize(
        self, x0: ArrayLike | None = None, u0: float = 0.0, *, include_coulomb: bool = False
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Analytic Jacobians ``A = ∂f/∂x`` and ``B = ∂f/∂u`` at ``(x0, u0)`` (default upright).

        Parameters
        ----------
        x0 : array_like, shape (n_states,), optional
            Operating state; default the upright at rest.
        u0 : float, default 0
            Operating input.
        include_coulomb : bool, default False
            Include the slope of the smoothed Coulomb friction. At zero speed that slope is
            ``F/ω_c``, an artefact of the smoothing width rather than physics, so design models
            leave it out by default (the nonlinear simulation always keeps the friction).

        Returns
        -------
        A : ndarray, shape (n_states, n_states)
        B : ndarray, shape (n_states, 1)

        Notes
        -----
        The Jacobian of the drive is taken on the branch active at ``(x0, u0)``: a saturated
        current, voltage or speed limit contributes zero slope.
        """
        n = self.n_states
        xv = np.zeros(n) if x0 is None else as_state(x0, n, "x0")
        uf = as_input(u0, "u0")
        p, prm = self._p, self.params
        th, om, wr = xv[0], xv[1], xv[2]
        J, Iw = p[_J], p[_IW]
        # Drive slopes: tau = tau_u * u + tau_w * wr (+ tau_i * i) on the active branch.
        tau_u = tau_w = tau_i = 0.0
        kt, ke, r = p[_KT], p[_KE], p[_R]
        tau, _ = _motor_impl(uf, wr, xv[3] if n > 3 else 0.0, p)
        speed_cut = tau == 0.0 and (abs(wr) >= p[_WMAX])
        if prm.drive is DriveMode.CURRENT:
            lo, hi = (-p[_VMAX] - ke * wr) / r, (p[_VMAX] - ke * wr) / r
            if lo < uf < hi and abs(uf) < p[_IMAX] and not speed_cut:
                tau_u = kt
            elif not (lo < uf < hi) and abs(min(max(uf, lo), hi)) < p[_IMAX] and not speed_cut:
                tau_w = -kt * ke / r  # voltage-limited: i = (±V_max − K_e ω)/R
        elif n == 3:
            i_lin = (min(max(uf, -p[_VMAX]), p[_VMAX]) - ke * wr) / r
            if abs(uf) < p[_VMAX] and abs(i_lin) < p[_IMAX] and not speed_cut:
                tau_u, tau_w = kt / r, -kt * ke / r
            elif abs(i_lin) < p[_IMAX] and not speed_cut:
                tau_w = -kt * ke / r
        elif abs(xv[3]) < p[_IMAX] and not speed_cut:
            tau_i = kt
        wc = p[_WC]
        fb_om = p[_CB] + (p[_FB] / wc * (1.0 - math.tanh(om / wc) ** 2) if include_coulomb else 0.0)
        fw_wr = p[_CW] + (p[_FW] / wc * (1.0 - math.tanh(wr / wc) ** 2) if include_coulomb else 0.0)
        d_thdd = np.zeros(n)
        d_thdd[0] = p[_M] * math.cos(th) / J
        d_thdd[1] = -fb_om / J
        d_thdd[2] = (-tau_w + fw_wr) / J
        A = np.zeros((n, n))
        A[0, 1] = 1.0
        A[1, :] = d_thdd
        A[2, :] = -d_thdd
        A[2, 2] += (tau_w - fw_wr) / Iw
        B = np.zeros((n, 1))
        B[1, 0] = -tau_u / J
        B[2, 0] = tau_u / Iw + tau_u / J
        if n > 3:
            A[1, 3] = -tau_i / J
            A[2, 3] = tau_i / Iw + tau_i / J
            ind = p[_L]
            v = min(max(uf, -p[_VMAX]), p[_VMAX])
            rate_free = not (
                (xv[3] >= p[_IMAX] and v - r * xv[3] - ke * wr > 0)
                or (xv[3] <= -p[_IMAX] and v - r * xv[3] - ke * wr < 0)
            )
            if rate_free:
                A[3, 2] = -ke / ind
                A[3, 3] = -r / ind
                B[3, 0] = 1.0 / ind if abs(uf) < p[_VMAX] else 0.0
        return A, B

    def output_matrix(self) -> NDArray[np.float64]:
        """``C = [[1, 0, 0(, 0)]]``: the body angle is measured (by the IMUs)."""
        C = np.zeros((1, self.n_states))
        C[0, 0] = 1.0
        return C

    def equilibrium(self) -> tuple[NDArray[np.float64], float]:
        """Upright, at rest, wheel still, no input."""
        return np.zeros(self.n_states), 0.0

    def energy(self, x: ArrayLike) -> float:
        """Mechanical energy ``½ J θ̇² + ½ I_w (θ̇ + φ̇)² + M cos θ`` in J.

        Parameters
        ----------
        x : array_like, shape (n_states,)
            ``[θ (rad), θ̇ (rad/s), φ̇ (rad/s)]`` (+ ``i`` in A for a voltage drive with L > 0).

        Returns
        -------
        float
            Energy in J (potential zero at the pivot height).
        """
        xv = as_state(x, self.n_states)
        p = self.params
        return (
            0.5 * p.pivot_inertia * xv[1] ** 2
            + 0.5 * p.wheel_inertia * (xv[1] + xv[2]) ** 2
            + p.gravity_torque * math.cos(xv[0])
        )

    def angular_momentum(self, x: ArrayLike) -> float:
        """Total angular momentum about the pivot ``(J + I_w) θ̇ + I_w φ̇`` in N·m·s.

        Parameters
        ----------
        x : array_like, shape (n_states,)
            ``[θ (rad), θ̇ (rad/s), φ̇ (rad/s)]`` (+ ``i`` in A for a voltage drive with L > 0).

        Returns
        -------
        float
            Angular momentum in N·m·s.
        """
        xv = as_state(x, self.n_states)
        p = self.params
        return (p.pivot_inertia + p.wheel_inertia) * xv[1] + p.wheel_inertia * xv[2]

    def characteristic_polynomial(self) -> NDArray[np.float64]:
        """Closed-form open-loop characteristic polynomial at the top (monic, 3 states).

        Viscous friction only (see the module docstring); for a ``VOLTAGE`` drive with
        ``L = 0`` the back-EMF adds ``K_t K_e / R`` to ``c_w``.

        Returns
        -------
        ndarray, shape (4,)
            Coefficients, highest power first.
        """
        if self.n_states != 3:
            raise ParameterError("the closed-form polynomial covers the 3-state model (L = 0)")
        p = self.params
        J, Iw, M, cb = p.pivot_inertia, p.wheel_inertia, p.gravity_torque, p.pivot_viscous
        cw = p.wheel_viscous
        if p.drive is DriveMode.VOLTAGE:
            cw += p.motor.torque_constant * p.motor.k_e / p.motor.resistance
        return np.array(
            [1.0, cb / J + cw / Iw + cw / J, cb * cw / (J * Iw) - M / J, -M * cw / (J * Iw)]
        )

    def unstable_pole(self) -> float:
        """The open-loop unstable pole in 1/s, from :meth:`characteristic_polynomial`.

        Without friction it is exactly ``√(M/J)``; friction lowers it slightly.
        """
        p = self.params
        if p.pivot_viscous == 0 and p.wheel_viscous == 0 and self.params.drive is DriveMode.CURRENT:
            return math.sqrt(p.gravity_torque / p.pivot_inertia)
        roots = np.roots(self.characteristic_polynomial())
        return float(max(roots.real))
