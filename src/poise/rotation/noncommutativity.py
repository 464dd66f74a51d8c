r"""Why rotations do not commute (thesis 3.17), and why the naive Euler update (3.11) fails.

For rotation generators :math:`A = [a\times]`, :math:`B = [b\times]` (unit axes ``a``, ``b``,
thesis 3.13–3.16), the Baker–Campbell–Hausdorff formula gives

.. math:: e^{\theta_1 A} e^{\theta_2 B}
          = e^{\theta_2 B} e^{\theta_1 A}\, e^{\theta_1\theta_2 [A, B] + O(\theta^3)},
          \qquad [A, B] = AB - BA = [(a \times b)\times].

The thesis's (3.17) names :math:`\{A, B\}` the *anticommutator*; it is the **commutator**
:math:`[A, B] = AB - BA` (the anticommutator :math:`AB + BA` is symmetric, not a rotation
generator, and does not vanish for ``a = b``). Also, for small angles that exponential tends
to the identity (not to zero). So the order of two turns changes the result by a rotation of
angle :math:`\approx |\theta_1 \theta_2|\,|a \times b|`: second order in the angles, zero for
parallel axes. The Euler-angle update (3.11) is wrong for a different, first-order reason too:
the Euler angles are turned about moved axes, so their rates are not the body rates (see
:func:`poise.rotation.integrate_euler_rates`); :func:`naive_increment_error` measures both.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._validate import as_batch, check_finite, restore
from poise.errors import DegenerateInputError, InputShapeError
from poise.rotation._kinematics_kernels import _quat_from_zyx_impl
from poise.rotation.axis_angle import quaternion_from_rotvec
from poise.rotation.kinematics import _check_inputs, _euler_naive_angles, _initial_angles
from poise.rotation.quaternion import quat_conjugate, quat_distance, quat_multiply

__all__ = [
    "integrate_euler_naive",
    "commutation_defect",
    "commutation_defect_leading_order",
    "naive_increment_error",
]

Array = NDArray[np.float64]


def integrate_euler_naive(gyr: ArrayLike, dt: ArrayLike, angles0: ArrayLike | None = None) -> Array:
    r"""Thesis (3.11): add ``dt·ω`` to the Euler angles — **wrong** except about a single axis.

    (3.11) reads :math:`(\phi, \theta, \psi)_{k+1} = (\phi, \theta, \psi)_k + \Delta t\,
    (\omega_x, \omega_y, \omega_z)_k`. The body rates are not the Euler-angle rates: the three
    Euler rotations are applied in sequence about moved axes, while ω turns about all three
    at once. The result is exact only when the body turns about one fixed axis that is also
    an Euler axis (e.g. pure roll, pitch or yaw from level); on a coning motion its error
    stays O(1) however small ``dt`` is. It exists to show that error; use
    :func:`~poise.rotation.integrate_euler_rates` or
    :func:`~poise.rotation.integrate_quaternion` instead. Sample semantics as in
    :mod:`poise.rotation.kinematics`.

    Parameters
    ----------
    gyr : array_like, shape (3,) or (N, 3)
        Body angular rate ω (rad/s), each sample held over its step.
    dt : float or array_like, shape (N,)
        Step of each sample (s), > 0.
    angles0 : array_like, shape (3,), optional
        Initial Z-Y-X angles ``[yaw, pitch, roll]`` (rad); default zeros.

    Returns
    -------
    ndarray, shape (3,) or (N, 3)
        Angles ``[yaw, pitch, roll]`` (rad, poise's sequence order, not wrapped) after samples
        ``0..k``: yaw += dt ω_z, pitch += dt ω_y, roll += dt ω_x.
    """
    g, d, single = _check_inputs(gyr, dt)
    return restore(_euler_naive_angles(g, d, _initial_angles(angles0)), single)


def _axis_angle_pairs(
    angle1: ArrayLike, axis1: ArrayLike, angle2: ArrayLike, axis2: ArrayLike
) -> tuple[Array, Array, Array, Array, bool]:
    """Broadcast two (angle, unit axis) arguments to a common length ``N``."""
    angs, axes, singles = [], [], []
    for k, (ang, ax) in enumerate(((angle1, axis1), (angle2, axis2)), start=1):
        a = np.asarray(ang, dtype=np.float64)
        if a.ndim > 1:
            raise InputShapeError(f"angle{k} must be a scalar or shape (N,); got {a.shape}")
        check_finite(np.atleast_1d(a), f"angle{k}")
        v, one = as_batch(ax, f"axis{k}", (3,))
        norm = np.linalg.norm(v, axis=1)
        if np.any(norm == 0.0):
            raise DegenerateInputError(f"axis{k} has zero length at index {int(np.argmin(norm))}")
        angs.append(np.atleast_1d(a))
        axes.append(v / norm[:, None])
        singles.append(a.ndim == 0 and one)
    lengths = {len(x) for x in (*angs, *axes)} - {1}
    if len(lengths) > 1:
        raise InputShapeError(f"angles and axes have incompatible lengths {sorted(lengths)}")
    n = lengths.pop() if lengths else 1
    a1, a2 = (np.broadcast_to(a, (n,)) for a in angs)
    v1, v2 = (np.broadcast_to(v, (n, 3)) for v in axes)
    return a1, v1, a2, v2, all(singles)


def commutation_defect(
    angle1: ArrayLike, axis1: ArrayLike, angle2: ArrayLike, axis2: ArrayLike
) -> Array | float:
    r"""Angle (rad) of :math:`R_1 R_2 (R_2 R_1)^T`: how much the order of two turns matters.

    ``R_i`` turns by ``angle_i`` about ``axis_i``. The result is zero when the axes are
    parallel and, for small angles, :math:`\approx |\theta_1\theta_2|\,|a_1 \times a_2|`
    (:func:`commutation_defect_leading_order`, thesis 3.17 with the commutator).

    Parameters
    ----------
    angle1, angle2 : float or array_like, shape (N,)
        Rotation angles (rad).
    axis1, axis2 : array_like, shape (3,) or (N, 3)
        Rotation axes (normalised here; must be non-zero).

    Returns
    -------
    float or ndarray, shape (N,)
        Rotation angle of the defect, in [0, π] (rad).
    """
    a1, v1, a2, v2, single = _axis_angle_pairs(angle1, axis1, angle2, axis2)
    q1 = quaternion_from_rotvec(np.ascontiguousarray(v1 * a1[:, None]))
    q2 = quaternion_from_rotvec(np.ascontiguousarray(v2 * a2[:, None]))
    # R1 R2 (R2 R1)ᵀ = R1 R2 R1ᵀ R2ᵀ  ↔  q1 ⊗ q2 ⊗ q1* ⊗ q2*
    d = quat_multiply(quat_multiply(q1, q2), quat_multiply(quat_conjugate(q1), quat_conjugate(q2)))
    ang = 2.0 * np.arctan2(np.linalg.norm(d[:, 1:], axis=1), np.abs(d[:, 0]))
    return float(ang[0]) if single else ang


def commutation_defect_leading_order(
    angle1: ArrayLike, axis1: ArrayLike, angle2: ArrayLike, axis2: ArrayLike
) -> Array | float:
    r"""Leading order of :func:`commutation_defect`: :math:`|\theta_1\theta_2|\,|[A, B]|` (3.17).

    Here :math:`[A, B] = AB - BA = [(a_1 \times a_2)\times]` is the **commutator** of the unit
    generators (the thesis's 3.17 says anticommutator — a slip), and :math:`|[A, B]|` is the
    rotation angle per unit of :math:`\theta_1\theta_2` of :math:`e^{[A, B]}`, i.e.
    :math:`|a_1 \times a_2|` (the Frobenius norm of that matrix is √2 times larger). The
    relative error of the prediction is O(θ).

    Parameters
    ----------
    angle1, angle2 : float or array_like, shape (N,)
        Rotation angles (rad).
    axis1, axis2 : array_like, shape (3,) or (N, 3)
        Rotation axes (normalised here; must be non-zero).

    Returns
    -------
    float or ndarray, shape (N,)
        Predicted defect angle (rad).
    """
    a1, v1, a2, v2, single = _axis_angle_pairs(angle1, axis1, angle2, axis2)
    pred = np.abs(a1 * a2) * np.linalg.norm(np.cross(v1, v2), axis=1)
    return float(pred[0]) if single else pred


def naive_increment_error(angles: ArrayLike, gyr: ArrayLike, dt: ArrayLike) -> Array | float:
    r"""Angle (rad) between one naive (3.11) step and the exact step from the same attitude.

    The naive step moves Z-Y-X angles ``[yaw, pitch, roll]`` by ``dt [ω_z, ω_y, ω_x]``; the
    exact step is :math:`q(\text{angles}) \otimes \exp(\tfrac12 \Delta t\,\omega)`. From a
    level attitude (zero pitch and roll) the naive step is
    :math:`e^{\Delta t\,\omega_z L_z} e^{\Delta t\,\omega_y L_y} e^{\Delta t\,\omega_x L_x}`
    instead of :math:`e^{\Delta t [\omega\times]}`, and by (3.17) the error is second order,
    :math:`\approx \tfrac12 \Delta t^2 \sqrt{\omega_x^2\omega_y^2 + \omega_y^2\omega_z^2
    + \omega_z^2\omega_x^2}`; from a tilted attitude it is first order in ``dt``, because the
    body rates are not the Euler-angle rates — so summed over a run it does not vanish as
    ``dt → 0``.

    Parameters
    ----------
    angles : array_like, shape (3,) or (N, 3)
        Attitude before the step, ``[yaw, pitch, roll]`` (rad).
    gyr : array_like, shape (3,) or (N, 3)
        Body angular rate ω (rad/s), held over the step.
    dt : float or array_like, shape (N,)
        Step (s), > 0.

    Returns
    -------
    float or ndarray, shape (N,)
        Rotation angle between the two results, in [0, π] (rad).
    """
    a, single_a = as_batch(angles, "angles", (3,))
    g, d, single_g = _check_inputs(gyr, dt)
    if len(a) != len(g) and 1 not in (len(a), len(g)):
        raise InputShapeError(f"angles and gyr have different lengths: {len(a)} and {len(g)}")
    n = max(len(a), len(g))
    a = np.ascontiguousarray(np.broadcast_to(a, (n, 3)))
    step = np.broadcast_to(g * d[:, None], (n, 3))
    q_naive = _quat_from_zyx_impl(np.ascontiguousarray(a + step[:, ::-1]))
    q_exact = quat_multiply(
        _quat_from_zyx_impl(a), quaternion_from_rotvec(np.ascontiguousarray(step))
    )
    err = quat_distance(q_naive, q_exact)
    return float(err[0]) if single_a and single_g else err
