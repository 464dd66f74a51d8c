r"""Quaternion algebra, vectorised over ``(N, 4)``.

Quaternions are ``[w, x, y, z]`` with the Hamilton product; a unit quaternion ``q`` maps
body-frame vectors to the Earth frame, :math:`v_E = q \otimes v_B \otimes q^*` (thesis 2.7–2.13,
:mod:`poise.conventions`). Every function accepts one quaternion, shape ``(4,)``, or a batch,
shape ``(N, 4)``, and returns the same layout. Functions whose meaning needs a unit quaternion
refuse non-unit input with :class:`~poise.errors.NotUnitQuaternionError`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._jit import njit
from poise._validate import as_batch, check_unit_quaternions, restore
from poise.errors import DegenerateInputError
from poise.rotation.kernels import qexp_rotvec, qlog_rotvec, qmul, qrot

__all__ = [
    "quat_identity",
    "quat_multiply",
    "quat_compose",
    "quat_conjugate",
    "quat_inverse",
    "quat_norm",
    "quat_normalize",
    "quat_exp",
    "quat_log",
    "quat_power",
    "quat_slerp",
    "quat_distance",
    "quat_canonical",
    "quat_rotate",
    "quat_rotate_inverse",
]

Array = NDArray[np.float64]


# --------------------------------------------------------------------------------------------
# kernels (unchecked)
# --------------------------------------------------------------------------------------------
@njit(cache=True)
def _multiply_impl(a: Array, b: Array) -> Array:
    n = max(a.shape[0], b.shape[0])
    out = np.empty((n, 4))
    sa = 0 if a.shape[0] == 1 else 1
    sb = 0 if b.shape[0] == 1 else 1
    for i in range(n):
        j = i * sa
        k = i * sb
        w, x, y, z = qmul(a[j, 0], a[j, 1], a[j, 2], a[j, 3], b[k, 0], b[k, 1], b[k, 2], b[k, 3])
        out[i, 0] = w
        out[i, 1] = x
        out[i, 2] = y
        out[i, 3] = z
    return out


@njit(cache=True)
def _rotate_impl(q: Array, v: Array, inverse: bool) -> Array:
    n = max(q.shape[0], v.shape[0])
    out = np.empty((n, 3))
    sq = 0 if q.shape[0] == 1 else 1
    sv = 0 if v.shape[0] == 1 else 1
    sign = -1.0 if inverse else 1.0
    for i in range(n):
        j = i * sq
        k = i * sv
        x, y, z = qrot(
            q[j, 0], sign * q[j, 1], sign * q[j, 2], sign * q[j, 3], v[k, 0], v[k, 1], v[k, 2]
        )
        out[i, 0] = x
        out[i, 1] = y
        out[i, 2] = z
    return out


@njit(cache=True)
def _exp_impl(q: Array) -> Array:
    out = np.empty_like(q)
    for i in range(q.shape[0]):
        ew = math.exp(q[i, 0])
        c, x, y, z = qexp_rotvec(2.0 * q[i, 1], 2.0 * q[i, 2], 2.0 * q[i, 3])
        out[i, 0] = ew * c
        out[i, 1] = ew * x
        out[i, 2] = ew * y
        out[i, 3] = ew * z
    return out


@njit(cache=True)
def _log_impl(q: Array) -> Array:
    out = np.empty_like(q)
    for i in range(q.shape[0]):
        w, x, y, z = q[i, 0], q[i, 1], q[i, 2], q[i, 3]
        nq = math.sqrt(w * w + x * x + y * y + z * z)
        vn = math.sqrt(x * x + y * y + z * z)
        out[i, 0] = math.log(nq)
        # angle of the versor q/|q| in [0, π]; log's vector part is that angle times the axis
        ang = math.atan2(vn, w)
        k = ang / vn if vn > 1e-300 else 1.0 / nq
        out[i, 1] = k * x
        out[i, 2] = k * y
        out[i, 3] = k * z
    return out


@njit(cache=True)
def _power_impl(q: Array, t: Array) -> Array:
    n = max(q.shape[0], t.shape[0])
    out = np.empty((n, 4))
    sq = 0 if q.shape[0] == 1 else 1
    st = 0 if t.shape[0] == 1 else 1
    for i in range(n):
        j = i * sq
        w, x, y, z = q[j, 0], q[j, 1], q[j, 2], q[j, 3]
        vn = math.sqrt(x * x + y * y + z * z)
        half = math.atan2(vn, w)  # in [0, π]: q^t follows q's own sign, not the shortest arc
        a = t[i * st] * half
        out[i, 0] = math.cos(a)
        if vn > 1e-300:
            s = math.sin(a) / vn
            out[i, 1] = s * x
            out[i, 2] = s * y
            out[i, 3] = s * z
        else:
            # q = ±1: for -1 (a 2π turn) the axis is arbitrary; take z so q^t stays unit
            out[i, 1] = 0.0
            out[i, 2] = 0.0
            out[i, 3] = 0.0 if w >= 0.0 else math.sin(a)
    return out


@njit(cache=True)
def _slerp_impl(q0: Array, q1: Array, t: Array) -> Array:
    n = max(q0.shape[0], q1.shape[0], t.shape[0])
    out = np.empty((n, 4))
    s0 = 0 if q0.shape[0] == 1 else 1
    s1 = 0 if q1.shape[0] == 1 else 1
    st = 0 if t.shape[0] == 1 else 1
    for i in range(n):
        a = q0[i * s0]
        b = q1[i * s1]
        # relative rotation d = a* ⊗ b, taken on the shortest arc
        dw, dx, dy, dz = qmul(a[0], -a[1], -a[2], -a[3], b[0], b[1], b[2], b[3])
        if dw < 0.0:
            dw, dx, dy, dz = -dw, -dx, -dy, -dz
        rx, ry, rz = qlog_rotvec(dw, dx, dy, dz)
        tt = t[i * st]
        ew, ex, ey, ez = qexp_rotvec(tt * rx, tt * ry, tt * rz)
        w, x, y, z = qmul(a[0], a[1], a[2], a[3], ew, ex, ey, ez)
        out[i, 0] = w
        out[i, 1] = x
        out[i, 2] = y
        out[i, 3] = z
    return out


@njit(cache=True)
def _distance_impl(a: Array, b: Array) -> Array:
    n = max(a.shape[0], b.shape[0])
    out = np.empty(n)
    sa = 0 if a.shape[0] == 1 else 1
    sb = 0 if b.shape[0] == 1 else 1
    for i in range(n):
        j = i * sa
        k = i * sb
        dw, dx, dy, dz = qmul(
            a[j, 0], -a[j, 1], -a[j, 2], -a[j, 3], b[k, 0], b[k, 1], b[k, 2], b[k, 3]
        )
        out[i] = 2.0 * math.atan2(math.sqrt(dx * dx + dy * dy + dz * dz), abs(dw))
    return out


# --------------------------------------------------------------------------------------------
# checked public API
# --------------------------------------------------------------------------------------------
def _pair(a: ArrayLike, b: ArrayLike, na: str, nb: str) -> tuple[Array, Array, bool]:
    qa, sa = as_batch(a, na, (4,))
    qb, sb = as_batch(b, nb, (4,))
    if qa.shape[0] != qb.shape[0] and 1 not in (qa.shape[0], qb.shape[0]):
        raise ValueError(f"{na} and {nb} have different lengths: {qa.shape[0]} and {qb.shape[0]}")
    return qa, qb, sa and sb


def quat_identity(n: int | None = None) -> Array:
    """Identity quaternion ``[1, 0, 0, 0]``, shape (4,), or ``n`` of them, shape (n, 4).

    Parameters
    ----------
    n : int or None, default None
        Number of identity quaternions; None gives a single one.

    Returns
    -------
    ndarray, shape (4,) or (n, 4)
    """
    if n is None:
        return np.array([1.0, 0.0, 0.0, 0.0])
    out = np.zeros((n, 4))
    out[:, 0] = 1.0
    return out


def quat_multiply(a: ArrayLike, b: ArrayLike) -> Array:
    r"""Hamilton product :math:`a \otimes b` (thesis eq. 2.13).

    Parameters
    ----------
    a, b : array_like, shape (4,) or (N, 4)
        Quaternions ``[w, x, y, z]``; a single one broadcasts against a batch.

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
    """
    qa, qb, single = _pair(a, b, "a", "b")
    return restore(_multiply_impl(qa, qb), single)


def quat_compose(*qs: ArrayLike) -> Array:
    r"""Compose rotations: ``quat_compose(q1, q2, q3) = q1 ⊗ q2 ⊗ q3``.

    With the body → Earth meaning, ``q_EB = q_EA ⊗ q_AB``: the rightmost rotation is expressed
    in the frame produced by the ones to its left (intrinsic order).

    Parameters
    ----------
    *qs : array_like, shape (4,) or (N, 4)
        One or more quaternions ``[w, x, y, z]``, multiplied left to right with
        :func:`quat_multiply`; single ones broadcast against batches of a common length N.

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
        The product. With one argument, that argument as a float64 copy.

    Raises
    ------
    ValueError
        If no quaternion is given, or batches have different lengths.
    """
    if not qs:
        raise ValueError("quat_compose needs at least one quaternion")
    out = np.asarray(qs[0], dtype=np.float64)
    for q in qs[1:]:
        out = quat_multiply(out, q)
    return np.array(out, dtype=np.float64)


def quat_conjugate(q: ArrayLike) -> Array:
    """Conjugate ``[w, -x, -y, -z]`` (thesis eq. 2.11); the inverse of a unit quaternion.

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Quaternions ``[w, x, y, z]`` (any norm).

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
    """
    b, single = as_batch(q, "q", (4,))
    out = b.copy()
    out[:, 1:] *= -1.0
    return restore(out, single)


def quat_norm(q: ArrayLike) -> Array | float:
    """Euclidean norm ``|q|`` (thesis eq. 2.9), shape () or (N,).

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Quaternions ``[w, x, y, z]``.

    Returns
    -------
    float or ndarray, shape (N,)
        A float for a single quaternion.
    """
    b, single = as_batch(q, "q", (4,))
    n = np.sqrt(np.einsum("ij,ij->i", b, b))
    return float(n[0]) if single else n


def quat_inverse(q: ArrayLike) -> Array:
    """Inverse ``q* / |q|²`` of any non-zero quaternion.

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Quaternions ``[w, x, y, z]``, none of them zero.

    Returns
    -------
    ndarray, shape (4,) or (N, 4)

    Raises
    ------
    DegenerateInputError
        If a quaternion is zero.
    """
    b, single = as_batch(q, "q", (4,))
    n2 = np.einsum("ij,ij->i", b, b)
    if np.any(n2 == 0.0):
        raise DegenerateInputError(f"q has zero norm at index {int(np.argmin(n2))}: no inverse")
    out = b.copy()
    out[:, 1:] *= -1.0
    out /= n2[:, None]
    return restore(out, single)


def quat_normalize(q: ArrayLike) -> Array:
    """Scale to unit norm. A zero quaternion cannot be normalised and raises.

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Quaternions ``[w, x, y, z]``, none of them zero.

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
        ``q / |q|``.

    Raises
    ------
    DegenerateInputError
        If a quaternion is zero.
    """
    b, single = as_batch(q, "q", (4,))
    n = np.sqrt(np.einsum("ij,ij->i", b, b))
    if np.any(n == 0.0):
        raise DegenerateInputError(
            f"q has zero norm at index {int(np.argmin(n))}: it has no direction to normalise to"
        )
    return restore(b / n[:, None], single)


def quat_exp(q: ArrayLike) -> Array:
    r"""Quaternion exponential :math:`e^{q} = e^{w}(\cos|v|, \hat v \sin|v|)`.

    For a pure quaternion ``(0, r/2)`` this is the unit quaternion of rotation vector ``r``.

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Quaternions ``[w, x, y, z]`` (any, not necessarily unit).

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
    """
    b, single = as_batch(q, "q", (4,))
    return restore(_exp_impl(b), single)


def quat_log(q: ArrayLike) -> Array:
    r"""Quaternion logarithm :math:`\ln q = (\ln|q|, \hat v \,\mathrm{atan2}(|v|, w))`.

    The principal branch; for a unit quaternion the scalar part is zero and the vector part is
    half the rotation vector. ``quat_exp(quat_log(q)) == q`` for every non-zero ``q``.

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Quaternions ``[w, x, y, z]``, none of them zero.

    Returns
    -------
    ndarray, shape (4,) or (N, 4)

    Raises
    ------
    DegenerateInputError
        If a quaternion is zero.
    """
    b, single = as_batch(q, "q", (4,))
    n2 = np.einsum("ij,ij->i", b, b)
    if np.any(n2 == 0.0):
        raise DegenerateInputError(f"q has zero norm at index {int(np.argmin(n2))}: no logarithm")
    return restore(_log_impl(b), single)


def quat_power(q: ArrayLike, t: ArrayLike) -> Array:
    r"""Power :math:`q^t = e^{t \ln q}` of a unit quaternion: the rotation angle times ``t``.

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Unit quaternions.
    t : float or array_like, shape (N,)
        Exponent(s).
    """
    b, single = as_batch(q, "q", (4,))
    check_unit_quaternions(b, "q")
    tt = np.atleast_1d(np.asarray(t, dtype=np.float64))
    if tt.ndim != 1 or (tt.shape[0] != b.shape[0] and 1 not in (tt.shape[0], b.shape[0])):
        raise ValueError(f"t must be a scalar or shape ({b.shape[0]},); got {np.shape(t)}")
    return restore(_power_impl(b, tt), single and tt.shape[0] == 1)


def quat_slerp(q0: ArrayLike, q1: ArrayLike, t: ArrayLike) -> Array:
    r"""Spherical linear interpolation on the shortest arc: :math:`q_0 (q_0^* q_1)^t`.

    Parameters
    ----------
    q0, q1 : array_like, shape (4,) or (N, 4)
        Unit quaternions at ``t = 0`` and ``t = 1``.
    t : float or array_like, shape (M,)
        Interpolation parameter(s); with a single ``q0, q1`` and ``M`` values of ``t`` the
        result has shape (M, 4).
    """
    a, b, single = _pair(q0, q1, "q0", "q1")
    check_unit_quaternions(a, "q0")
    check_unit_quaternions(b, "q1")
    tt = np.atleast_1d(np.asarray(t, dtype=np.float64))
    if tt.ndim != 1:
        raise ValueError(f"t must be a scalar or 1-D; got shape {np.shape(t)}")
    n = max(a.shape[0], b.shape[0])
    if tt.shape[0] != n and 1 not in (tt.shape[0], n):
        raise ValueError(f"t has {tt.shape[0]} values for {n} quaternion pairs")
    return restore(_slerp_impl(a, b, tt), single and np.ndim(t) == 0)


def quat_distance(a: ArrayLike, b: ArrayLike) -> Array | float:
    """Angle (rad, in [0, π]) of the rotation between unit quaternions ``a`` and ``b``.

    Sign-invariant (``q`` and ``-q`` are the same rotation) and accurate for tiny angles.

    Parameters
    ----------
    a, b : array_like, shape (4,) or (N, 4)
        Unit quaternions; a single one broadcasts against a batch.

    Returns
    -------
    float or ndarray, shape (N,)
        Angle in rad; a float when both inputs are single quaternions.

    Raises
    ------
    NotUnitQuaternionError
        If ``a`` or ``b`` is not unit norm.
    """
    qa, qb, single = _pair(a, b, "a", "b")
    check_unit_quaternions(qa, "a")
    check_unit_quaternions(qb, "b")
    d = _distance_impl(qa, qb)
    return float(d[0]) if single else d


def quat_canonical(q: ArrayLike) -> Array:
    """The sign of ``q`` with ``w > 0`` (if ``w == 0``, the first non-zero component > 0).

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Quaternions ``[w, x, y, z]``; a zero quaternion is returned unchanged.

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
        ``q`` or ``-q``, row by row.
    """
    b, single = as_batch(q, "q", (4,))
    lead = np.zeros(len(b))
    for col in range(4):
        undecided = lead == 0.0
        lead[undecided] = b[undecided, col]
    out = np.where((lead < 0.0)[:, None], -b, b)
    return restore(out, single)


def quat_rotate(q: ArrayLike, v: ArrayLike) -> Array:
    r"""Rotate vectors by unit quaternions, :math:`q \otimes v \otimes q^*` (body → Earth).

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Unit quaternions.
    v : array_like, shape (3,) or (N, 3)
        Vectors in the body frame (any unit).

    Returns
    -------
    ndarray, shape (3,) or (N, 3)
        The vectors in the Earth frame.
    """
    b, sq = as_batch(q, "q", (4,))
    check_unit_quaternions(b, "q")
    vv, sv = as_batch(v, "v", (3,))
    if b.shape[0] != vv.shape[0] and 1 not in (b.shape[0], vv.shape[0]):
        raise ValueError(f"q and v have different lengths: {b.shape[0]} and {vv.shape[0]}")
    return restore(_rotate_impl(b, vv, False), sq and sv)


def quat_rotate_inverse(q: ArrayLike, v: ArrayLike) -> Array:
    r"""Rotate vectors by the inverse, :math:`q^* \otimes v \otimes q` (Earth → body).

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Unit quaternions (body → Earth).
    v : array_like, shape (3,) or (N, 3)
        Vectors in the Earth frame (any unit).

    Returns
    -------
    ndarray, shape (3,) or (N, 3)
        The vectors in the body frame.

    Raises
    ------
    NotUnitQuaternionError
        If ``q`` is not unit norm.
    """
    b, sq = as_batch(q, "q", (4,))
    check_unit_quaternions(b, "q")
    vv, sv = as_batch(v, "v", (3,))
    if b.shape[0] != vv.shape[0] and 1 not in (b.shape[0], vv.shape[0]):
        raise ValueError(f"q and v have different lengths: {b.shape[0]} and {vv.shape[0]}")
    return restore(_rotate_impl(b, vv, True), sq and sv)
