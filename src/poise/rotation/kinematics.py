r"""Gyroscope integration: body angular rate → orientation (thesis 3.1.3, eqs 3.11–3.20).

Every integrator here uses the same sample semantics:

- ``gyr[k]`` is the body-frame angular rate ω (rad/s) held constant over its step
  ``[t_k, t_k + dt_k]`` (zero-order hold); ``dt`` is one positive step (s) or one per sample.
- ``out[k]`` is the orientation *after* samples ``0..k``, i.e. at ``t_k + dt_k``; the initial
  orientation itself is not part of the output (prepend it if you need ``N + 1`` rows).

With ``q`` (and ``R``) mapping body vectors to the Earth frame, the kinematics are

.. math:: \dot R = R\,[\omega\times] \quad (3.18), \qquad
          \dot q = \tfrac12\, q \otimes (0, \omega) \quad (3.20, \text{corrected}).

The thesis's (3.20) omits the factor ½ (with it, a constant rate ω turns the body by |ω|t, as
it must). Five methods, in increasing faithfulness (:class:`IntegrationMethod`):

- naive Euler (3.11): the Euler angles advance by ``dt·ω`` — wrong unless one axis turns;
- Euler rates: the correct Euler-angle kinematics, forward Euler step (singular at gimbal lock);
- DCM (3.19): ``R ← R (I + dt [ω×])`` with polar re-orthonormalisation;
- quaternion, first order: ``q ← normalize(q + ½ dt q ⊗ (0, ω))``;
- quaternion, exact: ``q ← q ⊗ exp(½ dt ω)``, exact for a rate held constant over the step.

The (3.11) integrator :func:`~poise.rotation.integrate_euler_naive` and the non-commutativity
of rotations (3.17), which is why it fails, live in :mod:`poise.rotation.noncommutativity`.
"""

from __future__ import annotations

import enum
import math
import warnings

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from poise._validate import as_batch, check_finite, check_unit_quaternions, restore
from poise.errors import GimbalLockWarning, InputShapeError, PoiseError
from poise.rotation.dcm import check_rotation_matrix, orthonormalize, quaternion_from_matrix
from poise.rotation.kernels import qexp_rotvec, qmatrix_into, qmul

__all__ = [
    "IntegrationMethod",
    "integrate_euler_rates",
    "integrate_dcm",
    "integrate_quaternion",
    "integrate_gyro",
    "EULER_RATES_GIMBAL_TOL",
]

Array = NDArray[np.float64]

#: Default distance (rad) of the pitch from ±π/2 within which :func:`integrate_euler_rates`
#: treats a step as singular (gimbal lock).
EULER_RATES_GIMBAL_TOL = 1e-2

_TWO_PI = 2.0 * math.pi


class IntegrationMethod(enum.Enum):
    """How gyroscope samples are integrated to orientation (see the module docstring)."""

    NAIVE_EULER = "naive_euler"  #: thesis (3.11): Euler angles += dt·ω (wrong in general)
    EULER_RATES = "euler_rates"  #: correct Z-Y-X Euler-angle rates, forward Euler step
    DCM = "dcm"  #: thesis (3.19) with polar re-orthonormalisation every step
    QUATERNION_FIRST_ORDER = "first_order"  #: normalize(q + ½ dt q ⊗ (0, ω))
    QUATERNION_EXACT = "exact"  #: q ⊗ exp(½ dt ω), exact for a constant rate over the step

    @classmethod
    def parse(cls, value: IntegrationMethod | str) -> IntegrationMethod:
        """Accept an :class:`IntegrationMethod` or its value (``"exact"``, ``"dcm"``, …)."""
        if isinstance(value, IntegrationMethod):
            return value
        try:
            return cls(str(value).lower())
        except ValueError:
            raise ValueError(
                f"unknown integration method {value!r}; choose one of "
                f"{', '.join(m.value for m in cls)}"
            ) from None


# --------------------------------------------------------------------------------------------
# scalar kernels: Z-Y-X Euler angles [yaw, pitch, roll] <-> quaternion
# --------------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def _zyx_to_quat(yaw, pitch, roll):  # noqa: ANN001, ANN201
    """``qz(yaw) ⊗ qy(pitch) ⊗ qx(roll)``, i.e. ``R = Rz Ry Rx``, as a 4-tuple."""
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


