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
        Angle, axis, slew start and end, seed, engine, controller, estimator, limits.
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

        half = 0.5 * info["angle"]
        q_f = quat_multiply(q_s, np.r_[math.cos(half), math.sin(half) * axis])
        err_f = _angle_between(self.q_true, np.broadcast_to(q_f, self.q_true.shape))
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
