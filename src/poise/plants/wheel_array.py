r"""Reaction-wheel arrays: geometry (orthogonal, pyramid, 3 + 1 skew), wheel and drive limits.

A wheel array is ``n`` identical or different wheels with spin axes ``a_i`` (the columns of the
``3 × n`` matrix ``A``, body frame). A wheel whose motor applies torque ``τ_m,i`` to it pushes
the body with ``−a_i τ_m,i``; a body torque ``τ_b`` is therefore made by wheel torques
``τ_m = −A⁺ τ_b`` with the Moore–Penrose inverse ``A⁺ = Aᵀ(AAᵀ)⁻¹`` (the minimum-norm
solution; :meth:`WheelArray.distribute`). With four wheels the null space of ``A`` holds the
wheel-speed combination that leaves the body alone (used for speed biasing).

The drive of each wheel limits its torque, its current (``τ = k_t i``, ``|i| ≤ i_max``), the
current that the supply voltage can push against the back-EMF (``|v − k_t Ω| / R``), and its
speed (torque that would speed the wheel beyond ``Ω_max`` is cut): see
:func:`poise.plants._rigid_body_kernels.wheel_torque_impl`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.plants.base import ParameterError, check_nonnegative, check_positive, unit_field

__all__ = ["WheelSpec", "WheelArray"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class WheelSpec:
    """One reaction wheel and its drive (SI units).

    Attributes
    ----------
    inertia : float
        ``I_w`` in kg·m², about the spin axis, rotor included (> 0).
    torque_limit : float
        Largest motor torque in N·m (> 0).
    speed_limit : float
        ``Ω_max`` in rad/s relative to the body (> 0).
    torque_constant : float
        ``k_t`` in N·m/A (≥ 0). 0 switches the current and voltage limits off. Default 0.
    current_limit : float
        ``i_max`` in A (> 0). Default 1 A.
    resistance : float
        Winding resistance in Ω (> 0). Default 1 Ω.
    voltage : float
        Supply voltage in V (> 0). Default 12 V.
    viscous : float
        Bearing viscous friction in N·m·s/rad (≥ 0). Default 0.
    coulomb : float
        Bearing Coulomb friction in N·m (≥ 0), smoothed as ``F tanh(Ω / ω_c)``. Default 0.
    coulomb_speed : float
        ``ω_c`` in rad/s (> 0). Default 0.5 rad/s.
    """

    inertia: float = unit_field("kg·m²", doc="axial inertia I_w")
    torque_limit: float = unit_field("N·m", doc="motor torque limit")
    speed_limit: float = unit_field("rad/s", doc="speed limit Ω_max")
    torque_constant: float = unit_field("N·m/A", 0.0, "motor constant k_t (0: no current limit)")
    current_limit: float = unit_field("A", 1.0, "current limit")
    resistance: float = unit_field("Ω", 1.0, "winding resistance")
    voltage: float = unit_field("V", 12.0, "supply voltage")
    viscous: float = unit_field("N·m·s/rad", 0.0, "viscous friction")
    coulomb: float = unit_field("N·m", 0.0, "Coulomb friction")
    coulomb_speed: float = unit_field("rad/s", 0.5, "Coulomb smoothing speed ω_c")

    def __post_init__(self) -> None:
        check_positive(
            self,
            "inertia",
            "torque_limit",
            "speed_limit",
            "current_limit",
            "resistance",
            "voltage",
            "coulomb_speed",
        )
        check_nonnegative(self, "torque_constant", "viscous", "coulomb")
        if self.inertia > 10.0:
            raise ParameterError(
                f"WheelSpec.inertia {self.inertia} kg·m² is not a reaction wheel (unit kg·m²)"
            )

    @property
    def momentum_limit(self) -> float:
        """``I_w Ω_max`` in N·m·s."""
        return self.inertia * self.speed_limit


def _unit_columns(axes: ArrayLike) -> Array:
    try:
        a = np.array(axes, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"wheel axes must be numeric; got {type(axes).__name__}") from exc
    if a.ndim != 2 or a.shape[0] != 3 or a.shape[1] < 1:
        raise ParameterError(f"wheel axes must have shape (3, n) with n >= 1; got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ParameterError("wheel axes hold NaN or Inf")
    norms = np.linalg.norm(a, axis=0)
    if np.any(norms < 1e-12):
        raise ParameterError("a wheel axis is the zero vector")
    return a / norms


@dataclass(frozen=True, init=False)
class WheelArray:
    """``n`` reaction wheels with spin axes ``A`` (3, n) and one :class:`WheelSpec` each.

    Parameters
    ----------
    axes : array_like, shape (3, n)
        Spin axes (body frame; normalised here).
    specs : WheelSpec or sequence of WheelSpec
        One spec for all wheels, or one per wheel.
    """

    axes: Array
    specs: tuple[WheelSpec, ...]

    def __init__(self, axes: ArrayLike, specs: WheelSpec | tuple[WheelSpec, ...] | list) -> None:
        a = _unit_columns(axes)
        n = a.shape[1]
        if isinstance(specs, WheelSpec):
            sp = (specs,) * n
        else:
            sp = tuple(specs)
            if len(sp) != n or not all(isinstance(s, WheelSpec) for s in sp):
                raise ParameterError(f"specs must be one WheelSpec or {n} of them; got {specs!r}")
        object.__setattr__(self, "axes", a)
        object.__setattr__(self, "specs", sp)

    # ------------------------------------------------------------ geometries

    @classmethod
    def orthogonal(cls, spec: WheelSpec) -> WheelArray:
        """Three wheels on the body axes x, y, z.

        Parameters
        ----------
        spec : WheelSpec
            The wheel and drive used for all three wheels.

        Returns
        -------
        WheelArray
            ``A`` the 3 × 3 identity.
        """
        return cls(np.eye(3), spec)

    @classmethod
    def pyramid(
        cls, spec: WheelSpec, elevation: float = math.atan(1.0 / math.sqrt(2.0))
    ) -> WheelArray:
        """Four wheels in a pyramid about +z, each axis ``elevation`` rad above the xy plane.

        The default ``atan(1/√2) ≈ 35.26°`` gives equal momentum capacity on every body axis.
        Azimuths 45°, 135°, 225°, 315°.

        Parameters
        ----------
        spec : WheelSpec
            The wheel and drive used for all four wheels.
        elevation : float
            Angle of each spin axis above the body's xy plane in rad, in (0, π/2). Default
            ``atan(1/√2) ≈ 0.6155`` rad (35.26°).

        Returns
        -------
        WheelArray
            Four wheels, ``A`` of shape (3, 4).

        Raises
        ------
        ParameterError
            ``elevation`` outside (0, π/2).
        """
        if not (0.0 < elevation < math.pi / 2):
            raise ParameterError(f"pyramid elevation must be in (0, π/2) rad; got {elevation!r}")
        az = np.deg2rad([45.0, 135.0, 225.0, 315.0])
        ce, se = math.cos(elevation), math.sin(elevation)
        return cls(np.vstack([ce * np.cos(az), ce * np.sin(az), np.full(4, se)]), spec)

    @classmethod
    def skew_3p1(cls, spec: WheelSpec) -> WheelArray:
        """Three orthogonal wheels plus a fourth along ``(1, 1, 1)/√3`` (NASA standard).

        Parameters
        ----------
        spec : WheelSpec
            The wheel and drive used for all four wheels.

        Returns
        -------
        WheelArray
            Four wheels, ``A = [I₃, (1, 1, 1)ᵀ/√3]`` of shape (3, 4).
        """
        return cls(np.hstack([np.eye(3), np.ones((3, 1)) / math.sqrt(3.0)]), spec)

    # ------------------------------------------------------------ properties

    @property
    def n(self) -> int:
        """Number of wheels."""
        return int(self.axes.shape[1])

    @property
    def inertias(self) -> Array:
        """Axial inertias ``I_w`` in kg·m², shape (n,)."""
        return np.array([s.inertia for s in self.specs])

    @property
    def viscous(self) -> Array:
        """Viscous friction in N·m·s/rad, shape (n,)."""
        return np.array([s.viscous for s in self.specs])

    @property
    def coulomb(self) -> Array:
        """Coulomb friction in N·m, shape (n,)."""
        return np.array([s.coulomb for s in self.specs])

    @property
    def coulomb_speed(self) -> Array:
        """Coulomb smoothing speeds in rad/s, shape (n,)."""
        return np.array([s.coulomb_speed for s in self.specs])

    @property
    def torque_limits(self) -> Array:
        """Motor torque limits in N·m, shape (n,)."""
        return np.array([s.torque_limit for s in self.specs])

    @property
    def speed_limits(self) -> Array:
        """Speed limits in rad/s, shape (n,)."""
        return np.array([s.speed_limit for s in self.specs])

    @property
    def momentum_limits(self) -> Array:
        """``I_w Ω_max`` per wheel in N·m·s, shape (n,)."""
        return self.inertias * self.speed_limits

    @property
    def full_rank(self) -> bool:
        """True when the wheels can make a torque about every body axis (rank ``A`` = 3)."""
        return bool(np.linalg.matrix_rank(self.axes) == 3)

    def kernel_rows(self) -> Array:
        """Rows ``I_w, c_w, F_w, ω_c``, shape (4, n), for the plant kernels."""
        return np.vstack([self.inertias, self.viscous, self.coulomb, self.coulomb_speed])

    def limit_rows(self) -> Array:
        """Rows torque limit, speed limit, ``k_t``, ``i_max``, ``R``, ``V``, shape (6, n)."""
        s = self.specs
        return np.array(
            [
                [w.torque_limit for w in s],
                [w.speed_limit for w in s],
                [w.torque_constant for w in s],
                [w.current_limit for w in s],
                [w.resistance for w in s],
                [w.voltage for w in s],
            ]
        )

    # ------------------------------------------------------------ allocation

    def distribute(self, body_torque: ArrayLike) -> Array:
        """Wheel motor torques (N·m, shape (n,)) that push the body with ``body_torque``.

        The minimum-norm solution ``τ_m = −A⁺ τ_b``; limits are not applied here.

        Parameters
        ----------
        body_torque : array_like, shape (3,)
            The wanted torque on the body ``τ_b`` in N·m, body frame.

        Returns
        -------
        ndarray, shape (n,)
            Wheel motor torques ``τ_m`` in N·m (the reaction on the body is ``−A τ_m``).

        Raises
        ------
        ParameterError
            The array cannot make a torque about every axis (rank ``A`` < 3), or
            ``body_torque`` is not of shape (3,).
        """
        if not self.full_rank:
            raise ParameterError(
                f"these {self.n} wheel axes span fewer than 3 directions: "
                "no torque about every axis"
            )
        tb = np.asarray(body_torque, dtype=np.float64)
        if tb.shape != (3,):
            raise ParameterError(f"body_torque must have shape (3,) in N·m; got {tb.shape}")
        return -np.linalg.pinv(self.axes) @ tb

    def null_space(self) -> Array:
        """An orthonormal basis of the wheel-speed combinations that exert no body torque.

        Returns
        -------
        ndarray, shape (n, n - 3)
        """
        _, s, vt = np.linalg.svd(self.axes)
        rank = int(np.sum(s > 1e-12 * s[0]))
        return vt[rank:].T

    def torque_envelope(self, direction: ArrayLike) -> float:
        """The largest body torque (N·m) along the unit ``direction`` within every wheel's limit.

        Found by linear programming over the wheel torques (scipy ``linprog``), so redundant
        arrays use all their wheels.

        Parameters
        ----------
        direction : array_like, shape (3,)
            Direction in the body frame (finite, non-zero; normalised here, so only its
            direction matters).

        Returns
        -------
        float
            The largest torque magnitude in N·m along ``direction`` with every wheel within
            its torque limit (0 when the wheels cannot make a torque along it).

        Raises
        ------
        ParameterError
            ``direction`` is not a finite non-zero 3-vector.
        """
        return _envelope(self.axes, self.torque_limits, direction)

    def momentum_envelope(self, direction: ArrayLike) -> float:
        """The largest body momentum (N·m·s) along ``direction`` within every wheel's limit.

        The same linear programme as :meth:`torque_envelope` with the momentum limits
        ``I_w Ω_max`` in place of the torque limits.

        Parameters
        ----------
        direction : array_like, shape (3,)
            Direction in the body frame (finite, non-zero; normalised here, so only its
            direction matters).

        Returns
        -------
        float
            The largest wheel momentum magnitude in N·m·s along ``direction`` with every wheel
            within its speed limit (0 when the wheels cannot store momentum along it).

        Raises
        ------
        ParameterError
            ``direction`` is not a finite non-zero 3-vector.
        """
        return _envelope(self.axes, self.momentum_limits, direction)


def _envelope(axes: Array, limits: Array, direction: ArrayLike) -> float:
    from scipy.optimize import linprog

    d = np.asarray(direction, dtype=np.float64)
    if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0.0:
        raise ParameterError(f"direction must be a finite non-zero 3-vector; got {direction!r}")
    d = d / np.linalg.norm(d)
    n = axes.shape[1]
    # maximise s subject to A u = s d, |u_i| <= limit_i ; variables [u (n), s]
    c = np.zeros(n + 1)
    c[-1] = -1.0
    a_eq = np.hstack([axes, -d[:, None]])
    bounds = [(-lim, lim) for lim in limits] + [(0.0, None)]
    res = linprog(c, A_eq=a_eq, b_eq=np.zeros(3), bounds=bounds, method="highs")
    if not res.success:
        return 0.0
    return float(res.x[-1])