@njit(cache=True, inline="always")
def _quat_to_zyx(w, x, y, z, roll_hint):  # noqa: ANN001, ANN201
    """Z-Y-X angles ``(yaw, pitch, roll)`` of unit ``q``; at gimbal lock roll = ``roll_hint``."""
    r20 = 2.0 * (x * z - w * y)
    r21 = 2.0 * (y * z + w * x)
    r22 = 1.0 - 2.0 * (x * x + y * y)
    c2 = r21 * r21 + r22 * r22  # cos²(pitch)
    pitch = math.atan2(-r20, math.sqrt(c2))
    if c2 > 1e-18:
        return (
            math.atan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z)),
            pitch,
            math.atan2(r21, r22),
        )
    # only yaw ∓ roll is defined: keep roll, solve for yaw from R01, R02
    r01 = 2.0 * (x * y - w * z)
    r02 = 2.0 * (x * z + w * y)
    if r20 < 0.0:  # pitch = +π/2: R01 = sin(roll − yaw), R02 = cos(roll − yaw)
        return roll_hint - math.atan2(r01, r02), pitch, roll_hint
    return math.atan2(-r01, -r02) - roll_hint, pitch, roll_hint  # pitch = −π/2


@njit(cache=True, inline="always")
def _unwrap_near(a, ref):  # noqa: ANN001, ANN201
    """``a + 2πm`` with the integer ``m`` that brings it closest to ``ref``."""
    return a + _TWO_PI * math.floor((ref - a) / _TWO_PI + 0.5)


# --------------------------------------------------------------------------------------------
# integration kernels (unchecked). dt has length N or 1 (then it is used for every sample).
# --------------------------------------------------------------------------------------------
@njit(cache=True)
def _quat_exact_impl(gyr: Array, dt: Array, q0: Array) -> Array:
    n = gyr.shape[0]
    out = np.empty((n, 4))
    sd = 0 if dt.shape[0] == 1 else 1
    w, x, y, z = q0[0], q0[1], q0[2], q0[3]
    for i in range(n):
        h = dt[i * sd]
        dw, dx, dy, dz = qexp_rotvec(gyr[i, 0] * h, gyr[i, 1] * h, gyr[i, 2] * h)
        w, x, y, z = qmul(w, x, y, z, dw, dx, dy, dz)
        # cheap renormalisation (first order in the rounding drift, no sqrt / division)
        k = 1.5 - 0.5 * (w * w + x * x + y * y + z * z)
        w, x, y, z = k * w, k * x, k * y, k * z
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = w, x, y, z
    return out


@njit(cache=True)
def _quat_first_order_impl(gyr: Array, dt: Array, q0: Array) -> Array:
    n = gyr.shape[0]
    out = np.empty((n, 4))
    sd = 0 if dt.shape[0] == 1 else 1
    w, x, y, z = q0[0], q0[1], q0[2], q0[3]
    for i in range(n):
        hh = 0.5 * dt[i * sd]
        # q + ½ dt q ⊗ (0, ω) = q ⊗ (1, ½ dt ω)
        w, x, y, z = qmul(w, x, y, z, 1.0, gyr[i, 0] * hh, gyr[i, 1] * hh, gyr[i, 2] * hh)
        k = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
        w, x, y, z = k * w, k * x, k * y, k * z
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = w, x, y, z
    return out


