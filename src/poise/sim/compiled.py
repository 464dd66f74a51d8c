r"""The digital twin's closed loop compiled: one run, or a batch of seeds and parameter sets.

:func:`run_compiled` gives the same :class:`~poise.sim.closed_loop.ClosedLoopTrajectory` as
:meth:`DigitalTwin.run(..., engine="object") <poise.sim.twin.DigitalTwin.run>` — the object
loop :func:`~poise.sim.closed_loop.simulate_closed_loop` with
:class:`~poise.sim.twin_sensors.TwinSensors`, :class:`~poise.sim.twin_control.TwinEstimator`
and the twin's controllers — from the numba kernels of :mod:`poise.sim._loop_kernels`, tens
to hundreds of times faster. Both consume the same random stream: the sensors' generator
``numpy.random.default_rng([seed, 0x7717])`` draws the encoder phase (a uniform, when the
encoder quantises) and then, per sample, the standard normals of each triad
(``normal(size=(1, 3))`` for the white noise, another for the motion noise when the triad
has it). A Generator gives the same numbers whether drawn one call at a time or in one call
of the total size, so this module draws them all at once (:func:`draw_sensor_noise`) and the
kernel consumes them in the object loop's order. The tests check that both loops give the
same trajectory to 1e-9 for every estimator × controller, with noise, delays, PWM, encoder,
taps and a fall.

What is compiled is what :class:`~poise.sim.twin.DigitalTwin` builds: the 3-state plant, its
sensors, estimators, controllers and actuator, taps, arming, hold and fall.
:func:`compiled_coverage` names anything else (for instance a plant preset with armature
inductance, 4 states); :meth:`DigitalTwin.run <poise.sim.twin.DigitalTwin.run>` then falls
back to the object loop, and :func:`run_compiled` raises :class:`NotCompiledError`.

:func:`run_batch` runs many seeds — and, with :class:`RunParams`, true plants and IMU
placements that differ from the nominal twin the controller and estimator were designed for
(model mismatch) — in one parallel kernel call (``numba.prange``), returning per-run metrics
(:data:`METRIC_NAMES`) and, optionally, the trajectories.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from poise.control.errors import ControllerConfigError
from poise.control.pid import PID, AntiWindup
from poise.errors import DegenerateInputError
from poise.plants.base import ParameterError
from poise.plants.reaction_wheel import ReactionWheelParams, ReactionWheelPendulum
from poise.sim import _loop_kernels as K
from poise.sim.closed_loop import ClosedLoopTrajectory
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
    "METRIC_NAMES",
    "NOISE_SEED_TAG",
    "NotCompiledError",
    "RunParams",
    "BatchResult",
    "compiled_coverage",
    "draw_sensor_noise",
    "run_compiled",
    "run_batch",
    "trajectory_metrics",
]

Array = NDArray[np.float64]

#: Second entry of the sensors' seed sequence ``[seed, NOISE_SEED_TAG]``
#: (:meth:`poise.sim.twin_sensors.TwinSensors.reset`).
NOISE_SEED_TAG = 0x7717

#: Per-run metrics of :func:`run_batch` and :func:`trajectory_metrics`, over the control
#: ticks ``(t_k, x_k, u_k)`` of the trajectory: ``fallen`` (1.0 when the fall stop ended the
#: run), ``t_end`` (s, last tick), ``theta_final``/``theta_dot_final``/``wheel_speed_final``
#: (the last tick's state, rad, rad/s, rad/s), ``max_abs_theta`` (rad), ``rms_theta`` (rad),
#: ``settling_time`` (s: the first tick after which ``|θ| ≤ settle_band`` for good; NaN if the
#: run ends outside the band or fell), ``max_abs_u`` ([u]: over the inputs applied),
#: ``u_energy`` (∫u² dt over the ticks, zero-order hold, [u]²·s) and ``n_ticks``.
METRIC_NAMES = K.METRIC_NAMES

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


@dataclass
class BatchResult:
    """Result of :func:`run_batch`.

    Attributes
    ----------
    metrics : ndarray, shape (R, len(METRIC_NAMES))
        Per-run metrics, columns :data:`METRIC_NAMES`.
    seeds : ndarray of int, shape (R,)
        The sensor-noise seeds.
    trajectories : list of ClosedLoopTrajectory or None
        The runs, when asked for.
    """

    metrics: Array
    seeds: NDArray[np.int64]
    trajectories: list[ClosedLoopTrajectory] | None = None
    names: tuple[str, ...] = field(default=METRIC_NAMES)

    def column(self, name: str) -> Array:
        """The metric ``name`` (one of :data:`METRIC_NAMES`) of every run, shape (R,).

        Parameters
        ----------
        name : str
            A metric name.

        Returns
        -------
        ndarray, shape (R,)

        Raises
        ------
        ParameterError
            For an unknown name.
        """
        if name not in self.names:
            raise ParameterError(f"no metric {name!r}; the metrics are {self.names}")
        return self.metrics[:, self.names.index(name)]


# ---------------------------------------------------------------- coverage and packing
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
    if not isinstance(twin.plant, ReactionWheelPendulum) or twin.plant.n_states != 3:
        return (
            f"the plant of preset {twin.preset.name!r} has {twin.plant.n_states} states "
            "(armature inductance): only the 3-state reaction-wheel plant is compiled"
        )
    if est != "truth":
        sensors = TwinSensors(twin.sensor_spec, twin.preset.params.gravity)
        if sensors.imu1.gyr.sharpness_noise[0] > 0:
            return "motion-dependent gyro noise is not compiled"
    c = twin.make_controller(ctrl)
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
    reason = compiled_coverage(twin, ctrl, est)
    if reason is not None:
        raise NotCompiledError(f"{reason}; run it with engine='object'")
    if not isinstance(scenario, Scenario):
        raise ParameterError(f"scenario must be a Scenario; got {type(scenario).__name__}")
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
    plant_params = twin.preset.params if params is None or params.plant is None else params.plant
    plant = ReactionWheelPendulum(plant_params)
    if plant.n_states != 3:
        raise NotCompiledError("a true plant with armature inductance (4 states) is not compiled")
    events = np.zeros((1, 3))
    if scenario.tap_impulse != 0.0:
        dv = scenario.tap_impulse / twin.preset.params.pivot_inertia  # DigitalTwin.tap_event
        events[0] = (float(scenario.tap_time), dv, -dv)
        P[K._NEV] = 1
    if not math.isfinite(events[0, 0]):
        raise ParameterError(f"event times must be finite (s); got {events[0, 0]!r}")
    # sensors and estimator
    per_sample, cpr = 0, 0
    if est == "truth":
        meas_names = est_names = tuple(twin.plant.state_names)
    else:
        sensors, estimator = twin.make_sensing(est)
        assert isinstance(sensors, TwinSensors) and isinstance(estimator, TwinEstimator)
        spec = sensors.spec
        d1, d2 = (spec.d1, spec.d2) if params is None or params.imu_arms is None else params.imu_arms
        cpr = spec.encoder_cpr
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
            P[K._KF_SW], P[K._KF_SB], P[K._KF_R] = fp.gyro_noise_std, fp.bias_rw_std, (
                fp.accel_angle_std**2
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
    # controller and actuator
    c = twin.make_controller(ctrl)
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
        The normals, in the order :class:`~poise.sim.twin_sensors.TwinSensors` consumes them.
    """
    rng = np.random.default_rng([int(seed), NOISE_SEED_TAG])
    phase = float(rng.uniform(0.0, 2 * math.pi / cpr)) if cpr else 0.0
    return phase, rng.normal(size=n_normals)


