"""Packing a :class:`~poise.sim.twin.DigitalTwin` and a scenario for the compiled loop.

The parameter vector (layout :mod:`poise.sim._loop_parts`) is filled from the very objects
the object loop runs — :meth:`DigitalTwin.make_sensing <poise.sim.twin.DigitalTwin.make_sensing>`
and :meth:`~poise.sim.twin.DigitalTwin.make_controller` — so the two loops cannot drift apart
in their constants; and the sensors' random stream is drawn here, in the order
:class:`~poise.sim.twin_sensors.TwinSensors` consumes it (:func:`draw_sensor_noise`).
Public names are re-exported by :mod:`poise.sim.compiled`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from poise.control.pid import PID, AntiWindup
from poise.plants.base import ParameterError
from poise.plants.reaction_wheel import ReactionWheelParams, ReactionWheelPendulum
from poise.sim import _loop_parts as K
from poise.sim._loop_noise import standard_normals
from poise.sim.twin import DigitalTwin, Scenario
from poise.sim.twin_control import (
    CONTROLLERS,
    ESTIMATORS,
    CascadePID,
    LQRController,
    TiltPID,
    TwinEstimator,
)
from poise.sim.twin_sensors import TwinSensors

__all__ = [
    "NOISE_SEED_TAG",
    "DEFAULT_SETTLE_BAND",
    "NotCompiledError",
    "RunParams",
    "compiled_coverage",
    "draw_sensor_noise",
]

Array = NDArray[np.float64]

#: Second entry of the sensors' seed sequence ``[seed, NOISE_SEED_TAG]``
#: (:meth:`poise.sim.twin_sensors.TwinSensors.reset`).
NOISE_SEED_TAG = 0x7717

#: Default settling band of the metrics, rad (1°).
DEFAULT_SETTLE_BAND = math.radians(1.0)

_EST_CODE = {"truth": 0.0, "kalman": 1.0, "complementary": 2.0, "adaptive": 3.0}
_CTRL_CODE = {"lqr": 0.0, "pid": 1.0, "pid-tilt": 2.0}
_AW_CODE = {AntiWindup.NONE: 0.0, AntiWindup.CLAMPING: 1.0, AntiWindup.BACK_CALCULATION: 2.0}


class NotCompiledError(ParameterError):
    """The compiled loop does not cover a part of this configuration (the message names it);
    run it with ``engine="object"``."""


@dataclass(frozen=True)
class RunParams:
    """How one run's *true* twin differs from the nominal one (for :func:`run_batch`).

    The controller gains, the estimator (its ``μ``, calibration constants and noise model)
    and the sensors' error models stay the nominal twin's: this is model mismatch.

    Attributes
    ----------
    plant : ReactionWheelParams or None
        The true plant (3-state: no armature inductance); None for the nominal plant.
    imu_arms : tuple of float or None
        True pivot-to-IMU distances ``(d1, d2)`` in m; None for the nominal ones.
    """

    plant: ReactionWheelParams | None = None
    imu_arms: tuple[float, float] | None = None


def _kinds(twin: DigitalTwin, controller: str | None, estimator: str | None) -> tuple[str, str]:
    ctrl = twin.config.controller if controller is None else controller
    est = twin.config.estimator if estimator is None else estimator
    if ctrl not in CONTROLLERS:
        raise ParameterError(f"unknown controller {ctrl!r}; expected one of {CONTROLLERS}")
    if est not in ESTIMATORS:
        raise ParameterError(f"unknown estimator {est!r}; expected one of {ESTIMATORS}")
    return ctrl, est


def compiled_coverage(
    twin: DigitalTwin, controller: str | None = None, estimator: str | None = None
) -> str | None:
    """Why the compiled loop cannot run this twin, or None when it can.

    Parameters
    ----------
    twin : DigitalTwin
    controller, estimator : str, optional
        As in :meth:`DigitalTwin.run <poise.sim.twin.DigitalTwin.run>` (default the config's).

    Returns
    -------
    str or None
        A sentence naming the part that is not compiled.
    """
    ctrl, est = _kinds(twin, controller, estimator)
    sensors = None if est == "truth" else TwinSensors(twin.sensor_spec, twin.preset.params.gravity)
    gyro = sensors is not None and sensors.imu1.gyr.sharpness_noise[0] > 0
    return _reason(twin, gyro, twin.make_controller(ctrl))


def _reason(twin: DigitalTwin, gyro_motion_noise: bool, c: object) -> str | None:
    if not isinstance(twin.plant, ReactionWheelPendulum) or twin.plant.n_states != 3:
        return (
            f"the plant of preset {twin.preset.name!r} has {twin.plant.n_states} states "
            "(armature inductance): only the 3-state reaction-wheel plant is compiled"
        )
    if gyro_motion_noise:
        return "motion-dependent gyro noise is not compiled"
    if isinstance(c, LQRController):
        sf = c._ctrl
        if sf.observer is not None or sf.C_int is not None or sf.m != 1 or sf.n != 3:
            return "LQR with an observer, integral action or several inputs is not compiled"
    return None


def _pid_block(P: Array, base: int, pid: PID) -> None:
    p, st = pid.params, pid.state
    if not st.enabled or st.bumpless_pending or st.integral != 0.0:
        raise NotCompiledError("a PID in manual mode or preset integral is not compiled")
    blk = [0.0] * K._PB
    blk[K._P_KP], blk[K._P_KIDT], blk[K._P_KD] = p.kp, p.ki * p.dt, p.kd
    blk[K._P_DT], blk[K._P_TF] = p.dt, p.derivative_filter
    blk[K._P_B], blk[K._P_C] = p.setpoint_weight, p.derivative_setpoint_weight
    blk[K._P_LO], blk[K._P_HI] = p.u_min, p.u_max
    blk[K._P_AW] = _AW_CODE[p.anti_windup]
    blk[K._P_AWG] = min(1.0, p.dt / p.effective_tracking_time)
    blk[K._P_KI] = p.ki
    P[base : base + K._PB] = blk


def _triad_block(P: Array, base: int, model: object, rate_hz: float) -> int:
    """Pack one triad; returns the number of normals it draws per sample."""
    m = model  # TriadErrorModel
    P[base + K._T_M : base + K._T_M + 9] = np.asarray(m.matrix).ravel()  # type: ignore[attr-defined]
    P[base + K._T_B : base + K._T_B + 3] = m.bias  # type: ignore[attr-defined]
    P[base + K._T_SIG : base + K._T_SIG + 3] = m.white_sigma(rate_hz)  # type: ignore[attr-defined]
    slope, intercept = m.sharpness_noise  # type: ignore[attr-defined]
    sharp = slope > 0 or intercept > 0
    P[base + K._T_SLOPE], P[base + K._T_INTER] = slope, intercept
    P[base + K._T_SHARP] = 1.0 if sharp else 0.0
    P[base + K._T_Q], P[base + K._T_RANGE] = m.quantization, m.range  # type: ignore[attr-defined]
    return 6 if sharp else 3


@dataclass
class _Packed:
    pp: Array
    P: Array
    events: Array
    per_sample: int
    n_total: int
    cpr: int
    n_ticks: int
    n_samples: int
    meas_names: tuple[str, ...]
    est_names: tuple[str, ...]


def _pack(
    twin: DigitalTwin,
    scenario: Scenario,
    ctrl: str,
    est: str,
    params: RunParams | None = None,
    settle_band: float = DEFAULT_SETTLE_BAND,
) -> _Packed:
    """Pack one run: the nominal twin, then the true twin's differences patched in."""
    base = _pack_nominal(twin, scenario, ctrl, est, settle_band)
    return base if params is None else _patch(base, scenario, params)


def _patch(base: _Packed, scenario: Scenario, params: RunParams) -> _Packed:
    """``base`` (the nominal pack of ``scenario``) with the true plant and IMU arms of ``params``.

    Only the plant vector, the tap's rate step (it uses the true inertia) and the arms differ
    from the nominal pack, so a study packs the nominal twin once and patches each draw.
    """
    pp, P, events = base.pp, base.P.copy(), base.events.copy()
    if params.plant is not None:
        plant = ReactionWheelPendulum(params.plant)
        if plant.n_states != 3:
            raise NotCompiledError(
                "a true plant with armature inductance (4 states) is not compiled"
            )
        pp = plant._p.copy()
        if scenario.tap_impulse != 0.0:
            dv = scenario.tap_impulse / plant.params.pivot_inertia
            events[0, 1], events[0, 2] = dv, -dv
    if params.imu_arms is not None and P[K._SENS] == 1.0:
        P[K._D1], P[K._D2] = params.imu_arms
    return replace(base, pp=pp, P=P, events=events)


@dataclass(frozen=True)
class _Sensing:
    """The sensors' and estimator's part of a pack: ``P[_SENS:_CTRL0]`` and what goes with it."""

    block: Array
    per_sample: int
    cpr: int
    meas_names: tuple[str, ...]
    est_names: tuple[str, ...]
    gyro_motion_noise: bool


#: Sensing blocks by everything :meth:`DigitalTwin.make_sensing` reads (building the sensors
#: and the estimator is ~90 % of a pack: 0.55 of 0.6 ms, measured here; ≤ 64 entries).
_SENSING_CACHE: dict[tuple[object, ...], _Sensing] = {}


def _sensing_block(twin: DigitalTwin, est: str) -> _Sensing:
    """The sensing part of the pack of ``twin`` with estimator ``est`` (cached)."""
    key = (
        est, twin.sensor_spec, twin.preset.params.gravity, twin.mu, twin.timing.sensor_dt,
        twin.config.calibration, twin.config.complementary_gain, tuple(twin.plant.state_names),
    )  # fmt: skip
    try:
        hit = _SENSING_CACHE.get(key)
    except TypeError:  # an unhashable spec: no cache
        hit, key = None, None  # type: ignore[assignment]
    if hit is not None:
        return hit
    # sensors and estimator
    P = np.zeros(K.N_PARAMS)
    per_sample, cpr, gyro = 0, 0, False
    if est == "truth":
        meas_names = est_names = tuple(twin.plant.state_names)
    else:
        sensors, estimator = twin.make_sensing(est)
        assert isinstance(sensors, TwinSensors) and isinstance(estimator, TwinEstimator)
        spec = sensors.spec
        d1, d2 = spec.d1, spec.d2
        cpr = spec.encoder_cpr
        gyro = bool(sensors.imu1.gyr.sharpness_noise[0] > 0)
        P[K._SENS], P[K._D1], P[K._D2], P[K._GRAV] = 1.0, d1, d2, sensors.gravity
        P[K._ENC_H], P[K._CPR] = 1.0 / spec.rate_hz, cpr
        for i, model in enumerate((sensors.imu1.acc, sensors.imu2.acc, sensors.imu1.gyr)):
            per_sample += _triad_block(P, K._TRI + i * K._TB, model, spec.rate_hz)
        P[K._EST] = _EST_CODE[est]
        P[K._CAL] = 1.0 if estimator.calibrated else 0.0
        for i, (b, s) in enumerate(estimator._cal):
            P[K._CALB + 3 * i : K._CALB + 3 * i + 3] = b
            P[K._CALS + 3 * i : K._CALS + 3 * i + 3] = s
        P[K._MU], P[K._EDT] = estimator.mu, estimator.dt
        f = estimator.filter
        if est in ("kalman", "adaptive"):
            fp = f.params
            P[K._KF_SW], P[K._KF_SB], P[K._KF_R] = (
                fp.gyro_noise_std,
                fp.bias_rw_std,
                (fp.accel_angle_std**2),
            )
            st = f._state  # type: ignore[union-attr]
            P[K._KF_TH0], P[K._KF_B0] = st.x[0], st.x[1]
            P[K._KF_P00], P[K._KF_P11] = st.P[0, 0], st.P[1, 1]
            if st.P[0, 1] != 0.0:
                raise NotCompiledError("a Kalman filter with an initial cross-covariance")
            P[K._KF_INIT], P[K._KF_WRAP] = float(st.initialized), float(fp.wrap)
            if est == "adaptive":
                P[K._AD_A], P[K._AD_TAU] = fp.sharpness_gain, fp.sharpness_tau
                P[K._AD_FLOOR] = float(fp.subtract_noise_floor)
        else:
            P[K._CF_TAU] = f.tau  # type: ignore[union-attr]
            cst = f._state  # type: ignore[union-attr]
            P[K._CF_TH0], P[K._CF_INIT] = cst.theta, float(cst.initialized)
            P[K._CF_WRAP] = float(f.params.wrap)
        meas_names, est_names = tuple(sensors.names), tuple(estimator.names)
    out = _Sensing(P[K._SENS : K._CTRL0].copy(), per_sample, cpr, meas_names, est_names, gyro)
    out.block.flags.writeable = False  # shared by every pack that hits the cache
    if key is not None:
        if len(_SENSING_CACHE) >= 64:
            _SENSING_CACHE.clear()
        _SENSING_CACHE[key] = out
    return out


def _pack_nominal(
    twin: DigitalTwin,
    scenario: Scenario,
    ctrl: str,
    est: str,
    settle_band: float = DEFAULT_SETTLE_BAND,
) -> _Packed:
    if not isinstance(scenario, Scenario):
        raise ParameterError(f"scenario must be a Scenario; got {type(scenario).__name__}")
    c = twin.make_controller(ctrl)
    sensing = _sensing_block(twin, est)
    reason = _reason(twin, sensing.gyro_motion_noise, c)
    if reason is not None:
        raise NotCompiledError(f"{reason}; run it with engine='object'")
    timing = twin.timing
    hs, ratio, sub = timing.sensor_dt, timing.ratio, timing.substeps
    n_ticks = int(round(scenario.duration / timing.control_dt))
    n_samples = n_ticks * ratio
    n_hold = int(round(scenario.hold / hs))
    P = np.zeros(K.N_PARAMS)
    P[K._HS], P[K._H], P[K._RATIO], P[K._SUB] = hs, hs / sub, ratio, sub
    P[K._NSAMP], P[K._NHOLD] = n_samples, n_hold
    P[K._SDELAY], P[K._ADELAY] = timing.sensing_delay, timing.actuation_delay
    P[K._ARM], P[K._FALL] = scenario.arm_time, twin.preset.fall_angle
    P[K._X0] = scenario.tilt0
    plant = twin.plant
    if plant.n_states != 3:
        raise NotCompiledError("a true plant with armature inductance (4 states) is not compiled")
    events = np.zeros((1, 3))
    if scenario.tap_impulse != 0.0:
        # DigitalTwin.tap_event on the true body: Δθ̇ = P / J of the plant that is simulated
        dv = scenario.tap_impulse / plant.params.pivot_inertia
        events[0] = (float(scenario.tap_time), dv, -dv)
        P[K._NEV] = 1
    if not math.isfinite(events[0, 0]):
        raise ParameterError(f"event times must be finite (s); got {events[0, 0]!r}")
    P[K._SENS : K._CTRL0] = sensing.block
    per_sample, cpr = sensing.per_sample, sensing.cpr
    meas_names, est_names = sensing.meas_names, sensing.est_names
    # controller and actuator
    P[K._CTRL] = _CTRL_CODE[ctrl]
    if isinstance(c, LQRController):
        sf = c._ctrl
        P[K._LQR_NK : K._LQR_NK + 3] = (-sf.K_x).ravel()
        P[K._LQR_XREF : K._LQR_XREF + 3] = sf.x_ref
        P[K._LQR_LO], P[K._LQR_HI] = sf.u_min, sf.u_max
    elif isinstance(c, CascadePID):
        _pid_block(P, K._PIDA, c._outer)
        _pid_block(P, K._PIDB, c._inner)
    elif isinstance(c, TiltPID):
        _pid_block(P, K._PIDA, c._pid)
    act = twin.actuator
    P[K._ACT_ON], P[K._ACT_LIM], P[K._ACT_STEP] = 1.0, act.limit, act.step_size
    P[K._SETTLE_BAND] = settle_band
    return _Packed(
        plant._p.copy(), P, events, per_sample, n_hold + n_samples + 1, cpr, n_ticks,
        n_samples, meas_names, est_names,
    )  # fmt: skip


def draw_sensor_noise(seed: int, cpr: int, n_normals: int) -> tuple[float, Array]:
    """The twin sensors' random stream for ``seed``, drawn at once.

    Parameters
    ----------
    seed : int
        Sensor-noise seed of :meth:`DigitalTwin.run <poise.sim.twin.DigitalTwin.run>`.
    cpr : int
        Encoder counts per revolution (> 0: the phase is drawn first, uniform in
        ``[0, 2π/cpr)`` rad; 0: no phase).
    n_normals : int
        Number of standard normals to draw after it.

    Returns
    -------
    phase : float
        Encoder phase in rad (0 when ``cpr = 0``).
    normals : ndarray, shape (n_normals,)
        The normals, in the order :class:`~poise.sim.twin_sensors.TwinSensors` consumes them:
        the values of ``rng.standard_normal(n_normals)`` (and of the object loop's
        ``normal(size=(1, 3))`` calls), drawn by :func:`poise.sim._loop_noise.standard_normals`.
    """
    rng = np.random.default_rng([int(seed), NOISE_SEED_TAG])
    phase = float(rng.uniform(0.0, 2 * math.pi / cpr)) if cpr else 0.0
    normals = np.empty(n_normals)
    standard_normals(rng, normals)  # rng.standard_normal's values, twice as fast
    return phase, normals


def _fill_noise(job: tuple[_Packed, int, Array]) -> float:
    """Draw one run's stream into a row of the batch's noise matrix; returns the phase."""
    pk, seed, row = job
    rng = np.random.default_rng([seed, NOISE_SEED_TAG])
    phase = float(rng.uniform(0.0, 2 * math.pi / pk.cpr)) if pk.cpr else 0.0
    n = pk.per_sample * pk.n_total
    if n:
        standard_normals(rng, row[:n])
    return phase


def _noise_for(pk: _Packed, seed: int) -> Array:
    phase, normals = draw_sensor_noise(seed, pk.cpr, pk.per_sample * pk.n_total)
    pk.P[K._PHASE] = phase
    return normals if normals.size else np.zeros(1)