@njit(cache=True, inline="always")
def _polar_newton(r00, r01, r02, r10, r11, r12, r20, r21, r22):  # noqa: ANN001, ANN201, PLR0913
    """Orthogonal polar factor by Newton's iteration ``R ← ½ (R + R⁻ᵀ)`` (quadratic)."""
    for _ in range(12):
        c00 = r11 * r22 - r12 * r21
        c01 = r12 * r20 - r10 * r22
        c02 = r10 * r21 - r11 * r20
        c10 = r02 * r21 - r01 * r22
        c11 = r00 * r22 - r02 * r20
        c12 = r01 * r20 - r00 * r21
        c20 = r01 * r12 - r02 * r11
        c21 = r02 * r10 - r00 * r12
        c22 = r00 * r11 - r01 * r10
        g = 0.5 / (r00 * c00 + r01 * c01 + r02 * c02)  # R⁻ᵀ = cofactor matrix / det
        n00, n01, n02 = 0.5 * r00 + g * c00, 0.5 * r01 + g * c01, 0.5 * r02 + g * c02
        n10, n11, n12 = 0.5 * r10 + g * c10, 0.5 * r11 + g * c11, 0.5 * r12 + g * c12
        n20, n21, n22 = 0.5 * r20 + g * c20, 0.5 * r21 + g * c21, 0.5 * r22 + g * c22
        step = max(abs(n00 - r00), abs(n01 - r01), abs(n02 - r02), abs(n10 - r10), abs(n11 - r11))
        step = max(step, abs(n12 - r12), abs(n20 - r20), abs(n21 - r21), abs(n22 - r22))
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = n00, n01, n02, n10, n11, n12, n20, n21, n22
        if step < 1e-8:  # the remaining error is ~ step² / 2 < 1e-16
            break
    return r00, r01, r02, r10, r11, r12, r20, r21, r22


@njit(cache=True, inline="always")
def _row_step(u0, u1, u2, ax, ay, az):  # noqa: ANN001, ANN201
    """One row ``u`` of ``R`` times ``I + [a×]``: ``u + u [a×] = u + u × a``, as a 3-tuple."""
    return u0 + az * u1 - ay * u2, u1 - az * u0 + ax * u2, u2 + ay * u0 - ax * u1


#: With re-orthonormalisation every step, the closed-form step is used and the polar factor
#: is recomputed only every this many steps, to remove the accumulated rounding (~1e-14).
_DCM_ROUNDING_PERIOD = 256


@njit(cache=True, inline="always")
def _row_times(u0, u1, u2, m00, m01, m02, m10, m11, m12, m20, m21, m22):  # noqa: ANN001, ANN201, PLR0913
    """Row ``u`` times the 3×3 matrix ``m``, as a 3-tuple."""
    return (
        u0 * m00 + u1 * m10 + u2 * m20,
        u0 * m01 + u1 * m11 + u2 * m21,
        u0 * m02 + u1 * m12 + u2 * m22,
    )


@njit(cache=True)
def _dcm_polar_every_step_impl(gyr: Array, dt: Array, m0: Array) -> Array:
    """``_dcm_impl`` with ``every = 1`` in closed form.

    For orthogonal ``R``, the polar factor of ``R (I + [a×])`` is ``R U`` with ``U`` the polar
    factor of ``I + [a×]``: the rotation about ``a`` by ``atan |a|``,
    ``U = I + c [a×] + k [a×]²`` with ``r = √(1 + |a|²)``, ``c = 1/r``, ``k = 1/(r (r + 1))``
    (stable at ``a = 0``). Same result as a Newton polar step every step, to rounding.
    """
    n = gyr.shape[0]
    out = np.empty((n, 3, 3))
    sd = 0 if dt.shape[0] == 1 else 1
    r00, r01, r02 = m0[0, 0], m0[0, 1], m0[0, 2]
    r10, r11, r12 = m0[1, 0], m0[1, 1], m0[1, 2]
    r20, r21, r22 = m0[2, 0], m0[2, 1], m0[2, 2]
    since = 0
    for i in range(n):
        h = dt[i * sd]
        ax, ay, az = gyr[i, 0] * h, gyr[i, 1] * h, gyr[i, 2] * h
        xx, yy, zz = ax * ax, ay * ay, az * az
        r = math.sqrt(1.0 + xx + yy + zz)
        c = 1.0 / r
        k = c / (r + 1.0)
        # U = I + c [a×] + k (a aᵀ − |a|² I)
        u00, u11, u22 = 1.0 - k * (yy + zz), 1.0 - k * (xx + zz), 1.0 - k * (xx + yy)
        kxy, kxz, kyz = k * ax * ay, k * ax * az, k * ay * az
        u01, u10 = kxy - c * az, kxy + c * az
        u02, u20 = kxz + c * ay, kxz - c * ay
        u12, u21 = kyz - c * ax, kyz + c * ax
        r00, r01, r02 = _row_times(r00, r01, r02, u00, u01, u02, u10, u11, u12, u20, u21, u22)
        r10, r11, r12 = _row_times(r10, r11, r12, u00, u01, u02, u10, u11, u12, u20, u21, u22)
        r20, r21, r22 = _row_times(r20, r21, r22, u00, u01, u02, u10, u11, u12, u20, u21, u22)
        since += 1
        if since == _DCM_ROUNDING_PERIOD:
            since = 0
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = _polar_newton(
                r00, r01, r02, r10, r11, r12, r20, r21, r22
            )
        out[i, 0, 0], out[i, 0, 1], out[i, 0, 2] = r00, r01, r02
        out[i, 1, 0], out[i, 1, 1], out[i, 1, 2] = r10, r11, r12
        out[i, 2, 0], out[i, 2, 1], out[i, 2, 2] = r20, r21, r22
    return out