def _raise_status(status: int) -> None:
    if status == K.STATUS_PID_NONFINITE:
        raise ControllerConfigError("PID.step needs finite inputs; the estimate is not finite")
    if status == K.STATUS_LQR_NONFINITE:
        raise ControllerConfigError("measurement holds NaN or Inf")
    if status == K.STATUS_ZERO_GRAVITY:
        raise DegenerateInputError(
            "the gravity estimate is zero in 1 sample(s): the angle is undefined"
        )


def _record(pk: _Packed, seed: int, noise: Array, events: Array, twin: DigitalTwin):  # type: ignore[no-untyped-def]
    n_tk = pk.n_ticks + 2
    ns = pk.n_samples + 1
    p, q = len(pk.meas_names), len(pk.est_names)
    t_tk, u_tk, cmd_tk, arm_tk = np.empty(n_tk), np.empty(n_tk), np.empty(n_tk), np.empty(n_tk)
    x_tk, est_tk = np.empty((n_tk, 3)), np.empty((n_tk, q))
    t_s, meas_s, est_s, x_s = np.empty(ns), np.empty((ns, p)), np.empty((ns, q)), np.empty((ns, 3))
    metrics = np.empty(K.N_METRICS)
    nt, nsw, status, stopped = K.run_loop(
        pk.pp, pk.P, noise, events, t_tk, x_tk, u_tk, cmd_tk, arm_tk, est_tk, t_s, meas_s,
        est_s, x_s, metrics,
    )  # fmt: skip
    _raise_status(status)
    traj = ClosedLoopTrajectory(
        t=t_tk[:nt], x=x_tk[:nt], u=u_tk[:nt], u_cmd=cmd_tk[:nt], armed=arm_tk[:nt] != 0.0,
        estimate=est_tk[:nt], t_sensor=t_s[:nsw], measurements=meas_s[:nsw],
        estimates=est_s[:nsw], x_sensor=x_s[:nsw], stopped_early=bool(stopped),
        timing=twin.timing, measurement_names=pk.meas_names, estimate_names=pk.est_names,
    )  # fmt: skip
    return traj, metrics


