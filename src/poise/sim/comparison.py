r"""The thesis's future work on the twin: PID against LQR, and Kalman against complementary.

Chapter 6 proposes to finish the prototype and compare PID and LQR "by measuring features
like the settling time or the overshoot". :func:`compare_controllers` does that on the
digital twin (:class:`poise.sim.twin.DigitalTwin`), over several noise seeds, for each
scenario:

- **recovery** from an initial tilt ``θ0``: :func:`poise.control.metrics.recovery_metrics`
  on the true tilt (settling times to 2 % and 5 % of ``θ0``, overshoot = how far the tilt
  crosses the upright, in % of ``θ0``);
- **tap** (an impulse on the upright body): the same metrics on the part of the response
  after the peak tilt, with times counted from the tap (overshoot in % of the peak);

and for both the control effort (peak ``|u|``, RMS, ``∫u² dt`` over the run), the tilt's RMS
over the last second (the residual jitter the sensor noise leaves), and the fraction of
seeds that stayed up. The **capture region** (largest initial tilt from which the
controller balances, body at rest; success = not fallen and, at the end,
``|θ| ≤ 1°``, ``|θ̇| ≤ 0.1 rad/s``) is found by bisection on the twin with noise, below the
physical limit of :func:`poise.control.capture.physical_limit` (assumes success is
monotone in ``θ0``, as :func:`poise.control.capture.capture_region` does).

:func:`compare_estimators` runs one controller with each estimator in the loop and reports
the estimation error against the true tilt (RMSE, max) and the rate error, and what that
error does to the balance.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from poise.control.capture import physical_limit
from poise.control.metrics import recovery_metrics
from poise.plants.base import ParameterError
from poise.sim.closed_loop import ClosedLoopTrajectory
from poise.sim.twin import DigitalTwin, Scenario

__all__ = [
    "RunMetrics",
    "Summary",
    "run_metrics",
    "summarize",
    "capture_angle",
    "compare_controllers",
    "compare_estimators",
]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class RunMetrics:
    """Metrics of one twin run (SI units except where a ``_deg``/``_pct`` suffix says).

    Attributes
    ----------
    fallen : bool
    settling_2pct, settling_5pct : float
        s (NaN: not settled within the run).
    overshoot_pct : float
        Crossing of the upright in % of the initial (recovery) or peak (tap) tilt.
    peak_tilt_deg : float
        ``max |θ|`` after release (after the tap for a tap).
    u_peak, u_rms, u_energy : float
        Input peak, RMS and ``∫u² dt`` (V, V, V²·s for the thesis plant).
    residual_tilt_rms_deg : float
        RMS of the true tilt over the last second.
    est_rmse_deg, est_max_deg, rate_rmse_deg_s : float
        Estimate minus truth: tilt RMSE and max, rate RMSE (NaN for the ``truth`` estimator).
    """

    fallen: bool
    settling_2pct: float
    settling_5pct: float
    overshoot_pct: float
    peak_tilt_deg: float
    u_peak: float
    u_rms: float
    u_energy: float
    residual_tilt_rms_deg: float
    est_rmse_deg: float
    est_max_deg: float
    rate_rmse_deg_s: float


def run_metrics(traj: ClosedLoopTrajectory, scenario: Scenario) -> RunMetrics:
    """The :class:`RunMetrics` of a run of ``scenario``.

    Parameters
    ----------
    traj : ClosedLoopTrajectory
        A run of ``scenario`` (:meth:`poise.sim.twin.DigitalTwin.run`): tilt ``x[:, 0]`` in
        rad, rate ``x[:, 1]`` in rad/s, input ``u`` (V for the thesis plant) at the control
        ticks ``t`` (s); ``info["fallen"]`` and ``info["estimator"]`` are used when present.
    scenario : Scenario
        The scenario that was run: a non-zero ``tap_impulse`` selects the tap metrics
        (response after the peak tilt, times from ``tap_time``), else the recovery metrics.

    Returns
    -------
    RunMetrics
        Settling and overshoot are NaN for a run that fell (or has < 3 ticks); the
        estimation errors are NaN for the ``truth`` estimator.
    """
    t, th, u = traj.t, traj.x[:, 0], traj.u
    nan = math.nan
    if traj.estimate.shape[1] >= 2 and traj.info.get("estimator") != "truth":
        err = np.degrees(traj.estimate[:, 0] - th)
        rerr = np.degrees(traj.estimate[:, 1] - traj.x[:, 1])
        est = (float(np.sqrt(np.mean(err**2))), float(np.max(np.abs(err))),
               float(np.sqrt(np.mean(rerr**2))))  # fmt: skip
    else:
        est = (nan, nan, nan)
    fallen = bool(traj.info.get("fallen", traj.stopped_early))
    last = t >= t[-1] - 1.0
    resid = float(np.degrees(np.sqrt(np.mean(th[last] ** 2))))
    if fallen or t.size < 3:
        return RunMetrics(True, nan, nan, nan, float(np.degrees(np.max(np.abs(th)))),
                          float(np.max(np.abs(u))), nan, nan, resid, *est)  # fmt: skip
    if scenario.tap_impulse != 0.0:
        after = np.nonzero(t >= scenario.tap_time)[0]
        ipk = after[0] + int(np.argmax(np.abs(th[after])))
        seg = slice(ipk, None)
        t0 = scenario.tap_time
    else:
        seg, t0 = slice(0, None), 0.0
    if th[seg][0] == 0.0 or t[seg].size < 3:
        return RunMetrics(False, nan, nan, nan, 0.0, float(np.max(np.abs(u))), nan, nan,
                          resid, *est)  # fmt: skip
    m = recovery_metrics(t[seg] - t0, th[seg], u[seg], zero_order_hold=True)
    start = t >= t0
    e_peak = float(np.max(np.abs(u[start])))
    energy = float(np.sum(u[start][:-1] ** 2 * np.diff(t[start])))
    return RunMetrics(
        fallen=False,
        settling_2pct=m.settling_time_2pct,
        settling_5pct=m.settling_time_5pct,
        overshoot_pct=m.overshoot,
        peak_tilt_deg=float(np.degrees(abs(th[seg][0]))),
        u_peak=e_peak,
        u_rms=math.sqrt(energy / float(t[start][-1] - t[start][0])),
        u_energy=energy,
        residual_tilt_rms_deg=resid,
        est_rmse_deg=est[0],
        est_max_deg=est[1],
        rate_rmse_deg_s=est[2],
    )


@dataclass(frozen=True)
class Summary:
    """Mean and standard deviation of each :class:`RunMetrics` field over the seeds that
    stayed up (``n_up`` of ``n``), with ``settled_2pct``/``settled_5pct`` the number that
    settled; ``capture_deg`` when computed."""

    label: str
    scenario: str
    n: int
    n_up: int
    settled_2pct: int
    settled_5pct: int
    mean: dict[str, float]
    std: dict[str, float]
    capture_deg: float = math.nan

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return asdict(self)


def summarize(label: str, scenario: Scenario, runs: Sequence[RunMetrics]) -> Summary:
    """Aggregate runs: means/stds over the runs that stayed up (NaN-aware).

    Parameters
    ----------
    label : str
        What was compared (the controller or the estimator), stored as ``Summary.label``.
    scenario : Scenario
        The scenario of the runs (its ``name`` is stored).
    runs : sequence of RunMetrics
        One per seed. A field's mean and (population) standard deviation are over the runs
        that did not fall and where it is finite; NaN when there are none.

    Returns
    -------
    Summary
        ``capture_deg`` is left NaN.
    """
    up = [r for r in runs if not r.fallen]
    keys = [k for k in RunMetrics.__dataclass_fields__ if k != "fallen"]
    mean, std = {}, {}
    for k in keys:
        v = np.array([getattr(r, k) for r in up], dtype=float)
        v = v[np.isfinite(v)]
        mean[k] = float(v.mean()) if v.size else math.nan
        std[k] = float(v.std()) if v.size else math.nan
    return Summary(
        label, scenario.name, len(runs), len(up),
        sum(math.isfinite(r.settling_2pct) for r in up),
        sum(math.isfinite(r.settling_5pct) for r in up), mean, std,
    )  # fmt: skip


def _recovered(twin: DigitalTwin, controller: str, theta0: float, seed: int, t_end: float) -> bool:
    sc = Scenario("capture", tilt0=theta0, duration=t_end)
    tr = twin.run(sc, seed, controller=controller)
    if tr.info["fallen"]:
        return False
    x = tr.x[-1]
    speed_ok = abs(x[2]) < 0.999 * twin.preset.params.motor.speed_limit
    return abs(x[0]) <= math.radians(1.0) and abs(x[1]) <= 0.1 and speed_ok


def capture_angle(
    twin: DigitalTwin,
    controller: str,
    *,
    seed: int = 0,
    t_end: float = 3.0,
    resolution_deg: float = 0.1,
) -> tuple[float, float]:
    """Largest recovered initial tilt (rad) on the twin and the physical limit (rad).

    Bisection between 0 and the physical limit, each trial a full noisy twin run from rest.
    A trial succeeds if the body has not fallen and at the end ``|θ| ≤ 1°``,
    ``|θ̇| ≤ 0.1 rad/s`` and the wheel is below its speed limit.

    Parameters
    ----------
    twin : DigitalTwin
        The twin (its config's estimator is used).
    controller : str
        One of :data:`~poise.sim.twin_control.CONTROLLERS`.
    seed : int, default 0
        Noise seed of every trial.
    t_end : float, default 3.0
        Duration of each trial in s.
    resolution_deg : float, default 0.1
        Bisection stops when the bracket is narrower than this, in degrees (> 0).

    Returns
    -------
    capture : float
        Largest initial tilt in rad found to recover (the lower end of the final bracket;
        the physical limit itself if a trial from there recovers).
    limit : float
        The physical limit in rad (:func:`poise.control.capture.physical_limit`).

    Raises
    ------
    ParameterError
        If ``resolution_deg`` is not > 0 or ``controller`` is unknown.
    """
    if not resolution_deg > 0:
        raise ParameterError(f"resolution_deg must be > 0; got {resolution_deg!r}")
    lim = physical_limit(twin.plant, fall_angle=twin.preset.fall_angle).angle
    lo, hi = 0.0, lim
    if _recovered(twin, controller, hi, seed, t_end):
        return hi, lim
    while hi - lo > math.radians(resolution_deg):
        mid = 0.5 * (lo + hi)
        if _recovered(twin, controller, mid, seed, t_end):
            lo = mid
        else:
            hi = mid
    return lo, lim


def compare_controllers(
    twin: DigitalTwin,
    scenarios: Sequence[Scenario],
    seeds: Sequence[int],
    *,
    controllers: Sequence[str] = ("pid", "lqr"),
    capture: bool = True,
    capture_resolution_deg: float = 0.1,
    step: Callable[[str], None] | None = None,
) -> tuple[list[Summary], dict[str, list[ClosedLoopTrajectory]]]:
    """PID against LQR on the twin: a :class:`Summary` per (controller, scenario).

    Parameters
    ----------
    twin : DigitalTwin
        Its config's estimator is used.
    scenarios : sequence of Scenario
    seeds : sequence of int
        Noise seeds (at least one).
    controllers : sequence of str, default ("pid", "lqr")
    capture : bool, default True
        Also find each controller's capture region (seed ``seeds[0]``); it is stored on the
        controller's first summary.
    capture_resolution_deg : float, default 0.1
    step : callable, optional
        Called with a label after each run and each capture search (for progress):
        ``len(controllers) · (len(scenarios) · len(seeds) + capture)`` calls in all.

    Returns
    -------
    summaries : list of Summary
    trajectories : dict
        ``"controller/scenario"`` → the runs (in seed order), for figures.
    """
    if len(seeds) == 0:
        raise ParameterError("compare_controllers needs at least one seed")
    out: list[Summary] = []
    trajs: dict[str, list[ClosedLoopTrajectory]] = {}
    for c in controllers:
        first = True
        for sc in scenarios:
            runs = []
            for s in seeds:
                runs.append(twin.run(sc, int(s), controller=c))
                if step is not None:
                    step(f"{c}/{sc.name} seed {int(s)}")
            trajs[f"{c}/{sc.name}"] = runs
            summ = summarize(c, sc, [run_metrics(r, sc) for r in runs])
            if capture and first:
                ang, _ = capture_angle(twin, c, seed=int(seeds[0]),
                                       resolution_deg=capture_resolution_deg)  # fmt: skip
                summ = replace(summ, capture_deg=math.degrees(ang))
                if step is not None:
                    step(f"{c} capture region")
            first = False
            out.append(summ)
    return out, trajs


def compare_estimators(
    twin: DigitalTwin,
    scenario: Scenario,
    seeds: Sequence[int],
    *,
    estimators: Sequence[str] = ("kalman", "complementary", "adaptive"),
    controller: str = "lqr",
    step: Callable[[str], None] | None = None,
) -> tuple[list[Summary], dict[str, list[ClosedLoopTrajectory]]]:
    """Each estimator in the loop with ``controller``: estimation error and balance.

    Parameters
    ----------
    twin : DigitalTwin
        The twin to run.
    scenario : Scenario
        The scenario every estimator is run on.
    seeds : sequence of int
        Noise seeds (at least one).
    estimators : sequence of str, default ("kalman", "complementary", "adaptive")
        Each one of :data:`~poise.sim.twin_control.ESTIMATORS`.
    controller : str, default "lqr"
        One of :data:`~poise.sim.twin_control.CONTROLLERS`.
    step : callable, optional
        Called with a label after each run (for progress).

    Returns
    -------
    summaries : list of Summary
        One per estimator (its name as ``label``), in the order given.
    trajectories : dict
        Estimator name → the runs (in seed order).

    Raises
    ------
    ParameterError
        If ``seeds`` is empty or an estimator or the controller is unknown.
    """
    if len(seeds) == 0:
        raise ParameterError("compare_estimators needs at least one seed")
    out, trajs = [], {}
    for e in estimators:
        runs = []
        for s in seeds:
            runs.append(twin.run(scenario, int(s), controller=controller, estimator=e))
            if step is not None:
                step(f"{e} seed {int(s)}")
        trajs[e] = runs
        out.append(summarize(e, scenario, [run_metrics(r, scenario) for r in runs]))
    return out, trajs
