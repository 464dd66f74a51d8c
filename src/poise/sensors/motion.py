r"""Rigid-body motion: the truth an IMU simulation reads, and a seeded synthetic one.

- :class:`RigidBodyMotion` — a sampled motion: times, orientation, body rate, body angular
  acceleration and the acceleration of a reference point; what
  :func:`poise.sensors.imu.simulate_imu` samples at a lever arm. :meth:`RigidBodyMotion.static`
  and :meth:`RigidBodyMotion.constant_rate` build the simplest ones; the calibration motions
  are in :mod:`poise.sensors.scenarios`.
- :func:`synthetic_motion` — a seeded, smooth 3-D motion with its exact measurements
  (:class:`Motion`, shaped by :class:`MotionSpec`); :func:`motion_from_synthetic` turns it
  into a :class:`RigidBodyMotion`.

The synthetic orientation is defined by smooth intrinsic Z-Y-X Euler angles (sums of sines
with random phases), so the body rate, the specific force and the magnetic field in the body
frame follow in closed form at any instant — no numerical integration enters the truth.
``poise demo`` measures this motion in its measurement experiment
(:func:`poise.sim.experiments.run_measurement_experiment`: single-sample attitude and gyro
integration in 3-D); its balance experiments run on the digital twin of the prototype
(:mod:`poise.sim.twin`), a planar pendulum, which this module does not replace.

Body rate from ZYX Euler rates (``R = Rz(ψ) Ry(θ) Rx(φ)``, body → Earth):

.. math::
    ω_x = \dot φ - \dot ψ \sin θ,\quad
    ω_y = \dot θ \cos φ + \dot ψ \sin φ \cos θ,\quad
    ω_z = -\dot θ \sin φ + \dot ψ \cos φ \cos θ
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._validate import as_batch, check_unit_quaternions
from poise.conventions import GRAVITY
from poise.errors import InputShapeError
from poise.rotation.axis_angle import quaternion_from_rotvec
from poise.rotation.dcm import matrix_from_quaternion
from poise.rotation.euler import quaternion_from_euler
from poise.rotation.frames import Frame
from poise.rotation.quaternion import quat_multiply, quat_normalize

__all__ = ["RigidBodyMotion", "MotionSpec", "Motion", "synthetic_motion", "motion_from_synthetic"]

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
        dq = quaternion_from_rotvec(t[:, None] * w)
        q = quat_multiply(np.broadcast_to(quat_normalize(np.asarray(q0, float)), (n, 4)), dq)
        z = np.zeros((n, 3))
        return cls(t, quat_normalize(q), np.tile(w, (n, 1)), z, z.copy(), frame)


@dataclass(frozen=True)
class MotionSpec:
    """Shape of a synthetic motion.

    Attributes
    ----------
    duration : float
        Length in s (default 60).
    rate_hz : float
        Sample rate in Hz (default 100).
    roll_amplitude, pitch_amplitude : float
        Peak roll and pitch in rad (defaults 0.9 and 0.7 rad; pitch stays clear of ±π/2).
    yaw_rate : float
        Mean yaw rate in rad/s (default 0.15) on top of the yaw oscillation.
    yaw_amplitude : float
        Peak yaw oscillation in rad (default 1.2).
    max_frequency_hz : float
        Highest frequency of the angle oscillations in Hz (default 0.8).
    translation_amplitude : float
        Peak displacement per axis in m of a sinusoidal translation (default 0.02); it adds
        linear acceleration of roughly ``(2π f)² · amplitude`` to the accelerometer.
    inclination : float
        Magnetic dip angle in rad, positive downward (default 1.15 rad ≈ 66°, central Europe).
    declination : float
        Magnetic declination in rad, positive east (default 0.05 rad).
    field_strength : float
        Magnetic field magnitude (default 49.0, in µT).
    """

    duration: float = 60.0
    rate_hz: float = 100.0
    roll_amplitude: float = 0.9
    pitch_amplitude: float = 0.7
    yaw_rate: float = 0.15
    yaw_amplitude: float = 1.2
    max_frequency_hz: float = 0.8
    translation_amplitude: float = 0.02
    inclination: float = 1.15
    declination: float = 0.05
    field_strength: float = 49.0

    def __post_init__(self) -> None:
        if not (self.duration > 0 and self.rate_hz > 0):
            raise ValueError(
                f"duration and rate_hz must be positive; got {self.duration} s, {self.rate_hz} Hz"
            )
        if not 0 <= self.pitch_amplitude < np.pi / 2 - 0.05:
            raise ValueError("pitch_amplitude must be in [0, π/2 − 0.05) rad to avoid gimbal lock")
        if self.max_frequency_hz >= self.rate_hz / 2:
            raise ValueError("max_frequency_hz must be below the Nyquist frequency rate_hz / 2")


@dataclass(frozen=True)
class Motion:
    """A sampled motion and its exact measurements (no sensor errors).

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times in s.
    q : ndarray, shape (N, 4)
        True orientation, body → ENU.
    euler : ndarray, shape (N, 3)
        True intrinsic ZYX angles ``[yaw, pitch, roll]`` in rad (yaw unwrapped).
    gyr : ndarray, shape (N, 3)
        True body angular rate in rad/s.
    acc : ndarray, shape (N, 3)
        True specific force in the body frame in m/s² (gravity plus linear acceleration).
    lin_acc : ndarray, shape (N, 3)
        Linear acceleration of the sensor in the ENU frame in m/s².
    mag : ndarray, shape (N, 3)
        True magnetic field in the body frame (unit of ``spec.field_strength``).
    mag_ref : ndarray, shape (3,)
        The Earth's field in ENU.
    spec : MotionSpec
    """

    t: Array
    q: Array
    euler: Array
    gyr: Array
    acc: Array
    lin_acc: Array
    mag: Array
    mag_ref: Array
    spec: MotionSpec

    @property
    def dt(self) -> float:
        """Sample period in s."""
        return 1.0 / self.spec.rate_hz


def _sines(
    rng: np.random.Generator, t: Array, amplitude: float, fmax: float, n: int = 3
) -> tuple[Array, Array, Array]:
    """Sum of ``n`` sines with peak ≤ ``amplitude``: value, first and second derivative."""
    f = rng.uniform(0.1 * fmax, fmax, n)
    phase = rng.uniform(0, 2 * np.pi, n)
    a = rng.dirichlet(np.ones(n)) * amplitude
    w = 2 * np.pi * f
    arg = np.outer(t, w) + phase
    return np.sin(arg) @ a, np.cos(arg) @ (a * w), -np.sin(arg) @ (a * w * w)


def synthetic_motion(
    spec: MotionSpec | None = None, seed: int = 0, *, time_offset: float = 0.0
) -> Motion:
    """Generate a seeded, reproducible rigid-body motion with analytic truth.

    Parameters
    ----------
    spec : MotionSpec, optional
        Shape of the motion; defaults to ``MotionSpec()``.
    seed : int, default 0
        Seed of the random phases, frequencies and amplitudes.
    time_offset : float, default 0.0
        Evaluate the same motion (same seed) at ``t_k + time_offset`` (s) instead of at the
        sample instants ``t_k = k / rate_hz`` — e.g. half a step, for mid-step gyro rates.

    Returns
    -------
    Motion
    """
    spec = spec or MotionSpec()
    rng = np.random.default_rng(seed)
    n = int(round(spec.duration * spec.rate_hz))
    t = np.arange(n) / spec.rate_hz + float(time_offset)
    fmax = spec.max_frequency_hz
    phi, dphi, _ = _sines(rng, t, spec.roll_amplitude, fmax)
    th, dth, _ = _sines(rng, t, spec.pitch_amplitude, fmax)
    psi, dpsi, _ = _sines(rng, t, spec.yaw_amplitude, fmax)
    psi = psi + spec.yaw_rate * t
    dpsi = dpsi + spec.yaw_rate

    euler = np.column_stack([psi, th, phi])
    q = quaternion_from_euler(euler, "ZYX")
    sphi, cphi, sth, cth = np.sin(phi), np.cos(phi), np.sin(th), np.cos(th)
    gyr = np.column_stack(
        [dphi - dpsi * sth, dth * cphi + dpsi * sphi * cth, -dth * sphi + dpsi * cphi * cth]
    )

    lin = np.column_stack(
        [_sines(rng, t, spec.translation_amplitude, 2.0 * fmax)[2] for _ in range(3)]
    )
    f_enu = lin + np.array([0.0, 0.0, GRAVITY])
    r = matrix_from_quaternion(q)
    acc = np.einsum("nji,nj->ni", r, f_enu)  # Rᵀ f_E

    ci, si = np.cos(spec.inclination), np.sin(spec.inclination)
    cd, sd = np.cos(spec.declination), np.sin(spec.declination)
    mag_ref = spec.field_strength * np.array([ci * sd, ci * cd, -si])
    mag = np.einsum("nji,j->ni", r, mag_ref)
    return Motion(t, q, euler, gyr, acc, lin, mag, mag_ref, spec)


def motion_from_synthetic(
    spec: MotionSpec | None = None, seed: int = 0, *, h: float = 1e-4
) -> RigidBodyMotion:
    """A :class:`RigidBodyMotion` from :func:`synthetic_motion`.

    The angular acceleration is the central difference of the analytic body rate evaluated at
    ``t ± h`` (error O(h²) ≈ 1e-8 relative), the linear acceleration the analytic one.

    Parameters
    ----------
    spec : MotionSpec, optional
        Shape of the motion; defaults to ``MotionSpec()``.
    seed : int, default 0
        Seed of :func:`synthetic_motion`.
    h : float, default 1e-4
        Half step of the central difference in s.

    Returns
    -------
    RigidBodyMotion
    """
    m = synthetic_motion(spec, seed)
    wp = synthetic_motion(spec, seed, time_offset=h).gyr
    wm = synthetic_motion(spec, seed, time_offset=-h).gyr
    return RigidBodyMotion(m.t, m.q, m.gyr, (wp - wm) / (2 * h), m.lin_acc, Frame.ENU)
