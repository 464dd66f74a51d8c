"""Capture region of the twin against control rate, sensing delay, PWM bits and noise level.

For each **setting** (one factor changed from the thesis twin at a time, :data:`CAPTURE_SWEEPS`)
and each controller, every initial tilt of a grid (:data:`DEFAULT_TILTS_DEG`; the nominal
twin's physical limit is 5.57°) runs on the same ``n_seeds`` draws
(:mod:`poise.sim.studies`: sensor-noise seeds, and mismatch if asked). The **capture angle**
of a setting is the largest grid tilt up to which every tilt recovers in at least
``threshold`` of the draws (default 90 %), reported with the success rate and its Wilson 95 %
interval at that tilt and at the next one. A grid, not a bisection: the same runs answer
every threshold and the rates are on a fixed set of tilts.

Settings: ``control_rate_hz`` (the IMUs sample at ``max(100 Hz, rate)``, an integer multiple;
the gains are redesigned for each period), ``sensing_delay`` (IMU samples), ``pwm_bits``
(0: no quantisation) and ``noise`` (``"off"``: no sensor noise, ``"white"``: white noise only,
without the motion-dependent accelerometer noise of (5.3), ``"thesis"``: both, the default).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from poise.plants.base import ParameterError
from poise.sim import study_stats as S
from poise.sim.studies import Arm, Mismatch, Progress, StudySpec, run_study
from poise.sim.study_result import StudyResult
from poise.sim.twin import recovery

__all__ = [
    "CAPTURE_SWEEPS",
    "BASELINE",
    "DEFAULT_TILTS_DEG",
    "CaptureResult",
    "capture_spec",
    "capture_region",
]

#: The values of each setting swept (one at a time from :data:`BASELINE`).
CAPTURE_SWEEPS: dict[str, tuple[Any, ...]] = {
    "control_rate_hz": (50, 100, 200, 500),
    "sensing_delay": (0, 1, 2, 4),
    "pwm_bits": (0, 4, 6, 8, 10),
    "noise": ("off", "white", "thesis"),
}
#: The thesis twin's setting.
BASELINE: dict[str, Any] = {"control_rate_hz": 100, "sensing_delay": 0, "pwm_bits": 8,
                            "noise": "thesis"}  # fmt: skip
#: Default grid of initial tilts, degrees (finer near the nominal physical limit, 5.57°).
DEFAULT_TILTS_DEG = (1.0, 2.0, 3.0, 4.0, 4.5, 5.0, 5.25, 5.5, 5.75, 6.0)
_CONTROLLER_LABEL = {"lqr": "LQR", "pid": "PID", "pid-tilt": "PID-tilt"}


def _config(setting: Mapping[str, Any]) -> tuple[tuple[str, Any], ...]:
    rate = float(setting["control_rate_hz"])
    cfg: dict[str, Any] = {"pwm_bits": int(setting["pwm_bits"]),
                           "sensing_delay": int(setting["sensing_delay"])}  # fmt: skip
    if rate != 100.0:
        imu = max(100.0, rate)
        if abs(imu / rate - round(imu / rate)) > 1e-9:
            raise ParameterError(f"control rate {rate:g} Hz does not divide 100 Hz")
        cfg.update(imu_rate_hz=imu, control_dt=1.0 / rate)
    noise = setting["noise"]
    if noise == "off":
        cfg["noise"] = False
    elif noise == "white":
        cfg["sharpness_noise"] = False
    elif noise != "thesis":
        raise ParameterError(f"noise must be 'off', 'white' or 'thesis'; got {noise!r}")
    return tuple(sorted(cfg.items()))


def _settings(sweeps: Mapping[str, Sequence[Any]]) -> list[tuple[str, dict[str, Any]]]:
    """``(label, setting)`` for the baseline and each swept value (baseline once)."""
    unknown = sorted(set(sweeps) - set(BASELINE))
    if unknown:
        raise ParameterError(f"unknown sweep(s) {unknown}; expected some of {tuple(BASELINE)}")
    out = [("baseline", dict(BASELINE))]
    for key, values in sweeps.items():
        for v in values:
            if v != BASELINE[key]:
                out.append((f"{key}={v}", {**BASELINE, key: v}))
    return out


def capture_spec(
    n_seeds: int = 100,
    *,
    controllers: Sequence[str] = ("lqr", "pid"),
    sweeps: Mapping[str, Sequence[Any]] | None = None,
    tilts_deg: Sequence[float] | None = None,
    mismatch: float | Mismatch = 0.0,
    seed: int = 0,
    duration: float = 4.0,
) -> tuple[StudySpec, list[dict[str, Any]]]:
    """The capture study as data: the spec and, per arm, its setting and controller.

    One arm per (setting, controller): the baseline, then each swept value, each with every
    controller (LQR or PID, estimator ``"kalman"``); one recovery scenario per grid tilt.

    Parameters
    ----------
    n_seeds : int, default 100
        Draws per (setting, controller, tilt), the same for every arm and tilt (>= 1).
    controllers : sequence of str, default ("lqr", "pid")
        Controllers compared, of :data:`~poise.sim.twin_control.CONTROLLERS`.
    sweeps : mapping of str to sequence, optional
        Setting → values swept one at a time from :data:`BASELINE` (keys of
        :data:`BASELINE`: ``control_rate_hz`` in Hz dividing 100 Hz or a multiple of it,
        ``sensing_delay`` in IMU samples, ``pwm_bits`` (0: none), ``noise`` ``"off"``,
        ``"white"`` or ``"thesis"``); default :data:`CAPTURE_SWEEPS`.
    tilts_deg : sequence of float, optional
        Initial tilts tried, degrees (finite, > 0; sorted here); default
        :data:`DEFAULT_TILTS_DEG`.
    mismatch : float or Mismatch, default 0
        Model mismatch of the draws: relative half-width, uniform on every factor (0:
        nominal), or a :class:`~poise.sim.studies.Mismatch`.
    seed : int, default 0
        Study seed (>= 0).
    duration : float, default 4
        Simulated time of each run after the release, s (> 0).

    Returns
    -------
    spec : StudySpec
        Named ``"capture"``; arms labelled ``"<controller> <setting label>"``, scenarios the
        recoveries from the sorted tilts.
    info : list of dict
        Per arm, in order: ``label`` (``"baseline"`` or ``"<key>=<value>"``), ``setting`` (the
        full setting, a dict keyed as :data:`BASELINE`) and ``controller``.

    Raises
    ------
    ParameterError
        For an unknown sweep key, a control rate that does not divide 100 Hz, an unknown noise
        level, bad tilts, or a value :class:`~poise.sim.studies.StudySpec` rejects.
    """
    sweeps = CAPTURE_SWEEPS if sweeps is None else sweeps
    tilts = np.asarray(DEFAULT_TILTS_DEG if tilts_deg is None else tilts_deg, dtype=float)
    if tilts.size == 0 or np.any(~np.isfinite(tilts)) or np.any(tilts <= 0):
        raise ParameterError(f"tilts_deg must be finite tilts > 0 degrees; got {tilts.tolist()}")
    tilts = np.sort(tilts)
    arms, info = [], []
    for label, setting in _settings(sweeps):
        for c in controllers:
            arms.append(Arm(f"{_CONTROLLER_LABEL.get(c, c)} {label}", c, "kalman",
                            _config(setting)))  # fmt: skip
            info.append({"label": label, "setting": setting, "controller": c})
    mm = mismatch if isinstance(mismatch, Mismatch) else Mismatch(float(mismatch))
    scen = tuple(recovery(float(t), duration) for t in tilts)
    return StudySpec("capture", tuple(arms), scen, int(n_seeds), mm, int(seed)), info


@dataclass
class CaptureResult:
    """The capture study's runs (:class:`~poise.sim.study_result.StudyResult`) and reading.

    Attributes
    ----------
    study : StudyResult
        Arms = settings × controllers, scenarios = recoveries from each grid tilt.
    arms : list of dict
        Per arm: ``label`` (of the setting), ``setting``, ``controller``.
    tilts_deg : ndarray, shape (T,)
    threshold : float
        Success rate a tilt needs to count as captured.
    """

    study: StudyResult
    arms: list[dict[str, Any]]
    tilts_deg: np.ndarray
    threshold: float = 0.9

    def rates(self) -> np.ndarray:
        """Success rate per arm and tilt, shape (A, T)."""
        return self.study.success.mean(axis=2)

    def capture(self, arm: int) -> dict[str, Any]:
        """Capture angle of arm ``arm`` (module docstring) with the rates around it.

        Parameters
        ----------
        arm : int
            Index of the arm (a (setting, controller) pair) in :attr:`arms`, in
            ``0 .. len(arms) - 1``.

        Returns
        -------
        dict
            The arm's ``label``, ``setting`` and ``controller``; ``arm`` (its study label);
            ``capture_deg`` (largest grid tilt, degrees, up to which every tilt recovers in at
            least :attr:`threshold` of the draws; 0 if the smallest does not); ``at`` and
            ``next`` (``tilt_deg``, ``rate`` in [0, 1] and Wilson ``ci95`` at that tilt and at
            the next one, or None beyond the grid).
        """
        ok = self.study.success[arm]  # (T, N)
        n = ok.shape[1]
        k = ok.sum(axis=1)
        good = k >= self.threshold * n
        j = int(np.argmin(good)) if not good.all() else len(good)  # first tilt that fails
        at = j - 1
        out = {**self.arms[arm], "arm": self.study.arm_labels[arm],
               "capture_deg": float(self.tilts_deg[at]) if at >= 0 else 0.0}  # fmt: skip
        for key, t in (("at", at), ("next", j)):
            if 0 <= t < len(k):
                lo, hi = S.wilson_interval(int(k[t]), n)
                out[key] = {"tilt_deg": float(self.tilts_deg[t]), "rate": float(k[t] / n),
                            "ci95": [lo, hi]}  # fmt: skip
            else:
                out[key] = None
        return out

    def table(self) -> str:
        """Capture angle per setting (rows) and controller (columns)."""
        caps = [self.capture(a) for a in range(len(self.arms))]
        ctrls = list(dict.fromkeys(c["controller"] for c in caps))
        labels = list(dict.fromkeys(c["label"] for c in caps))
        n = self.study.spec.n_draws
        lo, hi = self.tilts_deg.min(), self.tilts_deg.max()
        lines = [f"capture region: largest tilt up to which every grid tilt recovers in >= "
                 f"{100 * self.threshold:g} % of {n} draws (grid {lo:g}° to {hi:g}°; "
                 "rate and Wilson 95 % CI at the next tilt)", ""]  # fmt: skip
        lines.append(f"  {'setting':<22}" + "".join(f" {_CONTROLLER_LABEL.get(c, c) + ' °':>8} "
                     f"{'next: rate [CI]':>24}" for c in ctrls))  # fmt: skip
        for lab in labels:
            row = f"  {lab:<22}"
            for c in ctrls:
                cap = next(x for x in caps if x["label"] == lab and x["controller"] == c)
                nx = cap["next"]
                tail = "—" if nx is None else (f"{nx['tilt_deg']:g}°: {100 * nx['rate']:.0f} % "
                       f"[{100 * nx['ci95'][0]:.0f}, {100 * nx['ci95'][1]:.0f}]")  # fmt: skip
                row += f" {cap['capture_deg']:8.1f} {tail:>24}"
            lines.append(row)
        if math.isfinite(self.study.wall_time):
            lines.append(
                f"({self.study.metrics[..., 0].size} runs in {self.study.wall_time:.1f} s)"
            )
        return "\n".join(lines)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: per arm the capture angle and the success rate of every tilt."""
        r, sp = self.rates(), self.study.spec
        n = sp.n_draws
        out = []
        for a in range(len(self.arms)):
            k = self.study.success[a].sum(axis=1)
            out.append({**self.capture(a), "rates": [
                {"tilt_deg": float(t), "rate": float(r[a, i]),
                 "ci95": list(S.wilson_interval(int(k[i]), n))}
                for i, t in enumerate(self.tilts_deg)]})  # fmt: skip
        return {"study": "capture", "n_draws": n, "seed": sp.seed, "threshold": self.threshold,
                "mismatch": sp.mismatch.fraction, "tilts_deg": self.tilts_deg.tolist(),
                "arms": out, "wall_time_s": self.study.wall_time}  # fmt: skip


