r"""The Earth's magnetic field as a reference vector, and the measured dip angle (thesis 3.6).

The field at a place is given by its strength :math:`B`, its inclination (dip)
:math:`\gamma` — the angle below the horizontal, positive when the field points down (northern
hemisphere) — and its declination :math:`\delta` — the azimuth of magnetic north from true
north, positive east. In ENU

.. math::

    m_E = B\,(\cos\gamma \sin\delta,\ \cos\gamma \cos\delta,\ -\sin\gamma)^T

and in general :math:`m_E = B(\cos\gamma(\cos\delta\,\hat n + \sin\delta\,\hat e) -
\sin\gamma\,\hat u)` with the frame's north, east and up unit vectors. The thesis's (3.6),
:math:`(B\cos\gamma, 0, -B\sin\gamma)`, is this with :math:`\delta = 0` in a frame whose x axis
points north and z axis up (NWU).

The inclination does not enter the heading (only the horizontal part of the field does); it
serves as a disturbance check: :func:`dip_angle` measures it from one accelerometer and one
magnetometer sample, and a local disturbance (iron, motor currents) shows up as a difference
from the expected value.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._validate import as_batch
from poise.errors import InputShapeError, NonFiniteInputError
from poise.measure._common import check_frame, check_nonzero, per_sample, row_norms
from poise.rotation.frames import Frame

__all__ = ["magnetic_reference", "dip_angle", "dip_angle_error"]

Array = NDArray[np.float64]


def magnetic_reference(
    inclination: ArrayLike,
    declination: ArrayLike = 0.0,
    strength: ArrayLike = 1.0,
    *,
    frame: Frame = Frame.ENU,
) -> Array:
    r"""Earth-frame magnetic field vector from inclination, declination and strength.

    Parameters
    ----------
    inclination : float or array_like, shape (N,)
        Dip angle :math:`\gamma` in rad, positive when the field points below the horizontal.
    declination : float or array_like, shape (N,), default 0.0
        Declination :math:`\delta` in rad, positive when magnetic north is east of true north.
    strength : float or array_like, shape (N,), default 1.0
        Field strength :math:`B` (any unit, e.g. T or µT; the output has the same unit).
    frame : Frame, default Frame.ENU
        Earth frame of the output.

    Returns
    -------
    ndarray, shape (3,) or (N, 3)
        :math:`m_E`; ENU: :math:`B(\cos\gamma\sin\delta, \cos\gamma\cos\delta, -\sin\gamma)`
        (thesis 3.6 generalised to any declination and frame). One vector when all inputs are
        scalars.
    """
    frame = check_frame(frame)
    try:
        inc, dec, bs = np.broadcast_arrays(
            np.asarray(inclination, dtype=np.float64),
            np.asarray(declination, dtype=np.float64),
            np.asarray(strength, dtype=np.float64),
        )
    except ValueError as exc:
        raise InputShapeError(
            "inclination, declination and strength must be scalars or arrays of one shape (N,)"
        ) from exc
    if inc.ndim > 1:
        raise InputShapeError(f"inclination etc. must be scalars or (N,) arrays; got {inc.shape}")
    for name, a in (("inclination", inc), ("declination", dec), ("strength", bs)):
        if not np.all(np.isfinite(a)):
            raise NonFiniteInputError(f"{name} holds NaN or Inf")
    horiz = bs * np.cos(inc)
    out = (
        np.multiply.outer(horiz * np.cos(dec), frame.north)
        + np.multiply.outer(horiz * np.sin(dec), frame.east)
        - np.multiply.outer(bs * np.sin(inc), frame.up)
    )
    return np.ascontiguousarray(out)


def dip_angle(acc: ArrayLike, mag: ArrayLike) -> Array | float:
    r"""Measured dip (inclination) of the magnetic field, from accelerometer + magnetometer.

    :math:`\gamma_{meas} = \operatorname{atan2}(-m\cdot\hat u, |m \times \hat u|)` with
    :math:`\hat u = f/|f|` the up direction in the body frame. It does not depend on the
    orientation or on the Earth frame, so it checks the magnetometer against the expected
    inclination (see :func:`dip_angle_error`) without knowing the attitude.

    Parameters
    ----------
    acc : array_like, shape (3,) or (N, 3)
        Accelerometer samples (specific force, any unit), body frame, taken at rest.
    mag : array_like, shape (3,) or (N, 3)
        Magnetometer samples (any unit), same body frame.

    Returns
    -------
    float or ndarray, shape (N,)
        Dip angle in rad, in ``[-π/2, π/2]``, positive when the field points below the
        horizontal.

    Raises
    ------
    DegenerateInputError
        A zero-norm ``acc`` or ``mag`` sample.
    """
    a, single_a = as_batch(acc, "acc", (3,))
    m, single_m = as_batch(mag, "mag", (3,))
    if a.shape != m.shape:
        raise InputShapeError(f"acc and mag must have the same shape; got {a.shape}, {m.shape}")
    na = check_nonzero(a, "acc", "the vertical (dip angle)")
    check_nonzero(m, "mag", "the field direction (dip angle)")
    up_b = a / na[:, None]
    vertical = np.einsum("ij,ij->i", m, up_b)
    horizontal = row_norms(np.cross(m, up_b))
    out = np.arctan2(-vertical, horizontal)
    return float(out[0]) if single_a else out


def dip_angle_error(acc: ArrayLike, mag: ArrayLike, inclination: ArrayLike) -> Array | float:
    """Measured minus expected dip angle (rad): a magnetic-disturbance indicator.

    Parameters
    ----------
    acc, mag : array_like, shape (3,) or (N, 3)
        As in :func:`dip_angle`.
    inclination : float or array_like, shape (N,)
        Expected inclination in rad (positive down), e.g. from
        :func:`poise.measure.geomagnetic_field`.

    Returns
    -------
    float or ndarray, shape (N,)
        ``dip_angle(acc, mag) - inclination`` in rad; near zero for an undisturbed field.
    """
    d = dip_angle(acc, mag)
    if isinstance(d, float):
        inc = np.asarray(inclination, dtype=np.float64)
        if inc.shape != ():
            raise InputShapeError(f"inclination must be a scalar for one sample; got {inc.shape}")
        if not np.isfinite(inc):
            raise NonFiniteInputError("inclination holds NaN or Inf")
        return d - float(inc)
    return d - per_sample(inclination, len(d), "inclination")
