r"""A rigid body on a spherical air bearing with reaction wheels: full 3-D rotational dynamics.

Derivation
----------
Frames: the Earth frame (ENU, z up) and the body frame, related by the attitude quaternion
``q`` (body to Earth, :mod:`poise.conventions`). The body turns freely about the bearing's
centre ``O``. It carries ``n`` reaction wheels with spin axes ``a_i`` (unit, body frame, the
columns of ``A``), axial inertias ``I_w,i`` and speeds ``Ω_i`` *relative to the body*. ``J`` is
the inertia tensor about ``O`` of everything with the wheels held rigid (their axial inertia
included), so the total angular momentum about ``O`` in the body frame is

.. math::

    H = J\omega + A I_w \Omega .

Euler's law about the fixed point ``O``, ``Ḣ + ω × H = τ``, with the wheel's own axial law
``I_w,i (a_iᵀ ω̇ + Ω̇_i) = τ_m,i − f_i(Ω_i)`` (motor torque minus bearing friction, acting
between wheel and body), gives

.. math::

    J_s \dot\omega &= \tau_g + m \times B_B + \tau_e - c_b\,\omega
        - A\,(\tau_m - f(\Omega)) - \omega \times H, \qquad J_s = J - A I_w A^T, \\
    \dot\Omega &= I_w^{-1} (\tau_m - f(\Omega)) - A^T \dot\omega, \qquad
    \dot q = \tfrac12\, q \otimes (0, \omega).

The gravity torque comes from the centre of mass sitting at ``r`` (body frame) from the
bearing's centre — the air-bearing platform's main practical problem:
``τ_g = r × (M g_B) = (M r) × g_B`` with ``g_B = Rᵀ(q)(0, 0, −g)``; ``M r`` is the *unbalance*
(kg·m). A magnetorquer dipole ``m`` (body frame) feels ``m × B_B`` in the lab field
``B_B = Rᵀ(q) B_E``. ``τ_e`` is any other body-frame torque (thrusters, disturbances) and
``c_b`` a viscous drag of the bearing's air film.

Checks built on it (:meth:`AirBearingPlatform.energy`, :meth:`~AirBearingPlatform.momentum`):
the energy

.. math::

    E = \tfrac12 \omega^T J \omega + \omega^T A I_w \Omega + \tfrac12 \Omega^T I_w \Omega
        + g\, e_z^T R(q)\, (M r)

obeys ``Ė = τ_mᵀ Ω − f(Ω)ᵀ Ω − c_b |ω|² + ωᵀ (τ_e + m × B_B)`` (the dipole's torque does
work like any external torque; a dipole held constant in the body frame has the potential
``−mᵀ B_B``) and the Earth-frame
momentum ``H_E = R(q) H`` obeys ``Ḣ_E = R(q)(τ_g + m × B_B + τ_e − c_b ω)``: its vertical
component is conserved under gravity, and all of it when the body is balanced.

Unpowered, frictionless wheels keep their *absolute* axial momentum ``h_a,i = I_w,i (a_iᵀ ω +
Ω_i)``, so ``H = J_s ω + A h_a`` with ``A h_a`` constant in the body: the body is a gyrostat of
inertia ``J_s`` (a rigid body of inertia ``J_s`` when ``h_a = 0``). About a spin ``s`` on a
principal axis ``k`` of ``J_s`` with wheel momentum ``h`` along it, the other axes ``a, b`` obey
``δω̈_a = −P δω_a``, ``P = (s (I_k − I_a) + h)(s (I_k − I_b) + h) / (I_a I_b)``: stable for
``P > 0``; for ``h = 0`` the intermediate axis is the unstable one, with rate
``s √((I_2 − I_1)(I_3 − I_2) / (I_1 I_3))`` (tests/plants/test_air_bearing_dynamics.py). A
pendulous platform (``r`` straight below the centre, diagonal ``J``) swings about x and y at
``√(M g |r_z| / (J_ii − I_w))`` with free wheels.

The analytic linearisation (:meth:`AirBearingPlatform.linearize`) is in the error state
``[δθ, ω, Ω]`` with ``q = q₀ ⊗ exp(δθ/2)`` (a body-frame rotation vector), about any attitude,
rates and inputs; it is checked against finite differences of :meth:`dynamics`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.errors import InputShapeError, NonFiniteInputError
from poise.plants._rigid_body_kernels import ENV_SIZE, rhs_impl, rk4_impl, wheel_torque_impl
from poise.plants.air_bearing_params import AirBearingParams, skew
from poise.plants.base import ParameterError
from poise.rotation.dcm import matrix_from_quaternion

# AirBearingParams and skew live in poise.plants.air_bearing_params; imported here too.
__all__ = ["AirBearingPlatform"]

Array = NDArray[np.float64]


class AirBearingPlatform:
    """An air-bearing platform with reaction wheels; state ``[q (4), ω (3), Ω (n)]``.

    Parameters
    ----------
    params : AirBearingParams
        Physical parameters; :func:`poise.plants.platform_presets.cubesat_platform` is a preset.

    Notes
    -----
    Inputs (SI, body frame): ``tau_m``, shape (n,), the wheel motor torques (N·m) *as applied*
    (pass commands through :meth:`wheel_torque` first to get the drive's limits);
    ``dipole``, shape (3,), the magnetorquer dipole (A·m²); ``tau_e``, shape (3,), any other
    torque on the body (N·m).
    """

    def __init__(self, params: AirBearingParams) -> None:
        if not isinstance(params, AirBearingParams):
            raise TypeError(f"expected AirBearingParams; got {type(params).__name__}")
        self.params = params
        w = params.wheels
        self.n_wheels = w.n
        self.n_states = 7 + w.n
        self._js = params.reduced_inertia
        self._js_inv = np.ascontiguousarray(np.linalg.inv(self._js))
        self._jt = np.ascontiguousarray(params.inertia)
        self._axes = np.ascontiguousarray(w.axes)
        self._wheel = np.ascontiguousarray(w.kernel_rows())
        self._limits = np.ascontiguousarray(w.limit_rows())
        env = np.zeros(ENV_SIZE)
        env[0:3] = params.unbalance
        env[3] = params.gravity
        env[4:7] = params.lab_field
        env[7] = params.bearing_drag
        self._env = env

    # ------------------------------------------------------------------ names

    @property
    def state_names(self) -> list[str]:
        """Names of the state entries."""
        return ["qw", "qx", "qy", "qz", "wx", "wy", "wz"] + [
            f"wheel{i + 1}" for i in range(self.n_wheels)
        ]

    @property
    def kernel_args(self) -> tuple[Array, Array, Array, Array, Array]:
        """``(js_inv, jt, axes, wheel, env)`` for the kernels in ``_rigid_body_kernels``."""
        return self._js_inv, self._jt, self._axes, self._wheel, self._env

    @property
    def limit_rows(self) -> Array:
        """The wheel drive limits, shape (6, n), for ``wheel_torque_impl``."""
        return self._limits

    # ------------------------------------------------------------------ checks

    def _state(self, x: ArrayLike) -> Array:
        arr = np.asarray(x, dtype=np.float64)
        if arr.shape != (self.n_states,):
            raise InputShapeError(
                f"state must have shape ({self.n_states},) = [q (4), ω (3), wheel speeds "
                f"({self.n_wheels})]; got {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise NonFiniteInputError(f"state holds NaN or Inf: {arr}")
        nq = float(np.linalg.norm(arr[:4]))
        if abs(nq - 1.0) > 1e-6:
            raise InputShapeError(f"state's quaternion must have unit norm; got norm {nq:.9g}")
        return np.ascontiguousarray(arr)

    def _vec(self, v: ArrayLike | None, n: int, name: str, unit: str) -> Array:
        if v is None:
            return np.zeros(n)
        arr = np.asarray(v, dtype=np.float64)
        if arr.shape == () and n == 1:
            arr = arr.reshape(1)
        if arr.shape != (n,):
            raise InputShapeError(f"{name} must have shape ({n},) in {unit}; got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise NonFiniteInputError(f"{name} holds NaN or Inf: {arr}")
        return np.ascontiguousarray(arr)

    def _inputs(
        self, tau_m: ArrayLike | None, dipole: ArrayLike | None, tau_e: ArrayLike | None
    ) -> tuple[Array, Array, Array]:
        return (
            self._vec(tau_m, self.n_wheels, "tau_m", "N·m"),
            self._vec(dipole, 3, "dipole", "A·m²"),
            self._vec(tau_e, 3, "tau_e", "N·m"),
        )

    # ------------------------------------------------------------------ model

    def initial_state(
        self,
        q: ArrayLike = (1.0, 0.0, 0.0, 0.0),
        rate: ArrayLike = (0.0, 0.0, 0.0),
        wheel_speed: ArrayLike | None = None,
    ) -> Array:
        """A state ``[q, ω, Ω]`` from an attitude, a body rate and wheel speeds.

        Parameters
        ----------
        q : array_like, shape (4,)
            Attitude quaternion ``[w, x, y, z]``, body to Earth (finite and non-zero; it is
            normalised here). Default ``(1, 0, 0, 0)``: the body frame on the Earth frame.
        rate : array_like, shape (3,)
            Body rate ``ω`` in rad/s, body frame. Default ``(0, 0, 0)`` rad/s.
        wheel_speed : array_like, shape (n,), optional
            Wheel speeds ``Ω`` in rad/s, relative to the body. Default ``None``: all at rest.

        Returns
        -------
        ndarray, shape (7 + n,)
            The state ``[q (4), ω (3), Ω (n)]``.

        Raises
        ------
        InputShapeError
            ``q`` is not a finite non-zero 4-vector, or ``rate`` or ``wheel_speed`` has the
            wrong shape.
        NonFiniteInputError
            ``rate`` or ``wheel_speed`` holds NaN or Inf.
        """
        qa = np.asarray(q, dtype=np.float64)
        if qa.shape != (4,) or not np.all(np.isfinite(qa)) or np.linalg.norm(qa) == 0.0:
            raise InputShapeError(f"q must be a finite non-zero quaternion [w, x, y, z]; got {q}")
        x = np.zeros(self.n_states)
        x[:4] = qa / np.linalg.norm(qa)
        x[4:7] = self._vec(rate, 3, "rate", "rad/s")
        x[7:] = self._vec(wheel_speed, self.n_wheels, "wheel_speed", "rad/s")
        return x

    def dynamics(
        self,
        x: ArrayLike,
        tau_m: ArrayLike | None = None,
        dipole: ArrayLike | None = None,
        tau_e: ArrayLike | None = None,
    ) -> Array:
        """The state derivative ``ẋ`` at state ``x`` for the inputs (see the class notes).

        Parameters
        ----------
        x : array_like, shape (7 + n,)
            State ``[q (4), ω (3), Ω (n)]``: the attitude quaternion (body to Earth, unit norm
            to 1e-6), the body rate in rad/s and the wheel speeds relative to the body in rad/s.
        tau_m : array_like, shape (n,), optional
            Wheel motor torques in N·m as applied (pass commands through
            :meth:`wheel_torque` first); a positive torque speeds wheel ``i`` up and pushes
            the body with ``−a_i τ_m,i``. Default ``None``: zero.
        dipole : array_like, shape (3,), optional
            Magnetorquer dipole ``m`` in A·m², body frame; the body feels ``m × B_B`` in the
            lab field. Not saturated here. Default ``None``: zero.
        tau_e : array_like, shape (3,), optional
            Any other torque on the body in N·m, body frame (thrusters, disturbances).
            Default ``None``: zero.

        Returns
        -------
        ndarray, shape (7 + n,)
            ``[q̇ (4), ω̇ (3), Ω̇ (n)]``: quaternion rate in 1/s, body and wheel angular
            accelerations in rad/s².

        Raises
        ------
        InputShapeError
            A state or input of the wrong shape, or a quaternion off unit norm.
        NonFiniteInputError
            A state or input holding NaN or Inf.
        """
        xs = self._state(x)
        out = np.empty(self.n_states)
        rhs_impl(xs, *self._inputs(tau_m, dipole, tau_e), *self.kernel_args, out)
        return out

    def step(
        self,
        x: ArrayLike,
        dt: float,
        tau_m: ArrayLike | None = None,
        dipole: ArrayLike | None = None,
        tau_e: ArrayLike | None = None,
        substeps: int = 1,
    ) -> Array:
        """Advance ``x`` by ``dt`` with the inputs held (``substeps`` classical RK4 steps).

        Parameters
        ----------
        x : array_like, shape (7 + n,)
            State ``[q (4), ω (3) in rad/s, Ω (n) in rad/s]`` at the start of the step
            (quaternion of unit norm to 1e-6).
        dt : float
            Step length in s (finite, > 0).
        tau_m : array_like, shape (n,), optional
            Applied wheel motor torques in N·m, held over the step (see :meth:`dynamics`).
            Default ``None``: zero.
        dipole : array_like, shape (3,), optional
            Magnetorquer dipole in A·m², body frame, held over the step. Default ``None``:
            zero.
        tau_e : array_like, shape (3,), optional
            Other body-frame torque in N·m, held over the step. Default ``None``: zero.
        substeps : int
            Number of RK4 steps of ``dt / substeps`` s each (≥ 1). Default 1.

        Returns
        -------
        ndarray, shape (7 + n,)
            The state after ``dt``, its quaternion renormalised after every RK4 step.

        Raises
        ------
        ParameterError
            ``dt`` is not finite and positive, or ``substeps`` < 1.
        InputShapeError, NonFiniteInputError
            As in :meth:`dynamics`.
        """
        if not (math.isfinite(dt) and dt > 0.0):
            raise ParameterError(f"dt must be a finite positive time in s; got {dt!r}")
        if int(substeps) < 1:
            raise ParameterError(f"substeps must be >= 1; got {substeps!r}")
        xs = self._state(x)
        return rk4_impl(
            xs, *self._inputs(tau_m, dipole, tau_e), float(dt), int(substeps), *self.kernel_args
        )

    def wheel_torque(self, command: ArrayLike, wheel_speed: ArrayLike) -> Array:
        """The motor torques the wheel drives deliver for commanded torques.

        Per wheel, the command is clipped to the torque limit, the current to the current
        limit and to what the supply voltage can push against the back-EMF ``k_t Ω``, and
        torque that would speed a wheel past its speed limit is cut (module notes of
        :mod:`poise.plants.wheel_array`).

        Parameters
        ----------
        command : array_like, shape (n,)
            Commanded wheel motor torques in N·m.
        wheel_speed : array_like, shape (n,)
            Wheel speeds ``Ω`` in rad/s relative to the body (for the back-EMF and the speed
            limit), e.g. ``x[7:]``.

        Returns
        -------
        ndarray, shape (n,)
            The applied torques in N·m, the ``tau_m`` input of :meth:`dynamics` and
            :meth:`step`.
        """
        cmd = self._vec(command, self.n_wheels, "command", "N·m")
        spd = self._vec(wheel_speed, self.n_wheels, "wheel_speed", "rad/s")
        out = np.empty(self.n_wheels)
        wheel_torque_impl(cmd, spd, self._limits, out)
        return out

    def momentum(self, x: ArrayLike, frame: str = "earth") -> Array:
        """Total angular momentum about the bearing's centre, ``H = Jω + A I_w Ω`` (N·m·s).

        Parameters
        ----------
        x : array_like, shape (7 + n,)
        frame : {"earth", "body"}
        """
        xs = self._state(x)
        w = self.params.wheels
        h = self._jt @ xs[4:7] + w.axes @ (w.inertias * xs[7:])
        if frame == "body":
            return h
        if frame != "earth":
            raise ValueError(f"frame must be 'earth' or 'body'; got {frame!r}")
        return matrix_from_quaternion(xs[:4]) @ h

    def wheel_momentum(self, x: ArrayLike) -> Array:
        """The wheels' momentum in the body frame, ``A I_w Ω`` (N·m·s).

        Parameters
        ----------
        x : array_like, shape (7 + n,)
            State ``[q (4), ω (3) in rad/s, Ω (n) in rad/s]``; only the wheel speeds
            (relative to the body) enter.

        Returns
        -------
        ndarray, shape (3,)
            N·m·s, body frame.
        """
        xs = self._state(x)
        w = self.params.wheels
        return w.axes @ (w.inertias * xs[7:])

    def energy(self, x: ArrayLike) -> float:
        """Kinetic plus gravitational potential energy (J); see the module notes.

        Parameters
        ----------
        x : array_like, shape (7 + n,)
            State ``[q (4), ω (3) in rad/s, Ω (n) in rad/s]`` (quaternion of unit norm).

        Returns
        -------
        float
            ``E = ½ ωᵀ J ω + ωᵀ A I_w Ω + ½ Ωᵀ I_w Ω + g e_zᵀ R(q) (M r)`` in J; the
            potential is zero with the centre of mass level with the bearing's centre.
        """
        xs = self._state(x)
        w = self.params.wheels
        om, sp = xs[4:7], xs[7:]
        kin = 0.5 * om @ self._jt @ om + om @ w.axes @ (w.inertias * sp)
        kin += 0.5 * float(np.sum(w.inertias * sp * sp))
        r = matrix_from_quaternion(xs[:4])
        pot = self.params.gravity * float(r[2] @ self.params.unbalance)
        return float(kin + pot)

    def gravity_torque(self, q: ArrayLike) -> Array:
        """``τ_g = (M r) × g_B`` in N·m, body frame, at attitude ``q``.

        Parameters
        ----------
        q : array_like, shape (4,)
            Attitude quaternion ``[w, x, y, z]``, body to Earth (normalised here), e.g.
            ``x[:4]``.

        Returns
        -------
        ndarray, shape (3,)
            The gravity torque about the bearing's centre in N·m, body frame.
        """
        qa = np.asarray(q, dtype=np.float64)
        r = matrix_from_quaternion(qa / np.linalg.norm(qa))
        g_b = r.T @ np.array([0.0, 0.0, -self.params.gravity])
        return np.cross(self.params.unbalance, g_b)

    def linearize(
        self,
        x0: ArrayLike,
        tau_m: ArrayLike | None = None,
        dipole: ArrayLike | None = None,
        tau_e: ArrayLike | None = None,
        coulomb_slope: bool = True,
    ) -> tuple[Array, Array]:
        """Analytic Jacobians in the error state ``[δθ (3), ω (3), Ω (n)]``.

        Parameters
        ----------
        x0 : array_like, shape (7 + n,)
            Operating point (any attitude, rates and wheel speeds).
        tau_m, dipole, tau_e : array_like, optional
            Inputs at the operating point (zero by default).
        coulomb_slope : bool, default True
            Keep the slope of the smoothed Coulomb friction ``F tanh(Ω/ω_c)``. Near ``Ω = 0``
            that slope, ``F/ω_c``, is an artefact of the smoothing (real Coulomb friction has
            no viscous part) and damps the wheels strongly; for stability analysis of wheels
            that run through or away from zero, pass False to keep only the viscous friction.

        Returns
        -------
        A : ndarray, shape (6 + n, 6 + n)
        B : ndarray, shape (6 + n, n + 3 + 3)
            Columns: the wheel torques, the dipole, the external torque.
        """
        xs = self._state(x0)
        tm, dip, te = self._inputs(tau_m, dipole, tau_e)
        p, w = self.params, self.params.wheels
        n = w.n
        om, sp = xs[4:7], xs[7:]
        r = matrix_from_quaternion(xs[:4])
        g_b = r.T @ np.array([0.0, 0.0, -p.gravity])
        b_b = r.T @ p.lab_field
        h = self._jt @ om + w.axes @ (w.inertias * sp)
        # d/dΩ of F tanh(Ω/ω_c) = (F/ω_c) sech²(Ω/ω_c), sech² = 4 e^{-2|u|} / (1 + e^{-2|u|})²
        # (cosh overflows past |u| ≈ 710; this form goes smoothly to 0)
        ex = np.exp(-2.0 * np.abs(sp / w.coulomb_speed))
        fprime = w.viscous + w.coulomb / w.coulomb_speed * 4.0 * ex / (1.0 + ex) ** 2
        if not coulomb_slope:
            fprime = w.viscous.copy()
        jsi = self._js_inv
        a_mat = np.zeros((6 + n, 6 + n))
        b_mat = np.zeros((6 + n, n + 6))
        # δθ̇ = −[ω₀×] δθ + δω
        a_mat[0:3, 0:3] = -skew(om)
        a_mat[0:3, 3:6] = np.eye(3)
        # torque sensitivities, then ω̇ rows = J_s⁻¹ (…)
        d_theta = skew(p.unbalance) @ skew(g_b) + skew(dip) @ skew(b_b)
        d_omega = -p.bearing_drag * np.eye(3) - skew(om) @ self._jt + skew(h)
        d_speed = w.axes @ np.diag(fprime) - skew(om) @ w.axes @ np.diag(w.inertias)
        a_mat[3:6, 0:3] = jsi @ d_theta
        a_mat[3:6, 3:6] = jsi @ d_omega
        a_mat[3:6, 6:] = jsi @ d_speed
        b_mat[3:6, 0:n] = -jsi @ w.axes
        b_mat[3:6, n : n + 3] = -jsi @ skew(b_b)
        b_mat[3:6, n + 3 :] = jsi
        # Ω̇ = I_w⁻¹ (τ_m − f) − Aᵀ ω̇
        iw_inv = np.diag(1.0 / w.inertias)
        a_mat[6:, :] = -w.axes.T @ a_mat[3:6, :]
        a_mat[6:, 6:] += -iw_inv @ np.diag(fprime)
        b_mat[6:, :] = -w.axes.T @ b_mat[3:6, :]
        b_mat[6:, 0:n] += iw_inv
        del tm, te
        return a_mat, b_mat