def _noise_for(pk: _Packed, seed: int) -> Array:
    phase, normals = draw_sensor_noise(seed, pk.cpr, pk.per_sample * pk.n_total)
    pk.P[K._PHASE] = phase
    return normals if normals.size else np.zeros(1)


def run_compiled(
    twin: DigitalTwin,
    scenario: Scenario,
    seed: int = 0,
    *,
    controller: str | None = None,
    estimator: str | None = None,
) -> ClosedLoopTrajectory:
    """:meth:`DigitalTwin.run <poise.sim.twin.DigitalTwin.run>` on the compiled loop.

    Parameters
    ----------
    twin : DigitalTwin
    scenario : Scenario
    seed : int, default 0
        Sensor-noise seed (the object loop's stream, module docstring).
    controller : {"lqr", "pid", "pid-tilt"}, optional
        Default ``twin.config.controller``.
    estimator : {"kalman", "complementary", "adaptive", "truth"}, optional
        Default ``twin.config.estimator``.

    Returns
    -------
    ClosedLoopTrajectory
        As the object loop's, ``info`` with ``fallen``, ``scenario``, ``controller``,
        ``estimator``, ``seed`` and ``engine = "compiled"``.

    Raises
    ------
    NotCompiledError
        If :func:`compiled_coverage` names a part that is not compiled.
    ParameterError
        For an unknown controller or estimator, or a scenario that is not a Scenario.
    ControllerConfigError, DegenerateInputError
        Where the object loop raises them (a non-finite estimate reaching a controller, a
        zero gravity estimate).
    """
    ctrl, est = _kinds(twin, controller, estimator)
    pk = _pack(twin, scenario, ctrl, est)
    noise = _noise_for(pk, seed)
    traj, _ = _record(pk, seed, noise, pk.events, twin)
    traj.info.update(
        fallen=traj.stopped_early, scenario=scenario.name, controller=ctrl, estimator=est,
        seed=seed, engine="compiled",
    )  # fmt: skip
    return traj


