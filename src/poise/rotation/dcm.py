r"""Rotation matrices (direction cosine matrices), vectorised over ``(N, 3, 3)``.

``R`` maps body vectors to the Earth frame, :math:`v_E = R v_B` (thesis 2.4–2.6); its columns
are the body axes expressed in the Earth frame. The thesis's 2.12 prints the transpose of the
off-diagonal terms for this meaning; :func:`matrix_from_quaternion` is the body → Earth form,
pinned by tests against scipy.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from poise._validate import as_batch, check_unit_quaternions, restore
from poise.errors import DegenerateInputError
from poise.rotation.kernels import qmatrix_into, quat_from_matrix_rows

__all__ = [
    "matrix_from_quaternion",
    "quaternion_from_matrix",
    "orthonormalize",
    "check_rotation_matrix",
    "skew",
]

Array = NDArray[np.float64]

#: Tolerance on ``max|R Rᵀ − I|`` and ``|det R − 1|`` for :func:`check_rotation_matrix`.
ROTATION_MATRIX_ATOL = 1e-6


@njit(cache=True)
def _matrix_from_quaternion_impl(q: Array) -> Array:
    out = np.empty((q.shape[0], 3, 3))
    for i in range(q.shape[0]):
        qmatrix_into(q[i, 0], q[i, 1], q[i, 2], q[i, 3], out[i])
    return out


@njit(cache=True)
def _quaternion_from_matrix_impl(m: Array) -> Array:
    out = np.empty((m.shape[0], 4))
    for i in range(m.shape[0]):
        r = m[i]
        w, x, y, z = quat_from_matrix_rows(
            r[0, 0], r[0, 1], r[0, 2], r[1, 0], r[1, 1], r[1, 2], r[2, 0], r[2, 1], r[2, 2]
        )
        out[i, 0] = w
        out[i, 1] = x
        out[i, 2] = y
        out[i, 3] = z
    return out


def matrix_from_quaternion(q: ArrayLike) -> Array:
    """Rotation matrix ``R(q)`` with ``v_E = R v_B``.

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Unit quaternions ``[w, x, y, z]``.

    Returns
    -------
    ndarray, shape (3, 3) or (N, 3, 3)
    """
    b, single = as_batch(q, "q", (4,))
    check_unit_quaternions(b, "q")
    return restore(_matrix_from_quaternion_impl(b), single)


def check_rotation_matrix(m: Array, name: str = "R", atol: float = ROTATION_MATRIX_ATOL) -> None:
    """Raise :class:`~poise.errors.DegenerateInputError` unless every ``m[i]`` is in SO(3)."""
    err = np.abs(np.einsum("nij,nkj->nik", m, m) - np.eye(3)).reshape(len(m), -1).max(axis=1)
    det = np.linalg.det(m)
    bad = np.flatnonzero((err > atol) | (np.abs(det - 1.0) > atol))
    if bad.size:
        i = int(bad[0])
        raise DegenerateInputError(
            f"{name} is not a rotation matrix at index {i} (max|R Rᵀ − I| = {err[i]:.3g}, "
            f"det = {det[i]:.6g}); use poise.rotation.orthonormalize first"
        )


def quaternion_from_matrix(m: ArrayLike, *, check: bool = True) -> Array:
    """Unit quaternion (``w ≥ 0``) of rotation matrices, robust near 180° (Shepperd's method).

    Parameters
    ----------
    m : array_like, shape (3, 3) or (N, 3, 3)
        Rotation matrices.
    check : bool, default True
        Refuse matrices that are not orthonormal with det +1 (to ``1e-6``).
    """
    b, single = as_batch(m, "m", (3, 3))
    if check:
        check_rotation_matrix(b, "m")
    return restore(_quaternion_from_matrix_impl(b), single)


def orthonormalize(m: ArrayLike) -> Array:
    """The nearest rotation matrix in the Frobenius norm (polar decomposition via SVD).

    Use after integrating a DCM (thesis 3.19), whose first-order update drifts off SO(3).
    A reflection (det < 0) or a rank-deficient matrix has no nearest rotation and raises.
    """
    b, single = as_batch(m, "m", (3, 3))
    u, s, vt = np.linalg.svd(b)
    if np.any(s[:, -1] <= 1e-12 * np.maximum(s[:, 0], 1e-300)):
        i = int(np.argmin(s[:, -1]))
        raise DegenerateInputError(f"m is rank-deficient at index {i}: no nearest rotation")
    r = u @ vt
    if np.any(np.linalg.det(r) < 0.0):
        i = int(np.flatnonzero(np.linalg.det(r) < 0.0)[0])
        raise DegenerateInputError(
            f"m is closer to a reflection than to a rotation at index {i} (det < 0)"
        )
    return restore(r, single)


def skew(v: ArrayLike) -> Array:
    """Cross-product matrix ``[v×]`` (thesis 3.13): ``skew(a) @ b == cross(a, b)``."""
    b, single = as_batch(v, "v", (3,))
    out = np.zeros((len(b), 3, 3))
    out[:, 0, 1] = -b[:, 2]
    out[:, 0, 2] = b[:, 1]
    out[:, 1, 0] = b[:, 2]
    out[:, 1, 2] = -b[:, 0]
    out[:, 2, 0] = -b[:, 1]
    out[:, 2, 1] = b[:, 0]
    return restore(out, single)
