r"""Three-axis attitude control of the air-bearing platform: quaternion PD and LQR.

Both controllers produce a body torque command ``τ_b`` and the wheel torques
``τ_m = −A⁺ τ_b`` (:meth:`~poise.plants.wheel_array.WheelArray.distribute`), then the torques
the drives deliver (:meth:`~poise.plants.air_bearing.AirBearingPlatform.wheel_torque`, the
torque, current, back-EMF and speed limits). The attitude error is the body-frame rotation
vector ``δθ`` with ``q = q_ref ⊗ exp(δθ/2)`` (:mod:`poise.control._attitude_kernels`).

**Quaternion PD** (:class:`QuaternionPD`):
``τ_b = −K_p δθ − K_d (ω − ω_r) + ω × (Jω + h) + J ω̇_r`` (+ optionally the model's gravity
torque cancelled). The compensation cancels the gyroscopic torque of the total momentum, so for
small errors each body axis is ``J_ii δθ̈ = −K_p δθ − K_d δθ̇ (+ M g r_z δθ`` on the horizontal
axes of a top-heavy platform). :func:`gains_from_bandwidth` sets ``K_p = J_ii ω_n²`` and
``K_d = 2 ζ J_ii ω_n``.

**LQR** (:class:`AttitudeLqr`) on :meth:`~poise.plants.air_bearing.AirBearingPlatform.linearize`
about an attitude, in the state ``[δθ, ω, Ω − Ω_ref]`` with the wheel torques as the input.
The total angular momentum ``H = Jω + A I_w Ω`` is not changed by the wheels (only by gravity,
the bearing's drag and external torques), so three combinations of the state cannot be
steered by them: in the no-gravity model they are eigenvalues at 0 that no gain moves, and the
Riccati equation has no stabilising solution on the full state. The design is therefore done on
the reduced state ``z = [δθ, ω, s]``, ``s = Nᵀ Ω`` the wheel speeds in the null space ``N`` of
``A I_w`` (none for three wheels, one for four), with the momentum held at its operating value:
``Ω − Ω_ref = N s − (A I_w)⁺ J ω``. The gain on the full state is ``K = K_z P``,
``P = diag(I, I, Nᵀ)``; the momentum is left to :mod:`poise.control.momentum`.

Bryson's rule (thesis 4.47) sets the weights from what is allowed: ``Q = diag(1/δθ_max²,
1/ω_max², w_s/Ω_max²)`` and ``R = diag(1/τ_max,i²)`` with ``τ_max`` the wheels' torque limits
and ``Ω_max`` their speed limits; the null-space wheel speeds are weighted lightly
(``w_s = 1e-2`` by default) so that they only keep the wheels away from the limits.

**Closed form** (:func:`double_integrator_lqr_gain`): for one axis ``I θ̈ = u`` with
``Q = diag(q_θ, q_ω)`` and ``R = r``, the Riccati solution ``P = [[p₁, p₂], [p₂, p₃]]`` obeys
``q_θ − p₂²/(I² r) = 0`` and ``2 p₂ + q_ω − p₃²/(I² r) = 0``, hence
``K = (1/(I r)) [p₂, p₃] = [√(q_θ/r), √(2 I √(q_θ/r) + q_ω/r)]``. With a diagonal inertia, no
gravity and three orthogonal wheels (``τ_b = −τ_m``) the LQR gain is ``−`` this per axis, with
``I`` the axis's reduced inertia ``J_ii − I_w``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.control._attitude_kernels import (
    distribute_impl,
    lqr_apply_impl,
    lqr_error_state_impl,
    pd_torque_impl,
)
from poise.control.lqr import LQRDesign, bryson_weights, lqr
from poise.errors import InputShapeError, NonFiniteInputError
from poise.plants.air_bearing import AirBearingPlatform
from poise.plants.base import ParameterError

__all__ = [
    "AttitudeCommand",
    "gains_from_bandwidth",
    "double_integrator_lqr_gain",
    "QuaternionPD",
    "AttitudeLqr",
]

Array = NDArray[np.float64]
_IDENTITY = (1.0, 0.0, 0.0, 0.0)
#: ``1/√2``, the default damping ratio.
SQRT_HALF = 0.7071067811865476


def _vec(v: ArrayLike | None, n: int, name: str, unit: str, default: float = 0.0) -> Array:
    if v is None:
        return np.full(n, default)
    arr = np.atleast_1d(np.asarray(v, dtype=np.float64))
    if arr.shape == (1,) and n > 1:
        arr = np.full(n, float(arr[0]))
    if arr.shape != (n,):
        raise InputShapeError(f"{name} must have shape ({n},) in {unit}; got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise NonFiniteInputError(f"{name} holds NaN or Inf: {arr}")
    return np.ascontiguousarray(arr)


def _quat(q: ArrayLike | None, name: str) -> Array:
    qa = _vec(_IDENTITY if q is None else q, 4, name, "[w, x, y, z]")
    nq = float(np.linalg.norm(qa))
    if abs(nq - 1.0) > 1e-6:
        raise InputShapeError(f"{name} must be a unit quaternion [w, x, y, z]; norm {nq:.9g}")
    return qa / nq


@dataclass(frozen=True)
class AttitudeCommand:
    """One controller output (SI units, body frame).

    Attributes
    ----------
    body_torque : ndarray, shape (3,)
        ``τ_b`` commanded, N·m.
    wheel_command : ndarray, shape (n,)
        ``τ_m`` commanded to the drives, N·m.
    wheel_torque : ndarray, shape (n,)
        ``τ_m`` the drives deliver (after their limits), N·m: the plant's ``tau_m`` input.
    """

    body_torque: Array
    wheel_command: Array
    wheel_torque: Array


def gains_from_bandwidth(
    inertia: ArrayLike, bandwidth: ArrayLike, damping: ArrayLike = SQRT_HALF
) -> tuple[Array, Array]:
    """PD gains per body axis from a natural frequency and a damping ratio.

    ``K_p = J_ii ω_n²`` (N·m/rad), ``K_d = 2 ζ J_ii ω_n`` (N·m·s/rad): the closed loop of each
    axis ``J_ii θ̈ = −K_p θ − K_d θ̇`` has poles ``−ζω_n ± jω_n√(1−ζ²)``.

    Parameters
    ----------
    inertia : array_like, shape (3, 3) or (3,)
        Inertia in kg·m² (its diagonal is used).
    bandwidth : float or array_like, shape (3,)
        ``ω_n`` in rad/s (> 0).
    damping : float or array_like, shape (3,)
        ``ζ`` (> 0). Default 1/√2.

    Returns
    -------
    kp, kd : ndarray, shape (3,)
    """
    j = np.asarray(inertia, dtype=np.float64)
    jd = np.diag(j) if j.shape == (3, 3) else _vec(j, 3, "inertia", "kg·m²")
    wn = _vec(bandwidth, 3, "bandwidth", "rad/s")
    ze = _vec(damping, 3, "damping", "1")
    if np.any(jd <= 0) or np.any(wn <= 0) or np.any(ze <= 0):
        raise ParameterError(
            f"inertia diagonal {jd} kg·m², bandwidth {wn} rad/s and damping {ze} must be > 0"
        )
    return jd * wn**2, 2.0 * ze * jd * wn


def double_integrator_lqr_gain(inertia: float, q_angle: float, q_rate: float, r: float) -> Array:
    """Closed-form LQR gain of ``I θ̈ = u`` with ``Q = diag(q_θ, q_ω)``, ``R = r``.

    ``K = [√(q_θ/r), √(2 I √(q_θ/r) + q_ω/r)]`` (derived in the module notes), ``u = −K x``.

    Parameters
    ----------
    inertia : float
        ``I`` in kg·m² (> 0).
    q_angle, q_rate : float
        State weights in 1/rad² and s²/rad² (≥ 0, ``q_angle`` > 0).
    r : float
        Input weight in 1/(N·m)² (> 0).

    Returns
    -------
    ndarray, shape (2,)
        ``[K_θ (N·m/rad), K_ω (N·m·s/rad)]``.
    """
    if not (inertia > 0 and q_angle > 0 and q_rate >= 0 and r > 0):
        raise ParameterError("need inertia > 0, q_angle > 0, q_rate >= 0, r > 0")
    k1 = math.sqrt(q_angle / r)
    return np.array([k1, math.sqrt(2.0 * inertia * k1 + q_rate / r)])


class _WheelController:
    """Shared plumbing: the platform, its allocation and the drive limits."""

    def __init__(self, platform: AirBearingPlatform) -> None:
        if not isinstance(platform, AirBearingPlatform):
            raise TypeError(f"expected an AirBearingPlatform; got {type(platform).__name__}")
        self.platform = platform
        wheels = platform.params.wheels
        if not wheels.full_rank:
            raise ParameterError("the wheel axes span fewer than 3 directions")
        self.n_wheels = wheels.n
        #: ``−A⁺`` (n, 3): body torque → wheel motor torques.
        self.alloc = np.ascontiguousarray(-np.linalg.pinv(wheels.axes))
        self._iw = wheels.inertias
        self._axes = wheels.axes

    def _finish(self, tau_b: Array, wheel_cmd: Array, speed: Array) -> AttitudeCommand:
        applied = self.platform.wheel_torque(wheel_cmd, speed)
        return AttitudeCommand(tau_b, wheel_cmd, applied)

    def _state(self, x: ArrayLike) -> Array:
        xs = np.asarray(x, dtype=np.float64)
        if xs.shape != (7 + self.n_wheels,):
            raise InputShapeError(
                f"state must have shape ({7 + self.n_wheels},) [q, ω, Ω]; got {xs.shape}"
            )
        if not np.all(np.isfinite(xs)):
            raise NonFiniteInputError(f"state holds NaN or Inf: {xs}")
        return np.ascontiguousarray(xs)


class QuaternionPD(_WheelController):
    """Quaternion-error PD with gyroscopic compensation and feedforward (module notes).

    Parameters
    ----------
    platform : AirBearingPlatform
        The plant (its inertia, wheels and drive limits are used).
    kp, kd : array_like, shape (3,)
        Gains per body axis in N·m/rad and N·m·s/rad (> 0); see :func:`gains_from_bandwidth`
        and :meth:`from_bandwidth`.
    gravity_compensation : bool
        Add ``−τ_g(q)`` from the model's unbalance ``M r`` (cancels the gravity stiffness and
        the level torque of an offset centre of mass; the wheels still absorb its momentum).
        Default False.
    """

    def __init__(
        self,
        platform: AirBearingPlatform,
        kp: ArrayLike,
        kd: ArrayLike,
        gravity_compensation: bool = False,
    ) -> None:
        super().__init__(platform)
        self.kp = _vec(kp, 3, "kp", "N·m/rad")
        self.kd = _vec(kd, 3, "kd", "N·m·s/rad")
        if np.any(self.kp <= 0) or np.any(self.kd <= 0):
            raise ParameterError(f"kp {self.kp} and kd {self.kd} must be > 0")
        self.gravity_compensation = bool(gravity_compensation)
        self._jt = np.ascontiguousarray(platform.params.inertia)

    @classmethod
    def from_bandwidth(
        cls,
        platform: AirBearingPlatform,
        bandwidth: ArrayLike,
        damping: ArrayLike = SQRT_HALF,
        gravity_compensation: bool = False,
    ) -> QuaternionPD:
        """Gains from ``ω_n`` (rad/s) and ``ζ`` per axis and the platform's inertia.

        ``K_p = J_ii ω_n²`` and ``K_d = 2 ζ J_ii ω_n`` with ``J_ii`` the diagonal of the
        platform's total inertia (:func:`gains_from_bandwidth`).

        Parameters
        ----------
        platform : AirBearingPlatform
            The plant: its inertia sets the gains; it is also the controller's plant.
        bandwidth : float or array_like, shape (3,)
            Natural frequency ``ω_n`` per body axis in rad/s (> 0); a scalar is used on all
            three axes.
        damping : float or array_like, shape (3,)
            Damping ratio ``ζ`` per body axis (dimensionless, > 0). Default 1/√2.
        gravity_compensation : bool
            Cancel the model's gravity torque (see the class parameters). Default False.

        Returns
        -------
        QuaternionPD
            The controller with those gains.
        """
        kp, kd = gains_from_bandwidth(platform.params.inertia, bandwidth, damping)
        return cls(platform, kp, kd, gravity_compensation)

    def body_torque(
        self,
        x: ArrayLike,
        q_ref: ArrayLike | None = None,
        w_ref: ArrayLike | None = None,
        wdot_ref: ArrayLike | None = None,
    ) -> Array:
        """The body torque ``τ_b`` the PD asks for (module notes).

        Parameters
        ----------
        x : array_like, shape (7 + n,)
            Plant state ``[q (4), ω (3) in rad/s, Ω (n) in rad/s]``: attitude (unit
            quaternion ``[w, x, y, z]``, body to Earth), body rate (body frame) and wheel
            speeds, as in :mod:`poise.plants.air_bearing`.
        q_ref : array_like, shape (4,), optional
            Reference attitude, unit quaternion ``[w, x, y, z]`` (body to Earth; norm within
            1e-6 of 1). Default the identity.
        w_ref : array_like, shape (3,), optional
            Reference body rate in rad/s, reference body frame (brought into the body frame
            here). Default 0.
        wdot_ref : array_like, shape (3,), optional
            Reference angular acceleration in rad/s², reference body frame: the feedforward
            ``J ω̇_r``. Default 0.

        Returns
        -------
        ndarray, shape (3,)
            ``τ_b`` in N·m, body frame (including ``−τ_g(q)`` when the controller was built
            with ``gravity_compensation``).
        """
        xs = self._state(x)
        qr = _quat(q_ref, "q_ref")
        wr = _vec(w_ref, 3, "w_ref", "rad/s")
        ar = _vec(wdot_ref, 3, "wdot_ref", "rad/s²")
        h = self._axes @ (self._iw * xs[7:])
        out = np.empty(3)
        pd_torque_impl(xs[:4], xs[4:7], qr, wr, ar, h, self._jt, self.kp, self.kd, out)
        if self.gravity_compensation:
            out -= self.platform.gravity_torque(xs[:4])
        return out

    def command(
        self,
        x: ArrayLike,
        q_ref: ArrayLike | None = None,
        w_ref: ArrayLike | None = None,
        wdot_ref: ArrayLike | None = None,
    ) -> AttitudeCommand:
        """Body torque, wheel commands ``−A⁺ τ_b`` and the torques the drives deliver.

        Parameters
        ----------
        x : array_like, shape (7 + n,)
            Plant state ``[q (4), ω (3) in rad/s, Ω (n) in rad/s]`` (see :meth:`body_torque`);
            the wheel speeds also set the drives' back-EMF and speed limits.
        q_ref : array_like, shape (4,), optional
            Reference attitude, unit quaternion ``[w, x, y, z]``. Default the identity.
        w_ref : array_like, shape (3,), optional
            Reference body rate in rad/s, reference body frame. Default 0.
        wdot_ref : array_like, shape (3,), optional
            Reference angular acceleration in rad/s², reference body frame. Default 0.

        Returns
        -------
        AttitudeCommand
            ``τ_b`` (3,) in N·m, the commanded wheel torques (n,) and the torques the drives
            deliver (n,) in N·m, the plant's ``tau_m``.
        """
        xs = self._state(x)
        tau_b = self.body_torque(xs, q_ref, w_ref, wdot_ref)
        cmd = np.empty(self.n_wheels)
        distribute_impl(tau_b, self.alloc, cmd)
        return self._finish(tau_b, cmd, xs[7:])


@dataclass(frozen=True)
class _Reduction:
    """Embedding ``E`` (z → x) and projection ``P`` (x → z) of the momentum-free subspace."""

    E: Array
    P: Array
    null: Array


def _reduction(platform: AirBearingPlatform) -> _Reduction:
    w = platform.params.wheels
    n = w.n
    m = w.axes * w.inertias  # A I_w, (3, n)
    _, sv, vt = np.linalg.svd(m)
    null = vt[3:].T  # (n, n - 3), orthonormal
    k = n - 3
    e = np.zeros((6 + n, 6 + k))
    e[0:6, 0:6] = np.eye(6)
    e[6:, 3:6] = -np.linalg.pinv(m) @ platform.params.inertia
    e[6:, 6:] = null
    p = np.zeros((6 + k, 6 + n))
    p[0:6, 0:6] = np.eye(6)
    p[6:, 6:] = null.T
    return _Reduction(e, p, null)


class AttitudeLqr(_WheelController):
    """LQR attitude controller ``τ_m = −K [δθ, ω − ω_r, Ω − Ω_ref]`` (module notes).

    Parameters
    ----------
    platform : AirBearingPlatform
        The plant: linearised for the design; its wheels' torque and speed limits set the
        Bryson weights and its drives limit the applied torques.
    q0 : array_like, shape (4,)
        Attitude to linearise about (default identity). The gain is used for any reference
        near it; with gravity, the tilt of ``q0`` sets the gravity stiffness.
    wheel_speed_ref : array_like, shape (n,)
        ``Ω_ref`` in rad/s (default 0), also the linearisation point.
    attitude_max : float
        Bryson's allowed attitude error in rad. Default 2°.
    rate_max : float
        Allowed rate error in rad/s. Default 1 °/s.
    wheel_weight : float
        ``w_s``, the null-space wheel speeds' weight relative to Bryson's ``1/Ω_max²``.
        Default 1e-2.
    torque_max : array_like, shape (n,)
        Allowed wheel torques in N·m (default the drives' torque limits).
    """

    def __init__(
        self,
        platform: AirBearingPlatform,
        q0: ArrayLike | None = None,
        wheel_speed_ref: ArrayLike | None = None,
        *,
        attitude_max: float = math.radians(2.0),
        rate_max: float = math.radians(1.0),
        wheel_weight: float = 1e-2,
        torque_max: ArrayLike | None = None,
    ) -> None:
        super().__init__(platform)
        n = self.n_wheels
        wheels = platform.params.wheels
        self.q0 = _quat(q0, "q0")
        self.wheel_speed_ref = _vec(wheel_speed_ref, n, "wheel_speed_ref", "rad/s")
        for name, v in (("attitude_max", attitude_max), ("rate_max", rate_max)):
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"{name} must be finite and > 0; got {v!r}")
        if not (math.isfinite(wheel_weight) and wheel_weight > 0):
            raise ParameterError(f"wheel_weight must be finite and > 0; got {wheel_weight!r}")
        tmax = (
            wheels.torque_limits if torque_max is None else _vec(torque_max, n, "torque_max", "N·m")
        )
        x0 = platform.initial_state(self.q0, (0.0, 0.0, 0.0), self.wheel_speed_ref)
        a_full, b_all = platform.linearize(x0)
        b_full = b_all[:, :n]
        red = _reduction(platform)
        a_z = red.P @ a_full @ red.E
        b_z = red.P @ b_full
        x_max = np.concatenate(
            [
                np.full(3, attitude_max),
                np.full(3, rate_max),
                _null_speed_max(red.null, wheels.speed_limits),
            ]
        )
        q_w, r_w = bryson_weights(x_max, tmax)
        q_w[6:, 6:] *= wheel_weight
        self.design: LQRDesign = lqr(a_z, b_z, q_w, r_w)
        #: Full-state gain (n, 6 + n) on ``[δθ, ω − ω_r, Ω − Ω_ref]``.
        self.K = np.ascontiguousarray(self.design.K @ red.P)
        self.A_full, self.B_full = a_full, b_full
        self._jt = np.ascontiguousarray(platform.params.inertia)
        self.reduction = red

    @property
    def closed_loop_poles(self) -> NDArray[np.complex128]:
        """Eigenvalues of the reduced closed loop ``A_z − B_z K_z`` (1/s)."""
        return self.design.poles

    @property
    def full_closed_loop_poles(self) -> NDArray[np.complex128]:
        """Eigenvalues of ``A − B K`` on the full state: the reduced ones and the three
        momentum modes the wheels cannot move (at 0 without gravity and drag)."""
        return np.linalg.eigvals(self.A_full - self.B_full @ self.K)

    def error_state(
        self, x: ArrayLike, q_ref: ArrayLike | None = None, w_ref: ArrayLike | None = None
    ) -> Array:
        """``[δθ, ω − ω_r, Ω − Ω_ref]`` at plant state ``x``: what the gain ``K`` acts on.

        Parameters
        ----------
        x : array_like, shape (7 + n,)
            Plant state ``[q (4), ω (3) in rad/s, Ω (n) in rad/s]``: attitude (unit
            quaternion ``[w, x, y, z]``, body to Earth), body rate and wheel speeds.
        q_ref : array_like, shape (4,), optional
            Reference attitude, unit quaternion ``[w, x, y, z]``. Default ``q0`` (the
            linearisation attitude).
        w_ref : array_like, shape (3,), optional
            Reference body rate in rad/s, reference body frame (``ω_r`` is it brought into the
            body frame). Default 0.

        Returns
        -------
        ndarray, shape (6 + n,)
            ``δθ`` (3) in rad (body frame, ``q = q_ref ⊗ exp(δθ/2)``), ``ω − ω_r`` (3) in
            rad/s and ``Ω − Ω_ref`` (n) in rad/s, ``Ω_ref`` the ``wheel_speed_ref``.
        """
        xs = self._state(x)
        out = np.empty(6 + self.n_wheels)
        qr = self.q0 if q_ref is None else _quat(q_ref, "q_ref")
        wr = _vec(w_ref, 3, "w_ref", "rad/s")
        lqr_error_state_impl(xs, qr, wr, self.wheel_speed_ref, out)
        return out

    def command(
        self,
        x: ArrayLike,
        q_ref: ArrayLike | None = None,
        w_ref: ArrayLike | None = None,
        wdot_ref: ArrayLike | None = None,
    ) -> AttitudeCommand:
        """Wheel commands ``−K x_err`` plus, for tracking, ``distribute(J ω̇_r + ω × H)``
        (the PD's compensation and feedforward); the body torque ``−A τ_m`` they make and the
        applied torques. The reference defaults to ``q0`` at rest.

        Parameters
        ----------
        x : array_like, shape (7 + n,)
            Plant state ``[q (4), ω (3) in rad/s, Ω (n) in rad/s]`` (see :meth:`error_state`);
            the wheel speeds also set the drives' back-EMF and speed limits.
        q_ref : array_like, shape (4,), optional
            Reference attitude, unit quaternion ``[w, x, y, z]``. Default ``q0``.
        w_ref : array_like, shape (3,), optional
            Reference body rate in rad/s, reference body frame. Default 0. When given (or
            ``wdot_ref`` is), the compensation and feedforward are added.
        wdot_ref : array_like, shape (3,), optional
            Reference angular acceleration in rad/s², reference body frame, for the
            feedforward ``J ω̇_r``. Default 0.

        Returns
        -------
        AttitudeCommand
            The body torque ``−A τ_m`` (3,) of the commanded wheel torques in N·m, the
            commanded wheel torques (n,) and the torques the drives deliver (n,) in N·m.
        """
        xs = self._state(x)
        err = self.error_state(xs, q_ref, w_ref)
        cmd = np.empty(self.n_wheels)
        lqr_apply_impl(self.K, err, cmd)
        if w_ref is not None or wdot_ref is not None:
            qr = self.q0 if q_ref is None else _quat(q_ref, "q_ref")
            ff = np.empty(3)
            h = self._axes @ (self._iw * xs[7:])
            wr = _vec(w_ref, 3, "w_ref", "rad/s")
            ar = _vec(wdot_ref, 3, "wdot_ref", "rad/s²")
            zero = np.zeros(3)
            pd_torque_impl(xs[:4], xs[4:7], qr, wr, ar, h, self._jt, zero, zero, ff)
            extra = np.empty(self.n_wheels)
            distribute_impl(ff, self.alloc, extra)
            cmd += extra
        return self._finish(-self._axes @ cmd, cmd, xs[7:])


def _null_speed_max(null: Array, speed_limits: Array) -> Array:
    """Allowed null-space speeds: the largest ``s`` with ``|N s| ≤ Ω_max`` per direction."""
    return np.array([float(np.min(speed_limits / np.maximum(np.abs(c), 1e-12))) for c in null.T])