@njit(cache=True)
def _dcm_impl(gyr: Array, dt: Array, m0: Array, every: int) -> Array:
    n = gyr.shape[0]
    out = np.empty((n, 3, 3))
    sd = 0 if dt.shape[0] == 1 else 1
    r00, r01, r02 = m0[0, 0], m0[0, 1], m0[0, 2]
    r10, r11, r12 = m0[1, 0], m0[1, 1], m0[1, 2]
    r20, r21, r22 = m0[2, 0], m0[2, 1], m0[2, 2]
    for i in range(n):
        h = dt[i * sd]
        ax, ay, az = gyr[i, 0] * h, gyr[i, 1] * h, gyr[i, 2] * h
        # R (I + [a×]), row by row
        r00, r01, r02 = _row_step(r00, r01, r02, ax, ay, az)
        r10, r11, r12 = _row_step(r10, r11, r12, ax, ay, az)
        r20, r21, r22 = _row_step(r20, r21, r22, ax, ay, az)
        if every > 0 and (i + 1) % every == 0:
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = _polar_newton(
                r00, r01, r02, r10, r11, r12, r20, r21, r22
            )
        out[i, 0, 0], out[i, 0, 1], out[i, 0, 2] = r00, r01, r02
        out[i, 1, 0], out[i, 1, 1], out[i, 1, 2] = r10, r11, r12
        out[i, 2, 0], out[i, 2, 1], out[i, 2, 2] = r20, r21, r22
    return out


@njit(cache=True)
def _euler_rates_impl(gyr: Array, dt: Array, a0: Array, sin_tol: float) -> tuple[Array, Array]:
    n = gyr.shape[0]
    out = np.empty((n, 3))
    flags = np.zeros(n, dtype=np.bool_)
    sd = 0 if dt.shape[0] == 1 else 1
    yaw, pitch, roll = a0[0], a0[1], a0[2]
    sp, cp = math.sin(pitch), math.cos(pitch)
    sr, cr = math.sin(roll), math.cos(roll)
    for i in range(n):
        h = dt[i * sd]
        wx, wy, wz = gyr[i, 0], gyr[i, 1], gyr[i, 2]
        singular = abs(cp) < sin_tol
        if not singular:
            t = sp / cp
            n_roll = roll + h * (wx + sr * t * wy + cr * t * wz)
            n_pitch = pitch + h * (cr * wy - sr * wz)
            n_yaw = yaw + h * (sr * wy + cr * wz) / cp
            n_cp = math.cos(n_pitch)
            singular = n_cp * cp <= 0.0  # the step jumped across the singularity
        if singular:
            # rates are unbounded here: take the exact rotation and re-read the angles
            qw, qx, qy, qz = _zyx_to_quat(yaw, pitch, roll)
            dw, dx, dy, dz = qexp_rotvec(wx * h, wy * h, wz * h)
            qw, qx, qy, qz = qmul(qw, qx, qy, qz, dw, dx, dy, dz)
            n_yaw, n_pitch, n_roll = _quat_to_zyx(qw, qx, qy, qz, roll)
            n_yaw = _unwrap_near(n_yaw, yaw)
            n_roll = _unwrap_near(n_roll, roll)
            n_cp = math.cos(n_pitch)
            flags[i] = True
        yaw, pitch, roll = n_yaw, n_pitch, n_roll
        sp, cp = math.sin(pitch), n_cp
        sr, cr = math.sin(roll), math.cos(roll)
        out[i, 0], out[i, 1], out[i, 2] = yaw, pitch, roll
    return out, flags


