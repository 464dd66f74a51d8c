r"""Magnetorquers: three body-axis coils whose dipole feels the lab's magnetic field.

Three coils (one per body axis) make a dipole ``m`` (A·m²) limited per axis to
``|m_i| ≤ m_max,i``. In the lab field ``B_B = Rᵀ(q) B_E`` (T, body frame) it feels

.. math::

    \tau = m \times B_B \quad (\text{N·m}),

never along ``B_B``: a magnetorquer can only make torque perpendicular to the field, which is
why momentum dumping by magnetorquers takes several field geometries (or a slow rotation).
:class:`AirBearingPlatform <poise.plants.air_bearing.AirBearingPlatform>` takes the dipole as
its ``dipole`` input and applies ``m × B_B`` itself; :meth:`Magnetorquers.saturate` gives the
dipole the coils can make: per axis (clip each axis) or, by default, direction-preserving
(scale the whole vector so the largest axis sits at its limit; the torque keeps its direction).

Kernels (``saturate_dipole_impl``, ``magnetic_torque_impl``) in
:mod:`poise.plants._actuator_kernels` do the same inside compiled loops.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.errors import ParameterError
from poise.plants._actuator_kernels import (
    SAT_DIRECTION,
    SAT_PER_AXIS,
    magnetic_torque_impl,
    saturate_dipole_impl,
)
from poise.plants._checks import param_array as _param_array
from poise.plants._checks import vec as _vec

__all__ = ["Magnetorquers", "cubesat_magnetorquers"]

Array = NDArray[np.float64]


@dataclass(frozen=True, init=False, eq=False)
class Magnetorquers:
    """Three magnetorquer coils along the body axes.

    Parameters
    ----------
    max_dipole : array_like, shape (3,) or float
        Largest dipole per body axis in A·m² (> 0; a float means the same on every axis).
    preserve_direction : bool
        The default saturation: True scales the whole dipole (direction kept), False clips
        each axis. Default True.

    Attributes
    ----------
    max_dipole : ndarray, shape (3,)
        A·m².
    preserve_direction : bool
    """

    max_dipole: Array
    preserve_direction: bool

    def __init__(self, max_dipole: ArrayLike, preserve_direction: bool = True) -> None:
        m = _param_array(max_dipole, "Magnetorquers.max_dipole", "A·m²")
        if m.shape == ():
            m = np.full(3, float(m))
        if m.shape != (3,):
            raise ParameterError(
                f"Magnetorquers.max_dipole must have shape (3,) or be a float (A·m²); got {m.shape}"
            )
        if np.any(m <= 0.0):
            raise ParameterError(f"Magnetorquers.max_dipole must be > 0 A·m² per axis; got {m}")
        if np.any(m > 1e3):
            raise ParameterError(
                f"Magnetorquers.max_dipole {m} A·m² is beyond any torquer of a lab platform "
                "(a CubeSat's is about 0.2 A·m²): the unit is A·m²"
            )
        object.__setattr__(self, "max_dipole", np.ascontiguousarray(m))
        object.__setattr__(self, "preserve_direction", bool(preserve_direction))

    def saturate(self, dipole: ArrayLike, preserve_direction: bool | None = None) -> Array:
        """The dipole the coils make for a commanded ``dipole`` (A·m², shape (3,)).

        Parameters
        ----------
        dipole : array_like, shape (3,)
            Commanded dipole in A·m², body frame.
        preserve_direction : bool, optional
            Override :attr:`preserve_direction` for this call.

        Returns
        -------
        ndarray, shape (3,)
            ``|m_i| ≤ m_max,i`` on every axis.
        """
        d = _vec(dipole, (3,), "dipole", "A·m²")
        keep = self.preserve_direction if preserve_direction is None else preserve_direction
        out = np.empty(3)
        saturate_dipole_impl(d, self.max_dipole, SAT_DIRECTION if keep else SAT_PER_AXIS, out)
        return out

    @property
    def saturation_mode(self) -> int:
        """The mode flag of ``_actuator_kernels.saturate_dipole_impl`` (1 keeps the direction)."""
        return SAT_DIRECTION if self.preserve_direction else SAT_PER_AXIS

    def torque(self, dipole: ArrayLike, field_body: ArrayLike, saturate: bool = True) -> Array:
        """``τ = m × B_B`` in N·m for a dipole (A·m²) in the body-frame field ``B_B`` (T).

        Parameters
        ----------
        dipole : array_like, shape (3,)
            Commanded dipole (A·m²).
        field_body : array_like, shape (3,)
            The magnetic field in the body frame (T); ``Rᵀ(q) B_E``.
        saturate : bool
            Apply :meth:`saturate` first. Default True.
        """
        m = self.saturate(dipole) if saturate else _vec(dipole, (3,), "dipole", "A·m²")
        b = _vec(field_body, (3,), "field_body", "T")
        out = np.empty(3)
        magnetic_torque_impl(m, b, out)
        return out

    @staticmethod
    def dipole_for_torque(torque: ArrayLike, field_body: ArrayLike) -> Array:
        r"""The smallest dipole whose torque is the part of ``torque`` normal to the field.

        ``m = B × τ / ‖B‖²`` (A·m²) gives ``m × B = τ − (τ·B̂) B̂``: the component along the
        field cannot be made. The field must be non-zero. No saturation is applied (see
        :meth:`saturate`).

        Parameters
        ----------
        torque : array_like, shape (3,)
            The wanted torque ``τ`` in N·m, body frame.
        field_body : array_like, shape (3,)
            The magnetic field ``B_B`` in T, body frame (``Rᵀ(q) B_E``; non-zero).

        Returns
        -------
        ndarray, shape (3,)
            The dipole ``m`` in A·m², body frame, perpendicular to the field.

        Raises
        ------
        ParameterError
            ``field_body`` is zero.
        """
        t = _vec(torque, (3,), "torque", "N·m")
        b = _vec(field_body, (3,), "field_body", "T")
        b2 = float(b @ b)
        if b2 == 0.0:
            raise ParameterError("field_body is zero: a magnetorquer needs a field")
        return np.cross(b, t) / b2


def cubesat_magnetorquers() -> Magnetorquers:
    """CubeSat-class torquer rods/coils: 0.2 A·m² on every axis, direction-preserving.

    0.2 A·m² is the usual class of a 1U–3U CubeSat torquer (air-core coils or small rods,
    ~0.2–0.4 W). In the lab field ``(0, 20, −44) µT`` (about 48 µT) the largest torque is about
    ``0.2 · 48e-6 ≈ 1e-5 N·m`` — a hundredth of a wheel's, enough to dump momentum over minutes.
    """
    return Magnetorquers(np.full(3, 0.2))
