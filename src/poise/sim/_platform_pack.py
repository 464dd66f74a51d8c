"""Packing of the platform twin for its kernels, and its random stream (private).

:func:`pack` turns a :class:`~poise.sim.platform_twin.PlatformConfig` and a slew into the
float64 arrays of :mod:`poise.sim._platform_kernels`; :func:`draw_noise` draws one run's
standard normals in the order :func:`poise.sensors.error_model.apply_triad_errors` draws them
(per triad — gyroscope, accelerometer, magnetometer — the Gauss–Markov drive ``(N, 3)`` and
its start ``(3,)`` when the triad has bias instability, the random-walk steps ``(N, 3)`` when
it has a bias random walk, then the white noise ``(N, 3)``), followed by one uniform encoder
phase per wheel. Both engines of :meth:`PlatformTwin.run
<poise.sim.platform_twin.PlatformTwin.run>` consume these numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from poise.plants.base import ParameterError
from poise.sensors.error_model import TriadErrorModel
from poise.sim import _platform_kernels as K

__all__ = ["NOISE_SEED_TAG", "Packed", "pack", "draw_noise", "noise_rng"]

Array = NDArray[np.float64]

#: Second word of the twin's seed sequence: ``numpy.random.default_rng([seed, tag])``.
NOISE_SEED_TAG = 0x3A1B

#: Tesla to microtesla (the magnetometer reads µT, the plant's lab field is in T).
T_TO_UT = 1e6


@dataclass
class Packed:
    """Everything one run of the kernels needs (see :func:`pack`)."""

    P: Array
    x0: Array
    q_start: Array
    dist: Array
    gain: Array
    mprm: Array
    mdt: Array
    mekf_state: tuple[Array, Array, Array, Array, Array]
    n_ticks: int
    n_noise: int
    triads: tuple[tuple[TriadErrorModel, int, int, int, int], ...]
    phase_offset: int
    n_wheels: int
    thr: tuple[Array, Array, Array, NDArray[np.int64], Array] = ()  # type: ignore[assignment]
    n_thr: int = 0


def _triad(P: Array, base: int, m: TriadErrorModel, rate_hz: float, n: int, off: int) -> tuple:
    """Fill a triad block of ``P``; returns ``(next offset, gm, gm0, rw, white offsets)``."""
    if m.sharpness_noise != (0.0, 0.0):
        raise ParameterError(
            "the platform twin does not model motion-dependent noise (sharpness_noise); "
            "set it to (0, 0)"
        )
    dt = 1.0 / rate_hz
    P[base + K._T : base + K._T + 9] = m.matrix.reshape(9)
    P[base + K._B : base + K._B + 3] = m.bias
    P[base + K._SIG : base + K._SIG + 3] = m.white_sigma(rate_hz)
    phi = math.exp(-dt / m.bias_correlation_time)
    P[base + K._PHI] = phi
    P[base + K._GMS : base + K._GMS + 3] = m.bias_instability * math.sqrt(1.0 - phi * phi)
    P[base + K._GM0S : base + K._GM0S + 3] = m.bias_instability
    P[base + K._RWS : base + K._RWS + 3] = m.bias_random_walk * math.sqrt(dt)
    P[base + K._QNT] = m.quantization
    P[base + K._RNG] = m.range
    gm = gm0 = rw = -1
    if np.any(m.bias_instability > 0):
        gm, gm0 = off, off + 3 * n
        off += 3 * n + 3
    if np.any(m.bias_random_walk > 0):
        rw = off
        off += 3 * n
    wh = off
    off += 3 * n
    P[base + K._OGM], P[base + K._OGM0], P[base + K._ORW], P[base + K._OWH] = gm, gm0, rw, wh
    return off, gm, gm0, rw, wh


def pack(twin: object, angle: float, axis: Array, duration: float, ctrl: str, est: str) -> Packed:
    """The arrays of one run of ``twin`` (a :class:`~poise.sim.platform_twin.PlatformTwin`).

    The arguments are not checked here: :meth:`PlatformTwin.run
    <poise.sim.platform_twin.PlatformTwin.run>` checks and normalises them first.

    Parameters
    ----------
    twin : PlatformTwin
        The twin: its configuration, plant, gains, slew profile and a fresh MEKF are packed.
    angle : float
        Slew angle in rad (either sign).
    axis : ndarray, shape (3,)
        Eigen-axis of the slew, body frame, already a unit vector (written as given).
    duration : float
        Simulated time in s; the run has ``round(duration · rate_hz)`` control periods of
        the IMU's sample period.
    ctrl : {"pd", "lqr"}
        The controller: the quaternion PD, or the LQR (whose gain is then packed).
    est : {"mekf", "truth"}
        The attitude and rate the controller sees: the MEKF's, or the plant's true ones.

    Returns
    -------
    Packed
        The parameter vector, initial state, allocation and LQR gain, the MEKF's parameters
        and starting state, the thruster arrays, and the layout of the random stream that
        :func:`draw_noise` fills.
    """
    cfg = twin.config  # type: ignore[attr-defined]
    plant = twin.plant  # type: ignore[attr-defined]
    imu = cfg.imu
    dt = 1.0 / imu.rate_hz
    n_ticks = int(round(duration / dt))
    n_s = n_ticks + 1
    nw = plant.n_wheels
    P = np.zeros(K.N_P)
    P[K._DT], P[K._SUB], P[K._NSTEP] = dt, cfg.substeps, n_ticks
    P[K._EST] = 1.0 if est == "mekf" else 0.0
    P[K._CTRL] = 0.0 if ctrl == "pd" else 1.0
    prof = twin.slew_profile(angle, axis)  # type: ignore[attr-defined]
    P[K._TSLEW], P[K._ANGLE] = cfg.slew_start, angle
    P[K._ACC], P[K._RATE] = prof["acc_max"], prof["rate_max"]
    P[K._AXIS : K._AXIS + 3] = axis
    kp, kd = twin.pd_gains  # type: ignore[attr-defined]
    P[K._KP : K._KP + 3], P[K._KD : K._KD + 3] = kp, kd
    P[K._LEVER : K._LEVER + 3] = imu.lever_arm
    P[K._GRAV] = cfg.params.gravity
    P[K._MAGSCALE] = T_TO_UT
    P[K._CPR] = cfg.encoder_cpr
    P[K._USE_MAG] = 1.0 if cfg.use_mag else 0.0
    if cfg.magnetorquers is not None and cfg.dump_gain > 0:
        P[K._MD_GAIN] = cfg.dump_gain
        P[K._MD_MAX : K._MD_MAX + 3] = cfg.magnetorquers.max_dipole
    thr, n_thr = _pack_thrusters(P, twin, angle, axis, dt)
    off = 0
    triads = []
    for i, m in enumerate((imu.gyr, imu.acc, imu.mag)):
        off, gm, gm0, rw, wh = _triad(P, K._TRI + i * K._TB, m, imu.rate_hz, n_s, off)
        triads.append((m, gm, gm0, rw, wh))
    P[K._PHASE_OFF] = off
    n_noise = off + nw
    mk = twin.new_mekf()  # type: ignore[attr-defined]
    st = mk._state
    gain = twin.lqr_gain if ctrl == "lqr" else np.zeros((nw, 6 + nw))  # type: ignore[attr-defined]
    return Packed(
        P=P,
        x0=twin.initial_state(),  # type: ignore[attr-defined]
        q_start=np.array(cfg.q_start, dtype=np.float64),
        dist=np.ascontiguousarray(-np.linalg.pinv(cfg.params.wheels.axes)),
        gain=np.ascontiguousarray(gain),
        mprm=mk._prm.copy(),
        mdt=np.array([mk.dt, mk.max_gap, mk.gyr_hold_max]),
        mekf_state=(st.q.copy(), st.bias.copy(), st.P.copy(), st.aux.copy(), st.mag_cal.copy()),
        n_ticks=n_ticks,
        n_noise=n_noise,
        triads=tuple(triads),
        phase_offset=off,
        n_wheels=nw,
        thr=thr,
        n_thr=n_thr,
    )


def _pack_thrusters(P: Array, twin: object, angle: float, axis: Array, dt: float) -> tuple:
    """Fill the thruster block of ``P``; returns the kernel's thruster arrays and ``k``.

    Mode 1 (the thruster slew) also puts the :class:`~poise.control.thruster_slew.ThrusterSlew`
    profile's acceleration and rate into ``P`` (the wheels' profile otherwise).
    """
    cfg = twin.config  # type: ignore[attr-defined]
    th = cfg.thrusters
    mode = 1 if cfg.actuator == "thrusters" else (2 if th is not None and cfg.desat_gain > 0 else 0)
    if th is None or mode == 0:
        dummy = (np.zeros((3, 1)), np.zeros((3, 1)), np.zeros(1), np.zeros(1, dtype=np.int64),
                 np.zeros(1))  # fmt: skip
        return dummy, 0
    gtor, gcost, grp, tmin = th.kernel_args
    P[K._THR_MODE], P[K._NTHR] = mode, th.n
    P[K._THR_TICKS] = int(round(cfg.thruster_period / dt))
    P[K._THR_PERIOD], P[K._THR_TMIN] = cfg.thruster_period, tmin
    P[K._DS_GAIN], P[K._DS_TMAX] = cfg.desat_gain, cfg.desat_torque_max
    if mode == 1:
        ts = twin.thruster_slew(angle, axis)  # type: ignore[attr-defined]
        P[K._ACC], P[K._RATE] = ts.slew.acc_max, ts.slew.rate_max
        P[K._TS_KA], P[K._TS_DB], P[K._TS_HDB] = ts.attitude_gain, ts.deadband, ts.impulse_deadband
    arrays = (np.ascontiguousarray(th.torque_matrix), np.ascontiguousarray(gtor),
              np.ascontiguousarray(gcost), np.ascontiguousarray(grp, dtype=np.int64),
              np.ascontiguousarray(th.mass_flow))  # fmt: skip
    return arrays, th.n


def noise_rng(seed: int) -> np.random.Generator:
    """The twin's generator for ``seed``: ``default_rng([seed, NOISE_SEED_TAG])``.

    Parameters
    ----------
    seed : int
        The run's noise seed (as :meth:`PlatformTwin.run
        <poise.sim.platform_twin.PlatformTwin.run>` takes it); converted with ``int``.

    Returns
    -------
    numpy.random.Generator
        A fresh generator, for :func:`draw_noise`: the same ``seed`` gives the same stream.
    """
    return np.random.default_rng([int(seed), NOISE_SEED_TAG])


def draw_noise(pk: Packed, rng: np.random.Generator, out: Array | None = None) -> Array:
    """One run's random stream (module docstring), shape ``(pk.n_noise,)``.

    Parameters
    ----------
    pk : Packed
    rng : numpy.random.Generator
        E.g. :func:`noise_rng`; ``numpy.random.default_rng(seed)`` gives the numbers
        :func:`poise.sensors.imu.simulate_imu` draws for the same seed (without jitter).
    out : ndarray, shape (pk.n_noise,), optional
        Written in place.
    """
    noise = np.empty(pk.n_noise) if out is None else out
    n = pk.n_ticks + 1
    for m, gm, gm0, rw, wh in pk.triads:
        if gm >= 0:
            noise[gm : gm + 3 * n] = rng.normal(size=(n, 3)).reshape(-1)
            noise[gm0 : gm0 + 3] = rng.normal(size=3)
        if rw >= 0:
            noise[rw : rw + 3 * n] = rng.normal(size=(n, 3)).reshape(-1)
        noise[wh : wh + 3 * n] = rng.normal(size=(n, 3)).reshape(-1)
        del m
    noise[pk.phase_offset : pk.phase_offset + pk.n_wheels] = rng.uniform(size=pk.n_wheels)
    return noise
