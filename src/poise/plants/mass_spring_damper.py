r"""The mass–spring–damper, the thesis's example of an LTI system (4.1–4.2, 4.30–4.31).

.. math:: m \ddot y + b \dot y + k y + k_3 y^3 = u

with state ``x = [y, ẏ]`` (m, m/s) and input force ``u`` (N). The cubic spring ``k_3`` (default
0) makes the plant nonlinear so that :meth:`MassSpringDamper.linearize` has something to do;
with ``k_3 = 0`` it is the linear plant of the thesis. Dividing by ``m`` gives the canonical
form (4.30) ``ÿ + 2ζω_n ẏ + ω_n² y = u/m`` with ``ω_n = √(k/m)`` and ``ζ = b / (2√(k m))``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.plants.base import (
    ParameterError,
    as_input,
    as_state,
    check_nonnegative,
    check_positive,
    unit_field,
)

__all__ = ["MassSpringDamperParams", "MassSpringDamper"]


@dataclass(frozen=True)
class MassSpringDamperParams:
    """Parameters of the mass–spring–damper (SI units).

    Attributes
    ----------
    mass : float
        Mass ``m`` in kg (> 0). Default 1 kg.
    damping : float
        Viscous damping ``b`` in N·s/m (≥ 0). Default 2 N·s/m.
    stiffness : float
        Linear spring constant ``k`` in N/m (> 0). Default 101 N/m, so that with the defaults
        the damped frequency is ω' = 10 rad/s (the thesis does not give its values; these
        make its input ``sin(10 t)`` on ``[0, π/ω']`` exactly one half-wave).
    cubic_stiffness : float
        Cubic spring constant ``k_3`` in N/m³ (any sign; default 0, the linear plant).
    """

    mass: float = unit_field("kg", 1.0, "mass m")
    damping: float = unit_field("N·s/m", 2.0, "viscous damping b")
    stiffness: float = unit_field("N/m", 101.0, "spring constant k")
    cubic_stiffness: float = unit_field("N/m³", 0.0, "cubic spring constant k3")

    def __post_init__(self) -> None:
        check_positive(self, "mass", "stiffness")
        check_nonnegative(self, "damping")
        if not math.isfinite(self.cubic_stiffness):
            raise ParameterError(
                f"MassSpringDamperParams.cubic_stiffness must be finite; got "
                f"{self.cubic_stiffness!r}"
            )

    @classmethod
    def from_canonical(
        cls, zeta: float, omega_n: float, mass: float = 1.0
    ) -> MassSpringDamperParams:
        """Parameters from the canonical form (4.30): damping ratio ζ and natural frequency ω_n.

        Parameters
        ----------
        zeta : float
            Damping ratio ζ (≥ 0, dimensionless).
        omega_n : float
            Undamped natural frequency ω_n in rad/s (> 0).
        mass : float, default 1
            Mass in kg; (4.30) is the ``m = 1`` case.
        """
        if not (math.isfinite(zeta) and zeta >= 0):
            raise ParameterError(f"zeta must be finite and >= 0; got {zeta!r}")
        if not (math.isfinite(omega_n) and omega_n > 0):
            raise ParameterError(f"omega_n must be finite and > 0 (rad/s); got {omega_n!r}")
        return cls(mass=mass, damping=2.0 * zeta * omega_n * mass, stiffness=omega_n**2 * mass)

    @property
    def natural_frequency(self) -> float:
        """ω_n = √(k/m) in rad/s."""
        return math.sqrt(self.stiffness / self.mass)

    @property
    def damping_ratio(self) -> float:
        """ζ = b / (2 √(k m)) (dimensionless)."""
        return self.damping / (2.0 * math.sqrt(self.stiffness * self.mass))

    @property
    def damped_frequency(self) -> float:
        """ω' = √(k/m − (b/2m)²) in rad/s (4.2); raises for a non-underdamped plant."""
        disc = self.stiffness / self.mass - (self.damping / (2.0 * self.mass)) ** 2
        if disc <= 0:
            raise ParameterError(
                f"the plant is not underdamped (ζ = {self.damping_ratio:.3g} >= 1): "
                "the damped frequency ω' of (4.2) does not exist"
            )
        return math.sqrt(disc)


class MassSpringDamper:
    """The mass–spring–damper plant (4.30); state ``[y, ẏ]``, input force ``u`` in N.

    Parameters
    ----------
    params : MassSpringDamperParams, optional
        Physical parameters (default: ``MassSpringDamperParams()``).
    """

    state_names = ("y", "y_dot")
    state_units = ("m", "m/s")
    input_name = "force"
    input_unit = "N"
    n_states = 2

    def __init__(self, params: MassSpringDamperParams | None = None) -> None:
        self.params = params if params is not None else MassSpringDamperParams()

    def dynamics(self, x: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
        """State derivative ``[ẏ, (u − b ẏ − k y − k_3 y³)/m]``.

        Parameters
        ----------
        x : array_like, shape (2,)
            ``[y (m), ẏ (m/s)]``.
        u : float
            Applied force in N.

        Returns
        -------
        ndarray, shape (2,)
            ``[ẏ (m/s), ÿ (m/s²)]``.
        """
        xv = as_state(x, 2)
        uf = as_input(u)
        p = self.params
        y, v = xv
        acc = (uf - p.damping * v - p.stiffness * y - p.cubic_stiffness * y**3) / p.mass
        return np.array([v, acc])

    def linearize(
        self, x0: ArrayLike | None = None, u0: float = 0.0
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Analytic Jacobians at ``(x0, u0)`` (default the rest state).

        Parameters
        ----------
        x0 : array_like, shape (2,), optional
            Operating state ``[y (m), ẏ (m/s)]`` (default: rest at ``y = 0``).
        u0 : float, default 0
            Operating force in N (checked; the dynamics are affine in it, so A and B do not
            depend on it).

        Returns
        -------
        A : ndarray, shape (2, 2)
            ``[[0, 1], [−(k + 3 k_3 y0²)/m, −b/m]]``.
        B : ndarray, shape (2, 1)
            ``[[0], [1/m]]``.
        """
        xv = np.zeros(2) if x0 is None else as_state(x0, 2, "x0")
        as_input(u0, "u0")
        p = self.params
        k_eff = p.stiffness + 3.0 * p.cubic_stiffness * xv[0] ** 2
        A = np.array([[0.0, 1.0], [-k_eff / p.mass, -p.damping / p.mass]])
        B = np.array([[0.0], [1.0 / p.mass]])
        return A, B

    def output_matrix(self) -> NDArray[np.float64]:
        """``C = [[1, 0]]``: the position is measured."""
        return np.array([[1.0, 0.0]])

    def equilibrium(self) -> tuple[NDArray[np.float64], float]:
        """Rest at ``y = 0`` with no force."""
        return np.zeros(2), 0.0

    def energy(self, x: ArrayLike) -> float:
        """Mechanical energy ``½ m ẏ² + ½ k y² + ¼ k_3 y⁴`` in J.

        Parameters
        ----------
        x : array_like, shape (2,)
            ``[y (m), ẏ (m/s)]``.

        Returns
        -------
        float
            Energy in J.
        """
        y, v = as_state(x, 2)
        p = self.params
        return 0.5 * p.mass * v**2 + 0.5 * p.stiffness * y**2 + 0.25 * p.cubic_stiffness * y**4

    def impulse_response(self, t: ArrayLike, impulse: float = 1.0) -> NDArray[np.float64]:
        r"""Closed-form response ``h(t)`` to a force impulse ``c δ(t)`` from rest (4.2).

        .. math:: h(t) = \frac{c}{m\,\omega'} e^{-\frac{b}{2m}t} \sin(\omega' t), \quad t \ge 0

        **Thesis slip corrected:** (4.2) omits the amplitude ``c/(m ω')``. The impulse sets
        ``m ẏ(0⁺) = c`` (as the thesis says), and ``d/dt[e^{-bt/2m} sin ω't]`` at 0 is ``ω'``,
        so the amplitude must be ``c/(m ω')`` for the initial momentum to be ``c``.
        Only the linear (``k_3 = 0``) underdamped plant has this form.

        Parameters
        ----------
        t : array_like
            Times in s; the response is 0 for ``t < 0``.
        impulse : float, default 1
            Impulse strength ``c`` in N·s.

        Returns
        -------
        ndarray, same shape as ``t``
            Position in m.
        """
        p = self.params
        if p.cubic_stiffness != 0.0:
            raise ParameterError("the closed-form impulse response needs cubic_stiffness = 0")
        wd = p.damped_frequency
        tt = np.asarray(t, dtype=np.float64)
        h = impulse / (p.mass * wd) * np.exp(-p.damping / (2 * p.mass) * tt) * np.sin(wd * tt)
        return np.where(tt >= 0.0, h, 0.0)

    def transfer_function_coefficients(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(num, den)`` of ``Y/U = 1 / (m s² + b s + k)`` (4.31 scaled by ``1/m``)."""
        p = self.params
        return np.array([1.0]), np.array([p.mass, p.damping, p.stiffness])
