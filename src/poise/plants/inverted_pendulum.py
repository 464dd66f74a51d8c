r"""The simple inverted pendulum (4.22–4.28): a point mass on a massless rod over a pivot.

With θ the angle from the upright position (rad), ``m`` the mass, ``l`` the pivot-to-mass
distance, ``b`` viscous pivot friction and ``τ`` an external torque about the pivot:

.. math:: m l^2 \ddot\theta = m g l \sin\theta - b\dot\theta + \tau

State ``x = [θ, θ̇]`` (rad, rad/s), input ``τ`` (N·m). Linearised about the top,
``θ̈ = (g/l) θ − b θ̇/(m l²) + τ/(m l²)`` — (4.22) for ``b = 0``, ``m l² = 1``.

**Thesis slips corrected.**

- Sec. 4.3.4 writes the nonlinear equation as ``θ̈ + (g/l) sin θ = 0``: that is the *hanging*
  pendulum (θ from the bottom). Measured from the top, gravity pushes the mass away from the
  upright: ``θ̈ − (g/l) sin θ = 0``, whose linearisation is (4.22) as printed.
- After (4.23) the eigenvalues are ``±√(g/l)``, not ``±√g / l``.
- With the plant ``θ/τ = 1/(m l² s² + b s − m g l)`` (= ``1/(s² − g/l)`` for the thesis's
  normalised plant), not ``s/(s² + l/g)`` as in (4.35).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.conventions import GRAVITY
from poise.plants.base import as_input, as_state, check_nonnegative, check_positive, unit_field

__all__ = ["InvertedPendulumParams", "InvertedPendulum"]


@dataclass(frozen=True)
class InvertedPendulumParams:
    """Parameters of the simple inverted pendulum (SI units).

    Attributes
    ----------
    mass : float
        Point mass ``m`` in kg (> 0). Default 1 kg.
    length : float
        Pivot-to-mass distance ``l`` in m (> 0). Default 1 m (with ``m = 1`` kg the input
        torque is then an angular acceleration, the thesis's normalisation).
    damping : float
        Viscous pivot friction ``b`` in N·m·s/rad (≥ 0). Default 0 (the thesis's frictionless
        first approximation).
    gravity : float
        Gravitational acceleration ``g`` in m/s² (> 0). Default :data:`poise.conventions.GRAVITY`.
    """

    mass: float = unit_field("kg", 1.0, "point mass m")
    length: float = unit_field("m", 1.0, "pivot-to-mass distance l")
    damping: float = unit_field("N·m·s/rad", 0.0, "viscous pivot friction b")
    gravity: float = unit_field("m/s²", GRAVITY, "gravitational acceleration g")

    def __post_init__(self) -> None:
        check_positive(self, "mass", "length", "gravity")
        check_nonnegative(self, "damping")

    @property
    def inertia(self) -> float:
        """Moment of inertia about the pivot ``m l²`` in kg·m²."""
        return self.mass * self.length**2

    @property
    def g_over_l(self) -> float:
        """``g/l`` in 1/s² — the square of the unstable pole (4.23)."""
        return self.gravity / self.length


class InvertedPendulum:
    """Simple inverted pendulum; state ``[θ, θ̇]`` (θ from upright), input torque in N·m.

    Parameters
    ----------
    params : InvertedPendulumParams, optional
        Physical parameters (default: ``InvertedPendulumParams()``, 1 kg at 1 m, no friction).
    """

    state_names = ("theta", "theta_dot")
    state_units = ("rad", "rad/s")
    input_name = "torque"
    input_unit = "N·m"
    n_states = 2

    def __init__(self, params: InvertedPendulumParams | None = None) -> None:
        self.params = params if params is not None else InvertedPendulumParams()

    def dynamics(self, x: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
        """``[θ̇, (m g l sin θ − b θ̇ + τ)/(m l²)]``.

        Parameters
        ----------
        x : array_like, shape (2,)
            ``[θ (rad), θ̇ (rad/s)]``, θ from the upright.
        u : float
            External torque about the pivot in N·m (positive increases θ).

        Returns
        -------
        ndarray, shape (2,)
            ``[θ̇ (rad/s), θ̈ (rad/s²)]``.
        """
        th, om = as_state(x, 2)
        tau = as_input(u)
        p = self.params
        acc = (p.mass * p.gravity * p.length * math.sin(th) - p.damping * om + tau) / p.inertia
        return np.array([om, acc])

    def linearize(
        self, x0: ArrayLike | None = None, u0: float = 0.0
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Analytic Jacobians at ``(x0, u0)`` (default: upright, (4.23)).

        Parameters
        ----------
        x0 : array_like, shape (2,), optional
            Operating state ``[θ (rad), θ̇ (rad/s)]`` (default: upright at rest).
        u0 : float, default 0
            Operating torque in N·m (checked; the dynamics are affine in it, so A and B do
            not depend on it).

        Returns
        -------
        A : ndarray, shape (2, 2)
            ``[[0, 1], [(g/l) cos θ0, −b/(m l²)]]``.
        B : ndarray, shape (2, 1)
            ``[[0], [1/(m l²)]]``.
        """
        xv = np.zeros(2) if x0 is None else as_state(x0, 2, "x0")
        as_input(u0, "u0")
        p = self.params
        A = np.array([[0.0, 1.0], [p.g_over_l * math.cos(xv[0]), -p.damping / p.inertia]])
        B = np.array([[0.0], [1.0 / p.inertia]])
        return A, B

    def output_matrix(self) -> NDArray[np.float64]:
        """``C = [[1, 0]]`` (4.23): the angle is measured."""
        return np.array([[1.0, 0.0]])

    def equilibrium(self) -> tuple[NDArray[np.float64], float]:
        """The upright: ``θ = θ̇ = 0``, no torque."""
        return np.zeros(2), 0.0

    def energy(self, x: ArrayLike) -> float:
        """``½ m l² θ̇² + m g l cos θ`` in J (zero of potential at the pivot height).

        Parameters
        ----------
        x : array_like, shape (2,)
            ``[θ (rad), θ̇ (rad/s)]``.

        Returns
        -------
        float
            Mechanical energy in J.
        """
        th, om = as_state(x, 2)
        p = self.params
        return 0.5 * p.inertia * om**2 + p.mass * p.gravity * p.length * math.cos(th)

    def transfer_function_coefficients(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(num, den)`` of ``θ/τ = 1/(m l² s² + b s − m g l)`` (corrected 4.35)."""
        p = self.params
        return np.array([1.0]), np.array([p.inertia, p.damping, -p.mass * p.gravity * p.length])

    def pd_characteristic_polynomial(self, kp: float, kd: float) -> NDArray[np.float64]:
        r"""Closed-loop characteristic polynomial under ``τ = −K_p θ − K_d θ̇`` (corrected 4.28).

        .. math:: m l^2 \lambda^2 + (b + K_d)\lambda + (K_p - m g l) = 0

        The thesis's (4.24)–(4.27) use ``τ = α θ − β θ̇``, i.e. ``α = −K_p``, ``β = K_d``;
        its (4.28) ``λ(β − λ) − g/l + α = 0`` has the wrong sign on ``g/l`` and on ``α``
        (the correct normalised form is ``λ² + βλ − g/l − α = 0``), and stability needs
        roots with *negative* real parts (``K_d > −b`` and ``K_p > m g l``), not positive.

        Parameters
        ----------
        kp : float
            Proportional gain ``K_p`` in N·m/rad.
        kd : float
            Derivative gain ``K_d`` in N·m·s/rad.

        Returns
        -------
        ndarray, shape (3,)
            Coefficients, highest power first.
        """
        p = self.params
        return np.array([p.inertia, p.damping + kd, kp - p.mass * p.gravity * p.length])
