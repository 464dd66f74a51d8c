r"""The air-bearing platform's digital twin: plant, IMU, encoders, MEKF and controller closed.

:class:`PlatformTwin` closes the loop of issue 13 on :class:`~poise.plants.air_bearing.
AirBearingPlatform`: per control period (the IMU's sample period) the IMU at its lever arm from
the bearing's centre (gyroscope, accelerometer reading ``Rᵀ(0, 0, g) + ω̇ × r + ω × (ω × r)``,
magnetometer in the lab field) with the consumer-MEMS triad error model of
:mod:`poise.sensors.error_model`, the wheel encoders (speeds from counts), one sample of the
MEKF (:class:`~poise.fusion.mekf.Mekf`; or the true attitude and rate, ``estimator="truth"``,
to separate the estimator's error from the controller's), the eigen-axis slew reference and
the quaternion PD with gyroscopic compensation or the LQR of :mod:`poise.control.attitude3d`,
the wheel drives' limits, optional momentum management (magnetorquer dumping, or thruster
desaturation), and RK4 substeps of the plant with the inputs held. With
``actuator="thrusters"`` the cold-gas thrusters slew the platform instead, the wheels off:
the thesis's bang–coast–bang slew of :class:`~poise.control.thruster_slew.ThrusterSlew` with
PWM (:mod:`poise.sim._platform_thrusters`), the plant integrated exactly per segment of
constant thruster torque. The loop is compiled (:mod:`poise.sim._platform_kernels`, one
kernel for any configuration; many seeds in parallel with :meth:`PlatformTwin.run_batch`);
``engine="python"`` runs the same loop in Python on the public objects (the plant's ``step``
and ``wheel_torque``, ``Mekf.update``, the sensor model in NumPy) as its reference: both
consume one pre-drawn random stream (:mod:`poise.sim._platform_pack`) and agree to 1e-9.

The slew is rest to rest about a body axis ``a`` by ``angle`` from ``q_start``, starting at
``slew_start`` s (the MEKF's first seconds average the accelerometer at rest). Its profile
uses ``slew_margin`` of the platform's limits along the eigen-axis: the torque envelope gives
``α_max = τ_env(Ja)/|Ja|`` and the momentum envelope ``ω_max = h_env(Ja)/|Ja|`` (the wheels'
capacity along the direction ``J a`` of the momentum the slew needs). The time-optimal
rest-to-rest bounds (:func:`slew_time_bounds`) are the bang–bang
``T_τ = 2 √(θ/α_max)`` (torque limit only) and, with the momentum limit,
``T_τh = θ/ω_max + ω_max/α_max`` when ``θ > ω_max²/α_max`` (else ``T_τ``); the gyroscopic
torque of an eigen-axis slew is second order and left out of the bounds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.errors import InputShapeError
from poise.plants.air_bearing import AirBearingParams, AirBearingPlatform
from poise.plants.base import ParameterError
from poise.sensors.imu import ImuModel
from poise.sim import _platform_kernels as K
from poise.sim._platform_defaults import (
    BALANCED_COM_OFFSET,
    balanced_platform_params,
    default_platform_imu,
    platform_mekf_params,
)
from poise.sim._platform_pack import NOISE_SEED_TAG, Packed, draw_noise, noise_rng, pack
from poise.sim.platform_run import PlatformRun

__all__ = [
    "NOISE_SEED_TAG",
    "PlatformConfig",
    "PlatformTwin",
    "BALANCED_COM_OFFSET",
    "balanced_platform_params",
    "default_platform_imu",
    "platform_mekf_params",
    "slew_time_bounds",
]

Array = NDArray[np.float64]
CONTROLLERS = ("pd", "lqr")
ESTIMATORS = ("mekf", "truth")
ACTUATORS = ("wheels", "thrusters")


@dataclass(frozen=True)
class PlatformConfig:
    """Configuration of :class:`PlatformTwin` (SI units).

    Attributes
    ----------
    params : AirBearingParams
        The plant. Default :func:`balanced_platform_params` (the CubeSat-class preset of
        :func:`~poise.plants.platform_presets.cubesat_platform_params`, balanced).
    imu : ImuModel
        The IMU; its ``rate_hz`` is the control rate. Default :func:`default_platform_imu`.
        Its ``q_mount`` must be the identity and ``jitter_s`` 0.
    substeps : int
        RK4 steps per control period. Default 4.
    encoder_cpr : int
        Wheel encoder counts per revolution (0: exact mean speed). Default 4096.
    controller : {"pd", "lqr"}
        Default "pd".
    estimator : {"mekf", "truth"}
        Default "mekf".
    bandwidth : float
        PD natural frequency ``ω_n`` in rad/s: ``k_p = J_ii ω_n²``, ``k_d = 2 ζ J_ii ω_n``.
        Default 0.5 rad/s.
    damping : float
        PD damping ratio ``ζ``. Default 0.9.
    lqr_attitude_max, lqr_rate_max : float
        Bryson's allowed errors of :class:`poise.control.attitude3d.AttitudeLqr` (rad,
        rad/s). Defaults 2° and 1 °/s.
    mekf : MekfParams or None
        MEKF tuning. Default None: :func:`platform_mekf_params`.
    use_mag : bool
        Give the MEKF the magnetometer (heading). Default True.
    q_start : tuple of float
        Reference attitude before the slew (and the initial attitude). Default identity.
    slew_start : float
        Time of the slew's start in s. Default 5 s.
    slew_margin : float
        Fraction of the torque and momentum envelopes the reference profile uses, in (0, 1].
        Default 0.8.
    magnetorquers : object or None
        With a ``max_dipole`` (3,) A·m² attribute (:class:`poise.plants.actuators3d.
        Magnetorquers`) and ``dump_gain > 0``: momentum dumping. Default None.
    dump_gain : float
        Momentum-dumping gain ``k`` in 1/s. Default 0.
    actuator : {"wheels", "thrusters"}
        What slews the platform: the wheels (PD/LQR), or the thrusters (the thesis's thruster
        slew, wheels off; needs ``thrusters``). Default "wheels".
    thrusters : Thrusters or None
        :class:`poise.plants.actuators3d.Thrusters` (e.g. ``cubesat_thrusters()``). Default None.
    desat_gain : float
        Thruster desaturation gain ``k`` in 1/s while the wheels hold (> 0 with ``thrusters``
        and ``actuator="wheels"`` switches it on). Default 0.
    desat_torque_max : float
        Largest desaturation torque in N·m. Default 2e-3 N·m.
    thruster_period : float
        PWM period in s, a whole number of control periods. Default 0.1 s.
    thruster_rate_max, thruster_torque_margin, thruster_attitude_gain, thruster_deadband
        The thruster slew's coast rate ``ω_max`` (rad/s, default 5 °/s), fraction of the
        thrusters' torque envelope (0.9), attitude gain ``k_a`` (1/s, 1) and attitude dead band
        (rad, 0.05°), as :class:`~poise.control.thruster_slew.ThrusterSlew` takes them.
    """

    params: AirBearingParams = field(default_factory=balanced_platform_params)
    imu: ImuModel = field(default_factory=default_platform_imu)
    substeps: int = 4
    encoder_cpr: int = 4096
    controller: str = "pd"
    estimator: str = "mekf"
    bandwidth: float = 0.5
    damping: float = 0.9
    lqr_attitude_max: float = math.radians(2.0)
    lqr_rate_max: float = math.radians(1.0)
    mekf: object | None = None
    use_mag: bool = True
    q_start: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    slew_start: float = 5.0
    slew_margin: float = 0.8
    magnetorquers: object | None = None
    dump_gain: float = 0.0
    actuator: str = "wheels"
    thrusters: object | None = None
    desat_gain: float = 0.0
    desat_torque_max: float = 2e-3
    thruster_period: float = 0.1
    thruster_rate_max: float = math.radians(5.0)
    thruster_torque_margin: float = 0.9
    thruster_attitude_gain: float = 1.0
    thruster_deadband: float = math.radians(0.05)

    @property
    def unload(self) -> str:
        """The momentum management in use: "none", "magnetorquers" or "thrusters"."""
        if self.actuator == "wheels" and self.thrusters is not None and self.desat_gain > 0:
            return "thrusters"
        return "magnetorquers" if self.magnetorquers is not None and self.dump_gain > 0 else "none"

    def __post_init__(self) -> None:
        if not isinstance(self.params, AirBearingParams):
            raise ParameterError(f"params must be AirBearingParams; got {type(self.params)}")
        if not isinstance(self.imu, ImuModel):
            raise ParameterError(f"imu must be an ImuModel; got {type(self.imu).__name__}")
        if self.imu.jitter_s != 0.0 or not np.allclose(self.imu.q_mount, [1, 0, 0, 0]):
            raise ParameterError(
                "the platform twin's IMU is aligned with the body and samples on the control "
                "clock: q_mount must be the identity and jitter_s 0"
            )
        if (
            isinstance(self.substeps, bool)
            or int(self.substeps) != self.substeps
            or self.substeps < 1
        ):
            raise ParameterError(f"substeps must be an integer >= 1; got {self.substeps!r}")
        if int(self.encoder_cpr) != self.encoder_cpr or self.encoder_cpr < 0:
            raise ParameterError(f"encoder_cpr must be an integer >= 0; got {self.encoder_cpr!r}")
        _choice(self.controller, CONTROLLERS, "controller")
        _choice(self.estimator, ESTIMATORS, "estimator")
        for name in ("bandwidth", "damping", "lqr_attitude_max", "lqr_rate_max"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"{name} must be finite and > 0; got {v!r}")
        if not (0.0 < self.slew_margin <= 1.0):
            raise ParameterError(f"slew_margin must be in (0, 1]; got {self.slew_margin!r}")
        if not (math.isfinite(self.slew_start) and self.slew_start >= 0):
            raise ParameterError(f"slew_start must be >= 0 s; got {self.slew_start!r}")
        if not (math.isfinite(self.dump_gain) and self.dump_gain >= 0):
            raise ParameterError(f"dump_gain must be >= 0 (1/s); got {self.dump_gain!r}")
        _choice(self.actuator, ACTUATORS, "actuator")
        from poise.sim._platform_thrusters import check_thruster_config

        check_thruster_config(self, 1.0 / self.imu.rate_hz)
        q = np.asarray(self.q_start, dtype=np.float64)
        if q.shape != (4,) or abs(float(np.linalg.norm(q)) - 1.0) > 1e-9:
            raise ParameterError(f"q_start must be a unit quaternion [w, x, y, z]; got {q}")


def _choice(value: str, allowed: tuple[str, ...], name: str) -> str:
    if value not in allowed:
        raise ParameterError(f"{name} must be one of {allowed}; got {value!r}")
    return value


def _axis(axis: ArrayLike) -> Array:
    a = np.asarray(axis, dtype=np.float64)
    if a.shape != (3,) or not np.all(np.isfinite(a)) or float(np.linalg.norm(a)) == 0.0:
        raise InputShapeError(f"axis must be a finite non-zero 3-vector (body frame); got {axis}")
    return a / np.linalg.norm(a)


def slew_time_bounds(params: AirBearingParams, axis: ArrayLike, angle: float) -> dict[str, float]:
    """Time-optimal rest-to-rest eigen-axis slew bounds (module docstring).

    Parameters
    ----------
    params : AirBearingParams
        The plant (inertia, wheel envelopes).
    axis : array_like, shape (3,)
        Eigen-axis, body frame (normalised here).
    angle : float
        Slew angle in rad.

    Returns
    -------
    dict
        ``acc_max`` (rad/s²), ``rate_max`` (rad/s), ``inertia_axis`` (``|J a|``, kg·m²),
        ``t_torque`` (s, bang–bang), ``t_torque_momentum`` (s, with the momentum limit).
    """
    a = _axis(axis)
    ja = params.inertia @ a
    nja = float(np.linalg.norm(ja))
    w = params.wheels
    acc = w.torque_envelope(ja) / nja
    rate = w.momentum_envelope(ja) / nja
    from poise.control.slew import bang_bang_time, trapezoid_time

    t_tau = bang_bang_time(angle, acc)
    t_h = trapezoid_time(angle, acc, rate)
    return {"acc_max": acc, "rate_max": rate, "inertia_axis": nja, "t_torque": t_tau,
            "t_torque_momentum": t_h}  # fmt: skip


def _thruster_fields(cfg: PlatformConfig, pk: Packed, s: Array) -> dict:
    """:class:`PlatformRun`'s thruster, fuel and capacity fields of a run."""
    k0 = K.S_WHEEL + 3 * pk.n_wheels
    out = {"lab_field": cfg.params.lab_field.copy(),
           "momentum_limits": cfg.params.wheels.momentum_limits.copy()}  # fmt: skip
    if pk.n_thr:
        out.update(thruster_on=s[:, k0 : k0 + pk.n_thr], fuel=s[:, k0 + pk.n_thr],
                   thruster_torque_matrix=pk.thr[0].copy())  # fmt: skip
    return out


