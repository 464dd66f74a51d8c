"""A synthetic disturbance suite with exact truth, scored like BROAD.

Seeded generators build IMU trials (gyr rad/s, acc m/s², mag µT, true orientation body → ENU,
a ``movement`` mask) on the IMU simulator, one per category of :data:`CATEGORIES`:

``attached_magnet``
    A magnet on the board (dipole 2–10 mA·m² at 1–5 cm: a body-fixed hard-iron offset of tens
    to hundreds of µT, with a few % of soft iron), present in the middle 30–75 % of the trial
    while the sensor turns about random axes at 100 Hz.
``room_magnet``
    A 0.5–2 A·m² magnet fixed in the room; the sensor passes it at 5–50 cm, resting 5–10 s far
    from it between passes (100 Hz).
``office_field``
    The Earth's field plus a 2–6 µT/m gradient and two far (2–3 m) dipoles while the sensor
    moves within a 1 m cube (100 Hz).
``tapping``
    Finger taps of 3–8 ms and 2–10 g (about −z), with a small gyro shock transient, 285.7 Hz.
``vibration``
    A 150–250 Hz vibration motor in bursts (2–6 m/s², 1–6 °/s), point-sampled at 100 Hz.
``fast_rotation``
    Turns peaking at 600–1500 °/s, gyro scale errors 0.5–1 % and ≈ 0.3° misalignment, 285.7 Hz.
``rest``
    Turns with rests of 5–10 s between them (gyro bias observable at rest), 100 Hz.
``pendulum``
    A damped pendulum, IMU 0.3–1 m from the pivot, released from 30–70°, 200 Hz.
``pendulum_stale``
    The same swing (same seed) logged with sample-and-hold: gyro held 20 ms, acc 40 ms.

Every trial starts with a rest (5 s in a full trial: filters converge there; it is not scored)
and the Earth's field has 49 µT, 66° dip and no declination (magnetic north is the truth's
north). The gyro reports the rate over the interval that ends at each sample (the step that
turns the true orientation at the previous sample into this one), which is how every estimator
applies it; the accelerometer and magnetometer sample at the instant. Sensor errors come from
:func:`poise.sensors.presets.consumer_mems_imu` (noise densities, bias instability, rate random
walk, quantisation, range) with residual constant biases drawn per trial
(``variant="consumer"``), or only white Gaussian noise with the same densities plus the constant
gyro bias (``variant="matched"``, for NEES tests); the densities, per-sample σ and biases used
are in each trial's ``meta["sensor"]``. The physics is in :mod:`poise.sensors.disturbances`.

Scoring is BROAD's (:func:`poise.fusion.metrics.broad_rmse` over the movement samples). A 6-D
estimate has no absolute heading, so before scoring it is turned about the vertical by the
circular mean of its heading error over the movement samples (heading RMSE then measures the
drift). :func:`run_synthetic` returns a :class:`SyntheticResult` (a
:class:`~poise.fusion.bench.BenchResult` with the per-category means over the seeds).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from poise.fusion import _synthetic_trials as gen
from poise.fusion._synthetic_score import (
    SyntheticResult,
    align_heading,
    default_estimators,
    score_trial,
)
from poise.fusion.bench import BenchResult, TrialScore
from poise.fusion.estimators import Estimator
from poise.io.broad import BroadTrial

__all__ = [
    "CATEGORIES",
    "NOISE_VARIANTS",
    "SyntheticTrial",
    "SyntheticResult",
    "make_trial",
    "build_suite",
    "align_heading",
    "score_trial",
    "default_estimators",
    "run_synthetic",
]

Array = NDArray[np.float64]

#: The trial categories, in table order.
CATEGORIES = (
    "attached_magnet",
    "room_magnet",
    "office_field",
    "tapping",
    "vibration",
    "fast_rotation",
    "rest",
    "pendulum",
    "pendulum_stale",
)
#: Sensor-error variants: the consumer MEMS model, or white noise matched to a filter's model.
NOISE_VARIANTS = ("consumer", "matched")


def _generator(category: str) -> Callable[[np.random.Generator, str, float], gen.Raw]:
    if category == "pendulum":
        return lambda rng, v, d: gen.pendulum(rng, v, d, stale=False)
    if category == "pendulum_stale":
        return lambda rng, v, d: gen.pendulum(rng, v, d, stale=True)
    return getattr(gen, category)


@dataclass(frozen=True)
class SyntheticTrial(BroadTrial):
    """A synthetic trial: a :class:`~poise.io.broad.BroadTrial` with exact truth and metadata.

    Attributes
    ----------
    category : str
        One of :data:`CATEGORIES`.
    seed : int
        Seed it was built from.
    variant : str
        One of :data:`NOISE_VARIANTS`.
    meta : dict
        Disturbance parameters (SI units, named with their unit), the sensor model
        (``meta["sensor"]``: noise densities in unit/√Hz, per-sample σ, biases) and a boolean
        ``meta["disturbed"]`` mask, shape (N,), of the samples where the disturbance acts.

    Notes
    -----
    The inherited fields: ``name`` (``"<category>-s<seed>"``), ``gyr`` (rad/s), ``acc``
    (m/s²), ``mag`` (µT), ``quat_ref`` (exact truth, body → ENU), ``movement``, ``rate_hz``
    and ``pos_ref`` (sensor position in m, Earth frame).
    """

    category: str = ""
    seed: int = 0
    variant: str = "consumer"
    meta: dict[str, Any] = field(default_factory=dict)


def _check_category(category: str) -> None:
    if category not in CATEGORIES:
        raise ValueError(f"unknown category {category!r}; known: {', '.join(CATEGORIES)}")


def make_trial(
    category: str, seed: int = 0, *, duration_s: float = 60.0, variant: str = "consumer"
) -> SyntheticTrial:
    """Build one trial of ``category`` (same arguments → same trial).

    Parameters
    ----------
    category : str
        One of :data:`CATEGORIES`.
    seed : int, default 0
        Seed (≥ 0); ``pendulum`` and ``pendulum_stale`` of one seed share the swing and noise.
    duration_s : float, default 60
        Approximate length in s (≥ 4; the last segment may overrun by a few s). Below 40 s
        the rests shrink in proportion (a quick suite).
    variant : str, default "consumer"
        One of :data:`NOISE_VARIANTS`.

    Returns
    -------
    SyntheticTrial

    Raises
    ------
    ValueError
        Unknown category or variant, a negative seed, a duration below 4 s or not finite.
    """
    _check_category(category)
    if variant not in NOISE_VARIANTS:
        raise ValueError(f"unknown noise variant {variant!r}; known: {', '.join(NOISE_VARIANTS)}")
    if int(seed) != seed or seed < 0:
        raise ValueError(f"seed must be an integer ≥ 0; got {seed!r}")
    if not (math.isfinite(duration_s) and duration_s >= 4.0):
        raise ValueError(f"duration_s must be a finite number ≥ 4 s; got {duration_s}")
    base = "pendulum" if category == "pendulum_stale" else category
    rng = np.random.default_rng([int(seed), CATEGORIES.index(base)])
    raw = _generator(category)(rng, variant, float(duration_s))
    return SyntheticTrial(
        name=f"{category}-s{seed}",
        gyr=np.ascontiguousarray(raw.gyr),
        acc=np.ascontiguousarray(raw.acc),
        mag=np.ascontiguousarray(raw.mag),
        quat_ref=np.ascontiguousarray(raw.q),
        movement=raw.movement,
        rate_hz=raw.rate_hz,
        pos_ref=raw.pos,
        category=category,
        seed=int(seed),
        variant=variant,
        meta=raw.meta,
    )


def _categories(categories: Sequence[str] | None) -> list[str]:
    cats = list(CATEGORIES) if categories is None else list(categories)
    for c in cats:
        _check_category(c)
    if not cats:
        raise ValueError("no categories chosen")
    return cats


def build_suite(
    seed: int = 0,
    *,
    categories: Sequence[str] | None = None,
    duration_s: float = 60.0,
    variant: str = "consumer",
) -> list[SyntheticTrial]:
    """All trials for one seed, one per category.

    Parameters
    ----------
    seed : int, default 0
        Seed of every trial.
    categories : sequence of str, optional
        Subset of :data:`CATEGORIES` (default all, in that order).
    duration_s : float, default 60
        Approximate length of each trial in s (see :func:`make_trial`).
    variant : str, default "consumer"
        One of :data:`NOISE_VARIANTS`.

    Returns
    -------
    list of SyntheticTrial
    """
    return [
        make_trial(c, seed, duration_s=duration_s, variant=variant) for c in _categories(categories)
    ]


def run_synthetic(
    estimators: Sequence[Estimator],
    *,
    seeds: Sequence[int] = (0, 1, 2),
    categories: Sequence[str] | None = None,
    duration_s: float = 60.0,
    variant: str = "consumer",
    progress: Callable[[int, int, str], None] | None = None,
    on_score: Callable[[TrialScore], None] | None = None,
) -> SyntheticResult:
    """Build the suite for every seed and score every estimator on every trial.

    Parameters
    ----------
    estimators : sequence of Estimator
        E.g. :func:`default_estimators`; labels must be unique.
    seeds : sequence of int, default (0, 1, 2)
        Seeds; each gives one trial per category.
    categories : sequence of str, optional
        Subset of :data:`CATEGORIES` (default all).
    duration_s : float, default 60
        Approximate trial length in s (8–10 s for a quick run).
    variant : str, default "consumer"
        One of :data:`NOISE_VARIANTS`.
    progress : callable(i, n, trial_name), optional
        Called before each trial (i from 1).
    on_score : callable(TrialScore), optional
        Called after each (estimator, trial) score.

    Returns
    -------
    SyntheticResult
    """
    labels = [e.label for e in estimators]
    if not estimators:
        raise ValueError("no estimators to run")
    if len(set(labels)) != len(labels):
        raise ValueError(f"estimator labels must be unique; got {labels}")
    cats, seeds = _categories(categories), [int(s) for s in seeds]
    if not seeds:
        raise ValueError("no seeds given")
    scores: list[TrialScore] = []
    names: list[str] = []
    total, i = len(cats) * len(seeds), 0
    for s in seeds:
        for c in cats:
            trial = make_trial(c, s, duration_s=duration_s, variant=variant)
            i += 1
            names.append(trial.name)
            if progress is not None:
                progress(i, total, trial.name)
            for e in estimators:
                sc = score_trial(e, trial)
                scores.append(sc)
                if on_score is not None:
                    on_score(sc)
    bench = BenchResult(scores, names, [e.describe() for e in estimators])
    return SyntheticResult(bench, cats, seeds, float(duration_s), variant)
