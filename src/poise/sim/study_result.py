"""The result of a Monte Carlo study (:mod:`poise.sim.studies`): tables, comparisons, verdict.

:class:`StudyResult` holds every run's metrics (arms × scenarios × draws) with the draws
(factors and sensor seeds) and aggregates them: :meth:`~StudyResult.group` (success rate and
Wilson interval, spread of the settling time, voltage and tilt, the worst run),
:meth:`~StudyResult.compare` (paired tests between two arms), :meth:`~StudyResult.table`,
:attr:`~StudyResult.verdict`, :meth:`~StudyResult.as_dict` and :meth:`~StudyResult.rerun`
(one run again with :func:`~poise.sim.compiled.run_compiled`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from poise.plants.base import ParameterError
from poise.plants.presets import get_preset
from poise.sim import study_stats as S

if TYPE_CHECKING:
    from poise.sim.closed_loop import ClosedLoopTrajectory
    from poise.sim.studies import StudySpec

__all__ = ["METRIC_COLUMNS", "SUMMARY_METRICS", "StudyResult"]

Array = NDArray[np.float64]

#: Column of each metric of :func:`~poise.sim.compiled.run_batch` (``METRIC_NAMES``).
METRIC_COLUMNS = {n: i for i, n in enumerate((
    "fallen", "t_end", "theta_final", "theta_dot_final", "wheel_speed_final", "max_abs_theta",
    "rms_theta", "settling_time", "max_abs_u", "u_energy", "n_ticks"))}  # fmt: skip
#: Metrics summarised per group: (key, metric, scale to the unit, unit, over which runs).
SUMMARY_METRICS = (
    ("settling_s", "settling_time", 1.0, "s", "success"),
    ("peak_u_V", "max_abs_u", 1.0, "V", "success"),
    ("u_energy_V2s", "u_energy", 1.0, "V²·s", "success"),
    ("peak_tilt_deg", "max_abs_theta", 180.0 / math.pi, "°", "all"),
)
_C = METRIC_COLUMNS


def _fmt_p(p: float) -> str:
    if not math.isfinite(p):
        return "n/a"
    return "< 1e-300" if p == 0.0 else "= " + (f"{p:.2g}" if p < 0.001 else f"{p:.3f}")


def _pct(g: dict[str, Any]) -> str:
    lo, hi = g["ci95"]
    return f"{100 * g['rate']:.2f} % [95 % CI {100 * lo:.2f}, {100 * hi:.2f}]"


def _diff_text(d: dict[str, Any], a: str, b: str, what: str, unit: str, nd: int) -> str:
    """``A settles faster by x s (95 % CI of A − B: lo to hi; Wilcoxon p)``."""
    lo, hi = d["ci95"]
    if d["mean"] == 0.0 or not math.isfinite(d["p_value"]):
        return f"no difference in {what.split()[-1]}"
    better = a if d["mean"] < 0 else b
    p = _fmt_p(d["p_value"])
    return (f"{better} {what} by {abs(d['mean']):.{nd}f} {unit} on average (95 % CI of "
            f"{a} − {b}: {lo:+.{nd}f} to {hi:+.{nd}f} {unit}; Wilcoxon p {p})")  # fmt: skip


@dataclass
class StudyResult:
    """Every run of a study and its aggregates.

    Attributes
    ----------
    spec : StudySpec
    metrics : ndarray, shape (A, S, N, 11)
        Per arm, scenario and draw, the metrics :data:`METRIC_COLUMNS` (SI units).
    factors : ndarray, shape (N, len(MISMATCH_FACTORS))
        Mismatch factors of each draw.
    sensor_seeds : ndarray of int, shape (N,)
        Sensor-noise seed of each draw.
    wall_time : float
        s, to run the study.
    """

    spec: StudySpec
    metrics: Array
    factors: Array
    sensor_seeds: NDArray[np.int64]
    wall_time: float = math.nan

    # ------------------------------------------------------------ indexing
    @property
    def arm_labels(self) -> list[str]:
        """Labels of the arms, in order."""
        return [a.label for a in self.spec.arms]

    @property
    def scenario_names(self) -> list[str]:
        """Names of the scenarios, in order."""
        return [s.name for s in self.spec.scenarios]

    def _arm(self, arm: int | str) -> int:
        if isinstance(arm, str):
            if arm not in self.arm_labels:
                raise ParameterError(f"no arm {arm!r}; the arms are {self.arm_labels}")
            return self.arm_labels.index(arm)
        if not 0 <= arm < len(self.spec.arms):
            raise ParameterError(f"arm index {arm} out of range 0..{len(self.spec.arms) - 1}")
        return int(arm)

    def _scen(self, scenario: int | str) -> int:
        if isinstance(scenario, str):
            if scenario not in self.scenario_names:
                raise ParameterError(
                    f"no scenario {scenario!r}; the scenarios are {self.scenario_names}"
                )
            return self.scenario_names.index(scenario)
        if not 0 <= scenario < len(self.spec.scenarios):
            raise ParameterError(f"scenario index {scenario} out of range")
        return int(scenario)

    @property
    def success(self) -> NDArray[np.bool_]:
        """Success of every run, shape (A, S, N) (:class:`~poise.sim.studies.Success`)."""
        out = np.empty(self.metrics.shape[:3], dtype=bool)
        for a, arm in enumerate(self.spec.arms):
            limit = get_preset(arm.twin_config().preset).params.motor.speed_limit
            out[a] = self.spec.success.of(self.metrics[a], limit)
        return out

    def column(self, arm: int | str, scenario: int | str, metric: str) -> Array:
        """One metric of every draw of ``(arm, scenario)``, shape (N,), SI units.

        Parameters
        ----------
        arm : int or str
            Index or label.
        scenario : int or str
            Index or name.
        metric : str
            A key of :data:`METRIC_COLUMNS`.

        Returns
        -------
        ndarray, shape (N,)
        """
        if metric not in _C:
            raise ParameterError(f"no metric {metric!r}; the metrics are {tuple(_C)}")
        return self.metrics[self._arm(arm), self._scen(scenario), :, _C[metric]]

    # ------------------------------------------------------------ aggregates
    def worst_draw(self, arm: int | str, scenario: int | str) -> int:
        """The draw of the worst run of ``(arm, scenario)``.

        Worst: a failure before a success; then the longest settling time (not settled
        counts as infinite); then the largest peak tilt; then the earliest end (the fastest
        fall).

        Parameters
        ----------
        arm : int or str
            Index of the arm (``0 .. A - 1``) or its label (:attr:`arm_labels`).
        scenario : int or str
            Index of the scenario (``0 .. S - 1``) or its name (:attr:`scenario_names`).

        Returns
        -------
        int
            The draw's index, in ``0 .. N - 1``.

        Raises
        ------
        ParameterError
            For an unknown arm or scenario.
        """
        a, s = self._arm(arm), self._scen(scenario)
        m, ok = self.metrics[a, s], self.success[a, s]
        settle = np.where(np.isfinite(m[:, _C["settling_time"]]), m[:, _C["settling_time"]],
                          np.inf)  # fmt: skip
        order = np.lexsort((-m[:, _C["t_end"]], m[:, _C["max_abs_theta"]], settle, ~ok))
        return int(order[-1])

    def draw(self, i: int) -> dict[str, Any]:
        """Draw ``i``: its sensor seed and factors (to re-run it).

        Parameters
        ----------
        i : int
            Index of the draw, in ``0 .. N - 1``.

        Returns
        -------
        dict
            ``draw`` (``i``), ``sensor_seed`` (int) and ``factors`` (each of
            :data:`~poise.sim.studies.MISMATCH_FACTORS` → its multiplier of the nominal value).
        """
        from poise.sim.studies import MISMATCH_FACTORS

        f = dict(zip(MISMATCH_FACTORS, self.factors[i].tolist(), strict=True))
        return {"draw": int(i), "sensor_seed": int(self.sensor_seeds[i]), "factors": f}

    def group(self, arm: int | str, scenario: int | str) -> dict[str, Any]:
        """Aggregates of ``(arm, scenario)`` over the draws.

        Parameters
        ----------
        arm : int or str
            Index of the arm (``0 .. A - 1``) or its label (:attr:`arm_labels`).
        scenario : int or str
            Index of the scenario (``0 .. S - 1``) or its name (:attr:`scenario_names`).

        Returns
        -------
        dict
            ``arm``, ``scenario``, ``n``, ``successes``, ``rate``, ``ci95`` (Wilson),
            ``fallen`` (count), one :func:`~poise.sim.study_stats.describe` per
            :data:`SUMMARY_METRICS` key (settling time, peak voltage and ``∫u² dt`` over the
            successful runs; peak tilt over all), and ``worst`` (:meth:`draw` of
            :meth:`worst_draw` with its metrics and success).
        """
        a, s = self._arm(arm), self._scen(scenario)
        m, ok = self.metrics[a, s], self.success[a, s]
        n, k = int(ok.size), int(ok.sum())
        out: dict[str, Any] = {
            "arm": self.arm_labels[a], "scenario": self.scenario_names[s], "n": n,
            "successes": k, "rate": k / n, "ci95": list(S.wilson_interval(k, n)),
            "fallen": int(np.sum(m[:, _C["fallen"]] != 0.0)),
        }  # fmt: skip
        for key, metric, scale, _unit, over in SUMMARY_METRICS:
            v = m[:, _C[metric]] * scale
            out[key] = S.describe(v[ok] if over == "success" else v)
        w = self.worst_draw(a, s)
        out["worst"] = {**self.draw(w), "success": bool(ok[w]),
                        "metrics": dict(zip(_C, m[w].tolist(), strict=True))}  # fmt: skip
        return out

    def compare(self, arm_a: int | str, arm_b: int | str, scenario: int | str) -> dict[str, Any]:
        """Paired comparison of two arms on the same draws of ``scenario``.

        Parameters
        ----------
        arm_a : int or str
            First arm (``a``): index (``0 .. A - 1``) or label (:attr:`arm_labels`).
        arm_b : int or str
            Second arm (``b``): index or label; differences are ``a − b``.
        scenario : int or str
            Index of the scenario (``0 .. S - 1``) or its name (:attr:`scenario_names`).

        Returns
        -------
        dict
            ``a``, ``b``, ``scenario``; ``mcnemar`` (:func:`~poise.sim.study_stats.mcnemar_test`
            on the successes), ``two_proportion`` (``z``, ``p_value``: the unpaired test, for
            reference); and, on the draws both arms recovered,
            :func:`~poise.sim.study_stats.paired_difference` of ``settling_s``, ``peak_u_V``
            and ``u_energy_V2s`` (``a − b``).
        """
        a, b, s = self._arm(arm_a), self._arm(arm_b), self._scen(scenario)
        ok = self.success
        oa, ob = ok[a, s], ok[b, s]
        n = int(oa.size)
        z, p = S.two_proportion_test(int(oa.sum()), n, int(ob.sum()), n)
        out: dict[str, Any] = {
            "a": self.arm_labels[a], "b": self.arm_labels[b], "scenario": self.scenario_names[s],
            "mcnemar": S.mcnemar_test(oa, ob), "two_proportion": {"z": z, "p_value": p},
        }  # fmt: skip
        both = oa & ob
        for key, metric, scale, _unit, _over in SUMMARY_METRICS[:3]:
            va = np.where(both, self.metrics[a, s, :, _C[metric]] * scale, np.nan)
            vb = np.where(both, self.metrics[b, s, :, _C[metric]] * scale, np.nan)
            out[key] = S.paired_difference(va, vb)
        return out

    # ------------------------------------------------------------ text
    def _scenario_verdict(self, s: int, alpha: float = 0.05) -> str:
        groups = [self.group(a, s) for a in range(len(self.spec.arms))]
        best = max(range(len(groups)), key=lambda i: (groups[i]["rate"],
                   -np.nan_to_num(groups[i]["settling_s"]["mean"], nan=np.inf)))  # fmt: skip
        g = groups[best]
        tied = [groups[o]["arm"] for o in range(len(groups))
                if o != best and groups[o]["successes"] == g["successes"]]  # fmt: skip
        others = [self.compare(best, o, s)["mcnemar"]["p_value"] for o in range(len(groups))
                  if o != best]  # fmt: skip
        if tied:
            who = " and ".join([g["arm"], *tied]) + " recover equally often"
        elif all(p < alpha for p in others):
            who = f"{g['arm']} recovers most often (significantly)"
        else:
            who = (
                f"{g['arm']} has the highest success rate, not significantly above every other arm"
            )

        parts = [f"{self.scenario_names[s]}: {who}, {_pct(g)}"]
        for o in range(len(groups)):
            if o == best:
                continue
            c = self.compare(best, o, s)
            go, mc = groups[o], c["mcnemar"]
            sig = "significant" if mc["p_value"] < alpha else "not significant"
            line = (f"; {go['arm']} {_pct(go)} (paired McNemar p {_fmt_p(mc['p_value'])}, "
                    f"{sig} at {alpha:g}: {mc['only_a']} draw(s) only {g['arm']} recovered, "
                    f"{mc['only_b']} only {go['arm']})")  # fmt: skip
            st, pu = c["settling_s"], c["peak_u_V"]
            if st["n"] >= 2:
                line += (
                    f"; on the {st['n']} draws both recovered, "
                    + _diff_text(st, g["arm"], go["arm"], "settles faster", "s", 3)
                    + ", "
                    + _diff_text(pu, g["arm"], go["arm"], "uses less peak voltage", "V", 2)
                )
            parts.append(line)
        return "".join(parts) + "."

    @property
    def verdict(self) -> str:
        """One sentence per scenario: which arm recovers more often, settles faster, uses less
        voltage, with the 95 % intervals and the paired tests' p-values."""
        m = self.spec.mismatch
        head = (f"Over {self.spec.n_draws} paired draws (±{100 * m.fraction:g} % "
                f"{m.distribution} mismatch of {len(m.factors)} factors, seed {self.spec.seed}), "
                "success rates with Wilson 95 % intervals. ")  # fmt: skip
        return head + " ".join(self._scenario_verdict(s) for s in range(len(self.spec.scenarios)))

    def table(self) -> str:
        """The aggregates as a text table (one block per scenario), then the verdict."""
        sp, mm = self.spec, self.spec.mismatch
        lines = [f"{sp.name}: {sp.n_draws} draws × {len(sp.arms)} arms × "
                 f"{len(sp.scenarios)} scenarios, mismatch ±{100 * mm.fraction:g} % "
                 f"{mm.distribution}, seed {sp.seed}"]  # fmt: skip
        head = (f"  {'arm':<14} {'success %':>9} {'95 % CI':>17} {'settle s':>8} {'± std':>6} "
                f"{'p50':>6} {'p95':>6} {'peak V':>6} {'∫u²dt':>7} {'tilt° p95':>9}"
                "  worst draw")  # fmt: skip
        for s, name in enumerate(self.scenario_names):
            lines += ["", name, head]
            for a in range(len(self.spec.arms)):
                g = self.group(a, s)
                st, w = g["settling_s"], g["worst"]
                ci = f"[{100 * g['ci95'][0]:.2f}, {100 * g['ci95'][1]:.2f}]"
                lines.append(
                    f"  {g['arm']:<14} {100 * g['rate']:9.2f} {ci:>17} "
                    f"{st['mean']:8.3f} {st['std']:6.3f} {st['p50']:6.3f} {st['p95']:6.3f} "
                    f"{g['peak_u_V']['mean']:6.2f} {g['u_energy_V2s']['mean']:7.2f} "
                    f"{g['peak_tilt_deg']['p95']:9.2f}  #{w['draw']} (seed {w['sensor_seed']}"
                    f"{', ok' if w['success'] else ', failed'})"
                )
        lines += ["", "verdict: " + self.verdict]
        if math.isfinite(self.wall_time):
            lines.append(f"({self.metrics[..., 0].size} runs in {self.wall_time:.1f} s)")
        return "\n".join(lines)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: the spec, every group, the pairwise comparisons, the verdict."""
        sp = self.spec
        arms = range(len(sp.arms))
        return {
            "study": sp.name, "n_draws": sp.n_draws, "seed": sp.seed,
            "mismatch": asdict(sp.mismatch), "success_criterion": asdict(sp.success),
            "arms": [asdict(a) for a in sp.arms],
            "scenarios": [asdict(s) for s in sp.scenarios],
            "groups": [self.group(a, s) for s in range(len(sp.scenarios)) for a in arms],
            "comparisons": [self.compare(a, b, s) for s in range(len(sp.scenarios))
                            for a in arms for b in arms if a < b],
            "verdict": self.verdict, "wall_time_s": self.wall_time,
            "runs": int(self.metrics[..., 0].size),
        }  # fmt: skip

    # ------------------------------------------------------------ re-run
    def rerun(self, arm: int | str, scenario: int | str, draw: int) -> ClosedLoopTrajectory:
        """Run draw ``draw`` of ``(arm, scenario)`` again with ``run_compiled`` (trajectory).

        Its :func:`~poise.sim.compiled.trajectory_metrics` equal ``metrics[arm, scenario,
        draw]``.

        Parameters
        ----------
        arm : int or str
            Index of the arm (``0 .. A - 1``) or its label (:attr:`arm_labels`).
        scenario : int or str
            Index of the scenario (``0 .. S - 1``) or its name (:attr:`scenario_names`).
        draw : int
            Index of the draw, in ``0 .. N - 1`` (e.g. :meth:`worst_draw`); its sensor seed and,
            with a mismatch, its true plant and IMU arms.

        Returns
        -------
        ClosedLoopTrajectory
            The run on the arm's nominal twin with its controller and estimator.

        Raises
        ------
        ParameterError
            For an unknown arm or scenario, or a draw out of range.
        """
        from poise.sim.compiled import run_compiled
        from poise.sim.studies import _twin, run_params

        a, s = self._arm(arm), self._scen(scenario)
        if not 0 <= draw < self.spec.n_draws:
            raise ParameterError(f"draw {draw} out of range 0..{self.spec.n_draws - 1}")
        sa = self.spec.arms[a]
        twin = _twin(sa)
        m = self.spec.mismatch
        params = (
            None if m.fraction == 0.0 or not m.factors else run_params(twin, self.factors[draw])
        )
        seed = int(self.sensor_seeds[draw])
        return run_compiled(twin, self.spec.scenarios[s], seed, controller=sa.controller,
                            estimator=sa.estimator, params=params)  # fmt: skip
