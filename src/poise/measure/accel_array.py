r"""Gravity from several accelerometers on one rigid body, free of the rotational terms
(the 3-D generalisation of thesis 5.4–5.5).

Model. Sensor :math:`i` sits at the lever arm :math:`r_i` (body frame, m) from a reference
point :math:`P` of the rigid body; all sensors' axes are parallel to the body axes (align them
first, :mod:`poise.measure.alignment`). With body rate :math:`\omega` and angular acceleration
:math:`\dot\omega` (body frame) each reads the specific force

.. math::

    f_i = s_P + K r_i, \qquad K = [\dot\omega\times] + [\omega\times]^2, \qquad
    s_P = a_{P,B} + R^T (g\,\hat u_E)

(tangential plus centripetal terms in :math:`K r_i`). When :math:`P` does not accelerate (a
pivot, an air bearing's centre of rotation) :math:`s_P = g_B = R^T(g\,\hat u_E)`, the specific
force of gravity in the body frame, whose direction gives roll and pitch
(:func:`poise.measure.roll_pitch_from_accel`). Otherwise the estimate is :math:`s_P`, the
specific force *at P*, which no accelerometer array can split into gravity and :math:`a_P`.

Two least-squares problems, both linear with a design matrix fixed by the lever arms:

* without gyro: unknowns :math:`s_P` and the full :math:`K` (12 per sample),
  :math:`f_i^T = [1\ r_i^T]\,[s_P\ K]^T`. :math:`K` needs ≥ 4 non-coplanar lever arms;
  :math:`s_P` alone only needs the arms not to lie on one plane (or line, or point) that misses
  :math:`P` — two sensors on a line through :math:`P` suffice (that is thesis 5.5).
* with the gyro rate :math:`\omega`: the centripetal term is known and
  :math:`f_i - [\omega\times]^2 r_i = s_P - [r_i\times]\dot\omega` (6 unknowns). Two distinct
  sensors suffice for :math:`s_P` unless they lie on a line that misses :math:`P` (the
  component of :math:`\dot\omega` along a line through :math:`P` is then unobservable, but
  :math:`s_P` is still determined).

Identifiability is checked for :math:`s_P` itself — the projection of its unknowns onto the
null space of the design matrix — not for the whole system's rank.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._validate import as_batch, check_finite
from poise.errors import DegenerateInputError, InputShapeError

__all__ = ["ArrayGravity", "gravity_from_accel_array"]

Array = NDArray[np.float64]

#: Singular values at or below ``rcond * s_max`` of the design matrix count as zero.
DEFAULT_RCOND = 1e-10
#: Norm of an unknown's projection on the null space above which it is unidentifiable.
_NULL_TOL = 1e-6


@dataclass(frozen=True)
class ArrayGravity:
    """Result of :func:`gravity_from_accel_array` (shapes without N for a single sample).

    Attributes
    ----------
    gravity : ndarray, shape (N, 3) or (3,)
        Specific force at the reference point in the body frame (m/s²); gravity
        :math:`R^T(g\\hat u_E)` when that point does not accelerate.
    residual : ndarray, shape (N,), or float
        RMS over the sensors of ``|f_i − model_i|`` (m/s²): zero for exact data when the
        system is not over-determined; a rigidity / noise check otherwise.
    angular_acceleration : ndarray, shape (N, 3) or (3,), or None
        :math:`\\dot\\omega` (rad/s², body frame) with a gyro, when fully observable.
    k_matrix : ndarray, shape (N, 3, 3) or (3, 3), or None
        :math:`K = [\\dot\\omega\\times] + [\\omega\\times]^2` (1/s²) without a gyro, when
        fully observable (≥ 4 non-coplanar lever arms).
    """

    gravity: Array
    residual: Array | float
    angular_acceleration: Array | None
    k_matrix: Array | None


def _pinv_and_null(a: Array, rcond: float) -> tuple[Array, Array]:
    """Truncated pseudo-inverse (cols × rows) and a null-space basis (rows = basis vectors)."""
    u, s, vt = np.linalg.svd(a, full_matrices=True)
    k = int(np.sum(s > rcond * s[0])) if s.size and s[0] > 0.0 else 0
    pinv = (vt[:k].T / s[:k]) @ u[:, :k].T
    return pinv, vt[k:]


def _check_identifiable(null: Array, cols: slice, reason: str) -> None:
    if null.size and np.linalg.norm(null[:, cols], axis=0).max() > _NULL_TOL:
        raise DegenerateInputError(f"gravity is not identifiable from these lever arms: {reason}")


def gravity_from_accel_array(
    acc: ArrayLike,
    lever_arms: ArrayLike,
    *,
    gyr: ArrayLike | None = None,
    rcond: float = DEFAULT_RCOND,
) -> ArrayGravity:
    r"""Gravity's specific force from M accelerometers on one rigid body (least squares).

    Parameters
    ----------
    acc : array_like, shape (M, 3) or (N, M, 3)
        Specific force (m/s²) of each sensor, in the common body axes.
    lever_arms : array_like, shape (M, 3)
        Position of each sensor relative to the reference point P (m, body frame).
    gyr : array_like, shape (3,) or (N, 3), optional
        Body angular rate (rad/s). With it the centripetal term is removed exactly and only
        :math:`\dot\omega` is estimated (2 sensors suffice); without it the full :math:`K`.
    rcond : float, default 1e-10
        Relative singular-value cut-off of the design matrix.

    Returns
    -------
    ArrayGravity
        ``gravity`` (specific force at P, gravity when P is fixed), the fit ``residual``, and
        ``angular_acceleration`` / ``k_matrix`` when they are observable.

    Raises
    ------
    DegenerateInputError
        When the lever arms do not determine gravity: fewer than 2 distinct arms, all arms
        equal, or (without gyro) all on one plane or line that misses P, or (with gyro) all
        on one line that misses P.

    Examples
    --------
    Two sensors on a line through a pivot, no gyro needed (the thesis's dual-accelerometer
    case); ``acc`` has shape (N, 2, 3)::

        arms = np.array([[0.0, 0.0, 0.25], [0.0, 0.0, 0.06]])  # m, from the pivot
        res = gravity_from_accel_array(acc, arms)
        roll_pitch = roll_pitch_from_accel(res.gravity)
    """
    f = np.asarray(acc, dtype=np.float64)
    if f.ndim == 2 and f.shape[1] == 3:
        single, f = True, f[None]
    elif f.ndim == 3 and f.shape[2] == 3:
        single = False
    else:
        raise InputShapeError(f"acc must have shape (M, 3) or (N, M, 3); got {f.shape}")
    check_finite(f, "acc")
    r = np.asarray(lever_arms, dtype=np.float64)
    if r.ndim != 2 or r.shape[1] != 3 or r.shape[0] != f.shape[1]:
        raise InputShapeError(
            f"lever_arms must have shape (M, 3) with M = {f.shape[1]} sensors; got {r.shape}"
        )
    check_finite(r, "lever_arms")
    if not (np.isfinite(rcond) and 0.0 < rcond < 1.0):
        raise ValueError(f"rcond must be in (0, 1); got {rcond}")
    n, m = f.shape[0], f.shape[1]

    if gyr is None:
        design = np.hstack([np.ones((m, 1)), r])  # (M, 4): f_iᵀ = [1, r_iᵀ] [s_P, K]ᵀ
        pinv, null = _pinv_and_null(design, rcond)
        _check_identifiable(
            null,
            slice(0, 1),
            "without a gyro the arms must not all lie on one plane, line or point that misses "
            "the reference point (use sensors on a line/plane through it, >= 4 non-coplanar "
            "sensors, or pass gyr)",
        )
        theta = np.einsum("km,nmj->nkj", pinv, f)  # (N, 4, 3)
        grav = theta[:, 0, :]
        resid_vec = f - np.einsum("mk,nkj->nmj", design, theta)
        k_matrix = None if null.size else np.ascontiguousarray(theta[:, 1:].transpose(0, 2, 1))
        ang_acc = None
    else:
        w, single_w = as_batch(gyr, "gyr", (3,))
        if len(w) != n or single_w != single:
            raise InputShapeError(
                f"gyr must have shape {(3,) if single else (n, 3)} to match acc; got "
                f"{np.shape(gyr)}"
            )
        # centripetal [ω×]² r = ω (ω·r) − r |ω|²
        cent = np.einsum("ni,mi->nm", w, r)[:, :, None] * w[:, None, :] - np.einsum(
            "n,mi->nmi", np.einsum("ni,ni->n", w, w), r
        )
        y = (f - cent).reshape(n, 3 * m)
        design = np.zeros((3 * m, 6))
        for i in range(m):
            rx, ry, rz = r[i]
            design[3 * i : 3 * i + 3, :3] = np.eye(3)
            # −[r×] α
            design[3 * i : 3 * i + 3, 3:] = [[0.0, rz, -ry], [-rz, 0.0, rx], [ry, -rx, 0.0]]
        pinv, null = _pinv_and_null(design, rcond)
        _check_identifiable(
            null,
            slice(0, 3),
            "with a gyro the arms must not all be equal, nor all lie on one line that misses "
            "the reference point",
        )
        x = y @ pinv.T  # (N, 6)
        grav = x[:, :3]
        resid_vec = (y - x @ design.T).reshape(n, m, 3)
        ang_acc = np.ascontiguousarray(x[:, 3:]) if not null.size else None
        k_matrix = None

    residual = np.sqrt(np.einsum("nmj,nmj->n", resid_vec, resid_vec) / m)
    grav = np.ascontiguousarray(grav)
    if single:
        return ArrayGravity(
            gravity=grav[0],
            residual=float(residual[0]),
            angular_acceleration=None if ang_acc is None else ang_acc[0],
            k_matrix=None if k_matrix is None else k_matrix[0],
        )
    return ArrayGravity(grav, residual, ang_acc, k_matrix)
