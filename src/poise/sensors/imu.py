r"""IMU simulation from a rigid-body motion, with lever arm, sample timing and sensor errors.

A triad at lever arm :math:`r` (body frame, from the motion's reference point) on a body with
orientation :math:`R` (body → Earth), body rate :math:`ω`, body angular acceleration
:math:`\dot ω` and reference-point acceleration :math:`a_{ref}` (Earth frame) reads the
specific force

.. math::
    f_B = R^\top (a_{ref} + g\,\hat u) + \dot ω \times r + ω \times (ω \times r),

(tangential and centripetal terms; at rest the up axis reads :math:`+g`), the rate
:math:`ω` (the same at every point of a rigid body) and the field :math:`R^\top m_E`.
A mounting rotation ``q_mount`` (sensor → body) turns these into the sensor's axes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._validate import as_batch, check_unit_quaternions
from poise.conventions import GRAVITY
from poise.errors import InputShapeError
from poise.measure.magnetic import magnetic_reference
from poise.rotation.dcm import matrix_from_quaternion
from poise.rotation.frames import Frame
from poise.rotation.quaternion import quat_multiply, quat_normalize
from poise.sensors.error_model import TriadErrorModel, apply_triad_errors
from poise.sim.motion import MotionSpec, synthetic_motion

__all__ = [
    "RigidBodyMotion",
    "ImuModel",
    "ImuReadings",
    "motion_from_synthetic",
    "specific_force_at",
    "simulate_imu",
]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class RigidBodyMotion:
    """A sampled rigid-body motion (the truth an IMU simulation reads).

    Attributes
    ----------
    t : ndarray, shape (N,)
        Strictly increasing times in s.
    q : ndarray, shape (N, 4)
        Orientation body → Earth, ``[w, x, y, z]``.
    gyr : ndarray, shape (N, 3)
        Body angular rate ω in rad/s (body frame).
    gyr_dot : ndarray, shape (N, 3)
        Body angular acceleration ω̇ in rad/s² (body frame).
    acc_ref : ndarray, shape (N, 3)
        Linear acceleration of the reference point in the Earth frame, m/s².
    frame : Frame
        Earth frame (default ENU).
    """

    t: Array
    q: Array
    gyr: Array
    gyr_dot: Array
    acc_ref: Array
    frame: Frame = Frame.ENU

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=np.float64)
        if t.ndim != 1 or len(t) < 2 or np.any(np.diff(t) <= 0):
            raise InputShapeError("t must be a strictly increasing (N,) array with N ≥ 2")
        q, _ = as_batch(self.q, "q", (4,))
        check_unit_quaternions(q, "q")
        arrays = {}
        for name in ("gyr", "gyr_dot", "acc_ref"):
            a, _ = as_batch(getattr(self, name), name, (3,))
            if len(a) != len(t):
                raise InputShapeError(f"{name} must have {len(t)} rows like t; got {len(a)}")
            arrays[name] = a
        if len(q) != len(t):
            raise InputShapeError(f"q must have {len(t)} rows like t; got {len(q)}")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "q", q)
        for k, v in arrays.items():
            object.__setattr__(self, k, v)

    @classmethod
    def static(
        cls, q: ArrayLike, duration: float, rate_hz: float, frame: Frame = Frame.ENU
    ) -> RigidBodyMotion:
        """The body at rest in one orientation.

        Parameters
        ----------
        q : array_like, shape (4,)
            Orientation body → Earth, ``[w, x, y, z]`` (normalised here).
        duration : float
            Length in s; ``round(duration · rate_hz)`` samples (at least 2).
        rate_hz : float
            Sample rate in Hz.
        frame : Frame, default Frame.ENU
            Earth frame.

        Returns
        -------
        RigidBodyMotion
            Zero rate, angular acceleration and reference-point acceleration.

        Raises
        ------
        InputShapeError
            Fewer than 2 samples.
        """
        n = int(round(duration * rate_hz))
        qq = np.tile(quat_normalize(np.asarray(q, dtype=np.float64)), (n, 1))
        z = np.zeros((n, 3))
        return cls(np.arange(n) / rate_hz, qq, z, z.copy(), z.copy(), frame)

    @classmethod
    def constant_rate(
        cls,
        q0: ArrayLike,
        rate: ArrayLike,
        duration: float,
        rate_hz: float,
        frame: Frame = Frame.ENU,
    ) -> RigidBodyMotion:
        """Rotation at a constant body rate from ``q0``, with the exact orientation.

        Parameters
        ----------
        q0 : array_like, shape (4,)
            Initial orientation body → Earth, ``[w, x, y, z]`` (normalised here).
        rate : array_like, shape (3,)
            Body angular rate ω in rad/s (body frame).
        duration : float
            Length in s; ``round(duration · rate_hz)`` samples (at least 2).
        rate_hz : float
            Sample rate in Hz.
        frame : Frame, default Frame.ENU
            Earth frame.

        Returns
        -------
        RigidBodyMotion
            ``q(t) = q0 ⊗ exp(ω t / 2)``, zero angular and reference-point acceleration.

        Raises
        ------
        InputShapeError
            Fewer than 2 samples.
        """
        n = int(round(duration * rate_hz))
        t = np.arange(n) / rate_hz
        w = np.asarray(rate, dtype=np.float64)
        from poise.rotation.axis_angle import quaternion_from_rotvec

        dq = quaternion_from_rotvec(t[:, None] * w)
        q = quat_multiply(np.broadcast_to(quat_normalize(np.asarray(q0, float)), (n, 4)), dq)
        z = np.zeros((n, 3))
        return cls(t, quat_normalize(q), np.tile(w, (n, 1)), z, z.copy(), frame)


def motion_from_synthetic(
    spec: MotionSpec | None = None, seed: int = 0, *, h: float = 1e-4
) -> RigidBodyMotion:
    """A :class:`RigidBodyMotion` from :func:`poise.sim.motion.synthetic_motion`.

    The angular acceleration is the central difference of the analytic body rate evaluated at
    ``t ± h`` (error O(h²) ≈ 1e-8 relative), the linear acceleration the analytic one.

    Parameters
    ----------
    spec : MotionSpec, optional
    seed : int, default 0
    h : float, default 1e-4
        Half step of the central difference in s.
    """
    m = synthetic_motion(spec, seed)
    wp = synthetic_motion(spec, seed, time_offset=h).gyr
    wm = synthetic_motion(spec, seed, time_offset=-h).gyr
    return RigidBodyMotion(m.t, m.q, m.gyr, (wp - wm) / (2 * h), m.lin_acc, Frame.ENU)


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
