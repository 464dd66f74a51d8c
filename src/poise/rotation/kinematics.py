r"""Gyroscope integration: body angular rate → orientation (thesis 3.1.3, eqs 3.11–3.20).

Every integrator here uses the same sample semantics:

- ``gyr[k]`` is the body-frame angular rate ω (rad/s) held constant over its step
  ``[t_k, t_k + dt_k]`` (zero-order hold); ``dt`` is one positive step (s) or one per sample.
- ``out[k]`` is the orientation *after* samples ``0..k``, i.e. at ``t_k + dt_k``; the initial
  orientation itself is not part of the output (prepend it if you need ``N + 1`` rows).

With ``q`` (and ``R``) mapping body vectors to the Earth frame, the kinematics are

.. math:: \dot R = R\,[\omega\times] \quad (3.18), \qquad
          \dot q = \tfrac12\, q \otimes (0, \omega) \quad (3.20, \text{corrected}).

The thesis's (3.20) omits the factor ½ (with it, a constant rate ω turns the body by ``|ω| t``, as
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
from numpy.typing import ArrayLike, NDArray

from poise._validate import as_batch, check_finite, check_unit_quaternions, restore
from poise.errors import GimbalLockWarning, InputShapeError, PoiseError
from poise.rotation._kinematics_kernels import (
    _dcm_impl,
    _dcm_polar_every_step_impl,
    _euler_rates_impl,
    _quat_exact_impl,
    _quat_first_order_impl,
    _quat_from_zyx_impl,
    _quat_to_zyx,
)
from poise.rotation.dcm import check_rotation_matrix, orthonormalize, quaternion_from_matrix
from poise.rotation.kernels import qmatrix_into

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


class IntegrationMethod(enum.Enum):
    """How gyroscope samples are integrated to orientation (see the module docstring)."""

    NAIVE_EULER = "naive_euler"  #: thesis (3.11): Euler angles += dt·ω (wrong in general)
    EULER_RATES = "euler_rates"  #: correct Z-Y-X Euler-angle rates, forward Euler step
    DCM = "dcm"  #: thesis (3.19) with polar re-orthonormalisation every step
    QUATERNION_FIRST_ORDER = "first_order"  #: normalize(q + ½ dt q ⊗ (0, ω))
    QUATERNION_EXACT = "exact"  #: q ⊗ exp(½ dt ω), exact for a constant rate over the step

    @classmethod
    def parse(cls, value: IntegrationMethod | str) -> IntegrationMethod:
        """Accept an :class:`IntegrationMethod` or its value (``"exact"``, ``"dcm"``, …).

        Parameters
        ----------
        value : IntegrationMethod or str
            A method, or its value in any case.

        Returns
        -------
        IntegrationMethod

        Raises
        ------
        ValueError
            If ``value`` names no method; the message lists the valid values.
        """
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
        out = quaternion_from_matrix(_dcm_polar_every_step_impl(g, d, m0), check=False)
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
