r"""The pendulum of :mod:`poise.sensors.disturbances` (re-exported there).

A rigid pendulum swinging about a horizontal axis, IMU at l from the pivot:
:math:`\ddot θ = -(g/l)\sin θ - c\,\dot θ`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.conventions import GRAVITY
from poise.rotation.axis_angle import quaternion_from_rotvec
from poise.rotation.dcm import matrix_from_quaternion
from poise.rotation.quaternion import quat_multiply, quat_normalize
from poise.sensors.motion import RigidBodyMotion

__all__ = ["pendulum_motion"]

Array = NDArray[np.float64]


def _positive(x: float, name: str, unit: str) -> float:
    v = float(x)
    if not np.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a positive finite number of {unit}; got {x}")
    return v


def _pendulum_angle(
    t: Array, length: float, theta0: float, damping: float
) -> tuple[Array, Array, Array]:
    w0sq = GRAVITY / length
    if damping == 0.0:
        from scipy.special import ellipj, ellipk

        k = np.sin(theta0 / 2.0)
        w0 = np.sqrt(w0sq)
        sn, cn, dn, _ = ellipj(w0 * t + ellipk(k * k), k * k)
        th = 2.0 * np.arcsin(k * sn)
        dth = 2.0 * k * w0 * cn
    else:
        from scipy.integrate import solve_ivp

        sol = solve_ivp(
            lambda _t, y: [y[1], -w0sq * np.sin(y[0]) - damping * y[1]],
            (t[0], t[-1]),
            [theta0, 0.0],
            t_eval=t,
            rtol=1e-11,
            atol=1e-12,
            method="DOP853",
        )
        th, dth = sol.y
    return th, dth, -w0sq * np.sin(th) - damping * dth


def pendulum_motion(
    length: float,
    amplitude: float,
    duration: float,
    rate_hz: float,
    *,
    damping: float = 0.0,
    q_mount: ArrayLike = (1.0, 0.0, 0.0, 0.0),
    azimuth: float = 0.0,
) -> tuple[RigidBodyMotion, Array, Array]:
    r"""A pendulum released from rest at ``amplitude``, swinging about a horizontal axis.

    :math:`\ddot θ = -(g/l)\sin θ - c\,\dot θ`; undamped (:math:`c = 0`) the solution is
    closed-form (Jacobi elliptic functions), damped it is integrated (DOP853, rtol 1e-11).
    The motion's reference point is the pivot (it does not accelerate); the IMU sits at the
    returned lever arm. The pendulum frame P has its swing axis along x_P and the rod along
    −z_P when hanging, turned by ``azimuth`` about the vertical; the sensor's axes are
    ``q_mount`` (sensor → P) away from P's.

    Parameters
    ----------
    length : float
        Pivot–IMU distance l in m (> 0; e.g. 0.3–1).
    amplitude : float
        Release angle θ0 in rad, in (0, π).
    duration : float
        Length in s.
    rate_hz : float
        Sample rate in Hz.
    damping : float, default 0
        Viscous damping c in 1/s (≥ 0).
    q_mount : array_like, shape (4,), default identity
        Sensor → pendulum-frame rotation ``[w, x, y, z]``.
    azimuth : float, default 0
        Rotation of the swing axis about the vertical (Up) in rad.

    Returns
    -------
    motion : RigidBodyMotion
        Orientation sensor → ENU, body rate and angular acceleration (sensor axes).
    lever_arm : ndarray, shape (3,)
        IMU position from the pivot in the sensor axes, m (for
        :func:`~poise.sensors.imu.specific_force_at`).
    theta : ndarray, shape (N,)
        Swing angle θ(t) in rad.

    Raises
    ------
    ValueError
        Non-positive length, duration or rate, an amplitude outside (0, π), negative damping.
    """
    ln = _positive(length, "length", "m")
    dur = _positive(duration, "duration", "s")
    fs = _positive(rate_hz, "rate_hz", "Hz")
    if not (np.isfinite(amplitude) and 0 < amplitude < np.pi):
        raise ValueError(f"amplitude must lie in (0, π) rad; got {amplitude}")
    if not (np.isfinite(damping) and damping >= 0):
        raise ValueError(f"damping must be a finite number ≥ 0 of 1/s; got {damping}")
    n = int(round(dur * fs))
    if n < 2:
        raise ValueError("duration · rate_hz must give at least 2 samples")
    t = np.arange(n) / fs
    th, dth, ddth = _pendulum_angle(t, ln, float(amplitude), float(damping))
    qm = np.asarray(q_mount, dtype=np.float64).reshape(4)
    if not np.all(np.isfinite(qm)):
        raise ValueError("q_mount must be finite; got NaN or Inf")
    qm = quat_normalize(qm)
    rm = matrix_from_quaternion(qm)  # sensor → P
    axis_s = rm.T @ np.array([1.0, 0.0, 0.0])
    lever = rm.T @ np.array([0.0, 0.0, -ln])
    q_az = quaternion_from_rotvec(np.array([0.0, 0.0, float(azimuth)]))
    q_sw = quaternion_from_rotvec(th[:, None] * np.array([1.0, 0.0, 0.0]))
    q = quat_multiply(
        np.broadcast_to(q_az, (n, 4)), quat_multiply(q_sw, np.broadcast_to(qm, (n, 4)))
    )
    motion = RigidBodyMotion(
        t, quat_normalize(q), dth[:, None] * axis_s, ddth[:, None] * axis_s, np.zeros((n, 3))
    )
    return motion, lever, th