@njit(cache=True)
def _quat_from_zyx_impl(a: Array) -> Array:
    out = np.empty((a.shape[0], 4))
    for i in range(a.shape[0]):
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = _zyx_to_quat(a[i, 0], a[i, 1], a[i, 2])
    return out


# --------------------------------------------------------------------------------------------
# checked public API
# --------------------------------------------------------------------------------------------
def _check_inputs(gyr: ArrayLike, dt: ArrayLike) -> tuple[Array, Array, bool]:
    """Validate ``gyr`` (3,)/(N, 3) rad/s and ``dt`` (s, scalar or (N,)); return batches."""
    g, single = as_batch(gyr, "gyr", (3,))
    n = g.shape[0]
    try:
        d = np.asarray(dt, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputShapeError(f"dt must be numeric (s); got {type(dt).__name__}") from exc
    if d.ndim == 0:
        d = d.reshape(1)
    elif d.shape != (n,):
        raise InputShapeError(
            f"dt must be a scalar or have shape (N,) = ({n},) to match gyr; got {d.shape}"
        )
    check_finite(d, "dt")
    if d.size and d.min() <= 0.0:
        i = int(np.argmin(d))
        raise PoiseError(f"dt must be > 0 s; got {d[i]:g} at index {i}")
    return g, np.ascontiguousarray(d), single


def _one(x: ArrayLike, name: str, tail: tuple[int, ...]) -> Array:
    """The single element ``x`` of shape ``tail`` (an initial state), checked and finite."""
    b, single = as_batch(x, name, tail)
    if not single:
        raise InputShapeError(f"{name} must be one element, shape {tail}; got {np.shape(x)}")
    return b[0]


def _initial_quaternion(q0: ArrayLike | None) -> Array:
    if q0 is None:
        return np.array([1.0, 0.0, 0.0, 0.0])
    q = _one(q0, "q0", (4,))
    check_unit_quaternions(q[None], "q0")
    return q / np.linalg.norm(q)


def _initial_angles(angles0: ArrayLike | None) -> Array:
    return np.zeros(3) if angles0 is None else _one(angles0, "angles0", (3,))


def _euler_naive_angles(g: Array, d: Array, a0: Array) -> Array:
    """(3.11) on checked input: ``[yaw, pitch, roll] += dt [ω_z, ω_y, ω_x]``, cumulated."""
    return a0 + np.cumsum(g[:, ::-1] * d[:, None], axis=0)


def _euler_rates_run(g: Array, d: Array, a0: Array, gimbal_tol: float) -> tuple[Array, NDArray]:
    """Euler-rate integration on checked input, warning about singular steps."""
    if not (0.0 <= gimbal_tol < math.pi / 2):
        raise PoiseError(f"gimbal_tol must be in [0, π/2) rad; got {gimbal_tol!r}")
    out, flags = _euler_rates_impl(g, d, a0, math.sin(gimbal_tol))
    if flags.any():
        idx = np.flatnonzero(flags)
        warnings.warn(
            f"pitch within {gimbal_tol:g} rad of ±π/2 (gimbal lock) in {idx.size} step(s), "
            f"first at index {idx[0]}; those steps were taken with the exact quaternion "
            "update and only yaw ∓ roll is meaningful there",
            GimbalLockWarning,
            stacklevel=3,
        )
    return out, flags


def integrate_euler_rates(
    gyr: ArrayLike,
    dt: ArrayLike,
    angles0: ArrayLike | None = None,
    *,
    gimbal_tol: float = EULER_RATES_GIMBAL_TOL,
    return_flags: bool = False,
) -> Array | tuple[Array, NDArray[np.bool_]]:
    r"""Integrate the Z-Y-X Euler-angle kinematics with a forward Euler step (first order).

    With ``R = Rz(ψ) Ry(θ) Rx(φ)`` and body rate ω,

    .. math:: \dot\phi = \omega_x + \sin\phi\tan\theta\,\omega_y + \cos\phi\tan\theta\,\omega_z,
              \quad \dot\theta = \cos\phi\,\omega_y - \sin\phi\,\omega_z, \quad
              \dot\psi = (\sin\phi\,\omega_y + \cos\phi\,\omega_z)/\cos\theta .

    The rates are unbounded as ``|θ| → π/2`` (gimbal lock). A step that starts within
    ``gimbal_tol`` of it, or that jumps across it, is flagged and taken instead as the exact
    rotation ``q(ψ, θ, φ) ⊗ exp(½ dt ω)`` read back as angles (roll kept, yaw and roll unwrapped
    to stay continuous), so the output is never NaN or garbage; a
    :class:`~poise.errors.GimbalLockWarning` names the flagged samples. Accuracy degrades
    as ``dt/cos θ`` on approach to the singularity.

    Parameters
    ----------
    gyr : array_like, shape (3,) or (N, 3)
        Body angular rate ω (rad/s), each sample held over its step.
    dt : float or array_like, shape (N,)
        Step of each sample (s), > 0.
    angles0 : array_like, shape (3,), optional
        Initial angles ``[yaw, pitch, roll]`` (rad); default zeros.
    gimbal_tol : float, default :data:`EULER_RATES_GIMBAL_TOL` (1e-2 rad)
        Distance of the pitch from ±π/2 (rad) below which a step counts as singular.
    return_flags : bool, default False
        Also return the per-sample singular-step flags.

    Returns
    -------
    angles : ndarray, shape (3,) or (N, 3)
        ``[yaw, pitch, roll]`` (rad) after samples ``0..k``; continuous, not wrapped.
    flags : ndarray of bool, shape () or (N,)
        Only with ``return_flags``: True where the step was singular.
    """
    g, d, single = _check_inputs(gyr, dt)
    out, flags = _euler_rates_run(g, d, _initial_angles(angles0), gimbal_tol)
    if return_flags:
        return restore(out, single), restore(flags, single)
    return restore(out, single)


def integrate_dcm(
    gyr: ArrayLike, dt: ArrayLike, R0: ArrayLike | None = None, *, reorthonormalize_every: int = 1
) -> Array:
    r"""Thesis (3.19): ``R ← R (I + dt [ω×])``, a first-order step of (3.18) ``Ṙ = R [ω×]``.

    ``R`` maps body to Earth (``v_E = R v_B``), for which (3.18) is right. The update matrix
    ``I + dt[ω×]`` is not orthogonal (``(I+A)ᵀ(I+A) = I − A²``), so ``R`` drifts off SO(3) by
    about ``(|ω| dt)²/2`` per step. Every ``reorthonormalize_every`` steps ``R`` is replaced by
    its orthogonal polar factor (the nearest rotation, as :func:`~poise.rotation.orthonormalize`)
    by Newton's iteration ``R ← ½(R + R⁻ᵀ)``, 2 iterations typically, to rounding.
    Re-orthonormalising every step makes each update exactly the rotation about ω by
    ``atan(|ω| dt)``, which is how that case is computed (closed form, with a Newton polar step
    every 256 steps against rounding); ``0`` disables it so the drift can be shown.

    Parameters
    ----------
    gyr : array_like, shape (3,) or (N, 3)
        Body angular rate ω (rad/s), each sample held over its step.
    dt : float or array_like, shape (N,)
        Step of each sample (s), > 0.
    R0 : array_like, shape (3, 3), optional
        Initial body → Earth rotation matrix; default identity.
    reorthonormalize_every : int, default 1
        Re-orthonormalise after every this many steps; 0 never.

    Returns
    -------
    ndarray, shape (3, 3) or (N, 3, 3)
        ``R`` after samples ``0..k``.
    """
    g, d, single = _check_inputs(gyr, dt)
    m0 = np.eye(3) if R0 is None else _one(R0, "R0", (3, 3))
    check_rotation_matrix(m0[None], "R0")
    every = int(reorthonormalize_every)
    if every != reorthonormalize_every or every < 0:
        raise PoiseError(
            f"reorthonormalize_every must be an integer >= 0; got {reorthonormalize_every!r}"
        )
    if every == 1:  # the same result in closed form (see _dcm_polar_every_step_impl)
        m0 = orthonormalize(m0)
        return restore(_dcm_polar_every_step_impl(g, d, m0), single)
    return restore(_dcm_impl(g, d, m0, every), single)


_QUATERNION_METHODS = (IntegrationMethod.QUATERNION_EXACT, IntegrationMethod.QUATERNION_FIRST_ORDER)


def integrate_quaternion(
    gyr: ArrayLike,
    dt: ArrayLike,
    q0: ArrayLike | None = None,
    *,
    method: IntegrationMethod | str = IntegrationMethod.QUATERNION_EXACT,
) -> Array:
    r"""Integrate ``q̇ = ½ q ⊗ (0, ω)`` (thesis 3.20, whose factor ½ is missing there).

    - ``QUATERNION_EXACT`` (``"exact"``): ``q ← q ⊗ exp(½ dt ω)``, the exponential map; exact
      (to rounding) for a rate held constant over each step, whatever its size.
    - ``QUATERNION_FIRST_ORDER`` (``"first_order"``): ``q ← normalize(q + ½ dt q ⊗ (0, ω))``.
      After the normalisation this is the rotation about ω by ``2 atan(|ω| dt / 2)`` instead
      of ``|ω| dt``: right axis, angle short by ``(|ω| dt)³/12`` per step.

    Parameters
    ----------
    gyr : array_like, shape (3,) or (N, 3)
        Body angular rate ω (rad/s), each sample held over its step.
    dt : float or array_like, shape (N,)
        Step of each sample (s), > 0.
    q0 : array_like, shape (4,), optional
        Initial unit quaternion ``[w, x, y, z]`` (body → Earth); default identity.
    method : IntegrationMethod or {"exact", "first_order"}, default exact

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
        Unit quaternions after samples ``0..k``, sign continuous along the run.
    """
    m = IntegrationMethod.parse(method)
    if m not in _QUATERNION_METHODS:
        raise ValueError(f"integrate_quaternion needs 'exact' or 'first_order'; got {m.value!r}")
    g, d, single = _check_inputs(gyr, dt)
    q = _initial_quaternion(q0)
    impl = _quat_exact_impl if m is IntegrationMethod.QUATERNION_EXACT else _quat_first_order_impl
    return restore(impl(g, d, q), single)


def integrate_gyro(
    gyr: ArrayLike,
    dt: ArrayLike,
    q0: ArrayLike | None = None,
    method: IntegrationMethod | str = IntegrationMethod.QUATERNION_EXACT,
) -> Array:
    """Integrate gyroscope samples with any :class:`IntegrationMethod`, returning quaternions.

    Euler-angle methods start from the Z-Y-X angles of ``q0`` and convert back; the DCM
    method from ``R(q0)``, with each matrix's quaternion signed to follow the previous one.
    The methods' own options take their defaults (DCM re-orthonormalised every step).

    Parameters
    ----------
    gyr : array_like, shape (3,) or (N, 3)
        Body angular rate ω (rad/s), each sample held over its step.
    dt : float or array_like, shape (N,)
        Step of each sample (s), > 0.
    q0 : array_like, shape (4,), optional
        Initial unit quaternion ``[w, x, y, z]`` (body → Earth); default identity.
    method : IntegrationMethod or str, default ``QUATERNION_EXACT``

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
        Unit quaternions after samples ``0..k``.
    """
    m = IntegrationMethod.parse(method)
    if m in _QUATERNION_METHODS:
        return integrate_quaternion(gyr, dt, q0, method=m)
    g, d, single = _check_inputs(gyr, dt)
    q = _initial_quaternion(q0)
    if m is IntegrationMethod.DCM:
        m0 = np.empty((3, 3))
        qmatrix_into(q[0], q[1], q[2], q[3], m0)
        out = quaternion_from_matrix(_dcm_impl(g, d, m0, 1), check=False)
        # sign of each quaternion chosen to follow the previous one (and q0)
        dots = np.einsum("ij,ij->i", out, np.vstack([q, out])[:-1])
        out *= np.cumprod(np.where(dots < 0.0, -1.0, 1.0))[:, None]
    else:
        a0 = np.array(_quat_to_zyx(q[0], q[1], q[2], q[3], 0.0))
        if m is IntegrationMethod.NAIVE_EULER:
            angles = _euler_naive_angles(g, d, a0)
        else:
            angles, _ = _euler_rates_run(g, d, a0, EULER_RATES_GIMBAL_TOL)
        out = _quat_from_zyx_impl(np.ascontiguousarray(angles))
    return restore(out, single)
