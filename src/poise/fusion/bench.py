"""Benchmark 3-D estimators on BROAD trials, poise's filters and the peers side by side.

Each estimator runs on each trial from the start; it is scored with BROAD's definitions
(:func:`poise.fusion.metrics.broad_rmse`: total, heading and inclination RMSE over the
``movement`` samples) and timed (samples/s of the estimation call alone, after a short warm-up
so numba compilation is not counted). Peers (optional packages), with their frames converted:

- ``vqf`` — ``vqf.VQF(dt).updateBatch(gyr, acc, mag)`` (online, ENU);
- ``vqf-offline`` — ``vqf.offlineVQF(gyr, acc, mag, dt, None)`` (ENU);
- ``fusion`` — imufusion's ``Ahrs`` with the settings its README recommends (gain 0.5,
  gyroscope range 2000 °/s, acceleration and magnetic rejection 10°, rejection timeout 5 s) and
  its gyroscope ``Bias`` (offset) algorithm; NWU convention, gyro in °/s, acc in g;
- ``ahrs-madgwick`` and ``ahrs-mahony`` — ``ahrs.filters.Madgwick``/``Mahony`` with their
  defaults and ``frequency``; ahrs 0.4's Madgwick reports NWU and its Mahony ENU (tests pin
  both); pure Python, hence slow: :attr:`Estimator.sample_limit` can cap their samples.
"""

from __future__ import annotations

import importlib.util
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from poise.fusion.metrics import broad_rmse
from poise.io.broad import BroadTrial, load_broad_trial
from poise.rotation.frames import Frame, convert_orientation

__all__ = [
    "Estimator",
    "FilterEstimator",
    "PeerEstimator",
    "PEER_NAMES",
    "available_peers",
    "peer_estimators",
    "TrialScore",
    "BenchResult",
    "run_bench",
    "load_trials",
]

Array = NDArray[np.float64]
_WARMUP = 200  # samples run once before timing (numba compilation, caches)


class Estimator:
    """Something that turns a trial's IMU data into body → ENU quaternions.

    Attributes
    ----------
    label : str
        Name in tables and JSON.
    sample_limit : int or None
        Run (and score) only the first ``sample_limit`` samples of each trial.
    """

    label: str = "estimator"
    sample_limit: int | None = None

    def estimate(self, gyr: Array, acc: Array, mag: Array | None, dt: float) -> Array:
        """Orientation after each sample, body → ENU, shape (N, 4).

        Parameters
        ----------
        gyr : ndarray, shape (N, 3)
            Angular rate in rad/s, body frame.
        acc : ndarray, shape (N, 3)
            Specific force in m/s².
        mag : ndarray, shape (N, 3), or None
            Magnetic field in µT; None for 6-D.
        dt : float
            Sample period in s.

        Returns
        -------
        ndarray, shape (N, 4)
            Orientation after each sample, body → ENU ``[w, x, y, z]``.
        """
        raise NotImplementedError

    def describe(self) -> dict[str, Any]:
        """Settings, for the JSON report."""
        return {"label": self.label}


class FilterEstimator(Estimator):
    """A registered poise filter (:func:`poise.fusion.registry.get_filter`).

    Parameters
    ----------
    name : str
        Registry name, e.g. ``"mekf"``.
    params : params dataclass, optional
        The filter's ``params_type`` instance; its defaults if None.
    use_mag : bool, default True
        9-D; False runs 6-D (magnetometer ignored).
    label : str, optional
        Defaults to ``name`` (with ``-6d`` appended for 6-D).
    """

    def __init__(
        self, name: str, params: Any = None, *, use_mag: bool = True, label: str | None = None
    ) -> None:
        from poise.fusion.registry import get_filter

        self.cls = get_filter(name)
        self.name = name
        self.params = params if params is not None else self.cls.params_type()
        self.use_mag = use_mag
        self.label = label or (name if use_mag else f"{name}-6d")

    def estimate(self, gyr: Array, acc: Array, mag: Array | None, dt: float) -> Array:
        """Run a fresh filter over the samples (``mag`` is dropped when ``use_mag`` is False).

        Parameters
        ----------
        gyr : ndarray, shape (N, 3)
            Angular rate in rad/s, body frame.
        acc : ndarray, shape (N, 3)
            Specific force in m/s².
        mag : ndarray, shape (N, 3), or None
            Magnetic field in µT; None for 6-D.
        dt : float
            Sample period in s.

        Returns
        -------
        ndarray, shape (N, 4)
            Orientation after each sample, body → ENU ``[w, x, y, z]``.
        """
        f = self.cls(self.params, dt)
        return f.run(gyr, acc, mag if self.use_mag else None).quat

    def warm_up(self, gyr: Array, acc: Array, mag: Array | None, dt: float) -> None:
        """Run a short prefix once (compiles numba kernels before timing).

        Parameters
        ----------
        gyr, acc : ndarray, shape (N, 3)
            Angular rate (rad/s) and specific force (m/s²); the first 200 samples are used.
        mag : ndarray, shape (N, 3), or None
            Magnetic field in µT; None for 6-D.
        dt : float
            Sample period in s.
        """
        self.estimate(gyr[:_WARMUP], acc[:_WARMUP], None if mag is None else mag[:_WARMUP], dt)

    def describe(self) -> dict[str, Any]:
        p = asdict(self.params) if is_dataclass(self.params) else repr(self.params)
        return {"label": self.label, "filter": self.name, "use_mag": self.use_mag, "params": p}


