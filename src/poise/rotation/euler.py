r"""Euler angles: elementary rotations and all twelve sequences, intrinsic and extrinsic.

``seq`` is three axis letters, case-insensitive (``"ZYX"`` and ``"zyx"`` are the same); whether
the rotations are intrinsic (about the moving body axes) or extrinsic (about the fixed Earth
axes) is the explicit ``extrinsic`` keyword, *not* the letter case as in scipy. Angles are in
rad, stored in sequence order: ``angles[..., i]`` is the angle about axis ``seq[i]``.

- intrinsic ``"ZYX"`` (the default, yaw–pitch–roll): :math:`R = R_z(a_0) R_y(a_1) R_x(a_2)`;
- extrinsic ``"XYZ"`` with angles ``(a, b, c)``: :math:`R = R_z(c) R_y(b) R_x(a)` (first
  about fixed x, then fixed y, then fixed z), i.e. the same rotation as intrinsic ``"ZYX"``
  with the angles reversed.

Returned angles (as in scipy): first and third in :math:`(-\pi, \pi]`; middle in
:math:`[-\pi/2, \pi/2]` for the six Tait–Bryan sequences (three different axes) and in
:math:`[0, \pi]` for the six proper Euler sequences (first axis = third axis).

Quaternion → Euler uses the direct, general method of Bernardes & Viollet (2022, PLoS ONE 17:
e0276302), written as branch-free numba code with a vectorisable ``atan2``; at (or within
``gimbal_tol`` of) gimbal lock the third angle is set to 0 and the whole rotation about the
locked axis goes into the first angle, with a :class:`~poise.errors.GimbalLockWarning`.

Thesis slips corrected here (ch. 2.1): the printed :math:`R_z` of (2.1) has its sine signs
transposed (it is the passive, frame rotation, unlike the printed :math:`R_x, R_y`); two
entries of the product (2.2) are wrong; the ``atan`` numerators of (2.14) miss a factor 2 on
the whole sum and need ``atan2`` to cover :math:`(-\pi, \pi]`.
"""

from __future__ import annotations

import warnings
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._validate import (
    UNIT_NORM_ATOL,
    as_batch,
    check_finite,
    check_unit_quaternions,
    restore,
)
from poise.errors import GimbalLockWarning, InputShapeError
from poise.rotation._euler_kernels import (
    _PIO2,
    GIMBAL_TOL,
    _euler_from_quat_impl,
    _matrix_from_euler_impl,
    _quat_from_euler_impl,
    euler_zyx_from_quat,
    quat_from_euler_zyx,
)
from poise.rotation.dcm import (
    ROTATION_MATRIX_ATOL,
    _count_non_rotations_impl,
    _quat_from_matrix_impl,
    check_rotation_matrix,
)

__all__ = [
    "EULER_SEQUENCES",
    "GIMBAL_TOL",
    "rotation_matrix_x",
    "rotation_matrix_y",
    "rotation_matrix_z",
    "quaternion_from_euler",
    "euler_from_quaternion",
    "matrix_from_euler",
    "euler_from_matrix",
    "quaternion_from_rpy",
    "rpy_from_quaternion",
    "euler_zyx_from_quat",
    "quat_from_euler_zyx",
]

Array = NDArray[np.float64]

#: The twelve valid sequences: six Tait–Bryan, then six proper Euler.
EULER_SEQUENCES = (
    *("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"),
    *("XYX", "XZX", "YXY", "YZY", "ZXZ", "ZYZ"),
)


# --------------------------------------------------------------------------------------------
# sequences
# --------------------------------------------------------------------------------------------
class _Seq(NamedTuple):
    label: str  # e.g. "intrinsic ZYX"
    proper: bool
    qaxes: tuple[int, int, int]  # Euler → quaternion: q = q_ax0 ⊗ q_ax1 ⊗ q_ax2 ...
    cols: tuple[int, int, int]  # ... of the angles in these columns
    m: tuple[tuple[float, ...], ...]  # quaternion → (a, b, c, d) of Bernardes–Viollet
    eps: float
    off: float
    rev: bool


