"""Monte Carlo studies as data: arms, mismatch, success criterion, draws, the named studies.

What :mod:`poise.sim.studies` runs: a :class:`StudySpec` (its :class:`Arm` s, scenarios,
number of draws, :class:`Mismatch` and :class:`Success` criterion), the draws of a study
(:func:`draw_factors`) and the specs of the named studies (:func:`pid_vs_lqr_spec`,
:func:`estimators_spec`). The module docstring of :mod:`poise.sim.studies` describes the draws,
the mismatch factors and the success criterion.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from poise.plants.base import ParameterError
from poise.sim.study_result import METRIC_COLUMNS as _M
from poise.sim.twin import Scenario, TwinConfig, recovery, tap

__all__ = [
    "DRAW_TAG",
    "MISMATCH_FACTORS",
    "PID_VS_LQR_TILT_DEG",
    "PID_VS_LQR_TAP",
    "Mismatch",
    "Success",
    "Arm",
    "StudySpec",
    "draw_factors",
    "pid_vs_lqr_spec",
    "estimators_spec",
]

Array = NDArray[np.float64]

#: Third entry of a draw's seed sequence ``[seed, i, DRAW_TAG]``.
DRAW_TAG = 0x57D1
#: The mismatch factors, in the order they are drawn (:mod:`poise.sim.studies`).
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
    """When a run counts as recovered (at the end of the run; :mod:`poise.sim.studies`).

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
    """A study as data: arms × scenarios × draws (:mod:`poise.sim.studies`).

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
    """The mismatch factors and sensor seeds of draws ``indices`` (:mod:`poise.sim.studies`).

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


# ---------------------------------------------------------------- the studies

#: Default scenarios of :func:`~poise.sim.studies.pid_vs_lqr`: recovery from 4° (the physical
#: limit of the nominal thesis twin is 5.57°) and a 2 mN·m·s tap on the upright body (4 s each).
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
    """The PID-against-LQR study as data (run by :func:`~poise.sim.studies.pid_vs_lqr`).

    Two arms, ``"PID"`` (the cascaded PID) and ``"LQR"``, both with ``estimator``, on the nominal
    thesis twin; two scenarios, a recovery from ``tilt_deg`` and a tap of ``tap_impulse``.

    Parameters
    ----------
    n_seeds : int, default 10 000
        Draws (parameter sets and sensor-noise seeds), the same for both arms and scenarios
        (>= 1).
    mismatch : float or Mismatch, default 0.2
        Relative half-width of the model mismatch, uniform on every factor of
        :data:`MISMATCH_FACTORS` (in [0, 0.9]; 0: the nominal twin); or a :class:`Mismatch`.
    seed : int, default 0
        Study seed (>= 0); draw ``i`` depends only on ``(seed, i)``.
    tilt_deg : float, default 4
        Initial tilt of the recovery scenario, degrees (:data:`PID_VS_LQR_TILT_DEG`).
    tap_impulse : float, default 2e-3
        Torque impulse of the tap on the upright body 0.5 s after the release, N·m·s
        (:data:`PID_VS_LQR_TAP`).
    duration : float, default 4
        Simulated time of each run after the release, s (> 0; the 1 s hold precedes it).
    estimator : str, default "kalman"
        Estimator of both arms, one of :data:`~poise.sim.twin_control.ESTIMATORS`.

    Returns
    -------
    StudySpec
        Named ``"pid-vs-lqr"``.

    Raises
    ------
    ParameterError
        For a value :class:`Mismatch`, :class:`StudySpec` or the scenarios reject.
    """
    mm = mismatch if isinstance(mismatch, Mismatch) else Mismatch(float(mismatch))
    return StudySpec(
        "pid-vs-lqr",
        (Arm("PID", "pid", estimator), Arm("LQR", "lqr", estimator)),
        (recovery(tilt_deg, duration), tap(tap_impulse, duration=duration)),
        int(n_seeds), mm, int(seed),
    )  # fmt: skip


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
    """The estimator study as data (run by :func:`~poise.sim.studies.estimator_study`).

    One arm per estimator, labelled by its name, all with ``controller``, on the nominal thesis
    twin; the scenarios of :func:`pid_vs_lqr_spec`.

    Parameters
    ----------
    n_seeds : int, default 1000
        Draws (parameter sets and sensor-noise seeds), the same for every arm and scenario
        (>= 1).
    mismatch : float or Mismatch, default 0.2
        Relative half-width of the model mismatch, uniform on every factor of
        :data:`MISMATCH_FACTORS` (in [0, 0.9]; 0: the nominal twin); or a :class:`Mismatch`.
    seed : int, default 0
        Study seed (>= 0); draw ``i`` depends only on ``(seed, i)``.
    controller : str, default "lqr"
        Controller of every arm, one of :data:`~poise.sim.twin_control.CONTROLLERS`.
    estimators : sequence of str, default all four
        The arms: estimators of :data:`~poise.sim.twin_control.ESTIMATORS` (unique;
        ``"truth"``: the true state, the bound).
    tilt_deg : float, default 4
        Initial tilt of the recovery scenario, degrees (:data:`PID_VS_LQR_TILT_DEG`).
    tap_impulse : float, default 2e-3
        Torque impulse of the tap on the upright body 0.5 s after the release, N·m·s
        (:data:`PID_VS_LQR_TAP`).
    duration : float, default 4
        Simulated time of each run after the release, s (> 0; the 1 s hold precedes it).

    Returns
    -------
    StudySpec
        Named ``"estimators"``.

    Raises
    ------
    ParameterError
        For a value :class:`Mismatch`, :class:`StudySpec` or the scenarios reject (an unknown
        controller or estimator, a repeated estimator).
    """
    mm = mismatch if isinstance(mismatch, Mismatch) else Mismatch(float(mismatch))
    return StudySpec(
        "estimators", tuple(Arm(e, controller, e) for e in estimators),
        (recovery(tilt_deg, duration), tap(tap_impulse, duration=duration)),
        int(n_seeds), mm, int(seed),
    )  # fmt: skip