#: Peer estimator names, in table order.
PEER_NAMES = ("vqf", "vqf-offline", "fusion", "ahrs-madgwick", "ahrs-mahony")
_PEER_PACKAGE = {
    "vqf": "vqf",
    "vqf-offline": "vqf",
    "fusion": "imufusion",
    "ahrs-madgwick": "ahrs",
    "ahrs-mahony": "ahrs",
}
_SLOW_PEERS = ("ahrs-madgwick", "ahrs-mahony")


def available_peers() -> list[str]:
    """The peers whose package is installed."""
    return [p for p in PEER_NAMES if importlib.util.find_spec(_PEER_PACKAGE[p]) is not None]


def _vqf(gyr: Array, acc: Array, mag: Array | None, dt: float, offline: bool) -> Array:
    import vqf

    g, a = np.ascontiguousarray(gyr), np.ascontiguousarray(acc)
    m = None if mag is None else np.ascontiguousarray(mag)
    key = "quat6D" if m is None else "quat9D"
    if offline:
        return np.asarray(vqf.offlineVQF(g, a, m, dt, None)[key])
    v = vqf.VQF(dt)
    out = v.updateBatch(g, a) if m is None else v.updateBatch(g, a, m)
    return np.asarray(out[key])


def _fusion(gyr: Array, acc: Array, mag: Array | None, dt: float) -> Array:
    import imufusion

    rate = 1.0 / dt
    ahrs = imufusion.Ahrs()
    ahrs.set_settings(
        imufusion.AhrsSettings(
            sample_rate=rate,
            convention=imufusion.CONVENTION_NWU,
            gain=0.5,
            gyroscope_range=2000.0,
            acceleration_rejection=10.0,
            magnetic_rejection=10.0,
            rejection_timeout=5.0,  # s (imufusion >= 1.3; README: "5 seconds")
        )
    )
    bias = imufusion.Bias()
    bias.set_settings(imufusion.BiasSettings(sample_rate=rate))
    g_dps = np.degrees(gyr)
    a_g = acc / 9.80665
    q = np.empty((len(gyr), 4))
    for k in range(len(gyr)):
        g = bias.update(g_dps[k])
        if mag is None:
            ahrs.update_no_magnetometer(g, a_g[k])
        else:
            ahrs.update(g, a_g[k], mag[k])
        q[k] = ahrs.get_quaternion()
    return convert_orientation(q, Frame.NWU, Frame.ENU)


def _ahrs(gyr: Array, acc: Array, mag: Array | None, dt: float, which: str) -> Array:
    from ahrs.filters import Madgwick, Mahony

    cls, frame = (Madgwick, Frame.NWU) if which == "madgwick" else (Mahony, Frame.ENU)
    f = cls(gyr=gyr, acc=acc, mag=mag, frequency=1.0 / dt)
    return convert_orientation(np.asarray(f.Q, dtype=np.float64), frame, Frame.ENU)


class PeerEstimator(Estimator):
    """A peer library's estimator (one of :data:`PEER_NAMES`), output converted to ENU.

    Parameters
    ----------
    name : str
        One of :data:`PEER_NAMES`.
    use_mag : bool, default True
        9-D; False runs the peer's 6-D variant.
    sample_limit : int, optional
        Run only the first ``sample_limit`` samples of each trial (for the slow ahrs peers).
    """

    def __init__(self, name: str, *, use_mag: bool = True, sample_limit: int | None = None):
        if name not in PEER_NAMES:
            raise ValueError(f"unknown peer {name!r}; available: {', '.join(PEER_NAMES)}")
        if importlib.util.find_spec(_PEER_PACKAGE[name]) is None:
            raise ImportError(f"peer {name!r} needs the package {_PEER_PACKAGE[name]!r}")
        self.name = name
        self.use_mag = use_mag
        self.sample_limit = sample_limit
        self.label = name if use_mag else f"{name}-6d"

    def estimate(self, gyr: Array, acc: Array, mag: Array | None, dt: float) -> Array:
        """Run the peer over the samples (``mag`` is dropped when ``use_mag`` is False).

        Parameters
        ----------
        gyr : ndarray, shape (N, 3)
            Angular rate in rad/s, body frame.
        acc : ndarray, shape (N, 3)
            Specific force in m/s².
        mag : ndarray, shape (N, 3), or None
            Magnetic field in µT; None for 6-D.
        dt : float
            Sample period in s.

        Returns
        -------
        ndarray, shape (N, 4)
            Orientation after each sample, body → ENU ``[w, x, y, z]``.
        """
        m = mag if self.use_mag else None
        if self.name in ("vqf", "vqf-offline"):
            return _vqf(gyr, acc, m, dt, offline=self.name == "vqf-offline")
        if self.name == "fusion":
            return _fusion(gyr, acc, m, dt)
        return _ahrs(gyr, acc, m, dt, self.name.removeprefix("ahrs-"))

    def describe(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "peer": self.name,
            "use_mag": self.use_mag,
            "sample_limit": self.sample_limit,
        }