def run_batch(
    twin: DigitalTwin,
    scenario: Scenario | Sequence[Scenario],
    seeds: Sequence[int] | NDArray[np.integer],
    *,
    params: Sequence[RunParams | None] | None = None,
    controller: str | None = None,
    estimator: str | None = None,
    trajectories: bool = False,
    settle_band: float = DEFAULT_SETTLE_BAND,
    chunk: int = 256,
) -> BatchResult:
    """Many runs of the compiled twin in one call: seeds, scenarios and true-twin variations.

    Run ``r`` is ``scenario[r]`` (or the one scenario) with sensor-noise seed ``seeds[r]`` on
    the true twin ``params[r]`` (:class:`RunParams`; None: nominal), the controller and
    estimator being the nominal twin's. Without ``trajectories`` the runs go through one
    parallel kernel per ``chunk`` of runs (``numba.prange`` over the runs, the noise of a
    chunk drawn beforehand) and only the metrics are kept.

    Parameters
    ----------
    twin : DigitalTwin
        The nominal twin (gains, estimator, sensors' error models, rates, delays, PWM).
    scenario : Scenario or sequence of Scenario
        One for all runs, or one per run.
    seeds : sequence of int, shape (R,)
        Sensor-noise seeds.
    params : sequence of RunParams or None, optional
        One per run; default all nominal.
    controller, estimator : str, optional
        Default the twin's config.
    trajectories : bool, default False
        Also return every run's :class:`~poise.sim.closed_loop.ClosedLoopTrajectory`
        (one recorded kernel call per run).
    settle_band : float, default 1° in rad
        Band of the ``settling_time`` metric, rad (> 0).
    chunk : int, default 256
        Runs per parallel kernel call (bounds the memory of the pre-drawn noise).

    Returns
    -------
    BatchResult
        ``metrics`` (R, len(METRIC_NAMES)) and, with ``trajectories``, the runs.

    Raises
    ------
    ParameterError
        For lengths that do not match ``seeds``, a bad ``chunk`` or ``settle_band``, or as
        :func:`run_compiled`.
    """
    ctrl, est = _kinds(twin, controller, estimator)
    seed_arr = np.asarray(seeds, dtype=np.int64).reshape(-1)
    n = seed_arr.size
    scen = [scenario] * n if isinstance(scenario, Scenario) else list(scenario)
    prm: list[RunParams | None] = [None] * n if params is None else list(params)
    if len(scen) != n or len(prm) != n:
        raise ParameterError(
            f"scenario and params must have one entry per seed ({n}); got {len(scen)} and "
            f"{len(prm)}"
        )
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise ParameterError(f"chunk must be an integer >= 1; got {chunk!r}")
    if not (math.isfinite(settle_band) and settle_band > 0):
        raise ParameterError(f"settle_band must be > 0 rad; got {settle_band!r}")
    metrics = np.empty((n, K.N_METRICS))
    trajs: list[ClosedLoopTrajectory] | None = [] if trajectories else None
    cache: dict[tuple[int, int], _Packed] = {}

    def packed(r: int) -> _Packed:
        key = (id(scen[r]), id(prm[r]))
        if key not in cache:
            cache.clear() if len(cache) > 64 else None
            cache[key] = _pack(twin, scen[r], ctrl, est, prm[r], settle_band)
        return cache[key]

    for lo in range(0, n, chunk):
        rows = range(lo, min(n, lo + chunk))
        pks = [packed(r) for r in rows]
        if trajectories:
            for r, pk in zip(rows, pks, strict=True):
                noise = _noise_for(pk, int(seed_arr[r]))
                traj, metrics[r] = _record(pk, int(seed_arr[r]), noise, pk.events, twin)
                traj.info.update(
                    fallen=traj.stopped_early, scenario=scen[r].name, controller=ctrl,
                    estimator=est, seed=int(seed_arr[r]), engine="compiled",
                )  # fmt: skip
                trajs.append(traj)  # type: ignore[union-attr]
            continue
        width = max(max(pk.per_sample * pk.n_total for pk in pks), 1)
        noise = np.zeros((len(pks), width))
        P = np.empty((len(pks), K.N_PARAMS))
        for i, (r, pk) in enumerate(zip(rows, pks, strict=True)):
            normals = _noise_for(pk, int(seed_arr[r]))
            noise[i, : normals.size] = normals
            P[i] = pk.P
        pp = np.stack([pk.pp for pk in pks])
        events = np.stack([pk.events for pk in pks])
        status = np.zeros(len(pks), dtype=np.int64)
        K.run_batch_metrics(pp, P, noise, events, metrics[lo : lo + len(pks)], status)
        for st in status:
            _raise_status(int(st))
    return BatchResult(metrics, seed_arr, trajs)


def trajectory_metrics(
    traj: ClosedLoopTrajectory, settle_band: float = DEFAULT_SETTLE_BAND
) -> Array:
    """The metrics :data:`METRIC_NAMES` of a trajectory (NumPy reference of the kernel's).

    Parameters
    ----------
    traj : ClosedLoopTrajectory
        A twin run (either engine).
    settle_band : float, default 1° in rad
        Band of ``settling_time``, rad.

    Returns
    -------
    ndarray, shape (len(METRIC_NAMES),)
    """
    t, th, u = traj.t, traj.x[:, 0], traj.u
    out = np.empty(K.N_METRICS)
    out[0] = 1.0 if traj.stopped_early else 0.0
    out[1] = t[-1]
    out[2:5] = traj.x[-1, :3]
    out[5] = np.max(np.abs(th))
    out[6] = math.sqrt(float(np.mean(th * th)))
    outside = np.flatnonzero(~(np.abs(th) <= settle_band))
    if traj.stopped_early or (outside.size and outside[-1] == len(th) - 1):
        out[7] = math.nan
    else:
        out[7] = t[outside[-1] + 1] if outside.size else t[0]
    out[8] = np.max(np.abs(u[:-1])) if len(u) > 1 else abs(u[0])
    out[9] = float(np.sum(u[:-1] ** 2 * np.diff(t)))
    out[10] = len(t)
    return out