_SEQ_HELP = "a 3-letter string of axes x, y, z with no two adjacent equal, e.g. 'ZYX' or 'zxz'"


@lru_cache(maxsize=64)
def _parse_seq_cached(s: str, extrinsic: bool) -> _Seq:
    axes = tuple("XYZ".index(ch) for ch in s)
    ex = axes if extrinsic else axes[::-1]  # extrinsic form: q = q_k(θ3) q_j(θ2) q_i(θ1)
    i, j, k = ex
    proper = i == k
    if proper:
        k = 3 - i - j
    eps = float((i - j) * (j - k) * (k - i) // 2)  # sign of the permutation (i, j, k)
    rows = np.zeros((4, 4))
    if proper:
        rows[0, 0] = 1.0
        rows[1, i + 1] = 1.0
        rows[2, j + 1] = 1.0
        rows[3, k + 1] = eps
    else:
        rows[0, 0], rows[0, j + 1] = 1.0, -1.0
        rows[1, i + 1], rows[1, k + 1] = 1.0, eps
        rows[2, 0], rows[2, j + 1] = 1.0, 1.0
        rows[3, i + 1], rows[3, k + 1] = -1.0, eps
    return _Seq(
        label=f"{'extrinsic' if extrinsic else 'intrinsic'} {s}",
        proper=proper,
        qaxes=ex[::-1],
        cols=(2, 1, 0) if extrinsic else (0, 1, 2),
        m=tuple(tuple(float(v) for v in r) for r in rows),
        eps=1.0 if proper else eps,
        off=0.0 if proper else _PIO2,
        rev=not extrinsic,
    )


def _parse_seq(seq: object, extrinsic: object) -> _Seq:
    if not isinstance(seq, str):
        raise ValueError(f"seq must be {_SEQ_HELP}; got {type(seq).__name__}")
    s = seq.upper()
    if len(s) != 3 or any(ch not in "XYZ" for ch in s):
        raise ValueError(f"seq must be {_SEQ_HELP}; got {seq!r}")
    if s[0] == s[1] or s[1] == s[2]:
        raise ValueError(
            f"seq {seq!r} repeats an axis in adjacent rotations; it must be {_SEQ_HELP}"
        )
    if not isinstance(extrinsic, bool | np.bool_):
        raise ValueError(f"extrinsic must be True or False; got {extrinsic!r}")
    return _parse_seq_cached(s, bool(extrinsic))


def _check_tol(gimbal_tol: float) -> float:
    tol = float(gimbal_tol)
    if not 0.0 <= tol < 0.1:
        raise ValueError(f"gimbal_tol must be in [0, 0.1) rad; got {gimbal_tol!r}")
    return tol


def _euler_from_batch(
    b: Array,
    p: _Seq,
    tol: float,
    return_flags: bool,
    single: bool,
    *,
    check_unit: bool = True,
    stacklevel: int = 3,
) -> Array | tuple[Array, Array]:
    """Checked core of the quaternion → Euler conversions (``b`` is a finite (N, 4) batch)."""
    unit_atol = UNIT_NORM_ATOL if check_unit else np.inf
    angles = np.empty((len(b), 3))
    lock = np.empty(len(b), dtype=np.bool_)
    n_lock, n_bad = _euler_from_quat_impl(
        np.ascontiguousarray(b).reshape(-1), np.array(p.m), p.eps, p.off, p.rev, tol, unit_atol,
        angles.reshape(-1), lock,
    )  # fmt: skip
    if n_bad:
        check_unit_quaternions(b, "q")  # raises, naming the worst sample
    if return_flags:
        return restore(angles, single), restore(lock, single)
    if n_lock:
        first = int(np.argmax(lock))
        sing = "0 or π" if p.proper else "±π/2"
        warnings.warn(
            f"gimbal lock ({p.label}) in {n_lock} of {lock.size} sample(s), first at index "
            f"{first}: middle angle within {tol:g} rad of {sing}; third angle set to 0, the "
            "first carries the rotation about the locked axis (return_flags=True gives the mask)",
            GimbalLockWarning,
            stacklevel=stacklevel,
        )
    return restore(angles, single)


# --------------------------------------------------------------------------------------------
# checked public API
# --------------------------------------------------------------------------------------------
def _elementary(angle: ArrayLike, axis: int) -> Array:
    try:
        arr = np.asarray(angle, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputShapeError(f"angle must be numeric; got {type(angle).__name__}") from exc
    if arr.ndim > 1:
        raise InputShapeError(f"angle must be a scalar or have shape (N,); got {arr.shape}")
    a = arr.reshape(-1)
    check_finite(a, "angle")
    c, s = np.cos(a), np.sin(a)
    i, j = (axis + 1) % 3, (axis + 2) % 3
    out = np.zeros((a.size, 3, 3))
    out[:, axis, axis] = 1.0
    out[:, i, i] = c
    out[:, j, j] = c
    out[:, j, i] = s
    out[:, i, j] = -s
    return out[0] if arr.ndim == 0 else out


def rotation_matrix_x(angle: ArrayLike) -> Array:
    r"""Active rotation by ``angle`` (rad) about x: :math:`R_x = [[1,0,0],[0,c,-s],[0,s,c]]`.

    Right-handed; maps body vectors to the Earth frame (``v_E = R v_B``). Thesis eq. (2.1).

    Parameters
    ----------
    angle : float or array_like, shape (N,)
        Rotation angle in rad.

    Returns
    -------
    ndarray, shape (3, 3) or (N, 3, 3)
    """
    return _elementary(angle, 0)


def rotation_matrix_y(angle: ArrayLike) -> Array:
    r"""Active rotation by ``angle`` (rad) about y: :math:`R_y = [[c,0,s],[0,1,0],[-s,0,c]]`.

    Right-handed, body → Earth. Thesis eq. (2.1).

    Parameters
    ----------
    angle : float or array_like, shape (N,)
        Rotation angle in rad.

    Returns
    -------
    ndarray, shape (3, 3) or (N, 3, 3)
    """
    return _elementary(angle, 1)


def rotation_matrix_z(angle: ArrayLike) -> Array:
    r"""Active rotation by ``angle`` (rad) about z: :math:`R_z = [[c,-s,0],[s,c,0],[0,0,1]]`.

    Right-handed, body → Earth, so ``rotation_matrix_z(π/2) @ [1, 0, 0] = [0, 1, 0]``.
    Thesis eq. (2.1) prints :math:`R_z = [[c,s,0],[-s,c,0],[0,0,1]]`, the transpose (a
    passive rotation, inconsistent with its :math:`R_x, R_y`); this is the corrected, active
    form.

    Parameters
    ----------
    angle : float or array_like, shape (N,)
        Rotation angle in rad.

    Returns
    -------
    ndarray, shape (3, 3) or (N, 3, 3)
    """
    return _elementary(angle, 2)


def quaternion_from_euler(angles: ArrayLike, seq: str = "ZYX", *, extrinsic: bool = False) -> Array:
    r"""Unit quaternion (``w ≥ 0``) of Euler angles.

    Intrinsic ``seq = "ABC"``: :math:`q = q_A(a_0) \otimes q_B(a_1) \otimes q_C(a_2)`,
    i.e. :math:`R = R_A(a_0) R_B(a_1) R_C(a_2)`; extrinsic: :math:`R = R_C(a_2) R_B(a_1)
    R_A(a_0)`. For the default, :math:`R = R_z(\psi) R_y(\theta) R_x(\phi)` — thesis (2.2),
    whose printed entries (0, 1) and (1, 2) are wrong; correctly they are
    :math:`s_\phi s_\theta c_\psi - c_\phi s_\psi` and :math:`c_\phi s_\theta s_\psi -
    s_\phi c_\psi` (see :func:`matrix_from_euler`).

    Parameters
    ----------
    angles : array_like, shape (3,) or (N, 3)
        Angles in rad, in sequence order (``angles[..., i]`` about axis ``seq[i]``); any
        finite value (no range restriction).
    seq : str, default "ZYX"
        Three axis letters, case-insensitive; one of :data:`EULER_SEQUENCES`.
    extrinsic : bool, default False
        Rotations about the fixed axes instead of the moving ones.

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
        ``[w, x, y, z]`` with ``w ≥ 0``.
    """
    p = _parse_seq(seq, extrinsic)
    b, single = as_batch(angles, "angles", (3,))
    return restore(_quat_from_euler_impl(b, *p.qaxes, *p.cols), single)


def matrix_from_euler(angles: ArrayLike, seq: str = "ZYX", *, extrinsic: bool = False) -> Array:
    r"""Rotation matrix (``v_E = R v_B``) of Euler angles; arguments as :func:`quaternion_from_euler`.

    For intrinsic ``"ZYX"`` with ``[ψ, θ, φ]`` this is the product of thesis (2.2), corrected:

    .. math::
        R = \begin{pmatrix}
        c_\theta c_\psi & s_\phi s_\theta c_\psi - c_\phi s_\psi & c_\phi s_\theta c_\psi + s_\phi s_\psi \\
        c_\theta s_\psi & s_\phi s_\theta s_\psi + c_\phi c_\psi & c_\phi s_\theta s_\psi - s_\phi c_\psi \\
        -s_\theta & s_\phi c_\theta & c_\phi c_\theta
        \end{pmatrix}

    Parameters
    ----------
    angles : array_like, shape (3,) or (N, 3)
        Angles in rad, in sequence order (``angles[..., i]`` about axis ``seq[i]``); any
        finite value.
    seq : str, default "ZYX"
        Three axis letters, case-insensitive; one of :data:`EULER_SEQUENCES`.
    extrinsic : bool, default False
        Rotations about the fixed axes instead of the moving ones.

    Returns
    -------
    ndarray, shape (3, 3) or (N, 3, 3)

    Raises
    ------
    ValueError
        If ``seq`` is not a valid sequence or ``extrinsic`` is not a bool.
    """  # noqa: E501
    p = _parse_seq(seq, extrinsic)
    b, single = as_batch(angles, "angles", (3,))
    return restore(_matrix_from_euler_impl(b, *p.qaxes, *p.cols), single)


def euler_from_quaternion(
    q: ArrayLike,
    seq: str = "ZYX",
    *,
    extrinsic: bool = False,
    return_flags: bool = False,
    gimbal_tol: float = GIMBAL_TOL,
) -> Array | tuple[Array, Array]:
    r"""Euler angles of unit quaternions, any of the twelve sequences (thesis 2.14, corrected).

    Direct method of Bernardes & Viollet (2022): no matrix, no ``asin`` (accurate near the
    singularity), never NaN. For intrinsic ``"ZYX"`` it reduces to the thesis's (2.14) with
    the factor 2 on the whole numerator, which (2.14) misses, and ``atan2`` in place of
    ``atan``: :math:`\phi = \mathrm{atan2}(2(wx + yz), w^2 - x^2 - y^2 + z^2)`,
    :math:`\psi = \mathrm{atan2}(2(wz + xy), w^2 + x^2 - y^2 - z^2)`,
    :math:`\theta = \mathrm{asin}(2(wy - xz))` (computed without ``asin``).

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Unit quaternions ``[w, x, y, z]`` (``|q| − 1`` up to 1e-6; the result is scale-free).
    seq : str, default "ZYX"
        Three axis letters, case-insensitive; one of :data:`EULER_SEQUENCES`.
    extrinsic : bool, default False
        Rotations about the fixed axes instead of the moving ones.
    return_flags : bool, default False
        Also return the gimbal-lock mask, and do not warn.
    gimbal_tol : float, default 1e-7
        Gimbal lock when the middle angle is within this (rad) of ±π/2 (Tait–Bryan) or of 0
        or π (proper Euler). Then the third angle is set to 0 and the first carries the whole
        rotation about the locked axis, so the angles reproduce the rotation exactly at lock
        and to within about ``gimbal_tol`` rad near it.

    Returns
    -------
    angles : ndarray, shape (3,) or (N, 3)
        Angles in rad, sequence order. First and third in (−π, π]; middle in [−π/2, π/2]
        (Tait–Bryan) or [0, π] (proper Euler), as scipy.
    gimbal_mask : ndarray of bool, shape (N,) (a bool for one quaternion)
        Only with ``return_flags=True``: True where gimbal lock was detected.

    Warns
    -----
    GimbalLockWarning
        Once per call if any sample is at gimbal lock (unless ``return_flags``), with the
        count and the first index.
    """
    p = _parse_seq(seq, extrinsic)
    tol = _check_tol(gimbal_tol)
    b, single = as_batch(q, "q", (4,))
    return _euler_from_batch(b, p, tol, return_flags, single)


def euler_from_matrix(
    m: ArrayLike,
    seq: str = "ZYX",
    *,
    extrinsic: bool = False,
    return_flags: bool = False,
    gimbal_tol: float = GIMBAL_TOL,
    check: bool = True,
) -> Array | tuple[Array, Array]:
    """Euler angles of rotation matrices (Shepperd's quaternion, then as a quaternion).

    Parameters
    ----------
    m : array_like, shape (3, 3) or (N, 3, 3)
        Rotation matrices, ``v_E = R v_B``.
    seq, extrinsic, return_flags, gimbal_tol
        As :func:`euler_from_quaternion`.
    check : bool, default True
        Refuse matrices that are not rotations (to 1e-6).

    Returns
    -------
    angles : ndarray, shape (3,) or (N, 3)
        As :func:`euler_from_quaternion` (and the gimbal mask with ``return_flags``).
    """
    p = _parse_seq(seq, extrinsic)
    tol = _check_tol(gimbal_tol)
    b, single = as_batch(m, "m", (3, 3))
    if check and _count_non_rotations_impl(b, ROTATION_MATRIX_ATOL):
        check_rotation_matrix(b, "m")  # raises, naming the first bad sample
    q = _quat_from_matrix_impl(b)
    return _euler_from_batch(q, p, tol, return_flags, single, check_unit=False)


def quaternion_from_rpy(rpy: ArrayLike) -> Array:
    r"""Unit quaternion (``w ≥ 0``) of ``[roll, pitch, yaw]`` (rad), the default Z-Y-X convention.

    ``R = Rz(yaw) Ry(pitch) Rx(roll)``; note the *storage* order ``[roll, pitch, yaw]`` is the
    reverse of :func:`quaternion_from_euler`'s sequence order ``[yaw, pitch, roll]``.

    Parameters
    ----------
    rpy : array_like, shape (3,) or (N, 3)
        ``[roll φ, pitch θ, yaw ψ]`` in rad.

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
    """
    b, single = as_batch(rpy, "rpy", (3,))
    return restore(_quat_from_euler_impl(b, 2, 1, 0, 2, 1, 0), single)


def rpy_from_quaternion(
    q: ArrayLike, *, return_flags: bool = False, gimbal_tol: float = GIMBAL_TOL
) -> Array | tuple[Array, Array]:
    """``[roll, pitch, yaw]`` (rad) of unit quaternions, the default Z-Y-X convention.

    Equal to ``euler_from_quaternion(q, "ZYX")[..., ::-1]`` (same ranges, same gimbal-lock
    handling: at ``|pitch| = π/2`` roll is set to 0 and yaw carries the rotation).

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Unit quaternions ``[w, x, y, z]``.
    return_flags, gimbal_tol
        As :func:`euler_from_quaternion`.

    Returns
    -------
    rpy : ndarray, shape (3,) or (N, 3)
        ``[roll φ, pitch θ, yaw ψ]``: roll and yaw in (−π, π], pitch in [−π/2, π/2] (and the
        gimbal mask with ``return_flags``).
    """
    p = _parse_seq("ZYX", False)
    tol = _check_tol(gimbal_tol)
    b, single = as_batch(q, "q", (4,))
    res = _euler_from_batch(b, p, tol, return_flags, False)
    angles, lock = res if isinstance(res, tuple) else (res, None)
    rpy = restore(np.ascontiguousarray(angles[:, ::-1]), single)
    return rpy if lock is None else (rpy, restore(lock, single))
