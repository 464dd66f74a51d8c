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
common random numbers also across mismatch fractions).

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

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from poise.plants.base import ParameterError
from poise.sim.study_result import METRIC_COLUMNS as _M
from poise.sim.study_result import StudyResult
from poise.sim.twin import DigitalTwin, Scenario, TwinConfig, recovery, tap

__all__ = [
    "DRAW_TAG",
    "MISMATCH_FACTORS",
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

#: Third entry of a draw's seed sequence ``[seed, i, DRAW_TAG]``.
DRAW_TAG = 0x57D1
#: The mismatch factors, in the order they are drawn (module docstring).
MISMATCH_FACTORS = (
    "body_mass", "body_inertia", "wheel_inertia", "motor_constant", "pivot_friction",
    "wheel_friction", "imu_d1", "imu_d2",
)  # fmt: skip
_DISTRIBUTIONS = ("uniform", "normal")


@dataclass(frozen=True)
class Mismatch:
    """How the true twin of a draw differs from the nominal one.

    Attributes
    ----------
    fraction : float
        Half-width of the relative spread (default 0.2: ±20 %), in [0, 0.9].
    distribution : {"uniform", "normal"}
        ``"uniform"`` (default): factors uniform in ``[1 − f, 1 + f]``; ``"normal"``: ``1 + f z/2``
        with ``z`` standard normal clipped to [−2, 2] (σ = f/2, the same bounds).
    factors : tuple of str
        Which of :data:`MISMATCH_FACTORS` vary (default all); the others stay 1.
    """

    fraction: float = 0.2
    distribution: str = "uniform"
    factors: tuple[str, ...] = MISMATCH_FACTORS

    def __post_init__(self) -> None:
        f = self.fraction
        if isinstance(f, bool) or not (isinstance(f, int | float) and 0.0 <= f <= 0.9):
            raise ParameterError(f"Mismatch.fraction must lie in [0, 0.9]; got {f!r}")
        if self.distribution not in _DISTRIBUTIONS:
            raise ParameterError(
                f"unknown distribution {self.distribution!r}; expected one of {_DISTRIBUTIONS}"
            )
        unknown = [x for x in self.factors if x not in MISMATCH_FACTORS]
        if unknown:
            raise ParameterError(
                f"unknown mismatch factor(s) {unknown}; expected some of {MISMATCH_FACTORS}"
            )


@dataclass(frozen=True)
class Success:
    """When a run counts as recovered (at the end of the run; module docstring).

    Attributes
    ----------
    theta_tol : float
        ``|θ|`` at the end, rad (default 1°).
    rate_tol : float
        ``|θ̇|`` at the end, rad/s (default 0.1).
    wheel_fraction : float
        The wheel speed stays below this fraction of the motor's speed limit (default 0.999).
    """

    theta_tol: float = math.radians(1.0)
    rate_tol: float = 0.1
    wheel_fraction: float = 0.999

    def of(self, metrics: Array, speed_limit: float) -> NDArray[np.bool_]:
        """Success of each run from :func:`~poise.sim.compiled.run_batch` metrics.

        Parameters
        ----------
        metrics : ndarray, shape (..., 11)
            Columns :data:`~poise.sim.compiled.METRIC_NAMES`.
        speed_limit : float
            The motor's speed limit, rad/s.

        Returns
        -------
        ndarray of bool, shape (...)
        """
        m = np.asarray(metrics)
        return (
            (m[..., _M["fallen"]] == 0.0)
            & (np.abs(m[..., _M["theta_final"]]) <= self.theta_tol)
            & (np.abs(m[..., _M["theta_dot_final"]]) <= self.rate_tol)
            & (np.abs(m[..., _M["wheel_speed_final"]]) < self.wheel_fraction * speed_limit)
        )


@dataclass(frozen=True)
class Arm:
    """One arm of a study: a nominal twin, its controller and its estimator.

    Attributes
    ----------
    label : str
        Shown in the tables (``"PID"``, ``"LQR"``, ``"delay 2"``).
    controller : str
        One of :data:`~poise.sim.twin_control.CONTROLLERS` (default ``"lqr"``).
    estimator : str
        One of :data:`~poise.sim.twin_control.ESTIMATORS` (default ``"kalman"``).
    config : tuple of (str, value) pairs
        :class:`~poise.sim.twin.TwinConfig` fields that differ from the defaults.
    """

    label: str
    controller: str = "lqr"
    estimator: str = "kalman"
    config: tuple[tuple[str, Any], ...] = ()

    def twin_config(self) -> TwinConfig:
        """The arm's :class:`~poise.sim.twin.TwinConfig` (checks the fields)."""
        return TwinConfig(**{**dict(self.config), "controller": self.controller,
                             "estimator": self.estimator})  # fmt: skip


@dataclass(frozen=True)
class StudySpec:
    """A study as data: arms × scenarios × draws (module docstring).

    Attributes
    ----------
    name : str
    arms : tuple of Arm
    scenarios : tuple of Scenario
    n_draws : int
        Draws (parameter sets and noise seeds), the same for every arm and scenario (>= 1).
    mismatch : Mismatch
    seed : int
        Study seed (>= 0).
    success : Success
    """

    name: str
    arms: tuple[Arm, ...]
    scenarios: tuple[Scenario, ...]
    n_draws: int
    mismatch: Mismatch = field(default_factory=Mismatch)
    seed: int = 0
    success: Success = field(default_factory=Success)

    def __post_init__(self) -> None:
        n = self.n_draws
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise ParameterError(f"n_draws must be an integer >= 1; got {n!r}")
        s = self.seed
        if isinstance(s, bool) or not isinstance(s, int | np.integer) or s < 0:
            raise ParameterError(f"seed must be an integer >= 0; got {s!r}")
        if not self.arms or not self.scenarios:
            raise ParameterError("a study needs at least one arm and one scenario")
        labels = [a.label for a in self.arms]
        if len(set(labels)) != len(labels):
            raise ParameterError(f"arm labels must be unique; got {labels}")
        for a in self.arms:
            a.twin_config()  # unknown controller / estimator / field → ParameterError
        for sc in self.scenarios:
            if not isinstance(sc, Scenario):
                raise ParameterError(f"scenarios must be Scenario; got {type(sc).__name__}")


# ---------------------------------------------------------------- draws


def draw_factors(
    mismatch: Mismatch, seed: int, indices: Sequence[int] | NDArray[np.integer]
) -> tuple[Array, NDArray[np.int64]]:
    """The mismatch factors and sensor seeds of draws ``indices`` (module docstring).

    Parameters
    ----------
    mismatch : Mismatch
    seed : int
        Study seed (>= 0).
    indices : sequence of int, shape (N,)
        Draw numbers (>= 0).

    Returns
    -------
    factors : ndarray, shape (N, len(MISMATCH_FACTORS))
        Multipliers of the nominal values (1 for the factors that do not vary).
    sensor_seeds : ndarray of int, shape (N,)
        Sensor-noise seeds, in [0, 2³¹).
    """
    idx = np.asarray(indices, dtype=np.int64).reshape(-1)
    varied = np.array([f in mismatch.factors for f in MISMATCH_FACTORS])
    out = np.ones((idx.size, len(MISMATCH_FACTORS)))
    seeds = np.empty(idx.size, dtype=np.int64)
    for r, i in enumerate(idx):
        rng = np.random.default_rng([int(seed), int(i), DRAW_TAG])
        seeds[r] = rng.integers(0, 2**31)
        if mismatch.distribution == "uniform":
            u = rng.uniform(-1.0, 1.0, len(MISMATCH_FACTORS))
        else:
            u = 0.5 * np.clip(rng.standard_normal(len(MISMATCH_FACTORS)), -2.0, 2.0)
        out[r] = np.where(varied, 1.0 + mismatch.fraction * u, 1.0)
    return out, seeds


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


# ---------------------------------------------------------------- the studies

#: Default scenarios of :func:`pid_vs_lqr`: recovery from 4° (the physical limit of the
#: nominal thesis twin is 5.57°) and a 2 mN·m·s tap on the upright body (4 s each).
PID_VS_LQR_TILT_DEG = 4.0
PID_VS_LQR_TAP = 2e-3


def pid_vs_lqr_spec(
    n_seeds: int = 10_000,
    *,
    mismatch: float | Mismatch = 0.2,
    seed: int = 0,
    tilt_deg: float = PID_VS_LQR_TILT_DEG,
    tap_impulse: float = PID_VS_LQR_TAP,
    duration: float = 4.0,
    estimator: str = "kalman",
) -> StudySpec:
    """The PID-against-LQR study as data (see :func:`pid_vs_lqr`)."""
    mm = mismatch if isinstance(mismatch, Mismatch) else Mismatch(float(mismatch))
    return StudySpec(
        "pid-vs-lqr",
        (Arm("PID", "pid", estimator), Arm("LQR", "lqr", estimator)),
        (recovery(tilt_deg, duration), tap(tap_impulse, duration=duration)),
        int(n_seeds), mm, int(seed),
    )  # fmt: skip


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


def estimators_spec(
    n_seeds: int = 1000,
    *,
    mismatch: float | Mismatch = 0.2,
    seed: int = 0,
    controller: str = "lqr",
    estimators: Sequence[str] = ("kalman", "complementary", "adaptive", "truth"),
    tilt_deg: float = PID_VS_LQR_TILT_DEG,
    tap_impulse: float = PID_VS_LQR_TAP,
    duration: float = 4.0,
) -> StudySpec:
    """The estimator study as data (see :func:`estimator_study`)."""
    mm = mismatch if isinstance(mismatch, Mismatch) else Mismatch(float(mismatch))
    return StudySpec(
        "estimators", tuple(Arm(e, controller, e) for e in estimators),
        (recovery(tilt_deg, duration), tap(tap_impulse, duration=duration)),
        int(n_seeds), mm, int(seed),
    )  # fmt: skip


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
