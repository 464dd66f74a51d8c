"""Grid search of a filter's parameters on BROAD trials, optionally in parallel with Dask.

The objective is BROAD's TAGP: the mean over the given trials of the total RMSE (degrees,
movement samples only, :func:`poise.fusion.metrics.broad_rmse`). Every (candidate, trial)
pair is one task; with a ``distributed.Client`` the tasks run on its workers, each worker
loading (and caching) the trial files itself — so the paths must be readable on the workers.
Without a client the tasks run here, one after the other.

Default grids (:func:`default_grid`, used when no grid is given) span each filter's main gains
(time constants, gains or noise levels: how fast the corrections act) from about a quarter to
four times their current defaults.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np

from poise._jsonio import json_safe, write_json

__all__ = [
    "DEFAULT_GRIDS",
    "default_grid",
    "expand_grid",
    "TuneRow",
    "TuneResult",
    "evaluate",
    "tune",
]

#: Default grids: filter name → {parameter: factors of the filter's current default value}.
DEFAULT_GRIDS: dict[str, dict[str, tuple[float, ...]]] = {
    "complementary": {"tau_acc": (0.33, 0.67, 1.0, 2.0, 4.0), "tau_mag": (0.5, 1.0, 2.0, 4.0)},
    "mahony": {"kp": (0.33, 0.67, 1.0, 2.0, 4.0), "ki": (0.0, 1.0, 4.0)},
    "madgwick": {"beta": (0.25, 0.5, 1.0, 2.0, 4.0), "mag_weight": (0.5, 1.0)},
    "mekf": {
        "acc_noise": (0.5, 1.0, 2.0),
        "mag_noise": (0.5, 1.0, 2.0),
        "gyr_noise": (0.5, 1.0, 2.0),
    },
    "mekf-smooth": {
        "acc_noise": (0.5, 1.0, 2.0),
        "mag_noise": (0.5, 1.0, 2.0),
        "gyr_noise": (0.5, 1.0, 2.0),
    },
}


def _scaled(default: float, factors: Sequence[float]) -> list[float]:
    """``default × factors``, rounded to 6 significant digits, duplicates dropped."""
    out: list[float] = []
    for f in factors:
        v = float(f"{default * f:.6g}")
        if v not in out:
            out.append(v)
    return out


def default_grid(filter_name: str) -> dict[str, list[Any]]:
    """The default grid of ``filter_name``: its main gains around their current defaults.

    :data:`DEFAULT_GRIDS` gives, per filter, the parameters to vary and the factors applied
    to each default (so the grid follows the defaults when they change). A filter without an
    entry gets its first two float parameters with a finite positive default, each at
    ``default × (0.5, 1, 2)``.

    Parameters
    ----------
    filter_name : str
        Registered filter name (:func:`poise.fusion.registry.available_filters`).

    Returns
    -------
    dict of str to list
        Parameter → values, each rounded to 6 significant digits.

    Raises
    ------
    ValueError
        Unknown filter, or no parameter to vary.
    """
    from poise.fusion.params import param_info
    from poise.fusion.registry import get_filter

    cls = get_filter(filter_name)
    infos = {p.name: p for p in param_info(cls.params_type)}
    grid: dict[str, list[Any]] = {}
    for k, factors in DEFAULT_GRIDS.get(filter_name, {}).items():
        d = infos[k].default if k in infos else None
        if isinstance(d, float) and math.isfinite(d):
            grid[k] = _scaled(d, factors)
    if grid:
        return grid
    for p in infos.values():
        d = p.default
        if p.type is float and isinstance(d, float) and math.isfinite(d) and d > 0:
            grid[p.name] = _scaled(d, (0.5, 1.0, 2.0))
        if len(grid) == 2:
            break
    if not grid:
        raise ValueError(f"no default grid for {filter_name!r}; give one (KEY=v1,v2,...)")
    return grid


def expand_grid(grid: Mapping[str, Sequence[Any]]) -> list[dict[str, Any]]:
    """All combinations of a grid, the last key varying fastest.

    Parameters
    ----------
    grid : mapping of str to sequence
        Parameter → candidate values (as from :func:`default_grid`).

    Returns
    -------
    list of dict
        One ``{parameter: value}`` per combination; ``[{}]`` for an empty grid.

    Raises
    ------
    ValueError
        An empty value list.
    """
    keys = list(grid)
    for k in keys:
        if len(grid[k]) == 0:
            raise ValueError(f"grid {k!r} has no values")
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*grid.values())]


@functools.lru_cache(maxsize=32)
def _trial(path: str) -> Any:
    """A loaded BROAD trial, cached per process (each Dask worker loads its own)."""
    from poise.io.broad import load_broad_trial

    return load_broad_trial(path)


def evaluate(
    path: str, filter_name: str, values: Mapping[str, Any], use_mag: bool = True, base: Any = None
) -> dict[str, Any]:
    """Score one candidate on one trial (the task a worker runs).

    Parameters
    ----------
    path : str or Path
        BROAD trial file (loaded once per process and cached).
    filter_name : str
        Registered filter name.
    values : mapping of str to Any
        The candidate's parameter values (typed), set on ``base`` or the defaults.
    use_mag : bool, default True
        9-D; False runs 6-D.
    base : params dataclass, optional
        Values of the parameters not in ``values``; default the filter's defaults.

    Returns
    -------
    dict
        ``trial``, ``total_rmse_deg``, ``heading_rmse_deg``, ``inclination_rmse_deg`` and
        ``error`` (None, or the text of an exception: the metrics are then NaN).
    """
    from poise.fusion.metrics import broad_rmse
    from poise.fusion.params import params_with
    from poise.fusion.registry import get_filter

    name = Path(path).stem
    try:
        tr = _trial(str(path))
        cls = get_filter(filter_name)
        params = params_with(cls.params_type, dict(values), base)
        q = cls(params, tr.dt).run(tr.gyr, tr.acc, tr.mag if use_mag else None).quat
        err = broad_rmse(q, tr.quat_ref, tr.movement)
    except Exception as exc:  # noqa: BLE001 - a failing candidate is reported, not fatal
        nan = math.nan
        return {
            "trial": name,
            "total_rmse_deg": nan,
            "heading_rmse_deg": nan,
            "inclination_rmse_deg": nan,
            "error": f"{type(exc).__name__}: {exc}",
        }
    return {"trial": name, **err.as_dict(), "error": None}


@dataclass
class TuneRow:
    """One candidate's scores.

    Attributes
    ----------
    values : dict
        The grid values of this candidate (other parameters: the base or the defaults).
    per_trial : dict of str to dict
        Trial name → :func:`evaluate`'s result.
    """

    values: dict[str, Any]
    per_trial: dict[str, dict[str, Any]] = field(default_factory=dict)

    def mean(self, metric: str = "total_rmse_deg") -> float:
        """Mean of one metric over the trials (NaN if a trial failed or there are none).

        Parameters
        ----------
        metric : str, default "total_rmse_deg"
            ``"total_rmse_deg"``, ``"heading_rmse_deg"`` or ``"inclination_rmse_deg"`` (a key
            of :func:`evaluate`'s result; another raises ``KeyError``).

        Returns
        -------
        float
            In degrees.
        """
        xs = [r[metric] for r in self.per_trial.values()]
        return float(np.mean(xs)) if xs else math.nan

    @property
    def errors(self) -> list[str]:
        """Error texts of failed trials."""
        return [f"{t}: {r['error']}" for t, r in self.per_trial.items() if r["error"]]


@dataclass
class TuneResult:
    """Result of :func:`tune`: every candidate's scores, in grid order."""

    filter: str
    grid: dict[str, list[Any]]
    trials: list[str]
    rows: list[TuneRow]
    use_mag: bool = True
    base: dict[str, Any] = field(default_factory=dict)

    def ranked(self) -> list[TuneRow]:
        """Rows by mean total RMSE, best first (failed candidates last)."""
        return sorted(self.rows, key=lambda r: (not math.isfinite(r.mean()), r.mean()))

    @property
    def best(self) -> TuneRow:
        """The candidate with the lowest mean total RMSE.

        Raises
        ------
        ValueError
            Every candidate failed.
        """
        r = self.ranked()[0]
        if not math.isfinite(r.mean()):
            raise ValueError(f"every candidate failed; first error: {self.rows[0].errors[:1]}")
        return r

    def table(self, top: int | None = 10) -> str:
        """Candidates ranked by mean total RMSE (degrees), with heading/inclination.

        Parameters
        ----------
        top : int or None, default 10
            Show the ``top`` best candidates; None or 0 shows all.

        Returns
        -------
        str
            The text table.
        """
        keys = list(self.grid)
        rows = self.ranked()[: top if top else None]
        kw = [max(len(k), 8) + 2 for k in keys]
        head = "".join(f"{k:>{w}}" for k, w in zip(keys, kw, strict=True))
        lines = [
            f"{self.filter} ({'9-D' if self.use_mag else '6-D'}): {len(self.rows)} candidates"
            f" × {len(self.trials)} trials, ranked by mean total RMSE (degrees)",
            f"{'rank':>4}{head}{'total':>9}{'heading':>9}{'inclin.':>9}",
        ]
        for i, r in enumerate(rows, start=1):
            cells = "".join(f"{r.values[k]!s:>{w}}" for k, w in zip(keys, kw, strict=True))
            m = [r.mean(x) for x in ("total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg")]
            tail = "".join(f"{v:>9.3f}" for v in m) + ("  (failed)" if r.errors else "")
            lines.append(f"{i:>4}{cells}{tail}")
        return "\n".join(lines)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready (NaN → null)."""
        try:
            best: dict[str, Any] | None = {
                "values": self.best.values,
                "mean_total_rmse_deg": self.best.mean(),
            }
        except ValueError:
            best = None
        return json_safe(
            {
                "objective": "mean over trials of BROAD total RMSE (movement samples), degrees",
                "filter": self.filter,
                "use_mag": self.use_mag,
                "base_params": self.base,
                "grid": self.grid,
                "trials": self.trials,
                "best": best,
                "candidates": [
                    {
                        "values": r.values,
                        "mean_total_rmse_deg": r.mean(),
                        "mean_heading_rmse_deg": r.mean("heading_rmse_deg"),
                        "mean_inclination_rmse_deg": r.mean("inclination_rmse_deg"),
                        "per_trial": r.per_trial,
                    }
                    for r in self.rows
                ],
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
        return write_json(path, self.as_dict())


def tune(
    trial_paths: Sequence[str | Path],
    filter_name: str,
    grid: Mapping[str, Sequence[Any]] | None = None,
    client: Any = None,
    *,
    use_mag: bool = True,
    base_params: Any = None,
    progress: Callable[[int, int, dict[str, Any], dict[str, Any]], None] | None = None,
) -> TuneResult:
    """Evaluate every grid candidate on every trial; the best minimises the mean total RMSE.

    Parameters
    ----------
    trial_paths : sequence of str or Path
        BROAD trial files (``.mat``/``.hdf5``), readable wherever the tasks run.
    filter_name : str
        Registered filter name.
    grid : mapping of str to sequence, optional
        Parameter → values (typed, e.g. from :func:`poise.fusion.params.grid_from_strings`);
        :func:`default_grid` if None.
    client : distributed.Client, optional
        Run the tasks on its cluster (``client.submit``); None runs them here.
    use_mag : bool, default True
        9-D; False runs 6-D.
    base_params : params dataclass, optional
        Values of the parameters outside the grid (the filter's defaults if None).
    progress : callable(done, total, values, result), optional
        Called as each task completes (in completion order).

    Returns
    -------
    TuneResult

    Raises
    ------
    ValueError
        No trials, an unknown filter, or a grid key/value the params dataclass rejects
        (:class:`~poise.fusion.params.ParameterError`; checked before any task starts).
    """
    from poise.fusion.params import params_with
    from poise.fusion.registry import get_filter

    paths = [str(p) for p in trial_paths]
    if not paths:
        raise ValueError("no trials to tune on")
    cls = get_filter(filter_name)
    g = default_grid(filter_name) if grid is None else {k: list(v) for k, v in grid.items()}
    candidates = expand_grid(g)
    for c in candidates:  # fail early, with the dataclass's own message
        params_with(cls.params_type, c, base_params)
    tasks = [(i, p) for i in range(len(candidates)) for p in paths]
    rows = [TuneRow(dict(c)) for c in candidates]
    total = len(tasks)
    if client is None:
        for done, (i, p) in enumerate(tasks, start=1):
            r = evaluate(p, filter_name, candidates[i], use_mag, base_params)
            rows[i].per_trial[r["trial"]] = r
            if progress is not None:
                progress(done, total, candidates[i], r)
    else:
        from distributed import as_completed

        futures = {
            client.submit(
                evaluate, p, filter_name, candidates[i], use_mag, base_params, pure=False
            ): i
            for i, p in tasks
        }
        for done, fut in enumerate(as_completed(list(futures)), start=1):
            i = futures[fut]
            r = fut.result()
            rows[i].per_trial[r["trial"]] = r
            if progress is not None:
                progress(done, total, candidates[i], r)
    for r in rows:  # trial order as given
        r.per_trial = {Path(p).stem: r.per_trial[Path(p).stem] for p in paths}
    base = asdict(base_params) if is_dataclass(base_params) else {}
    return TuneResult(filter_name, g, [Path(p).stem for p in paths], rows, use_mag, base)