def peer_estimators(
    names: Sequence[str] | None = None, *, use_mag: bool = True, slow_limit: int | None = None
) -> list[PeerEstimator]:
    """Peer estimators for ``names`` (default: every installed peer).

    Parameters
    ----------
    names : sequence of str, optional
        Peers among :data:`PEER_NAMES`; default :func:`available_peers`.
    use_mag : bool, default True
        9-D; False runs the peers' 6-D variants.
    slow_limit : int, optional
        ``sample_limit`` of the slow (pure-Python ahrs) peers; the others run in full.

    Returns
    -------
    list of PeerEstimator

    Raises
    ------
    ValueError
        If a name is not in :data:`PEER_NAMES`.
    ImportError
        If a named peer's package is not installed.
    """
    chosen = available_peers() if names is None else list(names)
    return [
        PeerEstimator(n, use_mag=use_mag, sample_limit=slow_limit if n in _SLOW_PEERS else None)
        for n in chosen
    ]


@dataclass(frozen=True)
class TrialScore:
    """One estimator on one trial (RMSE in degrees over the movement samples)."""

    estimator: str
    trial: str
    total_rmse_deg: float
    heading_rmse_deg: float
    inclination_rmse_deg: float
    samples: int
    seconds: float
    samples_per_s: float
    error: str | None = None


_METRICS = ("total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg")


