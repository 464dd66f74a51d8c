r"""The result of one run of the platform twin (:class:`~poise.sim.platform_twin.PlatformTwin`).

:class:`PlatformRun` holds the trajectory at the control ticks and derives the quantities
the figures and the report show: body torque, momentum, pointing and estimation errors, and
the slew's figures (:meth:`PlatformRun.metrics`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = ["PlatformRun"]

Array = NDArray[np.float64]


def _angle_between(q1: Array, q2: Array) -> Array:
    """Rotation angle (rad, in [0, π]) between the rows of two (N, 4) quaternion arrays."""
    d = np.abs(np.einsum("ij,ij->i", q1, q2))
    return 2.0 * np.arccos(np.clip(d, 0.0, 1.0))


@dataclass
class PlatformRun:
    """One closed-loop run of :class:`PlatformTwin`, sampled at the control ticks.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Tick times in s.
    x : ndarray, shape (N, 7 + n)
        Plant state ``[q, ω (rad/s), Ω (rad/s)]`` at the ticks.
    q_est, q_ref : ndarray, shape (N, 4)
        The attitude the controller used (the MEKF's, or the truth) and the reference.
    w_ref : ndarray, shape (N, 3)
        Reference rate, rad/s (reference frame).
    gyr, acc, mag : ndarray, shape (N, 3)
        IMU readings (rad/s, m/s², µT).
    bias_est : ndarray, shape (N, 3)
        The MEKF's gyro bias estimate, rad/s (zeros with the truth).
    att_sigma : ndarray, shape (N, 3)
        The MEKF's attitude standard deviation per Earth axis, rad (zeros with the truth).
    wheel_speed_meas, wheel_torque_cmd, wheel_torque : ndarray, shape (N, n)
        Encoder speeds (rad/s), commanded and applied motor torques (N·m, held over the
        period after the tick).
    dipole : ndarray, shape (N, 3)
        Magnetorquer dipole, A·m².
    info : dict
        Angle, axis, slew start and end, seed, engine, controller, estimator, limits,
        actuator, unload (and for a thruster slew the thesis's bounds, see
        :meth:`thruster_metrics`).
    lab_field : ndarray, shape (3,)
        The lab field in T (Earth frame).
    momentum_limits : ndarray, shape (n,)
        Each wheel's momentum capacity ``I_w Ω_max`` in N·m·s.
    thruster_on : ndarray, shape (N, k)
        Each thruster's on-time over the period after the tick, s (k = 0 without thrusters).
    fuel : ndarray, shape (N,)
        Fuel used until the tick, kg (zeros without thrusters).
    thruster_torque_matrix : ndarray, shape (3, k)
        Body torque of each thruster while on, N·m.
    """

    t: Array
    x: Array
    q_est: Array
    q_ref: Array
    w_ref: Array
    gyr: Array
    acc: Array
    mag: Array
    bias_est: Array
    att_sigma: Array
    wheel_speed_meas: Array
    wheel_torque_cmd: Array
    wheel_torque: Array
    dipole: Array
    axes: Array
    inertia: Array
    wheel_inertia: Array
    info: dict = field(default_factory=dict)
    lab_field: Array = field(default_factory=lambda: np.zeros(3))
    momentum_limits: Array = field(default_factory=lambda: np.zeros(0))
    thruster_on: Array = field(default_factory=lambda: np.zeros((0, 0)))
    fuel: Array = field(default_factory=lambda: np.zeros(0))
    thruster_torque_matrix: Array = field(default_factory=lambda: np.zeros((3, 0)))

    @property
    def dt(self) -> float:
        """Control period in s."""
        return float(self.t[1] - self.t[0]) if len(self.t) > 1 else math.nan

    @property
    def thruster_torque(self) -> Array:
        """Mean thruster torque over the period after each tick, N·m, body frame, (N, 3)."""
        if self.thruster_on.size == 0:
            return np.zeros((len(self.t), 3))
        return (self.thruster_on / self.dt) @ self.thruster_torque_matrix.T

    @property
    def magnetic_torque(self) -> Array:
        """Magnetorquer torque ``m × Rᵀ(q) B_E`` in N·m, body frame, shape (N, 3)."""
        from poise.rotation.dcm import matrix_from_quaternion

        b = np.einsum("nji,j->ni", matrix_from_quaternion(self.q_true), self.lab_field)
        return np.cross(self.dipole, b)

    @property
    def wheel_momentum(self) -> Array:
        """The wheels' momentum ``A I_w Ω`` in N·m·s, body frame, shape (N, 3)."""
        return (self.wheel_speed * self.wheel_inertia) @ self.axes.T

    @property
    def wheel_fill(self) -> Array:
        """Each wheel's momentum over its capacity, ``|I_w Ω| / (I_w Ω_max)``, shape (N, n)."""
        return np.abs(self.wheel_speed * self.wheel_inertia) / self.momentum_limits

    def momentum_metrics(self, hold_from: float = 10.0) -> dict[str, float]:
        """Momentum management's figures (SI).

        Parameters
        ----------
        hold_from : float, default 10
            Start in s of the window for the attitude figures (after the start-up).

        Returns
        -------
        dict
            ``wheel_momentum_end`` (``|A I_w Ω|`` at the end, N·m·s), ``wheel_fill_end`` and
            ``wheel_fill_peak`` (the fullest wheel's momentum over its capacity, at the end
            and over the run), ``capacity`` (the smallest wheel capacity, N·m·s),
            ``unloaded_momentum`` (``|Σ (τ_thr + τ_mag) Δt|``, the momentum the thrusters and
            magnetorquers took out, N·m·s, body frame), ``along_field_end`` and
            ``normal_to_field_end`` (the wheels' momentum at the end along the lab field
            ``Rᵀ(q) B_E`` and normal to it, N·m·s: a magnetorquer reaches only the normal
            part), ``fuel`` (kg), ``pulses`` (thruster firings, one per thruster and PWM
            period), and from ``hold_from`` on ``pointing_rms`` and ``pointing_max`` (rad).
        """
        dt = self.dt
        fill = self.wheel_fill
        ext = (self.thruster_torque[:-1] + self.magnetic_torque[:-1]).sum(axis=0) * dt
        hold = self.t >= min(hold_from, float(self.t[-1]))
        pe = self.attitude_error[hold]
        from poise.rotation.dcm import matrix_from_quaternion

        hw = self.wheel_momentum[-1]
        nb = float(np.linalg.norm(self.lab_field))
        b = matrix_from_quaternion(self.q_true[-1]).T @ self.lab_field / (nb if nb > 0 else 1.0)
        along = float(hw @ b)
        return {
            "along_field_end": abs(along),
            "normal_to_field_end": float(np.linalg.norm(hw - along * b)),
            "wheel_momentum_end": float(np.linalg.norm(self.wheel_momentum[-1])),
            "wheel_fill_end": float(np.max(fill[-1])),
            "wheel_fill_peak": float(np.max(fill)),
            "capacity": float(np.min(self.momentum_limits)),
            "unloaded_momentum": float(np.linalg.norm(ext)),
            "fuel": float(self.fuel[-1]) if self.fuel.size else 0.0,
            "pulses": self._pulses(),
            "pointing_rms": float(np.sqrt(np.mean(pe**2))),
            "pointing_max": float(np.max(pe)),
        }

    def thruster_metrics(self, band: float = math.radians(0.1)) -> dict[str, float]:
        """The thruster slew's figures against the thesis's (``actuator="thrusters"``).

        Parameters
        ----------
        band : float, default 0.1°
            Settling band in rad (as :meth:`ThrusterSlew.run
            <poise.control.thruster_slew.ThrusterSlew.run>`).

        Returns
        -------
        dict
            ``fuel`` (kg, the whole run), ``fuel_slew`` (kg, the PWM periods until the
            profile's end + 2 s),
            ``ideal_fuel`` (``γ · 2 I_n ω_p``, kg), ``fuel_ratio`` (``fuel_slew`` over it),
            ``l1_fuel`` (kg), ``settling_time`` (s from the slew's start until the error to
            the final attitude stays within ``band``), ``impulsive_time`` (``α/ω_p``, s),
            ``time_ratio`` (settling over ``α/ω_p``), ``burn_time`` (s), ``pulses``,
            ``final_error`` (rad), ``peak_rate`` (rad/s).
        """
        i = self.info
        t0 = i["slew_start"]
        err = self._final_error()
        outside = np.flatnonzero(err > band)
        if outside.size and outside[-1] == len(self.t) - 1:
            settle = math.inf
        else:
            settle = (float(self.t[outside[-1] + 1]) if outside.size else float(self.t[0])) - t0
        m = int(round(i["thruster_period"] / self.dt))  # whole PWM periods, as ThrusterSlew
        k_slew = min(
            len(self.t) - 1, m * int(math.ceil((i["slew_end"] + 2.0) / i["thruster_period"]))
        )
        fuel_slew = float(self.fuel[k_slew])
        return {
            "fuel": float(self.fuel[-1]), "fuel_slew": fuel_slew, "ideal_fuel": i["ideal_fuel"],
            "fuel_ratio": fuel_slew / i["ideal_fuel"], "l1_fuel": i["l1_fuel"],
            "settling_time": settle, "impulsive_time": i["impulsive_time"],
            "time_ratio": settle / i["impulsive_time"], "burn_time": i["burn_time"],
            "pulses": self._pulses(),
            "final_error": float(err[-1]),
            "peak_rate": float(np.max(np.linalg.norm(self.omega, axis=1))),
        }  # fmt: skip

    def _pulses(self) -> int:
        """Thruster firings: non-zero on-times at the PWM periods' starts."""
        if self.thruster_on.size == 0:
            return 0
        m = int(round(self.info["thruster_period"] / self.dt))
        return int(np.count_nonzero(self.thruster_on[:-1:m]))

    def _final_error(self) -> Array:
        from poise.rotation.quaternion import quat_multiply

        info = self.info
        half = 0.5 * info["angle"]
        axis = np.asarray(info["axis"])
        q_f = quat_multiply(
            np.asarray(info["q_start"]), np.r_[math.cos(half), math.sin(half) * axis]
        )
        return _angle_between(self.q_true, np.broadcast_to(q_f, self.q_true.shape))

    @property
    def q_true(self) -> Array:
        """True attitude, shape (N, 4)."""
        return self.x[:, :4]

    @property
    def omega(self) -> Array:
        """True body rate in rad/s, shape (N, 3)."""
        return self.x[:, 4:7]

    @property
    def wheel_speed(self) -> Array:
        """True wheel speeds relative to the body in rad/s, shape (N, n)."""
        return self.x[:, 7:]

    @property
    def body_torque(self) -> Array:
        """Torque of the wheels on the body, ``−A τ_m`` in N·m, shape (N, 3)."""
        return -self.wheel_torque @ self.axes.T

    @property
    def momentum(self) -> Array:
        """Total angular momentum about the bearing's centre, Earth frame, N·m·s, (N, 3)."""
        from poise.rotation.dcm import matrix_from_quaternion

        h = self.omega @ self.inertia.T + (self.wheel_speed * self.wheel_inertia) @ self.axes.T
        return np.einsum("nij,nj->ni", matrix_from_quaternion(self.q_true), h)

    @property
    def attitude_error(self) -> Array:
        """Pointing error: angle between the true attitude and the reference, rad, (N,)."""
        return _angle_between(self.q_true, self.q_ref)

    @property
    def estimation_error(self) -> Array:
        """Angle between the attitude the controller used and the truth, rad, shape (N,)."""
        return _angle_between(self.q_true, self.q_est)

    def metrics(self, settle_fraction: float = 0.02) -> dict[str, float]:
        """The slew's figures.

        Parameters
        ----------
        settle_fraction : float, default 0.02
            Settling band as a fraction of the slew angle.

        Returns
        -------
        dict
            ``settling_time`` (s from the slew's start until the error to the final attitude
            stays within the band; NaN if it never does), ``overshoot_pct`` (the largest
            rotation past the target along the axis, % of the angle), ``peak_wheel_speed``
            (rad/s), ``peak_wheel_speed_fraction`` (of the speed limit), ``t_torque`` and
            ``t_torque_momentum`` (s, :func:`slew_time_bounds`), ``slew_time_ratio``
            (settling time over ``t_torque_momentum``), and over the steady-state window
            (the last half of the time after the profile ends, at most 20 s):
            ``pointing_rms``, ``pointing_max`` (true attitude against the reference, rad),
            ``estimation_rms`` (estimate against truth, rad), ``mekf_sigma_tilt`` and
            ``mekf_sigma_heading`` (means of the MEKF's own 1σ: root-sum-square of the two
            horizontal Earth axes, and the vertical one; rad; 0 with the truth) and
            ``steady_from`` (s).
        """
        info = self.info
        angle, t0 = abs(info["angle"]), info["slew_start"]
        axis = np.asarray(info["axis"])
        q_s = np.asarray(info["q_start"])
        from poise.rotation.quaternion import quat_multiply

        err_f = self._final_error()
        band = settle_fraction * angle
        outside = np.flatnonzero(err_f > band)
        if outside.size and outside[-1] == len(self.t) - 1:
            settle = math.nan
        else:
            settle = (self.t[outside[-1] + 1] if outside.size else self.t[0]) - t0
        # the rotation from q_start, projected on the axis (signed like the angle)
        qs_conj = np.r_[q_s[0], -q_s[1:]]
        d = quat_multiply(np.broadcast_to(qs_conj, self.q_true.shape), self.q_true)
        d = d * np.sign(d[:, :1] + (d[:, :1] == 0))
        vn = np.linalg.norm(d[:, 1:], axis=1)
        ang = 2.0 * np.arctan2(vn, d[:, 0])
        proj = np.where(vn > 0, ang * (d[:, 1:] @ axis) / np.maximum(vn, 1e-300), 0.0)
        proj *= math.copysign(1.0, info["angle"])
        overshoot = max(0.0, float(np.max(proj)) - angle) / angle * 100.0 if angle else 0.0
        t_end, t_prof = float(self.t[-1]), info["slew_end"]
        steady_from = max(t_prof, t_end - min(20.0, 0.5 * (t_end - t_prof)))
        ss = self.t >= steady_from
        pe, ee = self.attitude_error[ss], self.estimation_error[ss]
        sig_tilt = np.sqrt(np.sum(self.att_sigma[ss, :2] ** 2, axis=1))
        sig_head = self.att_sigma[ss, 2]
        peak = float(np.max(np.abs(self.wheel_speed)))
        bound = info["t_torque_momentum"]
        return {
            "settling_time": settle,
            "overshoot_pct": overshoot,
            "peak_wheel_speed": peak,
            "peak_wheel_speed_fraction": peak / info["speed_limit"],
            "t_torque": info["t_torque"],
            "t_torque_momentum": bound,
            "slew_time_ratio": settle / bound if math.isfinite(settle) else math.nan,
            "pointing_rms": float(np.sqrt(np.mean(pe**2))) if pe.size else math.nan,
            "pointing_max": float(np.max(pe)) if pe.size else math.nan,
            "estimation_rms": float(np.sqrt(np.mean(ee**2))) if ee.size else math.nan,
            "mekf_sigma_tilt": float(np.mean(sig_tilt)) if ss.any() else math.nan,
            "mekf_sigma_heading": float(np.mean(sig_head)) if ss.any() else math.nan,
            "steady_from": steady_from,
        }
