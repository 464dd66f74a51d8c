r"""IMU simulation from a rigid-body motion, with lever arm, sample timing and sensor errors.

A triad at lever arm :math:`r` (body frame, from the motion's reference point) on a body with
orientation :math:`R` (body → Earth), body rate :math:`ω`, body angular acceleration
:math:`\dot ω` and reference-point acceleration :math:`a_{ref}` (Earth frame) reads the
specific force

.. math::
    f_B = R^\top (a_{ref} + g\,\hat u) + \dot ω \times r + ω \times (ω \times r),

(tangential and centripetal terms; at rest the up axis reads :math:`+g`), the rate
:math:`ω` (the same at every point of a rigid body) and the field :math:`R^\top m_E`.
A mounting rotation ``q_mount`` (sensor → body) turns these into the sensor's axes. The motion
itself (:class:`~poise.sensors.motion.RigidBodyMotion`) is in :mod:`poise.sensors.motion`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.conventions import GRAVITY
from poise.measure.magnetic import magnetic_reference
from poise.rotation.dcm import matrix_from_quaternion
from poise.rotation.quaternion import quat_multiply, quat_normalize
from poise.sensors.error_model import TriadErrorModel, apply_triad_errors
from poise.sensors.motion import RigidBodyMotion

__all__ = [
    "ImuModel",
    "ImuReadings",
    "specific_force_at",
    "simulate_imu",
]

Array = NDArray[np.float64]


def specific_force_at(motion: RigidBodyMotion, lever_arm: ArrayLike) -> Array:
    """Specific force (m/s², body frame) at a lever arm from the reference point.

    ``f_B = Rᵀ(a_ref + g·up) + ω̇ × r + ω × (ω × r)`` (module docstring).

    Parameters
    ----------
    motion : RigidBodyMotion
        The body's motion.
    lever_arm : array_like, shape (3,)
        Position ``r`` of the point from the motion's reference point, body frame, m.

    Returns
    -------
    ndarray, shape (N, 3)
        Specific force at each sample, m/s², body frame.
    """
    r = np.asarray(lever_arm, dtype=np.float64).reshape(3)
    rot = matrix_from_quaternion(motion.q)
    f_e = motion.acc_ref + GRAVITY * motion.frame.up
    w = motion.gyr
    return (
        np.einsum("nji,nj->ni", rot, f_e)
        + np.cross(motion.gyr_dot, r)
        + np.cross(w, np.cross(w, r))
    )


@dataclass(frozen=True)
class ImuModel:
    """An IMU: three triads, where it sits, and how it samples.

    Attributes
    ----------
    gyr, acc, mag : TriadErrorModel
        Error models of the gyroscope (rad/s), accelerometer (m/s²), magnetometer (µT).
    rate_hz : float
        Sample rate in Hz (default 100).
    jitter_s : float
        Standard deviation of the sample-time jitter in s (default 0): the sensor samples the
        motion at ``k/rate_hz + δ_k`` but the log stamps ``k/rate_hz``.
    lever_arm : ndarray, shape (3,)
        Position of the accelerometer from the motion's reference point, body frame, m.
    q_mount : ndarray, shape (4,)
        Sensor → body rotation (default identity).
    inclination, declination : float
        Magnetic dip and declination in rad (defaults 1.15 and 0.05 rad).
    field_strength : float
        Field magnitude in µT (default 49).
    name : str
        A label.
    """

    gyr: TriadErrorModel = field(default_factory=TriadErrorModel)
    acc: TriadErrorModel = field(default_factory=TriadErrorModel)
    mag: TriadErrorModel = field(default_factory=TriadErrorModel)
    rate_hz: float = 100.0
    jitter_s: float = 0.0
    lever_arm: Array = field(default_factory=lambda: np.zeros(3))
    q_mount: Array = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    inclination: float = 1.15
    declination: float = 0.05
    field_strength: float = 49.0
    name: str = "imu"

    def __post_init__(self) -> None:
        if not self.rate_hz > 0 or self.jitter_s < 0:
            raise ValueError("rate_hz must be positive and jitter_s non-negative")
        object.__setattr__(self, "lever_arm", np.asarray(self.lever_arm, float).reshape(3))
        object.__setattr__(self, "q_mount", quat_normalize(np.asarray(self.q_mount, float)))


@dataclass(frozen=True)
class ImuReadings:
    """Simulated readings and their truth (all in the sensor's axes).

    Attributes
    ----------
    t : ndarray, shape (N,)
        Logged sample times in s (nominal, without jitter).
    gyr, acc, mag : ndarray, shape (N, 3)
        Readings in rad/s, m/s², µT.
    gyr_true, acc_true, mag_true : ndarray, shape (N, 3)
        Error-free values at the (jittered) sampling instants.
    gyr_dot_true : ndarray, shape (N, 3)
        True angular acceleration (rad/s², sensor axes).
    q_true : ndarray, shape (N, 4)
        True sensor → Earth orientation.
    model : ImuModel
    """

    t: Array
    gyr: Array
    acc: Array
    mag: Array
    gyr_true: Array
    acc_true: Array
    mag_true: Array
    gyr_dot_true: Array
    q_true: Array
    model: ImuModel


def _resample(motion: RigidBodyMotion, ts: Array) -> RigidBodyMotion:
    """Linear interpolation of the vectors and normalised linear (≈ slerp) of q at ``ts``."""
    t = motion.t
    if ts[0] < t[0] - 1e-12 or ts[-1] > t[-1] + 1e-12:
        raise ValueError("sample instants fall outside the motion's time span")
    ts = np.clip(ts, t[0], t[-1])

    def lin(a: Array) -> Array:
        return np.column_stack([np.interp(ts, t, a[:, i]) for i in range(a.shape[1])])

    q = motion.q.copy()
    flip = np.cumsum(np.r_[False, np.einsum("ij,ij->i", q[1:], q[:-1]) < 0]) % 2 == 1
    q[flip] *= -1.0  # continuous sign so interpolation does not cross the antipode
    return RigidBodyMotion(
        ts,
        quat_normalize(lin(q)),
        lin(motion.gyr),
        lin(motion.gyr_dot),
        lin(motion.acc_ref),
        motion.frame,
    )


def simulate_imu(motion: RigidBodyMotion, imu: ImuModel, seed: int = 0) -> ImuReadings:
    """Sample a rigid-body motion with an IMU's geometry, timing and error models.

    Parameters
    ----------
    motion : RigidBodyMotion
        The truth; it is interpolated at the IMU's sampling instants when their rate or jitter
        differs from the motion's own samples (sample the motion finely enough for that).
    imu : ImuModel
    seed : int, default 0
        Seed of the noise and the jitter; same seed → same readings.

    Returns
    -------
    ImuReadings
    """
    rng = np.random.default_rng(seed)
    dt_m = np.diff(motion.t)
    same_rate = np.allclose(dt_m, 1.0 / imu.rate_hz, rtol=1e-9, atol=1e-12)
    if same_rate and imu.jitter_s == 0:
        m, t_log = motion, motion.t
    else:
        n = int(np.floor((motion.t[-1] - motion.t[0]) * imu.rate_hz)) + 1
        t_log = motion.t[0] + np.arange(n) / imu.rate_hz
        ts = t_log + rng.normal(size=n) * imu.jitter_s if imu.jitter_s > 0 else t_log
        m = _resample(motion, np.clip(ts, motion.t[0], motion.t[-1]))
    rm = matrix_from_quaternion(imu.q_mount)  # sensor → body
    f_body = specific_force_at(m, imu.lever_arm)
    mag_e = magnetic_reference(imu.inclination, imu.declination, imu.field_strength, frame=m.frame)
    rot = matrix_from_quaternion(m.q)
    mag_body = np.einsum("nji,j->ni", rot, mag_e)
    # body → sensor: v_S = Rmᵀ v_B
    gyr_t, acc_t, mag_t = m.gyr @ rm, f_body @ rm, mag_body @ rm
    wd = m.gyr_dot @ rm
    q_true = quat_multiply(m.q, np.broadcast_to(imu.q_mount, m.q.shape))
    gyr = apply_triad_errors(gyr_t, imu.gyr, imu.rate_hz, rng)
    acc = apply_triad_errors(acc_t, imu.acc, imu.rate_hz, rng, angular_acceleration=wd)
    mag = apply_triad_errors(mag_t, imu.mag, imu.rate_hz, rng)
    return ImuReadings(t_log, gyr, acc, mag, gyr_t, acc_t, mag_t, wd, q_true, imu)