def _nan_to_none(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _nan_to_none(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_nan_to_none(v) for v in x]
    return x


@dataclass
class BenchResult:
    """All scores of a benchmark run.

    Attributes
    ----------
    scores : list of TrialScore
        One per (estimator, trial).
    trials : list of str
        Trial names, in order.
    estimators : list of dict
        Each estimator's :meth:`Estimator.describe`.
    """

    scores: list[TrialScore]
    trials: list[str]
    estimators: list[dict[str, Any]] = field(default_factory=list)

    @property
    def labels(self) -> list[str]:
        """Estimator labels, in order."""
        return [e["label"] for e in self.estimators]

    def means(self) -> dict[str, dict[str, float]]:
        """Per estimator: mean of each RMSE over the trials (TAGP) and overall samples/s."""
        out = {}
        for lab in self.labels:
            rows = [s for s in self.scores if s.estimator == lab]
            d = {
                m: float(np.mean([getattr(s, m) for s in rows])) if rows else math.nan
                for m in _METRICS
            }
            secs = sum(s.seconds for s in rows)
            d["samples_per_s"] = sum(s.samples for s in rows) / secs if secs > 0 else math.nan
            d["failed_trials"] = sum(s.error is not None for s in rows)
            out[lab] = d
        return out

    def as_dict(self) -> dict[str, Any]:
        """Everything, JSON-ready (NaN → null)."""
        return _nan_to_none(
            {
                "metric": "BROAD RMSE over movement samples, degrees; mean over trials",
                "trials": self.trials,
                "estimators": self.estimators,
                "mean": self.means(),
                "scores": [asdict(s) for s in self.scores],
            }
        )

    def write_json(self, path: str | Path) -> Path:
        """Write :meth:`as_dict` to ``path``.

        Parameters
        ----------
        path : str or Path
            Output JSON file (replaced; its directory must exist).

        Returns
        -------
        Path
        """
        p = Path(path)
        p.write_text(json.dumps(self.as_dict(), indent=2, default=str))
        return p

    def table(self, per_trial: Sequence[str] = ("total",)) -> str:
        """Text table: per trial RMSE for each estimator, then the means.

        Parameters
        ----------
        per_trial : sequence of str, default ("total",)
            Which per-trial tables to print, among ``"total"``, ``"heading"``,
            ``"inclination"`` (the means of all three always follow).
        """
        labs = self.labels
        w = max([12, *(len(x) + 2 for x in labs)])
        tw = max([10, *(len(t) + 2 for t in self.trials)])
        by = {(s.estimator, s.trial): s for s in self.scores}
        lines: list[str] = []
        for metric in per_trial:
            if metric not in ("total", "heading", "inclination"):
                raise ValueError(f"unknown metric {metric!r}; use total, heading, inclination")
            attr = f"{metric}_rmse_deg"
            lines += [
                f"{metric.capitalize()} RMSE (degrees) per trial",
                f"{'trial':<{tw}}" + "".join(f"{x:>{w}}" for x in labs),
            ]
            for t in self.trials:
                cells = []
                for lab in labs:
                    s = by.get((lab, t))
                    cells.append(
                        f"{'fail':>{w}}" if s is None or s.error else f"{getattr(s, attr):>{w}.3f}"
                    )
                lines.append(f"{t:<{tw}}" + "".join(cells))
            lines.append("")
        means = self.means()
        lines += [
            "Mean over trials",
            f"{'estimator':<{w}}{'total':>10}{'heading':>10}{'inclin.':>10}{'samples/s':>13}",
        ]
        for lab in labs:
            m = means[lab]
            lines.append(
                f"{lab:<{w}}{m['total_rmse_deg']:>10.3f}{m['heading_rmse_deg']:>10.3f}"
                f"{m['inclination_rmse_deg']:>10.3f}{m['samples_per_s']:>13.4g}"
                + (f"  ({m['failed_trials']} failed)" if m["failed_trials"] else "")
            )
        return "\n".join(lines)


def load_trials(trials: Sequence[BroadTrial | str | Path]) -> list[BroadTrial]:
    """BROAD trials from paths (loaded) or already loaded trials.

    Parameters
    ----------
    trials : sequence of BroadTrial, str or Path
        Trials, or trial files for :func:`~poise.io.broad.load_broad_trial`.

    Returns
    -------
    list of BroadTrial
        In the given order.
    """
    return [t if isinstance(t, BroadTrial) else load_broad_trial(t) for t in trials]


def _score(est: Estimator, trial: BroadTrial) -> TrialScore:
    n = len(trial) if est.sample_limit is None else min(len(trial), int(est.sample_limit))
    gyr, acc, mag = trial.gyr[:n], trial.acc[:n], trial.mag[:n]
    try:
        warm = getattr(est, "warm_up", None)
        if warm is not None:
            warm(gyr, acc, mag, trial.dt)
        t0 = time.perf_counter()
        q = est.estimate(gyr, acc, mag, trial.dt)
        secs = time.perf_counter() - t0
        err = broad_rmse(q, trial.quat_ref[:n], trial.movement[:n])
    except Exception as exc:  # noqa: BLE001 - one failing estimator must not stop the bench
        nan = math.nan
        return TrialScore(
            est.label, trial.name, nan, nan, nan, n, 0.0, nan, f"{type(exc).__name__}: {exc}"
        )
    return TrialScore(
        est.label,
        trial.name,
        err.total_rmse_deg,
        err.heading_rmse_deg,
        err.inclination_rmse_deg,
        n,
        secs,
        n / secs if secs > 0 else math.inf,
    )


def run_bench(
    trials: Sequence[BroadTrial | str | Path],
    estimators: Sequence[Estimator],
    *,
    progress: Callable[[int, int, str], None] | None = None,
    on_score: Callable[[TrialScore], None] | None = None,
) -> BenchResult:
    """Run every estimator on every trial and score it.

    Parameters
    ----------
    trials : sequence of BroadTrial or path
        BROAD trials (paths are loaded one at a time).
    estimators : sequence of Estimator
        E.g. :class:`FilterEstimator` and :func:`peer_estimators`; labels must be unique.
    progress : callable(i, n, trial_name), optional
        Called before each trial (i from 1).
    on_score : callable(TrialScore), optional
        Called after each (estimator, trial) score.

    Returns
    -------
    BenchResult
        An estimator that raises on a trial gets NaN scores and the error text (it does not
        stop the run).
    """
    labels = [e.label for e in estimators]
    if len(set(labels)) != len(labels):
        raise ValueError(f"estimator labels must be unique; got {labels}")
    if not estimators:
        raise ValueError("no estimators to benchmark")
    scores: list[TrialScore] = []
    names: list[str] = []
    for i, tr in enumerate(trials, start=1):
        trial = tr if isinstance(tr, BroadTrial) else load_broad_trial(tr)
        names.append(trial.name)
        if progress is not None:
            progress(i, len(trials), trial.name)
        for e in estimators:
            sc = _score(e, trial)
            scores.append(sc)
            if on_score is not None:
                on_score(sc)
    return BenchResult(scores, names, [e.describe() for e in estimators])
