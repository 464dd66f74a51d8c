r"""Monte Carlo studies of the digital twin: PID against LQR, capture region, estimators.

A study is data (:class:`StudySpec`): the **arms** compared (:class:`Arm`: controller,
estimator and :class:`~poise.sim.twin.TwinConfig` overrides — the nominal twin the controller
and estimator are designed for), the **scenarios**, the number of **draws** and the
**mismatch** (:class:`Mismatch`) between that nominal twin and the true one each draw runs on.

Draw ``i`` of a study with seed ``s`` is made from its own generator
``numpy.random.default_rng([s, i, DRAW_TAG])``: first the sensor-noise seed of the run (an
integer, for :func:`~poise.sim.compiled.run_compiled`), then one uniform ``u_j`` in [−1, 1] per
factor of :data:`MISMATCH_FACTORS` (for the ``"normal"`` distribution, a standard normal
clipped to [−2, 2] and halved), the factor being ``1 + fraction · u_j``. So a draw depends
only on ``(s, i)``: results do not depend on the chunking, the number of workers or whether
Dask runs them, and every arm and scenario runs on the *same* draws (a paired comparison;
common random numbers also across mismatch fractions). The study as data (the classes above,
:func:`draw_factors` and the named studies' specs) is in :mod:`poise.sim.study_specs`,
re-exported here; this module runs it.

What the factors scale (the true plant, :class:`~poise.sim.compiled.RunParams`):

===============  ==========================================================================
body_mass        ``m_b`` and, the body keeping its shape, ``I_b`` with it (so the gravity
                 torque ``M`` and the pivot inertia move together)
body_inertia     ``I_b`` further (clipped at the parallel-axis bound ``m_b l_b²``)
wheel_inertia    ``I_w``
motor_constant   ``K_t`` and ``K_e`` (the same constant in SI)
pivot_friction   ``c_b`` and ``F_b``
wheel_friction   ``c_w`` and ``F_w``
imu_d1, imu_d2   the true IMU arms ``d1``, ``d2`` (the estimator keeps the nominal μ)
===============  ==========================================================================

A run **succeeds** (:class:`Success`) when the body has not fallen and at the end
``|θ| ≤ 1°``, ``|θ̇| ≤ 0.1 rad/s`` and the wheel is below 0.999 of its speed limit (the
criterion of :func:`poise.sim.comparison.capture_angle`).

Runs go in chunks of draws (one ``(arm, scenario, chunk)`` per task) through
:func:`~poise.sim.compiled.run_batch`, in this process (``client=None``) or on a
``distributed.Client``. :class:`StudyResult` aggregates them: per arm and scenario the success
rate with its Wilson 95 % interval, mean/std/percentiles of the settling time (successful runs),
peak voltage, ``∫u² dt`` and peak tilt, and the worst run (its draw, sensor seed and factors, so
:meth:`StudyResult.rerun` replays it with ``run_compiled``); paired comparisons between arms
(McNemar on the successes, Wilcoxon on settling time and voltage) give :attr:`StudyResult.verdict`.

Measured: ``poise study pid-vs-lqr --seeds 10000`` (or ``python benchmarks/study_pid_vs_lqr.py``)
— 10 000 draws × 2 controllers × 2 scenarios = 40 000 runs of 4 s (+1 s hold) — took 98 s
(benchmark) to 146 s (the command, 157 s with the cluster start and the figures) on a 2-worker
LocalCluster, 2 cores shared with other jobs (~270-410 runs/s; about 80 % of a run's cost is
packing its true twin, 1.6 ms, the compiled kernel the rest). With ±20 %
uniform mismatch both controllers recover from 4° in 99.1 % of the draws and from a
2 mN·m·s tap in 96.3 % (McNemar p = 1: no difference); where both recover, LQR settles
faster (by 0.28 s and 0.35 s) and PID needs less peak voltage (by 3.6 V and 2.0 V), both
with Wilcoxon p < 1e-300.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from poise.plants.base import ParameterError
from poise.sim.study_result import METRIC_COLUMNS as _M
from poise.sim.study_result import StudyResult
from poise.sim.study_specs import (
    DRAW_TAG,
    MISMATCH_FACTORS,
    PID_VS_LQR_TAP,
    PID_VS_LQR_TILT_DEG,
    Arm,
    Mismatch,
    StudySpec,
    Success,
    draw_factors,
    estimators_spec,
    pid_vs_lqr_spec,
)
from poise.sim.twin import DigitalTwin

__all__ = [
    "DRAW_TAG",
    "MISMATCH_FACTORS",
    "PID_VS_LQR_TILT_DEG",
    "PID_VS_LQR_TAP",
    "Mismatch",
    "Success",
    "Arm",
    "StudySpec",
    "StudyResult",
    "draw_factors",
    "run_params",
    "run_study",
    "pid_vs_lqr_spec",
    "pid_vs_lqr",
    "estimators_spec",
    "estimator_study",
]

Array = NDArray[np.float64]
Progress = Callable[[int, int], None]


def run_params(twin: DigitalTwin, factors: Sequence[float] | Array) -> Any:
    """The :class:`~poise.sim.compiled.RunParams` (true plant and IMU arms) of one draw.

    Parameters
    ----------
    twin : DigitalTwin
        The nominal twin.
    factors : sequence of float, shape (len(MISMATCH_FACTORS),)
        Multipliers, as :func:`draw_factors` gives them.

    Returns
    -------
    RunParams
    """
    from poise.sim._loop_pack import RunParams

    f = dict(zip(MISMATCH_FACTORS, np.asarray(factors, dtype=float).tolist(), strict=True))
    p = twin.preset.params
    m_b = p.body_mass * f["body_mass"]
    i_b = max(p.body_inertia * f["body_mass"] * f["body_inertia"], m_b * p.body_com_distance**2)
    motor = p.motor
    ke = motor.back_emf_constant
    motor = replace(motor, torque_constant=motor.torque_constant * f["motor_constant"],
                    back_emf_constant=None if ke is None else ke * f["motor_constant"])  # fmt: skip
    plant = replace(
        p, body_mass=m_b, body_inertia=i_b, wheel_inertia=p.wheel_inertia * f["wheel_inertia"],
        motor=motor, pivot_viscous=p.pivot_viscous * f["pivot_friction"],
        pivot_coulomb=p.pivot_coulomb * f["pivot_friction"],
        wheel_viscous=p.wheel_viscous * f["wheel_friction"],
        wheel_coulomb=p.wheel_coulomb * f["wheel_friction"],
    )  # fmt: skip
    d1, d2 = twin.sensor_spec.d1, twin.sensor_spec.d2
    return RunParams(plant=plant, imu_arms=(d1 * f["imu_d1"], d2 * f["imu_d2"]))


# ---------------------------------------------------------------- running

_TWINS: dict[tuple[tuple[str, Any], ...], DigitalTwin] = {}


def _twin(arm: Arm) -> DigitalTwin:
    key = tuple(sorted(arm.config))
    if key not in _TWINS:
        _TWINS[key] = DigitalTwin(arm.twin_config())
    return _TWINS[key]


def _run_chunk(spec: StudySpec, a: int, s: int, lo: int, hi: int) -> Array:
    """Metrics of draws ``lo..hi-1`` of arm ``a`` on scenario ``s``, shape (hi − lo, 11)."""
    from poise.sim.compiled import run_batch

    try:  # on a Dask worker: one numba thread per worker thread (no oversubscription)
        from distributed import get_worker

        get_worker()
        import numba

        numba.set_num_threads(1)
    except (ImportError, ValueError):
        pass
    arm = spec.arms[a]
    twin = _twin(arm)
    factors, seeds = draw_factors(spec.mismatch, spec.seed, np.arange(lo, hi))
    nominal = spec.mismatch.fraction == 0.0 or not spec.mismatch.factors
    params = None if nominal else [run_params(twin, f) for f in factors]
    res = run_batch(twin, spec.scenarios[s], seeds, params=params, controller=arm.controller,
                    estimator=arm.estimator, chunk=max(1, hi - lo))  # fmt: skip
    return res.metrics


def _tasks(spec: StudySpec, chunk: int) -> list[tuple[int, int, int, int]]:
    n = spec.n_draws
    return [(a, s, lo, min(n, lo + chunk)) for a in range(len(spec.arms))
            for s in range(len(spec.scenarios)) for lo in range(0, n, chunk)]  # fmt: skip


def run_study(
    spec: StudySpec,
    *,
    client: Any = None,
    progress: Progress | None = None,
    chunk: int = 250,
) -> StudyResult:
    """Run every (arm, scenario, draw) of ``spec`` and collect the metrics.

    Parameters
    ----------
    spec : StudySpec
    client : distributed.Client, optional
        Run the chunks on its workers (they must import poise); None: in this process.
    progress : callable(done, total), optional
        Called after each chunk with the runs done and the total.
    chunk : int, default 250
        Draws per task (>= 1). The results do not depend on it.

    Returns
    -------
    StudyResult

    Raises
    ------
    ParameterError
        For a bad ``chunk``, or what :func:`~poise.sim.compiled.run_batch` raises.
    """
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise ParameterError(f"chunk must be an integer >= 1; got {chunk!r}")
    t0 = time.perf_counter()
    tasks = _tasks(spec, chunk)
    n = spec.n_draws
    metrics = np.empty((len(spec.arms), len(spec.scenarios), n, len(_M)))
    total, done = len(spec.arms) * len(spec.scenarios) * n, 0
    if client is None:
        for a, s, lo, hi in tasks:
            metrics[a, s, lo:hi] = _run_chunk(spec, a, s, lo, hi)
            done += hi - lo
            if progress is not None:
                progress(done, total)
    else:
        from distributed import as_completed

        spec_f = client.scatter(spec, broadcast=True) if len(tasks) > 1 else spec
        futs = {client.submit(_run_chunk, spec_f, *t, pure=False): t for t in tasks}
        for fut in as_completed(futs):
            a, s, lo, hi = futs[fut]
            metrics[a, s, lo:hi] = fut.result()
            done += hi - lo
            if progress is not None:
                progress(done, total)
    factors, seeds = draw_factors(spec.mismatch, spec.seed, np.arange(n))
    return StudyResult(spec, metrics, factors, seeds, wall_time=time.perf_counter() - t0)


def pid_vs_lqr(
    n_seeds: int = 10_000,
    *,
    mismatch: float | Mismatch = 0.2,
    seed: int = 0,
    tilt_deg: float = PID_VS_LQR_TILT_DEG,
    tap_impulse: float = PID_VS_LQR_TAP,
    duration: float = 4.0,
    estimator: str = "kalman",
    client: Any = None,
    progress: Progress | None = None,
    chunk: int = 250,
) -> StudyResult:
    """Monte Carlo of the cascaded PID against LQR on the thesis twin with model mismatch.

    Both controllers run on the same ``n_seeds`` draws (true plant, IMU arms, sensor noise;
    :class:`Mismatch`) of a recovery from ``tilt_deg`` and of a tap of ``tap_impulse``.

    Parameters
    ----------
    n_seeds : int, default 10 000
        Draws (>= 1).
    mismatch : float or Mismatch, default 0.2
        ±fraction, uniform, on every factor of :data:`MISMATCH_FACTORS`; or a Mismatch.
    seed : int, default 0
        Study seed.
    tilt_deg : float, default 4
        Initial tilt of the recovery scenario, degrees.
    tap_impulse : float, default 2e-3
        Tap on the upright body, N·m·s.
    duration : float, default 4
        Simulated time of each run, s.
    estimator : str, default "kalman"
        Estimator of both arms.
    client : distributed.Client, optional
        Dask client; None runs in this process.
    progress : callable(done, total), optional
        Called after each chunk.
    chunk : int, default 250
        Draws per task.

    Returns
    -------
    StudyResult
        Arms ``"PID"`` and ``"LQR"``; :attr:`~StudyResult.verdict` compares them.
    """
    spec = pid_vs_lqr_spec(
        n_seeds, mismatch=mismatch, seed=seed, tilt_deg=tilt_deg, tap_impulse=tap_impulse,
        duration=duration, estimator=estimator,
    )  # fmt: skip
    return run_study(spec, client=client, progress=progress, chunk=chunk)


def estimator_study(
    n_seeds: int = 1000,
    *,
    mismatch: float | Mismatch = 0.2,
    seed: int = 0,
    controller: str = "lqr",
    estimators: Sequence[str] = ("kalman", "complementary", "adaptive", "truth"),
    tilt_deg: float = PID_VS_LQR_TILT_DEG,
    tap_impulse: float = PID_VS_LQR_TAP,
    duration: float = 4.0,
    client: Any = None,
    progress: Progress | None = None,
    chunk: int = 250,
) -> StudyResult:
    """Each estimator in the loop of ``controller``, on the same draws (as :func:`pid_vs_lqr`).

    Parameters
    ----------
    n_seeds : int, default 1000
    mismatch, seed, tilt_deg, tap_impulse, duration, client, progress, chunk
        As :func:`pid_vs_lqr`.
    controller : str, default "lqr"
    estimators : sequence of str, default all four
        The arms, labelled by the estimator's name (``"truth"``: the true state, the bound).

    Returns
    -------
    StudyResult
    """
    spec = estimators_spec(n_seeds, mismatch=mismatch, seed=seed, controller=controller,
                           estimators=estimators, tilt_deg=tilt_deg, tap_impulse=tap_impulse,
                           duration=duration)  # fmt: skip
    return run_study(spec, client=client, progress=progress, chunk=chunk)
