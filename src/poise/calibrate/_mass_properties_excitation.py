r"""The mass-property excitation: a multisine wheel-torque run on the air-bearing platform.

:func:`design_excitation` makes body-torque sequences, one multisine per body axis on
interleaved harmonics of ``1/T`` (so the three axes are uncorrelated over the run), with
Schroeder phases for a low crest factor, tapered in and out, after a rest of ``rest_s`` s (the
gyro bias is taken there). :func:`simulate_excitation` runs it on an
:class:`~poise.plants.air_bearing.AirBearingPlatform` (RK4, torques held over each sample,
drive limits applied by :meth:`~poise.plants.air_bearing.AirBearingPlatform.wheel_torque`),
with a slow attitude hold about the start attitude that stands for the lab's controller (it
keeps the run inside the bearing's tilt limit; its torque goes through the wheels like the
excitation's, so the identification sees it like any other), and measures the run as a lab
would: the IMU through :func:`poise.sensors.simulate_imu` (default the consumer-MEMS preset),
quadrature encoders on the wheels (speed = count difference over a sample period) and the
attitude from :class:`poise.fusion.Mekf` on the IMU.

The start attitude is the platform's gravity equilibrium when it is pendulous (the centre of
mass straight below the bearing's centre: a platform left alone settles there) and that is
within 60 % of the tilt limit; level otherwise (a balanced, nearly neutral platform), where the
hold keeps it. The amplitude is scaled down until the tilt from the vertical stays within
``max_tilt`` (the bearing's limit, default 30°).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from poise.plants.air_bearing import AirBearingParams, AirBearingPlatform
from poise.plants.base import ParameterError
from poise.sensors.imu import ImuModel, ImuReadings, simulate_imu
from poise.sensors.motion import RigidBodyMotion

__all__ = [
    "ExcitationRun",
    "design_excitation",
    "simulate_excitation",
    "estimate_attitude",
    "equilibrium_attitude",
]

Array = NDArray[np.float64]


def _qmul(a: Array, b: Array) -> Array:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def equilibrium_attitude(params: AirBearingParams) -> Array:
    """The attitude that puts the centre of mass straight below the bearing's centre.

    The shortest rotation taking the body vector ``r/|r|`` onto the Earth's down ``(0, 0, −1)``;
    identity when the offset is zero or the platform is top-heavy (``r_z ≥ 0``: no stable
    equilibrium near level).

    Parameters
    ----------
    params : AirBearingParams
        The platform; only its ``com_offset`` ``r`` (m, shape (3,), body frame, from the
        bearing's centre) is used.

    Returns
    -------
    ndarray, shape (4,)
        ``[w, x, y, z]``, body → Earth.
    """
    r = np.asarray(params.com_offset, dtype=float)
    nr = float(np.linalg.norm(r))
    if nr == 0.0 or r[2] >= 0.0:
        return np.array([1.0, 0.0, 0.0, 0.0])
    u = r / nr
    down = np.array([0.0, 0.0, -1.0])
    axis = np.cross(u, down)
    s, c = float(np.linalg.norm(axis)), float(u @ down)
    if s < 1e-15:
        return np.array([1.0, 0.0, 0.0, 0.0])
    ang = math.atan2(s, c)
    return np.r_[math.cos(ang / 2), math.sin(ang / 2) * axis / s]


def design_excitation(
    duration: float = 60.0,
    rate_hz: float = 100.0,
    torque_amplitude: float | np.ndarray = 1.0e-3,
    f_min: float = 0.05,
    f_max: float = 1.0,
    rest_s: float = 2.0,
    taper_s: float = 3.0,
) -> tuple[Array, Array]:
    r"""Body-torque multisines about x, y and z.

    Axis ``i`` gets the harmonics ``k f₀`` with ``k ≡ i + 1 (mod 3)`` of ``f₀ = 1/(duration −
    rest_s)`` inside ``[f_min, f_max]``, equal amplitudes and Schroeder phases
    ``φ_k = −π k (k − 1)/K``, scaled to an RMS of ``torque_amplitude`` per axis, and
    multiplied by a cosine taper of ``taper_s`` s at both ends.

    Parameters
    ----------
    duration : float
        Length of the run in s (rest included), default 60.
    rate_hz : float
        Sample rate in Hz, default 100.
    torque_amplitude : float or array_like, shape (3,)
        RMS body torque per axis in N·m, default 1 mN·m.
    f_min, f_max : float
        Band in Hz, default 0.05–1 Hz.
    rest_s : float
        Rest (zero torque) at the start in s, default 2.
    taper_s : float
        Cosine taper in and out in s, default 3.

    Returns
    -------
    t : ndarray, shape (N,)
        Sample times in s, from 0.
    torque : ndarray, shape (N, 3)
        Body torque in N·m, body frame.
    """
    if not (duration > rest_s + 2 * taper_s and rate_hz > 0 and 0 < f_min < f_max):
        raise ParameterError(
            "design_excitation needs duration > rest_s + 2 taper_s, rate_hz > 0 and "
            f"0 < f_min < f_max; got {duration}, {rest_s}, {taper_s}, {rate_hz}, {f_min}, {f_max}"
        )
    if f_max > rate_hz / 4:
        raise ParameterError(f"f_max {f_max} Hz is above a quarter of the rate {rate_hz} Hz")
    n = int(round(duration * rate_hz))
    t = np.arange(n) / rate_hz
    amp = np.broadcast_to(np.asarray(torque_amplitude, dtype=float), (3,))
    active = duration - rest_s
    f0 = 1.0 / active
    s = t - rest_s
    torque = np.zeros((n, 3))
    k_all = np.arange(1, int(f_max / f0) + 1)
    for i in range(3):
        ks = k_all[(k_all * f0 >= f_min) & (k_all % 3 == (i + 1) % 3)]
        if len(ks) == 0:
            raise ParameterError(
                f"no harmonic of {f0:.4g} Hz in [{f_min}, {f_max}] Hz for axis {i}"
            )
        kk = np.arange(1, len(ks) + 1)
        phase = -np.pi * kk * (kk - 1) / len(ks)
        sig = np.sin(2 * np.pi * f0 * np.outer(s, ks) + phase).sum(axis=1)
        torque[:, i] = sig * amp[i] / math.sqrt(len(ks) / 2.0)
    on = s >= 0.0
    taper = np.ones(n)
    ramp_in = np.clip(s / taper_s, 0.0, 1.0)
    ramp_out = np.clip((active - s) / taper_s, 0.0, 1.0)
    taper = 0.5 - 0.5 * np.cos(np.pi * np.minimum(ramp_in, ramp_out))
    torque *= (taper * on)[:, None]
    return t, torque


@dataclass(frozen=True)
class ExcitationRun:
    """A simulated excitation and what the lab would have recorded (SI units).

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times in s.
    params : AirBearingParams
        The platform (the truth).
    q_true : ndarray, shape (N, 4)
        True attitude, body → Earth (ENU).
    rate_true : ndarray, shape (N, 3)
        True body rate in rad/s.
    wheel_speed_true : ndarray, shape (N, n)
        True wheel speeds (relative to the body) in rad/s at ``t``.
    wheel_speed : ndarray, shape (N, n)
        Encoder speeds in rad/s: the count difference over the period before each sample
        (``wheel_speed[0] = 0``, the wheels start at rest).
    wheel_torque_command, wheel_torque : ndarray, shape (N, n)
        Commanded and applied (after the drive limits) motor torques in N·m, held over the
        sample period after ``t``.
    imu : ImuReadings
        Gyro (rad/s), accelerometer (m/s²), magnetometer (µT) and their truth.
    q_est : ndarray, shape (N, 4)
        The MEKF's attitude from the IMU.
    gyro_bias_rest : ndarray, shape (3,)
        The mean gyro reading over the rest at the start, rad/s.
    max_tilt : float
        Largest tilt of the body's z axis from the vertical in the run, rad.
    rest_s : float
        Length of the rest at the start in s.
    """

    t: Array
    params: AirBearingParams
    q_true: Array
    rate_true: Array
    wheel_speed_true: Array
    wheel_speed: Array
    wheel_torque_command: Array
    wheel_torque: Array
    imu: ImuReadings
    q_est: Array
    gyro_bias_rest: Array
    max_tilt: float
    rest_s: float

    @property
    def gyr(self) -> Array:
        """The gyro readings less the rest bias, rad/s, shape (N, 3)."""
        return self.imu.gyr - self.gyro_bias_rest


def estimate_attitude(
    gyr: Array, acc: Array, mag: Array | None, rate_hz: float, smooth: bool = True
) -> Array:
    """The MEKF's attitude for a slow air-bearing run, shape (N, 4).

    The MEKF's default rest detector (gyro below 0.035 rad/s) takes a whole air-bearing run,
    whose rates are a few hundredths of a rad/s, for rest and learns the motion as gyro bias;
    here it is tuned for the platform: rest below 0.003 rad/s, and a small initial bias
    uncertainty (1e-3 rad/s) because the bias measured at the run's start rest has been taken
    off ``gyr``.

    Parameters
    ----------
    gyr : ndarray, shape (N, 3)
        Body rate in rad/s, body frame, with the gyro bias measured at the run's start rest
        already subtracted.
    acc : ndarray, shape (N, 3)
        Specific force in m/s², body frame (the accelerometer).
    mag : ndarray, shape (N, 3), or None
        Magnetic field in µT, body frame (the magnetometer, as
        :func:`~poise.sensors.imu.simulate_imu` gives it); None for a 6-D estimate (no
        heading reference).
    rate_hz : float
        Sample rate of the readings in Hz (the MEKF's step is ``1/rate_hz`` s).
    smooth : bool, default True
        Run the forward-backward smoother (:class:`~poise.fusion.mekf.MekfSmoother`), for a
        recorded run; False for the forward pass of :class:`~poise.fusion.mekf.Mekf` only
        (what a real-time loop would have).

    Returns
    -------
    ndarray, shape (N, 4)
        Estimated attitude ``[w, x, y, z]``, body → Earth (ENU), one per sample.
    """
    from poise.fusion.mekf import Mekf, MekfParams, MekfSmoother

    prm = MekfParams(rest_gyr_th=0.003, bias_init=1e-3)
    cls = MekfSmoother if smooth else Mekf
    return np.asarray(cls(prm, dt=1.0 / rate_hz).run(gyr, acc, mag).quat)


def _run_plant(
    params: AirBearingParams,
    t: Array,
    body_torque: Array,
    q0: Array,
    hold_hz: float,
    substeps: int,
) -> tuple[Array, Array, Array, Array, Array]:
    """Integrate the platform; returns states (N, 7+n), wheel angles, wdot, commands, torques."""
    plat = AirBearingPlatform(params)
    n = len(t)
    dt = float(t[1] - t[0])
    nw = plat.n_wheels
    alloc = -np.linalg.pinv(params.wheels.axes)  # τ_m = −A⁺ τ_b
    jt = params.inertia
    wn = 2 * np.pi * hold_hz
    q0c = q0 * np.array([1.0, -1.0, -1.0, -1.0])
    xs = np.empty((n, plat.n_states))
    angle = np.zeros((n, nw))
    wdot = np.empty((n, 3))
    cmds = np.empty((n, nw))
    taus = np.empty((n, nw))
    x = plat.initial_state(q0)
    for k in range(n):
        xs[k] = x
        tb = body_torque[k].copy()
        if wn > 0.0:
            qe = _qmul(q0c, x[:4])
            dth = 2.0 * qe[1:] * (1.0 if qe[0] >= 0 else -1.0)
            tb -= jt @ (wn * wn * dth + 1.4 * wn * x[4:7])
        cmd = alloc @ tb
        tau = plat.wheel_torque(cmd, x[7:])
        cmds[k], taus[k] = cmd, tau
        wdot[k] = plat.dynamics(x, tau)[4:7]
        if k + 1 < n:
            xn = plat.step(x, dt, tau, substeps=substeps)
            xn[:4] /= np.linalg.norm(xn[:4])
            angle[k + 1] = angle[k] + 0.5 * dt * (x[7:] + xn[7:])
            x = xn
    return xs, angle, wdot, cmds, taus


def _tilt(q: Array) -> Array:
    """Angle of the body z axis from the Earth's up, rad, shape (N,)."""
    zz = 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2)
    return np.arccos(np.clip(zz, -1.0, 1.0))


def simulate_excitation(
    params: AirBearingParams,
    imu: ImuModel | None = None,
    seed: int = 0,
    duration: float = 60.0,
    torque_amplitude: float = 1.5e-3,
    f_min: float = 0.05,
    f_max: float = 1.0,
    rest_s: float = 2.0,
    max_tilt: float = math.radians(30.0),
    hold_hz: float = 0.02,
    encoder_cpr: int = 4096,
    substeps: int = 2,
    smooth: bool = True,
) -> ExcitationRun:
    """Simulate the excitation on a platform and measure it (see the module notes).

    Parameters
    ----------
    params : AirBearingParams
        The platform, e.g. :func:`poise.plants.cubesat_platform_params`.
    imu : ImuModel, optional
        Default :func:`poise.sensors.presets.consumer_mems_imu` with ``with_errors=False``
        (noise, bias drift, quantisation and range: a calibrated MPU-class IMU), at 100 Hz,
        mounted 5/3/8 cm from the bearing's centre.
    seed : int
        Seed of the IMU noise and the encoders' phase.
    duration : float
        Length of the run in s (default 60).
    torque_amplitude : float
        RMS body torque per axis in N·m (default 1.5 mN·m), lowered when the tilt limit needs.
    f_min, f_max : float
        Excitation band in Hz (default 0.05–1).
    rest_s : float
        Rest at the start in s (default 2).
    max_tilt : float
        Largest allowed tilt of the body's z axis from the vertical, rad (default 30°).
    hold_hz : float
        Natural frequency of the attitude hold about the start attitude in Hz (default 0.02,
        below the band; 0 for none). It acts on the true state.
    encoder_cpr : int
        Encoder counts per wheel revolution (default 4096: 1024 lines, quadrature).
    substeps : int
        RK4 steps per sample (default 2).
    smooth : bool
        Attitude from the MEKF's forward-backward smoother (default) or its forward pass
        (:func:`estimate_attitude`).

    Returns
    -------
    ExcitationRun
    """
    from poise.sensors.presets import consumer_mems_imu

    if imu is None:
        imu = consumer_mems_imu(with_errors=False, lever_arm=np.array([0.05, 0.03, 0.08]))
    if encoder_cpr < 1:
        raise ParameterError(f"encoder_cpr must be a positive count; got {encoder_cpr}")
    rate = float(imu.rate_hz)
    q0 = equilibrium_attitude(params)
    tilt0 = float(_tilt(q0[None])[0])
    if tilt0 > 0.6 * max_tilt:  # nearly neutral or sideways-heavy: start level, held there
        q0, tilt0 = np.array([1.0, 0.0, 0.0, 0.0]), 0.0
    amp = float(torque_amplitude)
    for _ in range(6):
        t, tb = design_excitation(duration, rate, amp, f_min, f_max, rest_s)
        xs, angle, wdot, cmds, taus = _run_plant(params, t, tb, q0, hold_hz, substeps)
        tilt = float(np.max(_tilt(xs[:, :4])))
        if tilt <= max_tilt:
            break
        amp *= 0.9 * (max_tilt - tilt0) / max(tilt - tilt0, 1e-9)
    else:
        raise ParameterError(f"could not keep the run within the tilt limit (reached {tilt} rad)")
    rng = np.random.default_rng([seed, 13])
    nw = params.wheels.n
    scale = encoder_cpr / (2 * np.pi)
    counts = np.floor(angle * scale + rng.uniform(0.0, 1.0, nw))
    enc = np.zeros_like(angle)
    enc[1:] = np.diff(counts, axis=0) / scale * rate
    motion = RigidBodyMotion(t, xs[:, :4], xs[:, 4:7], wdot, np.zeros((len(t), 3)))
    readings = simulate_imu(motion, imu, seed=seed)
    n_rest = max(int(rest_s * rate), 1)
    bias = readings.gyr[:n_rest].mean(axis=0)
    q_est = estimate_attitude(readings.gyr - bias, readings.acc, readings.mag, rate, smooth)
    return ExcitationRun(
        t=t,
        params=params,
        q_true=xs[:, :4],
        rate_true=xs[:, 4:7],
        wheel_speed_true=xs[:, 7:],
        wheel_speed=enc,
        wheel_torque_command=cmds,
        wheel_torque=taus,
        imu=readings,
        q_est=np.asarray(q_est),
        gyro_bias_rest=bias,
        max_tilt=tilt,
        rest_s=rest_s,
    )
