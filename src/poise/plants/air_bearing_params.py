r"""Parameters of the air-bearing platform (:mod:`poise.plants.air_bearing`) and their checks.

:class:`AirBearingParams` holds the inertia tensor about the bearing's centre, the floating mass,
the centre-of-mass offset, the wheels, the lab field and the air film's drag, each checked on
construction (:func:`check_inertia`: symmetric, positive definite, triangle inequality; units
that cannot be right are refused with the unit named). :func:`skew` is the cross-product matrix
the linearisation is written with.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.conventions import GRAVITY
from poise.plants.base import ParameterError, check_nonnegative, check_positive, unit_field
from poise.plants.wheel_array import WheelArray

__all__ = ["AirBearingParams", "check_inertia", "skew"]

Array = NDArray[np.float64]


def skew(v: ArrayLike) -> Array:
    """The cross-product matrix ``[v×]`` with ``[v×] u = v × u``.

    Parameters
    ----------
    v : array_like, shape (3,)

    Returns
    -------
    ndarray, shape (3, 3)
    """
    x, y, z = np.asarray(v, dtype=np.float64)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _matrix3(value: ArrayLike, name: str) -> Array:
    try:
        m = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name} must be numeric; got {type(value).__name__}") from exc
    if m.shape == (3,):
        m = np.diag(m)
    if m.shape != (3, 3):
        raise ParameterError(f"{name} must have shape (3, 3) or (3,); got {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ParameterError(f"{name} holds NaN or Inf")
    return m


def _vector3(value: ArrayLike, name: str, unit: str) -> Array:
    try:
        v = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ParameterError(
            f"{name} must be numeric ({unit}); got {type(value).__name__}"
        ) from exc
    if v.shape != (3,):
        raise ParameterError(f"{name} must have shape (3,) ({unit}); got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ParameterError(f"{name} holds NaN or Inf")
    return v


def check_inertia(j: Array, name: str) -> None:
    """Raise :class:`ParameterError` unless ``j`` is a physical inertia tensor.

    Symmetric (to 1e-9 relative), positive definite, and its principal moments obey the
    triangle inequality (``I_a + I_b ≥ I_c``), which every real body does.

    Parameters
    ----------
    j : ndarray, shape (3, 3)
        The tensor in kg·m².
    name : str
        What to call it in the message (e.g. ``"AirBearingParams.inertia"``).

    Raises
    ------
    ParameterError
        Naming the first property that fails.
    """
    scale = float(np.max(np.abs(j)))
    if scale == 0.0 or not np.allclose(j, j.T, rtol=0.0, atol=1e-9 * scale):
        raise ParameterError(f"{name} must be a symmetric, non-zero 3×3 tensor (kg·m²); got {j}")
    ev = np.linalg.eigvalsh(j)
    if ev[0] <= 0.0:
        raise ParameterError(f"{name} must be positive definite (kg·m²); eigenvalues {ev}")
    if ev[0] + ev[1] < ev[2] * (1.0 - 1e-9):
        raise ParameterError(
            f"{name}'s principal moments {ev} break the triangle inequality I1 + I2 >= I3: "
            "no rigid body has them"
        )


@dataclass(frozen=True)
class AirBearingParams:
    """Parameters of an air-bearing platform (SI units).

    Attributes
    ----------
    inertia : ndarray, shape (3, 3)
        ``J`` in kg·m², about the bearing's centre, body frame, the wheels held rigid (their
        axial inertia included). A shape-(3,) value means a diagonal tensor.
    mass : float
        ``M`` in kg, everything that floats (> 0).
    com_offset : ndarray, shape (3,)
        ``r`` in m: the centre of mass from the bearing's centre, body frame. Negative z (below
        the centre) makes the platform pendulous.
    wheels : WheelArray
        The reaction wheels (geometry, inertia, limits, friction).
    lab_field : ndarray, shape (3,)
        ``B_E`` in T, the lab's magnetic field in the Earth frame (ENU). Default
        ``(0, 20e-6, -44e-6)`` (a mid-latitude northern site).
    bearing_drag : float
        ``c_b`` in N·m·s/rad, the air film's viscous drag on the body rate (≥ 0). Default 0.
    gravity : float
        ``g`` in m/s². Default :data:`poise.conventions.GRAVITY`.
    """

    inertia: Array = field(metadata={"unit": "kg·m²", "doc": "inertia tensor J about O"})
    mass: float = unit_field("kg", doc="floating mass M")
    com_offset: Array = field(metadata={"unit": "m", "doc": "centre of mass from O, body r"})
    wheels: WheelArray = field(metadata={"unit": "", "doc": "reaction wheels"})
    lab_field: Array = field(
        default_factory=lambda: np.array([0.0, 20e-6, -44e-6]),
        metadata={"unit": "T", "doc": "lab magnetic field B_E (ENU)"},
    )
    bearing_drag: float = unit_field("N·m·s/rad", 0.0, "air-film viscous drag c_b")
    gravity: float = unit_field("m/s²", GRAVITY, "gravitational acceleration g")

    def __post_init__(self) -> None:
        object.__setattr__(self, "inertia", _matrix3(self.inertia, "AirBearingParams.inertia"))
        check_inertia(self.inertia, "AirBearingParams.inertia")
        check_positive(self, "mass", "gravity")
        check_nonnegative(self, "bearing_drag")
        object.__setattr__(
            self, "com_offset", _vector3(self.com_offset, "AirBearingParams.com_offset", "m")
        )
        object.__setattr__(
            self, "lab_field", _vector3(self.lab_field, "AirBearingParams.lab_field", "T")
        )
        if not isinstance(self.wheels, WheelArray):
            raise ParameterError(
                f"AirBearingParams.wheels must be a WheelArray; got {type(self.wheels).__name__}"
            )
        if float(np.linalg.norm(self.com_offset)) > 1.0:
            raise ParameterError(
                f"AirBearingParams.com_offset {self.com_offset} m is over 1 m from the bearing's "
                "centre: an offset is in m, not mm"
            )
        if float(np.linalg.norm(self.lab_field)) > 1e-2:
            raise ParameterError(
                f"AirBearingParams.lab_field {self.lab_field} T is over 10 mT: a field is in T "
                "(the Earth's is about 50e-6 T)"
            )
        js = self.inertia - self.wheels.axes @ np.diag(self.wheels.inertias) @ self.wheels.axes.T
        if np.linalg.eigvalsh(0.5 * (js + js.T))[0] <= 0.0:
            raise ParameterError(
                "AirBearingParams: the inertia less the wheels' axial inertia J - A I_w A^T is "
                "not positive definite; J must include the wheels"
            )

    @property
    def unbalance(self) -> Array:
        """``M r`` in kg·m, body frame."""
        return self.mass * self.com_offset

    @property
    def reduced_inertia(self) -> Array:
        """``J_s = J − A I_w Aᵀ`` in kg·m², the inertia that the body's rate equation sees."""
        w = self.wheels
        return self.inertia - w.axes @ np.diag(w.inertias) @ w.axes.T