class PlatformTwin:
    """The platform's closed loop (module docstring).

    Parameters
    ----------
    config : PlatformConfig, optional
        Default ``PlatformConfig()``: the CubeSat-class preset, the calibrated consumer-MEMS
        IMU at 100 Hz, PD control, the MEKF in the loop.
    """

    def __init__(self, config: PlatformConfig | None = None) -> None:
        self.config = PlatformConfig() if config is None else config
        if not isinstance(self.config, PlatformConfig):
            raise TypeError(f"expected PlatformConfig; got {type(self.config).__name__}")
        self.plant = AirBearingPlatform(self.config.params)
        self._lqr: Array | None = None

    # ------------------------------------------------------------------ design
    @property
    def dt(self) -> float:
        """Control (and IMU) period in s."""
        return 1.0 / self.config.imu.rate_hz

    @property
    def pd_gains(self) -> tuple[Array, Array]:
        """``(k_p (N·m/rad), k_d (N·m·s/rad))`` per body axis, shape (3,) each."""
        c = self.config
        jd = np.diag(c.params.inertia)
        return jd * c.bandwidth**2, 2.0 * c.damping * c.bandwidth * jd

    @property
    def lqr_gain(self) -> Array:
        """LQR gain (n, 6 + n) of :class:`poise.control.attitude3d.AttitudeLqr`."""
        if self._lqr is None:
            from poise.control.attitude3d import AttitudeLqr

            c = self.config
            lqr = AttitudeLqr(self.plant, q0=c.q_start, attitude_max=c.lqr_attitude_max,
                              rate_max=c.lqr_rate_max)  # fmt: skip
            self._lqr = np.ascontiguousarray(lqr.K)
        return self._lqr

    def new_mekf(self):  # type: ignore[no-untyped-def]  # noqa: ANN201
        """A fresh :class:`~poise.fusion.mekf.Mekf` as the twin runs it (tuning as configured)."""
        from poise.fusion.mekf import Mekf

        c = self.config
        prm = platform_mekf_params(c.params, c.imu) if c.mekf is None else c.mekf
        return Mekf(prm, dt=self.dt)

    def initial_state(self) -> Array:
        """The plant at ``q_start``, at rest, wheels still, shape (7 + n,)."""
        return self.plant.initial_state(self.config.q_start)

    def slew_profile(self, angle: float, axis: ArrayLike) -> dict[str, float]:
        """The reference profile's limits and length for a slew (module docstring).

        With ``actuator="thrusters"``, the profile of :meth:`thruster_slew` instead: the same
        keys on the thrusters' torque envelope and coast rate, plus ``impulsive_time`` (s),
        ``ideal_fuel`` and ``l1_fuel`` (kg), ``gamma`` (kg/(N·m·s)), ``burn_time`` (s),
        ``torque_envelope`` (N·m) and ``thruster_period`` (s).

        Parameters
        ----------
        angle : float
            Slew angle in rad (either sign; only its magnitude sets the profile).
        axis : array_like, shape (3,)
            Eigen-axis, body frame (normalised here).

        Returns
        -------
        dict
            :func:`slew_time_bounds` (``inertia_axis`` in kg·m², ``t_torque`` and
            ``t_torque_momentum`` in s) with ``acc_max`` (rad/s²) and ``rate_max`` (rad/s)
            now the profile's (``slew_margin`` of the bounds), ``acc_bound`` and
            ``rate_bound`` the bounds themselves, and the profile's ``duration`` in s.
        """
        from poise.control.slew import trapezoid_time

        if self.config.actuator == "thrusters":
            from poise.sim._platform_thrusters import thruster_profile

            return thruster_profile(self.thruster_slew(angle, axis), angle)
        b = slew_time_bounds(self.config.params, axis, angle)
        m = self.config.slew_margin
        out = dict(b)
        out["acc_bound"], out["rate_bound"] = b["acc_max"], b["rate_max"]
        out["acc_max"], out["rate_max"] = m * b["acc_max"], m * b["rate_max"]
        out["duration"] = trapezoid_time(angle, out["acc_max"], out["rate_max"])
        return out

    def thruster_slew(self, angle: float, axis: ArrayLike):  # type: ignore[no-untyped-def]  # noqa: ANN201
        """The :class:`~poise.control.thruster_slew.ThrusterSlew` of a slew with the thrusters.

        From ``q_start`` to ``q_start ⊗ exp(angle · axis / 2)`` with the configured thrusters,
        PWM period, coast rate, torque margin, attitude gain and dead band.

        Parameters
        ----------
        angle : float
            Slew angle in rad, at most π in magnitude (a thruster slew turns the short way).
        axis : array_like, shape (3,)
            Eigen-axis, body frame (normalised here).

        Returns
        -------
        ThrusterSlew
            The bang–coast–bang slew; needs ``thrusters`` in the configuration.
        """
        from poise.sim._platform_thrusters import make_thruster_slew

        return make_thruster_slew(self, angle, _axis(axis))

    # ------------------------------------------------------------------ runs
    def _check(
        self, angle: float, axis: ArrayLike, duration: float, controller: str | None,
        estimator: str | None,
    ) -> tuple[float, Array, float, str, str]:  # fmt: skip
        if not math.isfinite(angle) or abs(angle) > 2 * math.pi:
            raise ParameterError(f"angle must be a finite angle in rad within ±2π; got {angle!r}")
        if not (math.isfinite(duration) and duration >= self.dt):
            raise ParameterError(
                f"duration must be at least one period ({self.dt} s); got {duration!r}"
            )
        if self.config.actuator == "thrusters" and abs(angle) > math.pi:
            raise ParameterError(
                f"a thruster slew turns at most π rad (the short way); got {angle!r}"
            )
        ctrl = _choice(controller or self.config.controller, CONTROLLERS, "controller")
        est = _choice(estimator or self.config.estimator, ESTIMATORS, "estimator")
        return float(angle), _axis(axis), float(duration), ctrl, est

    def _run_from(self, pk: Packed, noise: Array, engine: str, meta: dict) -> PlatformRun:
        n = pk.n_wheels
        out_x = np.empty((pk.n_ticks + 1, 7 + n))
        out_s = np.empty((pk.n_ticks + 1, K.S_WHEEL + 3 * n + pk.n_thr + (pk.n_thr > 0)))
        if engine == "compiled":
            mq, mb, mp, maux, mmc = (a.copy() for a in pk.mekf_state)
            K.run_impl(pk.x0, pk.P, noise, *self.plant.kernel_args, self.plant.limit_rows,
                       pk.dist, pk.gain, pk.q_start, pk.mprm, pk.mdt, mq, mb, mp, maux, mmc,
                       *pk.thr, out_x, out_s)  # fmt: skip
        elif engine == "python":
            from poise.sim._platform_reference import run_python

            run_python(self, pk, noise, out_x, out_s)
        else:
            raise ParameterError(f"engine must be 'compiled' or 'python'; got {engine!r}")
        return self._result(pk, out_x, out_s, dict(meta, engine=engine))

    def _meta(self, angle: float, axis: Array, ctrl: str, est: str, seed: int) -> dict:
        prof = self.slew_profile(angle, axis)
        w = self.config.params.wheels
        return {
            "angle": angle, "axis": axis.tolist(), "q_start": list(self.config.q_start),
            "slew_start": self.config.slew_start,
            "slew_end": self.config.slew_start + prof["duration"], "seed": seed,
            "controller": ctrl, "estimator": est, "t_torque": prof["t_torque"],
            "t_torque_momentum": prof["t_torque_momentum"], "acc_max": prof["acc_max"],
            "rate_max": prof["rate_max"], "speed_limit": float(np.min(w.speed_limits)),
            "actuator": self.config.actuator, "unload": self.config.unload,
            "thruster_period": self.config.thruster_period,
            **{k: prof[k] for k in ("gamma", "ideal_fuel", "l1_fuel", "impulsive_time",
                                    "burn_time", "torque_envelope") if k in prof},
        }  # fmt: skip

    def _result(self, pk: Packed, out_x: Array, out_s: Array, meta: dict) -> PlatformRun:
        n = pk.n_wheels
        w = self.config.params.wheels
        s = out_s
        return PlatformRun(
            t=np.arange(pk.n_ticks + 1) * self.dt, x=out_x,
            q_est=s[:, K.S_QEST : K.S_QEST + 4], q_ref=s[:, K.S_QREF : K.S_QREF + 4],
            w_ref=s[:, K.S_WREF : K.S_WREF + 3], gyr=s[:, K.S_GYR : K.S_GYR + 3],
            acc=s[:, K.S_ACC : K.S_ACC + 3], mag=s[:, K.S_MAG : K.S_MAG + 3],
            bias_est=s[:, K.S_BIAS : K.S_BIAS + 3], att_sigma=s[:, K.S_PSIG : K.S_PSIG + 3],
            dipole=s[:, K.S_DIP : K.S_DIP + 3],
            wheel_speed_meas=s[:, K.S_WHEEL : K.S_WHEEL + n],
            wheel_torque_cmd=s[:, K.S_WHEEL + n : K.S_WHEEL + 2 * n],
            wheel_torque=s[:, K.S_WHEEL + 2 * n : K.S_WHEEL + 3 * n],
            axes=w.axes.copy(), inertia=self.config.params.inertia.copy(),
            wheel_inertia=w.inertias.copy(), info=meta,
            **_thruster_fields(self.config, pk, s),
        )  # fmt: skip

    def run(
        self, angle: float = math.pi / 2, axis: ArrayLike = (0.0, 0.0, 1.0), duration: float = 60.0,
        seed: int = 0, *, controller: str | None = None, estimator: str | None = None,
        engine: str = "compiled",
    ) -> PlatformRun:  # fmt: skip
        """One eigen-axis slew.

        Parameters
        ----------
        angle : float, default π/2
            Slew angle in rad (either sign, at most 2π).
        axis : array_like, shape (3,), default (0, 0, 1)
            Eigen-axis in the body frame (normalised).
        duration : float, default 60
            Simulated time in s.
        seed : int, default 0
            Noise seed (stream ``default_rng([seed, NOISE_SEED_TAG])``).
        controller, estimator : str, optional
            Override the config's.
        engine : {"compiled", "python"}
            The numba kernel, or the Python reference loop (slow; same numbers to 1e-9).

        Returns
        -------
        PlatformRun
        """
        angle, ax, duration, ctrl, est = self._check(angle, axis, duration, controller, estimator)
        pk = pack(self, angle, ax, duration, ctrl, est)
        noise = draw_noise(pk, noise_rng(seed))
        return self._run_from(pk, noise, engine, self._meta(angle, ax, ctrl, est, int(seed)))

    def run_batch(
        self, seeds: ArrayLike, angle: float = math.pi / 2, axis: ArrayLike = (0.0, 0.0, 1.0),
        duration: float = 60.0, *, controller: str | None = None, estimator: str | None = None,
    ) -> list[PlatformRun]:  # fmt: skip
        """:meth:`run` for many seeds in one parallel kernel call (``numba.prange``).

        Parameters
        ----------
        seeds : array_like of int, shape (R,)
        angle, axis, duration, controller, estimator
            As :meth:`run`.

        Returns
        -------
        list of PlatformRun
            One per seed, each equal to ``run(..., seed=s)``.
        """
        angle, ax, duration, ctrl, est = self._check(angle, axis, duration, controller, estimator)
        seed_arr = np.asarray(seeds, dtype=np.int64).reshape(-1)
        pk = pack(self, angle, ax, duration, ctrl, est)
        r, n = seed_arr.size, pk.n_wheels
        noise = np.empty((r, pk.n_noise))
        for i, s in enumerate(seed_arr):
            draw_noise(pk, noise_rng(int(s)), noise[i])
        out_x = np.empty((r, pk.n_ticks + 1, 7 + n))
        out_s = np.empty((r, pk.n_ticks + 1, K.S_WHEEL + 3 * n + pk.n_thr + (pk.n_thr > 0)))
        mq, mb, mp, maux, mmc = pk.mekf_state
        K.run_batch_impl(pk.x0, pk.P, noise, *self.plant.kernel_args, self.plant.limit_rows,
                         pk.dist, pk.gain, pk.q_start, pk.mprm, pk.mdt, mq, mb, mp, maux, mmc,
                         *pk.thr, out_x, out_s)  # fmt: skip
        return [
            self._result(pk, out_x[i], out_s[i],
                         dict(self._meta(angle, ax, ctrl, est, int(s)), engine="compiled"))
            for i, s in enumerate(seed_arr)
        ]  # fmt: skip
