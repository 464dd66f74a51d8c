r"""The digital twin's closed loop compiled: one run, or a batch of seeds and parameter sets.

:func:`run_compiled` gives the same :class:`~poise.sim.closed_loop.ClosedLoopTrajectory` as
:meth:`DigitalTwin.run(..., engine="object") <poise.sim.twin.DigitalTwin.run>` — the object
loop :func:`~poise.sim.closed_loop.simulate_closed_loop` with
:class:`~poise.sim.twin_sensors.TwinSensors`, :class:`~poise.sim.twin_control.TwinEstimator`
and the twin's controllers — from the numba kernels of :mod:`poise.sim._loop_kernels`, some
500 times faster (``benchmarks/bench_loop.py``: about 9000× real time at 100 Hz and 1000× at
1 kHz IMUs and control with the twin's 4 RK4 substeps per sample, where the plant's libm
``tanh`` and ``sin``, 17 of each per sample, take about half of the time). Both consume the
same random stream: the sensors' generator ``numpy.random.default_rng([seed, 0x7717])``
draws the encoder phase (a uniform, when the encoder quantises) and then, per sample, the
standard normals of each triad (``normal(size=(1, 3))`` for the white noise, another for the
motion noise when the triad has it). A Generator gives the same numbers whether drawn one
call at a time or in one call of the total size, so this module draws them all at once
(:func:`draw_sensor_noise`, through :mod:`poise.sim._loop_noise`: NumPy's ziggurat on the raw
PCG64 words, the same values twice as fast as ``standard_normal``) and the kernel consumes
them in the object loop's order. The tests check that both loops give the same trajectory to
1e-9 for every estimator × controller, with noise, delays, PWM, encoder, taps and a fall (in
practice bit for bit).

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
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numba
import numpy as np
from numpy.typing import NDArray

from poise.control.errors import ControllerConfigError
from poise.errors import DegenerateInputError
from poise.plants.base import ParameterError
from poise.sim import _loop_kernels as K
from poise.sim import _loop_parts as L
from poise.sim._loop_pack import (
    DEFAULT_SETTLE_BAND,
    NOISE_SEED_TAG,
    NotCompiledError,
    RunParams,
    _fill_noise,
    _kinds,
    _noise_for,
    _pack,
    _Packed,
    _patch,
    compiled_coverage,
    draw_sensor_noise,
)
from poise.sim.closed_loop import ClosedLoopTrajectory
from poise.sim.twin import DigitalTwin, Scenario

__all__ = [
    "METRIC_NAMES",
    "DEFAULT_SETTLE_BAND",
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

#: Per-run metrics of :func:`run_batch` and :func:`trajectory_metrics`, over the control
#: ticks ``(t_k, x_k, u_k)`` of the trajectory: ``fallen`` (1.0 when the fall stop ended the
#: run), ``t_end`` (s, last tick), ``theta_final``/``theta_dot_final``/``wheel_speed_final``
#: (the last tick's state, rad, rad/s, rad/s), ``max_abs_theta`` (rad), ``rms_theta`` (rad),
#: ``settling_time`` (s: the first tick after which ``|θ| ≤ settle_band`` for good; NaN if the
#: run ends outside the band or fell), ``max_abs_u`` ([u]: over the inputs applied),
#: ``u_energy`` (∫u² dt over the ticks, zero-order hold, [u]²·s) and ``n_ticks``.
METRIC_NAMES = L.METRIC_NAMES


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


def _raise_status(status: int) -> None:
    if status == L.STATUS_PID_NONFINITE:
        raise ControllerConfigError("PID.step needs finite inputs; the estimate is not finite")
    if status == L.STATUS_LQR_NONFINITE:
        raise ControllerConfigError("measurement holds NaN or Inf")
    if status == L.STATUS_ZERO_GRAVITY:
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
    metrics = np.empty(L.N_METRICS)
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


def run_compiled(
    twin: DigitalTwin,
    scenario: Scenario,
    seed: int = 0,
    *,
    controller: str | None = None,
    estimator: str | None = None,
    params: RunParams | None = None,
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
    params : RunParams, optional
        The true twin (plant, IMU arms) when it differs from the nominal one, as in
        :func:`run_batch` (default None: nominal); the same run as that draw of a batch.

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
    pk = _pack(twin, scenario, ctrl, est, params)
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
    metrics = np.empty((n, L.N_METRICS))
    trajs: list[ClosedLoopTrajectory] | None = [] if trajectories else None
    nominal: dict[int, _Packed] = {}  # the nominal twin packed once per scenario, then patched

    def packed(r: int) -> _Packed:
        key = id(scen[r])
        if key not in nominal:
            nominal.clear() if len(nominal) > 64 else None
            nominal[key] = _pack(twin, scen[r], ctrl, est, None, settle_band)
        base = nominal[key]
        return base if prm[r] is None else _patch(base, scen[r], prm[r])  # type: ignore[arg-type]

    pool = ThreadPoolExecutor(max(1, numba.get_num_threads()))  # numpy draws without the GIL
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
        P = np.empty((len(pks), L.N_PARAMS))
        jobs = [
            (pk, int(seed_arr[r]), noise[i])
            for i, (r, pk) in enumerate(zip(rows, pks, strict=True))
        ]
        phases = list(pool.map(_fill_noise, jobs))
        for i, pk in enumerate(pks):
            P[i] = pk.P
            P[i, L._PHASE] = phases[i]
        pp = np.stack([pk.pp for pk in pks])
        events = np.stack([pk.events for pk in pks])
        status = np.zeros(len(pks), dtype=np.int64)
        K.run_batch_metrics(pp, P, noise, events, metrics[lo : lo + len(pks)], status)
        for st in status:
            _raise_status(int(st))
    pool.shutdown()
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
    out = np.empty(L.N_METRICS)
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
