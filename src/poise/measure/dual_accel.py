r"""Pendulum angle from two accelerometers on the same rigid pendulum (thesis 5.2, eqs 5.4–5.5).

Model (1-D pendulum). A rigid pendulum turns about a fixed horizontal pivot axis. Both
sensors sit on one line through the pivot, at distances :math:`d_1, d_2 > 0`, with parallel
axes: **z** along the pendulum, pointing from the pivot towards the sensors; **y** along the
pivot axis; **x** = y × z, tangential. :math:`\theta` is the pendulum's rotation about +y,
zero when z points straight down (sensors hanging below the pivot; :math:`\theta = \pi` is
the inverted position — for an inverted pendulum the deviation from upright is
:math:`\theta - \pi`, wrapped). Each sensor measures specific force (thesis 5.4, verified):

.. math::

    a_n = (d_n\ddot\theta + g\sin\theta,\ -d_n\dot\theta^2 - g\cos\theta) \qquad (x, z)

the tangential (:math:`d_n\ddot\theta`) and centripetal (:math:`-d_n\dot\theta^2`) terms are
proportional to :math:`d_n`, gravity is common. With :math:`\mu = d_1/d_2`,

.. math::

    \frac{a_1 - \mu a_2}{1 - \mu} = g\,(\sin\theta, -\cos\theta), \qquad
    \theta = \operatorname{atan2}\!\Big(\frac{a_{1x} - \mu a_{2x}}{1-\mu},\
             -\frac{a_{1z} - \mu a_{2z}}{1-\mu}\Big)

exactly, for any :math:`\dot\theta, \ddot\theta`.

Thesis slip corrected: (5.5) prints the denominator as :math:`-a_{1,2} - \mu a_{2,2}` (the
:math:`\mu` term has the wrong sign, so the centripetal terms do not cancel) and drops the
factor :math:`1/(1-\mu)`; for the prototype's :math:`\mu = 4.17 > 1` that factor is negative,
flips both atan2 arguments and puts the angle in the opposite quadrant (off by π).
The division by :math:`1 - \mu` here keeps the quadrant. Noise is amplified by about
:math:`\sqrt{1+\mu^2}/|1-\mu|`: place the sensors far apart.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._jit import njit
from poise._validate import as_batch, restore
from poise.errors import DegenerateInputError, InputShapeError, NonFiniteInputError

__all__ = [
    "PendulumAngle",
    "lever_arm_ratio",
    "gravity_from_dual_accel",
    "pendulum_angle_dual_accel",
    "MU_MIN_SEPARATION",
]

Array = NDArray[np.float64]

#: ``|1 − μ|`` at or below which the two sensors count as being at the same distance.
MU_MIN_SEPARATION = 1e-9


class PendulumAngle(NamedTuple):
    """Result of :func:`pendulum_angle_dual_accel`."""

    #: Pendulum angle θ in rad, ``(-π, π]``, 0 when hanging straight down; (N,) or float.
    theta: Array | float
    #: Norm of the gravity estimate (same unit as the input, ≈ g); (N,) or float.
    gravity: Array | float


def lever_arm_ratio(d1: float, d2: float) -> float:
    """``μ = d1 / d2`` for two sensors at distances ``d1``, ``d2`` from the pivot.

    Parameters
    ----------
    d1, d2 : float
        Distances (m, or any common unit) of sensors 1 and 2 from the pivot, both > 0.

    Returns
    -------
    float
        ``μ`` (the thesis's prototype: 4.17).

    Raises
    ------
    DegenerateInputError
        A distance that is not positive, or ``d1 == d2`` (the sensors cannot separate
        gravity from the rotational terms).
    """
    d1, d2 = float(d1), float(d2)
    if not (math.isfinite(d1) and math.isfinite(d2)):
        raise NonFiniteInputError(f"d1 and d2 must be finite; got {d1}, {d2}")
    if d1 <= 0.0 or d2 <= 0.0:
        raise DegenerateInputError(
            f"distances from the pivot must be positive; got d1={d1}, d2={d2} (for sensors on "
            "opposite sides use poise.measure.gravity_from_accel_array with signed lever arms)"
        )
    return _check_mu(d1 / d2)


def _check_mu(mu: float) -> float:
    try:
        mu = float(mu)
    except (TypeError, ValueError) as exc:
        raise InputShapeError(f"mu must be a number; got {type(mu).__name__}") from exc
    if not math.isfinite(mu):
        raise NonFiniteInputError(f"mu must be finite; got {mu}")
    if mu <= 0.0:
        raise DegenerateInputError(f"mu = d1/d2 must be positive (both distances > 0); got {mu}")
    if abs(1.0 - mu) <= MU_MIN_SEPARATION:
        raise DegenerateInputError(
            f"mu = d1/d2 = {mu} is 1: both sensors are at the same distance from the pivot, "
            "so gravity cannot be separated from the tangential and centripetal terms"
        )
    return mu


def _accel_pair(acc1: ArrayLike, acc2: ArrayLike) -> tuple[Array, Array, bool]:
    shape1, shape2 = np.shape(acc1), np.shape(acc2)
    if shape1 != shape2:
        raise InputShapeError(f"acc1 and acc2 must have the same shape; got {shape1}, {shape2}")
    tail = (2,) if shape1[-1:] == (2,) else (3,)
    try:
        a1, single = as_batch(acc1, "acc1", tail)
        a2, _ = as_batch(acc2, "acc2", tail)
    except InputShapeError as exc:
        raise InputShapeError(
            f"acc1 and acc2 must have shape (2,), (N, 2), (3,) or (N, 3); got {shape1}"
        ) from exc
    return a1, a2, single


@njit(cache=True)
def _pendulum_impl(a1: Array, a2: Array, mu: float, zcol: int) -> tuple[Array, Array]:
    n = a1.shape[0]
    k = 1.0 / (1.0 - mu)
    theta = np.empty(n)
    gnorm = np.empty(n)
    ncol = a1.shape[1]
    for i in range(n):
        s = 0.0
        for j in range(ncol):
            gj = (a1[i, j] - mu * a2[i, j]) * k
            s += gj * gj
        gx = (a1[i, 0] - mu * a2[i, 0]) * k
        gz = (a1[i, zcol] - mu * a2[i, zcol]) * k
        theta[i] = math.atan2(gx, -gz)
        gnorm[i] = math.sqrt(s)
    return theta, gnorm


def gravity_from_dual_accel(acc1: ArrayLike, acc2: ArrayLike, mu: float) -> Array:
    r"""Gravity part of the specific force, :math:`(a_1 - \mu a_2)/(1 - \mu)` (thesis 5.5).

    Valid for any rigid motion in which both sensors lie on one line through a point that
    does not accelerate (the pivot), with parallel axes: the rotational terms are then
    proportional to the distance and cancel.

    Parameters
    ----------
    acc1, acc2 : array_like, shape (2,), (N, 2), (3,) or (N, 3)
        Specific force (m/s²) of the sensors at ``d1`` and ``d2``, in the axes of the module
        docstring: ``[x, z]`` or ``[x, y, z]``.
    mu : float
        ``d1 / d2`` (see :func:`lever_arm_ratio`), positive and not 1.

    Returns
    -------
    ndarray, same shape as ``acc1``
        Gravity's specific force in the sensor axes, ``g (sin θ, [0,] −cos θ)``.
    """
    mu = _check_mu(mu)
    a1, a2, single = _accel_pair(acc1, acc2)
    return restore((a1 - mu * a2) / (1.0 - mu), single)


def pendulum_angle_dual_accel(acc1: ArrayLike, acc2: ArrayLike, mu: float) -> PendulumAngle:
    """Pendulum angle from two accelerometers, free of tangential and centripetal terms (5.5).

    Parameters
    ----------
    acc1 : array_like, shape (2,), (N, 2), (3,) or (N, 3)
        Specific force (m/s²) of the sensor at distance ``d1`` from the pivot, ``[x, z]`` or
        ``[x, y, z]`` in the axes of the module docstring (z from the pivot towards the sensor,
        y along the pivot axis; y is only used in the gravity norm).
    acc2 : array_like, same shape as ``acc1``
        The sensor at ``d2`` (axes parallel to sensor 1's; align them first with
        :func:`poise.measure.align_sensor_frames` if they are not).
    mu : float
        ``d1 / d2`` (thesis: 4.17); positive and not 1.

    Returns
    -------
    PendulumAngle
        ``theta`` (rad, ``(-π, π]``, 0 hanging down) and ``gravity`` (norm of the gravity
        estimate, ≈ g when the model holds: a check).

    Raises
    ------
    DegenerateInputError
        ``mu <= 0`` or ``mu == 1``, or a sample whose gravity estimate is zero.
    """
    mu = _check_mu(mu)
    a1, a2, single = _accel_pair(acc1, acc2)
    theta, gnorm = _pendulum_impl(a1, a2, mu, a1.shape[1] - 1)
    bad = np.flatnonzero(gnorm == 0.0)
    if bad.size:
        raise DegenerateInputError(
            f"the gravity estimate is zero in {bad.size} sample(s), first at index {bad[0]}: "
            "the angle is undefined"
        )
    if single:
        return PendulumAngle(float(theta[0]), float(gnorm[0]))
    return PendulumAngle(theta, gnorm)
