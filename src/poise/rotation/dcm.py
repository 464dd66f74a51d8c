r"""Rotation matrices (direction cosine matrices), vectorised over ``(N, 3, 3)``.

``R`` maps body vectors to the Earth frame, :math:`v_E = R v_B` (thesis 2.4–2.6); its columns
are the body axes expressed in the Earth frame. The thesis's 2.12 prints the transpose of the
off-diagonal terms for this meaning; :func:`matrix_from_quaternion` is the body → Earth form,
pinned by tests against scipy.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._jit import njit
from poise._validate import UNIT_NORM_ATOL, as_batch, check_unit_quaternions, restore
from poise.errors import DegenerateInputError, InputShapeError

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


@njit(cache=True, error_model="numpy")
def _matrix_from_quaternion_impl(q: Array, out: Array) -> float:
    """``R(q)`` for each row and ``Σ (|q|² − 1)²`` (flat, branch-free: vectorises).

    The sum bounds every row's deviation (``(|q_i|² − 1)² ≤ Σ``) at the cost of one add per
    row, where a running maximum would stop the loop from vectorising. ``out`` (N, 3, 3) is
    allocated by the caller: numpy's allocation is about twice as fast as numba's here.
    """
    n = q.shape[0]
    of = out.reshape(-1)
    qf = q.reshape(-1)
    sq_dev = 0.0
    for i in range(n):
        w, x, y, z = qf[4 * i], qf[4 * i + 1], qf[4 * i + 2], qf[4 * i + 3]
        dev = w * w + x * x + y * y + z * z - 1.0
        sq_dev += dev * dev
        xx, yy, zz = x * x, y * y, z * z
        xy, xz, yz = x * y, x * z, y * z
        wx, wy, wz = w * x, w * y, w * z
        o = 9 * i
        of[o] = 1.0 - 2.0 * (yy + zz)
        of[o + 1] = 2.0 * (xy - wz)
        of[o + 2] = 2.0 * (xz + wy)
        of[o + 3] = 2.0 * (xy + wz)
        of[o + 4] = 1.0 - 2.0 * (xx + zz)
        of[o + 5] = 2.0 * (yz - wx)
        of[o + 6] = 2.0 * (xz - wy)
        of[o + 7] = 2.0 * (yz + wx)
        of[o + 8] = 1.0 - 2.0 * (xx + yy)
    return sq_dev


@njit(cache=True, error_model="numpy")
def _count_non_rotations_impl(m, atol):  # noqa: ANN001, ANN201
    """Number of ``m[i]`` with ``max|R Rᵀ − I| > atol`` or ``|det R − 1| > atol``."""
    mf = m.reshape(-1)
    bad = 0
    for i in range(m.shape[0]):  # branch-free: vectorises
        o = 9 * i
        a0, a1, a2 = mf[o], mf[o + 1], mf[o + 2]
        b0, b1, b2 = mf[o + 3], mf[o + 4], mf[o + 5]
        c0, c1, c2 = mf[o + 6], mf[o + 7], mf[o + 8]
        e = max(
            abs(a0 * a0 + a1 * a1 + a2 * a2 - 1.0),
            abs(b0 * b0 + b1 * b1 + b2 * b2 - 1.0),
            abs(c0 * c0 + c1 * c1 + c2 * c2 - 1.0),
        )
        e = max(e, abs(a0 * b0 + a1 * b1 + a2 * b2))
        e = max(e, abs(a0 * c0 + a1 * c1 + a2 * c2))
        e = max(e, abs(b0 * c0 + b1 * c1 + b2 * c2))
        det = a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0) + a2 * (b0 * c1 - b1 * c0)
        bad += (e > atol) | (abs(det - 1.0) > atol)
    return bad


@njit(cache=True, error_model="numpy")
def _quat_from_matrix_impl(m):  # noqa: ANN001, ANN201
    """Unit quaternions (``w ≥ 0``) of rotation matrices: Shepperd's method, branch-free.

    The pivot is the largest of ``4w², 4x², 4y², 4z²`` (the same choice as
    :func:`poise.rotation.kernels.quat_from_matrix_rows`); the pivot's row of the symmetric
    matrix ``4 q qᵀ`` is then normalised, so no division is by a small number.
    """
    n = m.shape[0]
    mf = m.reshape(-1)
    out = np.empty((n, 4))
    of = out.reshape(-1)
    for i in range(n):  # selects only: vectorises
        o = 9 * i
        m00, m01, m02 = mf[o], mf[o + 1], mf[o + 2]
        m10, m11, m12 = mf[o + 3], mf[o + 4], mf[o + 5]
        m20, m21, m22 = mf[o + 6], mf[o + 7], mf[o + 8]
        t0 = 1.0 + m00 + m11 + m22  # 4w²
        t1 = 1.0 + m00 - m11 - m22  # 4x²
        t2 = 1.0 - m00 + m11 - m22  # 4y²
        t3 = 1.0 - m00 - m11 + m22  # 4z²
        wx = m21 - m12  # 4wx
        wy = m02 - m20
        wz = m10 - m01
        xy = m01 + m10
        xz = m02 + m20
        yz = m12 + m21
        p01 = t0 >= t1
        p23 = t2 >= t3
        pw = p01 & (t0 >= t2) & (t0 >= t3)
        px = ~p01 & (t1 >= t2) & (t1 >= t3)
        py = ~pw & ~px & p23
        vw = t0 if pw else (wx if px else (wy if py else wz))
        vx = wx if pw else (t1 if px else (xy if py else xz))
        vy = wy if pw else (xy if px else (t2 if py else yz))
        vz = wz if pw else (xz if px else (yz if py else t3))
        k = 1.0 / math.sqrt(vw * vw + vx * vx + vy * vy + vz * vz)
        k = -k if vw < 0.0 else k
        of[4 * i] = k * vw
        of[4 * i + 1] = k * vx
        of[4 * i + 2] = k * vy
        of[4 * i + 3] = k * vz
    return out


def matrix_from_quaternion(q: ArrayLike, *, out: Array | None = None) -> Array:
    """Rotation matrix ``R(q)`` with ``v_E = R v_B``.

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Unit quaternions ``[w, x, y, z]``.
    out : ndarray, shape (N, 3, 3), optional
        A C-contiguous float64 buffer to write into (for a batch ``q``), so a loop over
        chunks does not pay for a fresh allocation each call; returned.

    Returns
    -------
    ndarray, shape (3, 3) or (N, 3, 3)
    """
    b, single = as_batch(q, "q", (4,))
    if out is None:
        out = np.empty((len(b), 3, 3))
    elif (
        single
        or not isinstance(out, np.ndarray)
        or out.shape != (len(b), 3, 3)
        or out.dtype != np.float64
        or not out.flags.c_contiguous
    ):
        raise InputShapeError(
            f"out must be a C-contiguous float64 array of shape ({len(b)}, 3, 3) for a batch q"
        )
    sq_dev = _matrix_from_quaternion_impl(b, out)
    if sq_dev > (2.0 * UNIT_NORM_ATOL) ** 2:  # | |q|² − 1 | ≈ 2 | |q| − 1 |: let the check decide
        check_unit_quaternions(b, "q")
    return restore(out, single)


def check_rotation_matrix(m: Array, name: str = "R", atol: float = ROTATION_MATRIX_ATOL) -> None:
    """Raise :class:`~poise.errors.DegenerateInputError` unless every ``m[i]`` is in SO(3).

    Parameters
    ----------
    m : ndarray, shape (N, 3, 3)
        Matrices to check (a batch, as returned by ``as_batch``).
    name : str, default "R"
        Argument name used in the error message.
    atol : float, default ``ROTATION_MATRIX_ATOL`` (1e-6)
        Largest accepted ``max|R Rᵀ − I|`` and ``|det R − 1|``.

    Raises
    ------
    DegenerateInputError
        Naming the first matrix that is not orthonormal with det +1.
    """
    if not _count_non_rotations_impl(np.ascontiguousarray(m), atol):
        return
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
    return restore(_quat_from_matrix_impl(b), single)


def orthonormalize(m: ArrayLike) -> Array:
    """The nearest rotation matrix in the Frobenius norm (polar decomposition via SVD).

    Use after integrating a DCM (thesis 3.19), whose first-order update drifts off SO(3).
    A reflection (det < 0) or a rank-deficient matrix has no nearest rotation and raises.

    Parameters
    ----------
    m : array_like, shape (3, 3) or (N, 3, 3)
        Finite, nearly orthonormal matrices.

    Returns
    -------
    ndarray, shape (3, 3) or (N, 3, 3)
        ``U Vᵀ`` of the SVD ``m = U Σ Vᵀ``.

    Raises
    ------
    DegenerateInputError
        If a matrix is rank-deficient or nearer a reflection than a rotation.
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
    """Cross-product matrix ``[v×]`` (thesis 3.13): ``skew(a) @ b == cross(a, b)``.

    Parameters
    ----------
    v : array_like, shape (3,) or (N, 3)
        Vectors (any unit).

    Returns
    -------
    ndarray, shape (3, 3) or (N, 3, 3)
        Skew-symmetric matrices.
    """
    b, single = as_batch(v, "v", (3,))
    out = np.zeros((len(b), 3, 3))
    out[:, 0, 1] = -b[:, 2]
    out[:, 0, 2] = b[:, 1]
    out[:, 1, 0] = b[:, 2]
    out[:, 1, 2] = -b[:, 0]
    out[:, 2, 0] = -b[:, 1]
    out[:, 2, 1] = b[:, 0]
    return restore(out, single)
