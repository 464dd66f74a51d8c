r"""Axis–angle and rotation-vector forms (thesis eq. 2.10), and the boundary to scipy.

A rotation vector ``r = α â`` (rad) is the axis ``â`` scaled by the angle ``α``; its unit
quaternion is :math:`(\cos\tfrac{α}{2}, â \sin\tfrac{α}{2})` (thesis 2.10). scipy's
:class:`~scipy.spatial.transform.Rotation` stores quaternions scalar-last ``[x, y, z, w]``: the
functions at the end of this module are the only place poise crosses that boundary.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._jit import njit
from poise._validate import as_batch, check_unit_quaternions, restore
from poise.errors import DegenerateInputError
from poise.rotation.kernels import qexp_rotvec, qlog_rotvec

__all__ = [
    "quaternion_from_rotvec",
    "rotvec_from_quaternion",
    "quaternion_from_axis_angle",
    "axis_angle_from_quaternion",
    "xyzw_from_wxyz",
    "wxyz_from_xyzw",
    "scipy_from_quaternion",
    "quaternion_from_scipy",
]

Array = NDArray[np.float64]


@njit(cache=True)
def _from_rotvec_impl(r: Array) -> Array:
    out = np.empty((r.shape[0], 4))
    for i in range(r.shape[0]):
        w, x, y, z = qexp_rotvec(r[i, 0], r[i, 1], r[i, 2])
        out[i, 0] = w
        out[i, 1] = x
        out[i, 2] = y
        out[i, 3] = z
    return out


@njit(cache=True)
def _to_rotvec_impl(q: Array) -> Array:
    out = np.empty((q.shape[0], 3))
    for i in range(q.shape[0]):
        x, y, z = qlog_rotvec(q[i, 0], q[i, 1], q[i, 2], q[i, 3])
        out[i, 0] = x
        out[i, 1] = y
        out[i, 2] = z
    return out


def quaternion_from_rotvec(r: ArrayLike) -> Array:
    """Unit quaternion of rotation vectors (rad), exact at and near zero.

    Parameters
    ----------
    r : array_like, shape (3,) or (N, 3)
        Rotation vectors ``α â`` in rad.

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
    """
    b, single = as_batch(r, "r", (3,))
    return restore(_from_rotvec_impl(b), single)


def rotvec_from_quaternion(q: ArrayLike) -> Array:
    """Rotation vector (rad, angle in [0, π]) of unit quaternions; ``q`` and ``-q`` agree.

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Unit quaternions ``[w, x, y, z]``.

    Returns
    -------
    ndarray, shape (3,) or (N, 3)
        Rotation vectors ``α â`` in rad, ``0 ≤ α ≤ π``.

    Raises
    ------
    NotUnitQuaternionError
        If ``q`` is not unit norm.
    """
    b, single = as_batch(q, "q", (4,))
    check_unit_quaternions(b, "q")
    return restore(_to_rotvec_impl(b), single)


def quaternion_from_axis_angle(axis: ArrayLike, angle: ArrayLike) -> Array:
    """Unit quaternion of a rotation by ``angle`` (rad) about ``axis`` (thesis eq. 2.10).

    Parameters
    ----------
    axis : array_like, shape (3,) or (N, 3)
        Rotation axes; normalised here, so they must be non-zero.
    angle : float or array_like, shape (N,)
        Angles in rad (right-hand rule).
    """
    a, single = as_batch(axis, "axis", (3,))
    n = np.linalg.norm(a, axis=1)
    if np.any(n == 0.0):
        raise DegenerateInputError(f"axis has zero length at index {int(np.argmin(n))}")
    ang = np.atleast_1d(np.asarray(angle, dtype=np.float64))
    if ang.ndim != 1 or (ang.shape[0] != a.shape[0] and 1 not in (ang.shape[0], a.shape[0])):
        raise ValueError(f"angle must be a scalar or shape ({a.shape[0]},); got {np.shape(angle)}")
    if not np.all(np.isfinite(ang)):
        raise ValueError("angle holds NaN or Inf")
    r = a / n[:, None] * ang[:, None]
    return restore(_from_rotvec_impl(np.ascontiguousarray(r)), single and ang.shape[0] == 1)


def axis_angle_from_quaternion(q: ArrayLike) -> tuple[Array, Array | float]:
    """Unit axis (3,)/(N, 3) and angle (rad, in [0, π]) of unit quaternions.

    For the identity the axis is undefined; ``[1, 0, 0]`` is returned with angle 0.

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Unit quaternions ``[w, x, y, z]``.

    Returns
    -------
    axis : ndarray, shape (3,) or (N, 3)
        Unit rotation axes.
    angle : float or ndarray, shape (N,)
        Rotation angles in rad, in [0, π]; a float for a single quaternion.

    Raises
    ------
    NotUnitQuaternionError
        If ``q`` is not unit norm.
    """
    b, single = as_batch(q, "q", (4,))
    check_unit_quaternions(b, "q")
    r = _to_rotvec_impl(b)
    ang = np.linalg.norm(r, axis=1)
    axis = np.tile(np.array([1.0, 0.0, 0.0]), (len(b), 1))
    nz = ang > 0.0
    axis[nz] = r[nz] / ang[nz, None]
    if single:
        return axis[0], float(ang[0])
    return axis, ang


def xyzw_from_wxyz(q: ArrayLike) -> Array:
    """Reorder scalar-first ``[w, x, y, z]`` to scalar-last ``[x, y, z, w]`` (scipy's order).

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Quaternions ``[w, x, y, z]``; any norm, NaN passes through.

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
        The same quaternions as ``[x, y, z, w]``.
    """
    b, single = as_batch(q, "q", (4,), finite=False)
    return restore(np.ascontiguousarray(b[:, [1, 2, 3, 0]]), single)


def wxyz_from_xyzw(q: ArrayLike) -> Array:
    """Reorder scalar-last ``[x, y, z, w]`` (scipy's order) to poise's ``[w, x, y, z]``.

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Quaternions ``[x, y, z, w]``; any norm, NaN passes through.

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
        The same quaternions as ``[w, x, y, z]``.
    """
    b, single = as_batch(q, "q", (4,), finite=False)
    return restore(np.ascontiguousarray(b[:, [3, 0, 1, 2]]), single)


def scipy_from_quaternion(q: ArrayLike):  # noqa: ANN201 - scipy type, imported lazily
    """A :class:`scipy.spatial.transform.Rotation` of poise quaternions (same meaning).

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Unit quaternions ``[w, x, y, z]`` (body → Earth).

    Returns
    -------
    scipy.spatial.transform.Rotation
        A single rotation for shape (4,), else a stack of N.

    Raises
    ------
    NotUnitQuaternionError
        If ``q`` is not unit norm.
    """
    from scipy.spatial.transform import Rotation

    b, single = as_batch(q, "q", (4,))
    check_unit_quaternions(b, "q")
    xyzw = b[:, [1, 2, 3, 0]]
    return Rotation.from_quat(xyzw[0] if single else xyzw)


def quaternion_from_scipy(rotation) -> Array:  # noqa: ANN001 - scipy type
    """Poise quaternions ``[w, x, y, z]`` of a scipy ``Rotation`` (same body → Earth meaning).

    Parameters
    ----------
    rotation : scipy.spatial.transform.Rotation
        A single rotation or a stack of them.

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
        Unit quaternions, shape (4,) for a single rotation.
    """
    return wxyz_from_xyzw(rotation.as_quat())