def capture_region(
    n_seeds: int = 100,
    *,
    controllers: Sequence[str] = ("lqr", "pid"),
    sweeps: Mapping[str, Sequence[Any]] | None = None,
    tilts_deg: Sequence[float] | None = None,
    mismatch: float | Mismatch = 0.0,
    threshold: float = 0.9,
    seed: int = 0,
    duration: float = 4.0,
    client: Any = None,
    progress: Progress | None = None,
    chunk: int = 250,
) -> CaptureResult:
    """The capture region of each controller against each setting (module docstring).

    Parameters
    ----------
    n_seeds : int, default 100
        Draws per (setting, controller, tilt).
    controllers : sequence of str, default ("lqr", "pid")
    sweeps : mapping of str to sequence, optional
        Setting → values (keys of :data:`BASELINE`); default :data:`CAPTURE_SWEEPS`.
    tilts_deg : sequence of float, optional
        Initial tilts tried, degrees (> 0); default :data:`DEFAULT_TILTS_DEG`.
    mismatch : float or Mismatch, default 0
        Model mismatch of the draws (:class:`~poise.sim.studies.Mismatch`; 0: nominal).
    threshold : float, default 0.9
        Success rate that counts as captured, in (0, 1].
    seed, duration, client, progress, chunk
        As :func:`~poise.sim.studies.pid_vs_lqr`.

    Returns
    -------
    CaptureResult
    """
    if not 0.0 < threshold <= 1.0:
        raise ParameterError(f"threshold must lie in (0, 1]; got {threshold!r}")
    spec, info = capture_spec(n_seeds, controllers=controllers, sweeps=sweeps,
                              tilts_deg=tilts_deg, mismatch=mismatch, seed=seed,
                              duration=duration)  # fmt: skip
    res = run_study(spec, client=client, progress=progress, chunk=chunk)
    tilts = np.array([math.degrees(s.tilt0) for s in spec.scenarios])
    return CaptureResult(res, info, tilts, threshold)
