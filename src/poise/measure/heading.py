r"""Tilt-compensated yaw and compass heading from the magnetometer (thesis 3.1.2, eqs 3.6–3.10).

Two angles, both in rad:

``yaw`` :math:`\psi`
    The first Z-Y-X Euler angle of the body → Earth orientation in the chosen frame,
    :math:`R = R_z(\psi) R_y(\theta) R_x(\phi)`, so that ``[yaw, pitch, roll]`` rebuild the
    orientation. In ENU, yaw = 0 means the body x axis points East and yaw grows
    counter-clockwise seen from above; in NWU yaw = 0 is North, counter-clockwise; in NED
    yaw = 0 is North, clockwise. Range ``(-π, π]``.
``heading``
    Compass azimuth of the body x axis (its horizontal projection) from **true** north,
    clockwise seen from above, in ``[0, 2π)``. It does not depend on the Earth frame.
    :func:`heading_from_yaw` / :func:`yaw_from_heading` convert:
    ENU ``heading = π/2 − yaw``, NED ``heading = yaw``, NWU ``heading = −yaw`` (mod 2π).

Derivation. With :math:`m_B = R^T m_E`, de-rotating by roll and pitch gives the field in the
yaw-only ("levelled") frame, :math:`h = R_y(\theta) R_x(\phi) m_B = R_z(\psi)^T m_E` (3.8):

.. math::

    h = \begin{pmatrix} c\theta\, m_x + s\theta s\phi\, m_y + s\theta c\phi\, m_z \\
                        c\phi\, m_y - s\phi\, m_z \\
                        -s\theta\, m_x + c\theta s\phi\, m_y + c\theta c\phi\, m_z \end{pmatrix}

:math:`R_z(\psi)^T` turns the horizontal part of :math:`m_E` by :math:`-\psi`, so
:math:`\psi = \alpha - \operatorname{atan2}(h_y, h_x)` with :math:`\alpha` the angle of
horizontal magnetic north from the frame's x axis about its z axis: ENU
:math:`\alpha = \pi/2 - \delta`, NED :math:`\alpha = \delta`, NWU :math:`\alpha = -\delta`.
For :math:`\delta = 0` in NWU (the thesis's setting, field (3.6)) this is
:math:`\psi = \operatorname{atan2}(s\phi\, m_z - c\phi\, m_y,\ h_x)`.

Thesis slip corrected: (3.9)'s right-hand side :math:`(c\psi c\gamma, -s\psi c\gamma,
-s\gamma)` gives :math:`\psi = \operatorname{atan2}(-h_y, h_x)`, but (3.10) prints the
numerator as :math:`c\phi\, m_y + s\phi\, m_z` (wrong overall sign and wrong sign of the
:math:`m_z` term). The inclination :math:`\gamma` cancels: only the horizontal part of the
field sets the heading (see :func:`poise.measure.dip_angle` for its use as a check).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._jit import njit
from poise._validate import as_batch
from poise.errors import DegenerateInputError, InputShapeError, NonFiniteInputError
from poise.measure._common import (
    PARALLEL_TOL,
    check_frame,
    check_nonzero,
    per_sample,
    wrap_2pi,
    wrap_pi,
)
from poise.measure.tilt import roll_pitch_from_accel
from poise.rotation.frames import Frame

__all__ = [
    "yaw_from_mag",
    "yaw_from_accel_mag",
    "heading_from_accel_mag",
    "heading_from_yaw",
    "yaw_from_heading",
]

Array = NDArray[np.float64]

# heading = offset + sign * yaw: the azimuth (clockwise from north) of the direction at angle
# yaw from the frame's x axis about its z axis. ENU: x = East, z up (counter-clockwise);
# NED: x = North, z down (clockwise); NWU: x = North, z up (counter-clockwise).
_HEADING_FROM_YAW: dict[Frame, tuple[float, float]] = {
    Frame.ENU: (0.5 * math.pi, -1.0),
    Frame.NED: (0.0, 1.0),
    Frame.NWU: (0.0, -1.0),
}


@njit(cache=True)
def _yaw_impl(mag: Array, rp: Array, alpha: Array) -> tuple[Array, Array]:
    n = mag.shape[0]
    yaw = np.empty(n)
    hnorm = np.empty(n)
    for i in range(n):
        sr = math.sin(rp[i, 0])
        cr = math.cos(rp[i, 0])
        sp = math.sin(rp[i, 1])
        cp = math.cos(rp[i, 1])
        mx = mag[i, 0]
        my = mag[i, 1]
        mz = mag[i, 2]
        hx = cp * mx + sp * (sr * my + cr * mz)
        hy = cr * my - sr * mz
        yaw[i] = alpha[i] - math.atan2(hy, hx)
        hnorm[i] = math.sqrt(hx * hx + hy * hy)
    return yaw, hnorm


def _alpha(frame: Frame, declination: Array) -> Array:
    """Angle of horizontal magnetic north from the frame's x axis, about the frame's z axis."""
    n, e = frame.north, frame.east
    c, s = np.cos(declination), np.sin(declination)
    return np.arctan2(c * n[1] + s * e[1], c * n[0] + s * e[0])


def yaw_from_mag(
    mag: ArrayLike,
    roll_pitch: ArrayLike,
    *,
    frame: Frame = Frame.ENU,
    declination: ArrayLike = 0.0,
) -> Array | float:
    r"""Tilt-compensated yaw (rad) from the magnetometer and known roll and pitch (3.8–3.10).

    Parameters
    ----------
    mag : array_like, shape (3,) or (N, 3)
        Magnetometer samples (any unit; hard/soft-iron calibrated), body frame.
    roll_pitch : array_like, shape (2,) or (N, 2)
        ``[roll, pitch]`` in rad in ``frame``, e.g. from
        :func:`poise.measure.roll_pitch_from_accel`.
    frame : Frame, default Frame.ENU
        Earth frame of the Z-Y-X Euler angles.
    declination : float or array_like, shape (N,), default 0.0
        Magnetic declination in rad, positive east; with it the yaw refers to true north,
        with 0 to magnetic north.

    Returns
    -------
    float or ndarray, shape (N,)
        Yaw in ``(-π, π]`` (see the module docstring for its meaning per frame).

    Raises
    ------
    DegenerateInputError
        A zero-norm ``mag`` sample, or one with no horizontal component after levelling
        (the field along gravity, ``|h_xy| <= 1e-9 |m|``): yaw is undefined there.
    """
    frame = check_frame(frame)
    m, single = as_batch(mag, "mag", (3,))
    rp, single_rp = as_batch(roll_pitch, "roll_pitch", (2,))
    if len(m) != len(rp) or single != single_rp:
        raise InputShapeError(
            f"mag and roll_pitch must hold the same number of samples; got {m.shape}, {rp.shape}"
        )
    norm = check_nonzero(m, "mag", "the field direction (yaw)")
    alpha = _alpha(frame, per_sample(declination, len(m), "declination"))
    yaw, hnorm = _yaw_impl(m, rp, alpha)
    bad = np.flatnonzero(hnorm <= PARALLEL_TOL * norm)
    if bad.size:
        raise DegenerateInputError(
            f"mag has no horizontal component after levelling in {bad.size} sample(s), first "
            f"at index {bad[0]}: the field is (anti)parallel to gravity, yaw is undefined"
        )
    out = wrap_pi(yaw)
    return float(out[0]) if single else out


def yaw_from_accel_mag(
    acc: ArrayLike,
    mag: ArrayLike,
    *,
    frame: Frame = Frame.ENU,
    declination: ArrayLike = 0.0,
) -> Array | float:
    """Yaw (rad) from one accelerometer and one magnetometer sample (thesis 3.3–3.10).

    Roll and pitch come from :func:`poise.measure.roll_pitch_from_accel`, then
    :func:`yaw_from_mag` levels the magnetometer. ``[yaw, pitch, roll]`` together are the
    Z-Y-X Euler angles of the orientation (the same as
    :func:`poise.measure.attitude_from_accel_mag`).

    Parameters
    ----------
    acc : array_like, shape (3,) or (N, 3)
        Accelerometer samples (specific force, any unit), body frame, at rest.
    mag : array_like, shape (3,) or (N, 3)
        Magnetometer samples (any unit), same body frame.
    frame : Frame, default Frame.ENU
        Earth frame of the Euler angles.
    declination : float or array_like, shape (N,), default 0.0
        Magnetic declination in rad, positive east.

    Returns
    -------
    float or ndarray, shape (N,)
        Yaw in ``(-π, π]``.

    Raises
    ------
    DegenerateInputError
        Zero-norm ``acc`` or ``mag``, or ``mag`` (anti)parallel to gravity.
    """
    a, single = as_batch(acc, "acc", (3,))
    m, single_m = as_batch(mag, "mag", (3,))
    if a.shape != m.shape:
        raise InputShapeError(f"acc and mag must have the same shape; got {a.shape}, {m.shape}")
    rp = roll_pitch_from_accel(a, frame=frame)
    out = yaw_from_mag(m, rp, frame=frame, declination=declination)
    return float(out[0]) if single else out


def heading_from_accel_mag(
    acc: ArrayLike, mag: ArrayLike, *, declination: ArrayLike = 0.0
) -> Array | float:
    """Compass heading (rad) of the body x axis from true north, clockwise, in ``[0, 2π)``.

    Frame-independent (the body-frame measurements do not depend on the Earth frame one
    chooses): equals ``heading_from_yaw(yaw_from_accel_mag(acc, mag, frame=f), frame=f)`` for
    every ``f``.

    Parameters
    ----------
    acc : array_like, shape (3,) or (N, 3)
        Accelerometer samples (specific force), body frame, at rest.
    mag : array_like, shape (3,) or (N, 3)
        Magnetometer samples, same body frame.
    declination : float or array_like, shape (N,), default 0.0
        Magnetic declination in rad, positive east (0 gives the magnetic heading).

    Returns
    -------
    float or ndarray, shape (N,)
        Heading in ``[0, 2π)``. Undefined (but returned, with a GimbalLockWarning from the
        tilt step) when the body x axis is vertical.
    """
    yaw = yaw_from_accel_mag(acc, mag, frame=Frame.NED, declination=declination)
    return heading_from_yaw(yaw, frame=Frame.NED)


def _angles(x: ArrayLike, name: str) -> Array:
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputShapeError(f"{name} must be a number or an array of numbers") from exc
    if not np.all(np.isfinite(arr)):
        raise NonFiniteInputError(f"{name} holds NaN or Inf")
    return arr


def heading_from_yaw(yaw: ArrayLike, *, frame: Frame = Frame.ENU) -> Array | float:
    """Compass heading (clockwise from north, ``[0, 2π)``) of a Z-Y-X yaw in ``frame``.

    ENU: ``π/2 − yaw``; NED: ``yaw``; NWU: ``−yaw`` (mod 2π). Whether north is true or
    magnetic follows the yaw.

    Parameters
    ----------
    yaw : float or array_like
        Yaw in rad, any shape.
    frame : Frame, default Frame.ENU
        Earth frame of the yaw.

    Returns
    -------
    float or ndarray, shape of ``yaw``
        Heading in rad, ``[0, 2π)``.
    """
    offset, sign = _HEADING_FROM_YAW[check_frame(frame)]
    out = wrap_2pi(offset + sign * _angles(yaw, "yaw"))
    return float(out) if out.ndim == 0 else out


def yaw_from_heading(heading: ArrayLike, *, frame: Frame = Frame.ENU) -> Array | float:
    """Z-Y-X yaw in ``frame`` (rad, ``(-π, π]``) of a compass heading (clockwise from north).

    Inverse of :func:`heading_from_yaw`.

    Parameters
    ----------
    heading : float or array_like
        Heading in rad, any shape.
    frame : Frame, default Frame.ENU
        Earth frame of the yaw.

    Returns
    -------
    float or ndarray, shape of ``heading``
        Yaw in rad, ``(-π, π]``.
    """
    offset, sign = _HEADING_FROM_YAW[check_frame(frame)]
    out = wrap_pi(sign * (_angles(heading, "heading") - offset))
    return float(out) if out.ndim == 0 else out
