r"""Full attitude from vector pairs: accelerometer + magnetometer (TRIAD), accelerometer alone,
and Wahba's problem for any number of weighted pairs (thesis 3.1; generalises 3.3–3.10).

Every function returns unit quaternions ``[w, x, y, z]`` (``w ≥ 0``) mapping body vectors to
the Earth frame (``v_E = q ⊗ v_B ⊗ q*``).

TRIAD construction (:func:`attitude_from_accel_mag`). At rest the accelerometer reads
:math:`f_B = R^T(g\,\hat u_E)`, so :math:`\hat u_B = f_B / |f_B|` is the Earth's up direction in
body coordinates in *every* frame. The magnetometer adds magnetic north:
:math:`\hat e_B = m_B \times \hat u_B / |m_B \times \hat u_B|` (east; the vertical part of the
field drops out) and :math:`\hat n_B = \hat u_B \times \hat e_B` (magnetic north). Declination
:math:`\delta` (positive east) turns them to true north by a rotation of :math:`+\delta` about
up: :math:`\hat n' = \cos\delta\,\hat n - \sin\delta\,\hat e`,
:math:`\hat e' = \cos\delta\,\hat e + \sin\delta\,\hat n`. Then
:math:`R = [\hat e_E\ \hat n_E\ \hat u_E]\,[\hat e'\ \hat n'\ \hat u_B]^T` with the frame's own
east/north/up unit vectors, which is how the Earth frame enters. The gravity direction is
matched exactly; the magnetometer only sets the rotation about it. The result equals the
Z-Y-X angles of :func:`poise.measure.roll_pitch_from_accel` and
:func:`poise.measure.yaw_from_mag`, but has no gimbal lock.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._jit import njit
from poise._validate import as_batch, check_finite, restore
from poise.errors import DegenerateInputError, InputShapeError
from poise.measure._common import (
    check_frame,
    check_nonzero,
    check_not_parallel,
    per_sample,
)
from poise.measure.tilt import roll_pitch_from_accel
from poise.rotation.dcm import quaternion_from_matrix
from poise.rotation.frames import Frame
from poise.rotation.kernels import qmul, qnormalize, quat_from_matrix_rows

__all__ = [
    "attitude_from_accel_mag",
    "attitude_from_accel",
    "attitude_from_vector_pairs",
    "quaternion_between_vectors",
    "WAHBA_RANK_TOL",
]

Array = NDArray[np.float64]

#: Ratio of the second to the first singular value of Wahba's attitude profile matrix at or
#: below which the pairs count as all parallel (for two unit pairs at angle ε it is ≈ ε²/4,
#: so directions closer than ~2e-5 rad are refused).
WAHBA_RANK_TOL = 1e-10


# ---------------------------------------------------------------------------------- kernels
@njit(cache=True)
def _triad_impl(acc: Array, mag: Array, decl: Array, axes: Array) -> Array:
    # axes: rows east, north, up of the Earth frame (frame coordinates)
    n = acc.shape[0]
    out = np.empty((n, 4))
    m = np.empty((3, 3))
    for i in range(n):
        ax, ay, az = acc[i, 0], acc[i, 1], acc[i, 2]
        na = math.sqrt(ax * ax + ay * ay + az * az)
        ux, uy, uz = ax / na, ay / na, az / na
        mx, my, mz = mag[i, 0], mag[i, 1], mag[i, 2]
        ex = my * uz - mz * uy
        ey = mz * ux - mx * uz
        ez = mx * uy - my * ux
        ne = math.sqrt(ex * ex + ey * ey + ez * ez)
        ex, ey, ez = ex / ne, ey / ne, ez / ne
        nx = uy * ez - uz * ey
        ny = uz * ex - ux * ez
        nz = ux * ey - uy * ex
        c = math.cos(decl[i])
        s = math.sin(decl[i])
        tex, tey, tez = c * ex + s * nx, c * ey + s * ny, c * ez + s * nz
        tnx, tny, tnz = c * nx - s * ex, c * ny - s * ey, c * nz - s * ez
        for j in range(3):
            m[j, 0] = axes[0, j] * tex + axes[1, j] * tnx + axes[2, j] * ux
            m[j, 1] = axes[0, j] * tey + axes[1, j] * tny + axes[2, j] * uy
            m[j, 2] = axes[0, j] * tez + axes[1, j] * tnz + axes[2, j] * uz
        q = quat_from_matrix_rows(
            m[0, 0], m[0, 1], m[0, 2], m[1, 0], m[1, 1], m[1, 2], m[2, 0], m[2, 1], m[2, 2]
        )
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = q
    return out


@njit(cache=True)
def _zyx_quat_impl(yaw: Array, rp: Array) -> Array:
    n = yaw.shape[0]
    out = np.empty((n, 4))
    for i in range(n):
        hz, hy, hx = 0.5 * yaw[i], 0.5 * rp[i, 1], 0.5 * rp[i, 0]
        a = qmul(math.cos(hz), 0.0, 0.0, math.sin(hz), math.cos(hy), 0.0, math.sin(hy), 0.0)
        w, x, y, z = qmul(a[0], a[1], a[2], a[3], math.cos(hx), math.sin(hx), 0.0, 0.0)
        if w < 0.0:
            w, x, y, z = -w, -x, -y, -z
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = qnormalize(w, x, y, z)
    return out


@njit(cache=True)
def _between_impl(a: Array, b: Array) -> Array:
    # minimal rotation taking unit a onto unit b
    n = a.shape[0]
    out = np.empty((n, 4))
    for i in range(n):
        ax, ay, az = a[i, 0], a[i, 1], a[i, 2]
        bx, by, bz = b[i, 0], b[i, 1], b[i, 2]
        d = ax * bx + ay * by + az * bz
        cx = ay * bz - az * by
        cy = az * bx - ax * bz
        cz = ax * by - ay * bx
        if d < 0.0 and math.sqrt(cx * cx + cy * cy + cz * cz) <= 1e-15:
            # antiparallel: half turn about an axis perpendicular to a
            if abs(ax) <= abs(ay) and abs(ax) <= abs(az):
                px, py, pz = 0.0, az, -ay
            elif abs(ay) <= abs(az):
                px, py, pz = -az, 0.0, ax
            else:
                px, py, pz = ay, -ax, 0.0
            out[i, 0], out[i, 1], out[i, 2], out[i, 3] = qnormalize(0.0, px, py, pz)
        else:
            out[i, 0], out[i, 1], out[i, 2], out[i, 3] = qnormalize(1.0 + d, cx, cy, cz)
    return out


# ----------------------------------------------------------------------------- public API
def _pair(acc: ArrayLike, mag: ArrayLike) -> tuple[Array, Array, bool]:
    a, single = as_batch(acc, "acc", (3,))
    m, _ = as_batch(mag, "mag", (3,))
    if a.shape != m.shape:
        raise InputShapeError(f"acc and mag must have the same shape; got {a.shape}, {m.shape}")
    return a, m, single


def attitude_from_accel_mag(
    acc: ArrayLike,
    mag: ArrayLike,
    *,
    frame: Frame = Frame.ENU,
    declination: ArrayLike = 0.0,
) -> Array:
    """Orientation (body → Earth) from one accelerometer and one magnetometer sample (TRIAD).

    See the module docstring for the construction. Gravity is matched exactly, the field only
    fixes the rotation about the vertical (its inclination does not matter).

    Parameters
    ----------
    acc : array_like, shape (3,) or (N, 3)
        Accelerometer samples (specific force, any unit), body frame, at rest.
    mag : array_like, shape (3,) or (N, 3)
        Magnetometer samples (any unit), same body frame.
    frame : Frame, default Frame.ENU
        Earth frame of the output orientation.
    declination : float or array_like, shape (N,), default 0.0
        Magnetic declination in rad, positive east (0: the result refers to magnetic north).

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
        Unit quaternions ``[w, x, y, z]``, ``w ≥ 0``.

    Raises
    ------
    DegenerateInputError
        Zero-norm ``acc`` or ``mag``, or ``mag`` (anti)parallel to gravity.
    """
    frame = check_frame(frame)
    a, m, single = _pair(acc, mag)
    na = check_nonzero(a, "acc", "the gravity direction")
    nm = check_nonzero(m, "mag", "the field direction")
    check_not_parallel(m, a / na[:, None], nm)
    decl = per_sample(declination, len(a), "declination")
    axes = np.ascontiguousarray(np.stack([frame.east, frame.north, frame.up]))
    return restore(_triad_impl(a, m, decl, axes), single)


def attitude_from_accel(acc: ArrayLike, *, frame: Frame = Frame.ENU, yaw: ArrayLike = 0.0) -> Array:
    """Orientation from the accelerometer alone (6-D: no heading), with a chosen yaw.

    ``q = q_z(yaw) ⊗ q_y(pitch) ⊗ q_x(roll)`` with roll and pitch from
    :func:`poise.measure.roll_pitch_from_accel` (thesis 3.3–3.5): the Z-Y-X orientation whose
    gravity direction matches ``acc``.

    Parameters
    ----------
    acc : array_like, shape (3,) or (N, 3)
        Accelerometer samples (specific force), body frame, at rest.
    frame : Frame, default Frame.ENU
        Earth frame of the output orientation and of the Euler angles.
    yaw : float or array_like, shape (N,), default 0.0
        Z-Y-X yaw in rad to use (unobservable from gravity).

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
        Unit quaternions ``[w, x, y, z]``, ``w ≥ 0``.
    """
    a, single = as_batch(acc, "acc", (3,))
    rp = roll_pitch_from_accel(a, frame=frame)
    y = per_sample(yaw, len(a), "yaw")
    return restore(_zyx_quat_impl(y, np.ascontiguousarray(rp)), single)


def quaternion_between_vectors(v_from: ArrayLike, v_to: ArrayLike) -> Array:
    """The minimal rotation (about ``v_from × v_to``) taking the direction of ``v_from`` onto
    that of ``v_to``: ``q ⊗ v̂_from ⊗ q* = v̂_to``.

    Parameters
    ----------
    v_from, v_to : array_like, shape (3,) or (N, 3)
        Non-zero vectors (only directions are used).

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
        Unit quaternions, ``w ≥ 0``. For antiparallel vectors the half turn is about an
        arbitrary axis perpendicular to ``v_from``.
    """
    a, single = as_batch(v_from, "v_from", (3,))
    b, _ = as_batch(v_to, "v_to", (3,))
    if a.shape != b.shape:
        raise InputShapeError(f"v_from and v_to must have the same shape; got {a.shape}, {b.shape}")
    na = check_nonzero(a, "v_from", "its direction")
    nb = check_nonzero(b, "v_to", "its direction")
    out = _between_impl(a / na[:, None], b / nb[:, None])
    return restore(out, single)


def _unit_pairs(x: ArrayLike, name: str) -> tuple[Array, bool]:
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputShapeError(f"{name} must be a numeric array") from exc
    if arr.ndim == 2 and arr.shape[1] == 3:
        single, arr = True, arr[None]
    elif arr.ndim == 3 and arr.shape[2] == 3:
        single = False
    else:
        raise InputShapeError(f"{name} must have shape (M, 3) or (N, M, 3); got {arr.shape}")
    check_finite(arr, name)
    norm = np.linalg.norm(arr, axis=2)
    if np.any(norm == 0.0):
        n, k = np.argwhere(norm == 0.0)[0]
        raise DegenerateInputError(f"{name} has a zero-norm vector (sample {n}, pair {k})")
    return arr / norm[..., None], single


def _wahba_rotation(
    body: ArrayLike,
    reference: ArrayLike,
    weights: ArrayLike | None = None,
    names: tuple[str, str] = ("body", "reference"),
) -> tuple[Array, Array, bool]:
    """Rotation matrices (N, 3, 3) solving Wahba's problem (checked).

    Internal workhorse of :func:`attitude_from_vector_pairs` and :mod:`poise.measure.alignment`.
    Returns ``(R, singular_values (N, 3), single)``.
    """
    b, single = _unit_pairs(body, names[0])
    r, single_r = _unit_pairs(reference, names[1])
    if r.shape[1:] != b.shape[1:] or (len(r) not in (1, len(b))):
        raise InputShapeError(
            f"{names[1]} must have shape (M, 3) or (N, M, 3) matching {names[0]}; got "
            f"{np.shape(reference)} for {names[0]} {np.shape(body)}"
        )
    n, m = len(b), b.shape[1]
    if m < 2:
        raise DegenerateInputError(
            f"too few vector pairs: got {m}, need at least 2 non-parallel pairs"
        )
    if weights is None:
        w = np.full((n, m), 1.0 / m)
    else:
        w = np.asarray(weights, dtype=np.float64)
        if w.shape not in ((m,), (n, m)):
            raise InputShapeError(f"weights must have shape ({m},) or ({n}, {m}); got {w.shape}")
        if not np.all(np.isfinite(w)) or np.any(w < 0.0):
            raise DegenerateInputError("weights must be finite and non-negative")
        w = np.broadcast_to(w, (n, m))
    prof = np.einsum("nm,nmi,nmj->nij", w, np.broadcast_to(r, b.shape), b)
    u, s, vt = np.linalg.svd(prof)
    bad = np.flatnonzero(~(s[:, 1] > WAHBA_RANK_TOL * s[:, 0]))
    if bad.size:
        raise DegenerateInputError(
            f"the weighted vector pairs are all parallel (or zero-weight) in {bad.size} "
            f"sample(s), first at {bad[0]}: the rotation about their common direction is "
            "undetermined; give at least 2 non-parallel pairs"
        )
    d = np.sign(np.linalg.det(u) * np.linalg.det(vt))
    u = u.copy()
    u[:, :, 2] *= d[:, None]
    return u @ vt, s, single and single_r


def attitude_from_vector_pairs(
    body: ArrayLike, reference: ArrayLike, weights: ArrayLike | None = None
) -> Array:
    r"""Orientation best mapping body vectors onto their reference directions (Wahba, SVD).

    Minimises :math:`\sum_k w_k |\hat r_k - R\,\hat b_k|^2` over rotations :math:`R` by the
    SVD of :math:`B = \sum_k w_k \hat r_k \hat b_k^T` (Markley's method, with the determinant
    correction so that :math:`\det R = +1`). Vectors are normalised first: only directions
    count, their relative trust is in ``weights``.

    Parameters
    ----------
    body : array_like, shape (M, 3) or (N, M, 3)
        Measured vectors in the body frame (e.g. accelerometer and magnetometer readings).
    reference : array_like, shape (M, 3) or (N, M, 3)
        The same physical vectors in the Earth frame (e.g. ``Frame.ENU.up`` and
        :func:`poise.measure.magnetic_reference`); an (M, 3) array is shared by all N samples.
    weights : array_like, shape (M,) or (N, M), optional
        Non-negative weights (default: equal).

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
        Unit quaternions ``[w, x, y, z]`` (``w ≥ 0``), body → Earth.

    Raises
    ------
    DegenerateInputError
        Fewer than 2 pairs, zero-norm vectors, negative weights, or all (weighted) pairs
        parallel, which leaves the rotation about that direction undetermined.
    """
    rot, _, single = _wahba_rotation(body, reference, weights)
    return restore(quaternion_from_matrix(rot, check=False), single)
