r"""Wheel-momentum management: magnetorquer unloading and thruster desaturation.

The wheels store the momentum that external torques (gravity of an offset centre of mass,
the bearing's drag, disturbances) put into the platform while the attitude is held; only an
external torque takes it out. With the attitude held (``ω ≈ 0``) the total momentum is the
wheels' ``h = A I_w Ω`` and ``ḣ ≈ τ_ext``, so an external torque ``τ = k Δh`` with
``Δh = h_target − h`` (N·m·s, body frame; the momentum change wanted) makes ``h`` approach
``h_target`` as ``e^{−k t}`` while the attitude controller holds the attitude.

**Magnetorquers** (:class:`MagneticUnloader`). The cross-product law

.. math::

    m = k\, \frac{B \times \Delta h}{|B|^2}, \qquad
    \tau = m \times B = k\,(\Delta h - \hat B\,(\hat B \cdot \Delta h))

makes the wanted torque less its component along the field ``B`` (body frame), which no
dipole can make. In orbit the field turns and every component is reached in time; in a lab
the field is fixed in the Earth frame and, with the attitude held, in the body frame too: the
component of the wheel momentum along ``B`` cannot be unloaded at all
(:meth:`MagneticUnloader.undumpable`); only a change of attitude (or thrusters) reaches it.
The dipole is scaled as a whole to the coils' limits
(:func:`~poise.control._attitude_kernels.magnetic_unload_impl`).

**Thrusters** (:class:`ThrusterDesaturator`): the couples fire ``τ = k Δh`` (limited to
``torque_max``) through pulse-width modulation; every component is reached, at the fuel
``γ ‖Δh‖₁`` for couples on the body axes, quantised to the minimum impulse bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.control._attitude_kernels import (
    desaturation_torque_impl,
    magnetic_unload_impl,
    quat_error_impl,
)
from poise.errors import InputShapeError
from poise.plants.air_bearing import AirBearingPlatform
from poise.plants.base import ParameterError
from poise.rotation.dcm import matrix_from_quaternion

__all__ = ["MagneticUnloader", "ThrusterDesaturator", "UnloadRun", "simulate_unloading"]

Array = NDArray[np.float64]


def _target(h: ArrayLike | None) -> Array:
    t = np.zeros(3) if h is None else np.asarray(h, dtype=np.float64)
    if t.shape != (3,) or not np.all(np.isfinite(t)):
        raise InputShapeError(f"h_target must be a finite (3,) vector in N·m·s; got {h!r}")
    return t


def _gain(k: float) -> float:
    if not (math.isfinite(k) and k > 0):
        raise ParameterError(f"gain must be finite and > 0 (1/s); got {k!r}")
    return float(k)


class MagneticUnloader:
    """Cross-product magnetorquer unloading (module notes).

    Parameters
    ----------
    platform : AirBearingPlatform
        Its lab field and wheels are used.
    max_dipole : array_like, shape (3,)
        The coils' limits in A·m² (e.g. ``cubesat_magnetorquers().max_dipole``).
    gain : float
        ``k`` in 1/s. Default 0.01 1/s.
    h_target : array_like, shape (3,), optional
        Wheel momentum to aim for in N·m·s, body frame (default 0).
    """

    def __init__(
        self,
        platform: AirBearingPlatform,
        max_dipole: ArrayLike,
        gain: float = 0.01,
        h_target: ArrayLike | None = None,
    ) -> None:
        self.platform = platform
        md = np.asarray(max_dipole, dtype=np.float64)
        if md.shape != (3,) or np.any(~np.isfinite(md)) or np.any(md <= 0):
            raise ParameterError(f"max_dipole must be three positive A·m² values; got {md}")
        self.max_dipole = md
        self.gain = _gain(gain)
        self.h_target = _target(h_target)

    def field_body(self, x: ArrayLike) -> Array:
        """The lab field in the body frame, ``Rᵀ(q) B_E`` (T).

        Parameters
        ----------
        x : array_like, shape (7 + n,)
            Plant state ``[q (4), ω (3) in rad/s, Ω (n) in rad/s]``; only the attitude
            ``q`` (unit quaternion ``[w, x, y, z]``, body to Earth) is used.

        Returns
        -------
        ndarray, shape (3,)
            ``B`` in the body frame, T.
        """
        q = np.asarray(x, dtype=np.float64)[:4]
        return matrix_from_quaternion(q).T @ self.platform.params.lab_field

    def dipole(self, x: ArrayLike) -> Array:
        """The unloading dipole at plant state ``x``.

        ``m = k (B × Δh) / ‖B‖²`` with ``Δh = h_target − A I_w Ω``, scaled as a whole to
        ``max_dipole`` (module notes).

        Parameters
        ----------
        x : array_like, shape (7 + n,)
            Plant state ``[q (4), ω (3) in rad/s, Ω (n) in rad/s]`` of the platform: its
            attitude sets the body-frame field, its wheel speeds the wheel momentum.

        Returns
        -------
        ndarray, shape (3,)
            The dipole in A·m², body frame.
        """
        dh = self.h_target - self.platform.wheel_momentum(x)
        out = np.empty(3)
        magnetic_unload_impl(self.field_body(x), dh, self.gain, self.max_dipole, out)
        return out

    def undumpable(self, x: ArrayLike) -> Array:
        """The part of ``Δh`` along the field (N·m·s, body frame) that no dipole reaches.

        Parameters
        ----------
        x : array_like, shape (7 + n,)
            Plant state ``[q (4), ω (3) in rad/s, Ω (n) in rad/s]`` of the platform: its
            attitude sets the body-frame field, its wheel speeds the wheel momentum.

        Returns
        -------
        ndarray, shape (3,)
            ``B̂ (B̂ · Δh)`` in N·m·s, body frame.
        """
        b = self.field_body(x)
        bh = b / np.linalg.norm(b)
        dh = self.h_target - self.platform.wheel_momentum(x)
        return bh * float(bh @ dh)

    def apply(self, x: ArrayLike) -> tuple[dict[str, Array], Array]:
        """Plant inputs ``{"dipole": m}`` and the torque they make, ``m × B`` (N·m).

        Parameters
        ----------
        x : array_like, shape (7 + n,)
            Plant state ``[q (4), ω (3) in rad/s, Ω (n) in rad/s]`` of the platform.

        Returns
        -------
        inputs : dict of str to ndarray
            ``{"dipole": m}``, ``m`` (3,) in A·m²: keyword inputs of
            :meth:`~poise.plants.air_bearing.AirBearingPlatform.step`.
        torque : ndarray, shape (3,)
            The magnetic torque ``m × B`` in N·m, body frame.
        """
        m = self.dipole(x)
        return {"dipole": m}, np.cross(m, self.field_body(x))


class ThrusterDesaturator:
    """Thruster desaturation: couples fire ``τ = k Δh`` through PWM (module notes).

    Parameters
    ----------
    platform : AirBearingPlatform
        The plant (its wheels' momentum is what is unloaded).
    thrusters : poise.plants.actuators3d.Thrusters
        The thrusters (``torque_matrix``, ``pulse_width_modulate``, ``fuel``).
    gain : float
        ``k`` in 1/s. Default 0.2 1/s.
    torque_max : float
        Largest desaturation torque in N·m (keep it below what the wheels can hold against).
        Default 2e-3 N·m.
    period : float
        PWM period in s. Default 0.1 s.
    h_target : array_like, shape (3,), optional
        Wheel momentum to aim for (N·m·s, body frame; default 0).
    """

    def __init__(
        self,
        platform: AirBearingPlatform,
        thrusters: object,
        gain: float = 0.2,
        torque_max: float = 2e-3,
        period: float = 0.1,
        h_target: ArrayLike | None = None,
    ) -> None:
        self.platform = platform
        self.thrusters = thrusters
        self.gain = _gain(gain)
        self.torque_max = _gain(torque_max)
        self.period = _gain(period)
        self.h_target = _target(h_target)
        self._carry = np.zeros(3)
        self.last_on_times = np.zeros(0)

    def torque(self, x: ArrayLike) -> Array:
        """The commanded external torque ``τ = k Δh``, limited in norm to ``torque_max``.

        Parameters
        ----------
        x : array_like, shape (7 + n,)
            Plant state ``[q (4), ω (3) in rad/s, Ω (n) in rad/s]`` of the platform; its
            wheel speeds give the wheel momentum.

        Returns
        -------
        ndarray, shape (3,)
            ``τ`` in N·m, body frame.
        """
        dh = self.h_target - self.platform.wheel_momentum(x)
        out = np.empty(3)
        desaturation_torque_impl(dh, self.gain, self.torque_max, out)
        return out

    def on_times(self, x: ArrayLike) -> Array:
        """Thruster on-times (s, shape (k,)) for the next period.

        The impulse the quantisation left out is carried to the next period (first-order
        sigma-delta), so the mean torque is ``k Δh`` even where one period's impulse is below
        the minimum bit. Each call advances that carry: call it once per period.

        Parameters
        ----------
        x : array_like, shape (7 + n,)
            Plant state ``[q (4), ω (3) in rad/s, Ω (n) in rad/s]`` of the platform; its
            wheel speeds give the wheel momentum.

        Returns
        -------
        ndarray, shape (k,)
            On-time of each of the ``k`` thrusters in s, within ``[0, period]``.
        """
        want = self.torque(x) * self.period + self._carry
        u = self.thrusters.pulse_width_modulate(want / self.period, self.period)  # type: ignore[attr-defined]
        made = self.thrusters.torque_matrix @ u  # type: ignore[attr-defined]
        self._carry = want - made
        return u

    def apply(self, x: ArrayLike) -> tuple[dict[str, Array], Array]:
        """Plant inputs for the period, ``{"tau_e": mean thruster torque}``, and that torque.

        Calls :meth:`on_times` (so advances its carry; once per period) and keeps the result
        in ``last_on_times``.

        Parameters
        ----------
        x : array_like, shape (7 + n,)
            Plant state ``[q (4), ω (3) in rad/s, Ω (n) in rad/s]`` of the platform; its
            wheel speeds give the wheel momentum.

        Returns
        -------
        inputs : dict of str to ndarray
            ``{"tau_e": τ}``, keyword inputs of
            :meth:`~poise.plants.air_bearing.AirBearingPlatform.step`.
        torque : ndarray, shape (3,)
            ``τ``, the thrusters' torque averaged over the period, in N·m, body frame.
        """
        u = self.on_times(x)
        self.last_on_times = u
        tau = self.thrusters.torque_matrix @ (u / self.period)  # type: ignore[attr-defined]
        return {"tau_e": tau}, tau


@dataclass(frozen=True)
class UnloadRun:
    """A simulated unloading: ``t`` (N,) s, states ``x`` (N, 7 + n), wheel momentum ``h``
    (N, 3) N·m·s (body frame), attitude error ``error`` (N,) rad, fuel (kg, thrusters)."""

    t: Array
    x: Array
    h: Array
    error: Array
    fuel: float


def simulate_unloading(
    platform: AirBearingPlatform,
    controller: object,
    unloader: MagneticUnloader | ThrusterDesaturator,
    x0: ArrayLike,
    t_end: float,
    dt: float = 0.1,
    substeps: int = 5,
) -> UnloadRun:
    """Hold the attitude ``x0[:4]`` with ``controller`` while ``unloader`` dumps momentum.

    Inputs are held over each ``dt`` (for thrusters: their mean torque over the PWM period,
    which should equal ``dt``). The unloading torque is known, so the wheels are also told to
    cancel it (``distribute(−τ)`` added to the controller's command), and the attitude barely
    moves. Plain Python loop.

    Parameters
    ----------
    platform : AirBearingPlatform
        The nonlinear plant.
    controller : QuaternionPD or AttitudeLqr
        Any object with ``command(x, q_ref)`` returning an
        :class:`~poise.control.attitude3d.AttitudeCommand`; run every ``dt`` s on the true
        state.
    unloader : MagneticUnloader or ThrusterDesaturator
        Its ``apply(x)`` gives the extra plant inputs and their torque every ``dt`` s.
    x0 : array_like, shape (7 + n,)
        Initial plant state ``[q (4), ω (3) in rad/s, Ω (n) in rad/s]``; the attitude
        ``x0[:4]`` is the one held.
    t_end : float
        Simulated time in s (rounded up to a whole number of ``dt``).
    dt : float
        Control period in s, inputs held over it. Default 0.1 s.
    substeps : int
        RK4 steps per ``dt`` (≥ 1). Default 5.

    Returns
    -------
    UnloadRun
        The sampled run (``ceil(t_end / dt) + 1`` samples from 0) and the thrusters' fuel.
    """
    x = np.asarray(x0, dtype=np.float64).copy()
    q_hold = x[:4].copy()
    n = int(math.ceil(t_end / dt))
    xs = np.empty((n + 1, x.size))
    xs[0] = x
    on_total = None
    alloc = -np.linalg.pinv(platform.params.wheels.axes)
    for k in range(n):
        cmd = controller.command(x, q_hold)  # type: ignore[attr-defined]
        extra, tau_u = unloader.apply(x)
        if isinstance(unloader, ThrusterDesaturator):
            u = unloader.last_on_times
            on_total = u.copy() if on_total is None else on_total + u
        wheel = platform.wheel_torque(cmd.wheel_command + alloc @ (-tau_u), x[7:])
        x = platform.step(x, dt, wheel, substeps=substeps, **extra)
        xs[k + 1] = x
    h = np.array([platform.wheel_momentum(xi) for xi in xs])
    err = np.array([np.linalg.norm(quat_error_impl(xi[:4], q_hold)) for xi in xs])
    fuel = 0.0
    if on_total is not None:
        fuel = float(unloader.thrusters.fuel(on_total))  # type: ignore[union-attr]
    return UnloadRun(np.arange(n + 1) * dt, xs, h, err, fuel)
