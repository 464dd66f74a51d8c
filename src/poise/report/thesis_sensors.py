"""The report's calibration section: thesis 5.1–5.2 (Figs 21–26, Tables 1–2) on simulated runs.

The thesis prototype's IMUs (:func:`poise.sensors.thesis_prototype_imu`, whose errors are the
thesis's figures) are put through the thesis's own procedures, simulated with exact truth
(:mod:`poise.sensors.scenarios`), and calibrated by :mod:`poise.calibrate`:

- gyro bias and noise from a rest (Fig 21), scale from a 90° turn (Fig 22);
- accelerometer extremes in a slow six-face tumble → zero-state error and scale per axis
  (Fig 23, Tables 1 and 2);
- the accelerometer angle's error in smooth and sharp oscillations (Figs 24–25) and the
  regression of its variance on the motion sharpness (5.2–5.3, Fig 26).

The figures are those ``poise calibrate`` and ``poise noise`` write (:mod:`poise.calibrate.
figures`) where one exists, so a reader's own log gives the same picture.
"""

from __future__ import annotations

import base64
import math
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from poise.conventions import GRAVITY  # noqa: E402
from poise.report.model import Comparison, Figure, Section, Table, png_data_uri  # noqa: E402

__all__ = ["GyroCalibrationRun", "calibration_section", "SHARPNESS_FREQUENCIES_HZ"]

FS = 100.0
R2D = 180.0 / math.pi
#: Oscillation frequencies of the sharpness recordings (amplitude 0.5 rad), Hz.
SHARPNESS_FREQUENCIES_HZ = (0.15, 0.3, 0.45, 0.6, 0.75, 0.9)
#: (m/s²)² of acceleration error → deg² of tilt-angle error (an error ⟂ gravity of g·δθ).
_DEG2_PER_SI = 1.0 / (GRAVITY * math.pi / 180.0) ** 2


def _file_uri(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode("ascii")


@dataclass(frozen=True)
class GyroCalibrationRun:
    """poise's figures from the simulated gyro procedure (SI units).

    Attributes
    ----------
    bias : ndarray, shape (3,)
        Rest mean, rad/s.
    variance : ndarray, shape (3,)
        Rest variance, (rad/s)².
    turn_measured : float
        The 90° turn integrated from the bias-corrected gyro, rad.
    scale : float
        ``turn_measured / (π/2)``.
    """

    bias: np.ndarray
    variance: np.ndarray
    turn_measured: float
    scale: float


def _gyro(seed: int, tmp: Path) -> tuple[GyroCalibrationRun, list[Figure]]:
    from poise.calibrate import detect_static, gyro_bias_from_rest, gyro_scale_from_rotation
    from poise.calibrate.figures import gyro_angle_figure, noise_figure
    from poise.calibrate.gyro import integrate_rate
    from poise.calibrate.noise import noise_statistics
    from poise.sensors import (
        RigidBodyMotion,
        concatenate_motions,
        simulate_imu,
        smooth_turn,
        thesis_prototype_imu,
    )

    q0 = np.array([1.0, 0, 0, 0])
    turn = smooth_turn(q0, [0, 1, 0], math.pi / 2, 3.0, FS)
    motion = concatenate_motions(
        [RigidBodyMotion.static(q0, 30.0, FS), turn, RigidBodyMotion.static(turn.q[-1], 5.0, FS)],
        FS,
    )
    r = simulate_imu(motion, thesis_prototype_imu(1), seed=seed)
    st = detect_static(r.gyr, r.acc, FS)
    gb = gyro_bias_from_rest(r.gyr, st.mask)
    seg = slice(st.segments[0][1], st.segments[-1][0])
    sc = gyro_scale_from_rotation(r.gyr[seg], 1 / FS, math.pi / 2, bias=gb.bias)
    run = GyroCalibrationRun(gb.bias, gb.variance, float(sc.measured[0, 1]), float(sc.scale[1]))
    s0, e0 = st.segments[0]
    rest = r.gyr[s0:e0]
    p21 = noise_figure(r.t[s0:e0], rest, noise_statistics(rest), tmp / "f21.png", unit="°/s",
                       scale=R2D)  # fmt: skip
    raw = integrate_rate(r.gyr, 1 / FS)[:, 1] * R2D
    cal = integrate_rate((r.gyr - gb.bias) / np.array([1.0, run.scale, 1.0]), 1 / FS)[:, 1] * R2D
    p22 = gyro_angle_figure(r.t, raw, cal, 90.0, tmp / "f22.png")
    cmd = "poise calibrate gyro LOG -o calib.json --angle-deg 90 --axis y"
    figs = [
        Figure(
            "Fig. 21",
            "Gyroscope static measurements and their histogram",
            _file_uri(p21),
            f"The first {len(rest) / FS:.0f} s rest of a simulated thesis IMU 1 (100 Hz): per "
            f"axis the samples and the histogram with its Gaussian fit. On y: mean "
            f"{gb.bias[1] * R2D:.3f} °/s, variance {gb.variance[1] * R2D**2:.4f} (°/s)².",
            f"poise noise LOG --sensor gyr  (or {cmd})",
        ),
        Figure(
            "Fig. 22",
            "Orientation from the gyroscope before and after calibration, against the reference",
            _file_uri(p22),
            f"A 90° turn about y between two rests. Raw: the bias makes the angle drift "
            f"({raw[-1]:.1f}° at the end); bias removed, the turn integrates to "
            f"{run.turn_measured * R2D:.2f}° → scale {run.scale:.4f}; both removed: 90°.",
            cmd,
        ),
    ]
    return run, figs


def _accel(seed: int, tmp: Path) -> tuple[list[Figure], list[Table], dict]:
    from poise.calibrate import accel_minmax
    from poise.calibrate.figures import minmax_figure
    from poise.sensors import THESIS_ACCEL_TABLES, simulate_imu, six_face_rotation
    from poise.sensors import thesis_prototype_imu as imu_of

    figs, tables, data = [], [], {}
    motion = six_face_rotation(FS, math.radians(5.0))
    for which in (1, 2):
        r = simulate_imu(motion, imu_of(which), seed=seed + 20 + which)
        res = accel_minmax(r.acc)
        printed = THESIS_ACCEL_TABLES[which]
        rows = []
        for i, ax in enumerate("xyz"):
            pos, neg, zse, scl = printed[ax]
            rows.append((
                f"{ax.upper()} axis",
                f"{res.positive[i]:.2f} ({pos:.2f})",
                f"{res.negative[i]:.2f} ({neg:.2f})",
                f"{res.zero_state_error[i]:.2f} ({zse:.2f})",
                f"{res.scale[i]:.3f} ({scl:.2f})",
            ))  # fmt: skip
        data[f"acc{which}"] = {
            "positive": res.positive.tolist(), "negative": res.negative.tolist(),
            "zero_state_error": res.zero_state_error.tolist(), "scale": res.scale.tolist(),
        }  # fmt: skip
        slip = (
            " Table 2's printed Z scale '9.99' is a slip: its own extremes give "
            "(9.65 + 9.92)/(2g) = 0.998; its X row's derived cells do not follow from its "
            "extremes either (1.03 and −0.145, printed 1.04 and −0.16)."
            if which == 2
            else ""
        )
        tables.append(
            Table(
                f"Table {which}",
                f"Maximum values of acceleration, zero-state bias and scaling error, "
                f"accelerometer {which}",
                (
                    f"Acc {which}",
                    "Positive (m/s²)",
                    "Negative (m/s²)",
                    "Zero state error (m/s²)",
                    "Scaling error",
                ),  # fmt: skip
                tuple(rows),
                "poise's figure from a simulated slow tumble (5 °/s through all six faces) of "
                f"the thesis IMU {which}, the thesis's printed value in brackets. Zero-state "
                "error = (pos + neg)/2, scale = (pos − neg)/(2g), with the extremes from a "
                "parabola fitted around each peak (less biased by noise than the raw "
                f"maximum).{slip}",
                "poise calibrate accel LOG -o calib.json",
            )
        )
        if which == 1:
            p = minmax_figure(r.t, r.acc, res, tmp / "f23.png")
            figs.append(
                Figure(
                    "Fig. 23",
                    "Acceleration measurement during the slow rotation",
                    _file_uri(p),
                    "Accelerometer 1 in the simulated tumble; each axis reaches ±g (its "
                    "extreme, marked) where the other two cross zero.",
                    "poise calibrate accel LOG -o calib.json",
                )
            )
    return figs, tables, data


def _tilt_error(freq: float, seed: int, imu: object) -> tuple[np.ndarray, np.ndarray, object]:
    from poise.sensors import oscillation, simulate_imu

    m = oscillation([1.0, 0, 0, 0], [0, 1, 0], 0.5, freq, 40.0, FS)
    r = simulate_imu(m, imu, seed=seed)
    acc = (r.acc - imu.acc.bias) / imu.acc.scale  # calibrated with the true constants
    theta_acc = np.arctan2(-acc[:, 0], acc[:, 2])
    theta = 0.5 * np.sin(2 * math.pi * freq * r.t)
    return r.t, theta_acc - theta, r


def _sharpness(seed: int) -> tuple[list[Figure], list[Comparison], dict]:
    from poise.calibrate import gyro_bias_from_rest, sharpness_regression
    from poise.sensors import RigidBodyMotion, simulate_imu, thesis_prototype_imu
    from poise.sensors.presets import THESIS_SHARPNESS_INTERCEPT, THESIS_SHARPNESS_SLOPE

    imu = thesis_prototype_imu(1)
    gcal = np.linalg.inv(imu.gyr.matrix)  # the gyro calibrated first (its scale inflates ᾱ²)
    rest = simulate_imu(RigidBodyMotion.static([1.0, 0, 0, 0], 20.0, FS), imu, seed=seed + 99)
    noise_var = gyro_bias_from_rest(rest.gyr @ gcal.T).variance
    errs, gyrs, angle_errs = [], [], {}
    for k, f in enumerate(SHARPNESS_FREQUENCIES_HZ):
        t, e_theta, r = _tilt_error(f, seed + k, imu)
        errs.append(r.acc - (r.acc_true @ imu.acc.matrix.T + imu.acc.bias))
        gyrs.append(r.gyr @ gcal.T)
        angle_errs[f] = (t, e_theta)
    sm = sharpness_regression(errs, gyrs, 1 / FS, gyro_noise_var=noise_var)
    slope, icpt = sm.slope * _DEG2_PER_SI, sm.intercept * _DEG2_PER_SI
    figs = []
    for f, label, kind in ((SHARPNESS_FREQUENCIES_HZ[0], "Fig. 24", "smooth"),
                           (SHARPNESS_FREQUENCIES_HZ[-1], "Fig. 25", "sharp")):  # fmt: skip
        t, e = angle_errs[f]
        e_deg = e * R2D
        fig, ax = plt.subplots(1, 2, figsize=(10, 3.2), constrained_layout=True,
                               gridspec_kw={"width_ratios": (2.2, 1)})  # fmt: skip
        ax[0].plot(t, e_deg, "C1", lw=0.5)
        ax[0].set(title=f"{kind} motion: ±0.5 rad at {f:g} Hz", xlabel="t (s)",
                  ylabel="accelerometer angle − truth (°)")  # fmt: skip
        ax[1].hist(e_deg, bins=50, density=True, color="C1", alpha=0.7)
        sd = float(np.std(e_deg))
        xs = np.linspace(e_deg.min(), e_deg.max(), 200)
        ax[1].plot(xs, np.exp(-0.5 * (xs / sd) ** 2) / (sd * math.sqrt(2 * math.pi)), "k", lw=1)
        ax[1].set(title=f"histogram, σ² = {sd * sd:.3f} deg²", xlabel="error (°)")
        for a in ax:
            a.grid(True, alpha=0.3)
        figs.append(
            Figure(
                label,
                f"Accelerometer angle error for {kind} motion, and its histogram",
                png_data_uri(fig),
                "Tilt from one calibrated accelerometer at the pivot minus the exact angle (the "
                "thesis used a complementary-filter angle as the reference; the simulation "
                "knows the truth).",
                "python -c 'from poise.sensors import oscillation' …  (see "
                "poise.report.thesis_sensors)",
            )
        )
    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    a2 = sm.alpha2
    ax.plot(a2, sm.variance * _DEG2_PER_SI, "C0o", label="simulated recordings")
    xs = np.linspace(0, a2.max() * 1.05, 50)
    ax.plot(xs, slope * xs + icpt, "C0", label=f"poise fit {slope:.4f} ᾱ² + {icpt:.4f}")
    ax.plot(xs, THESIS_SHARPNESS_SLOPE * xs + THESIS_SHARPNESS_INTERCEPT, "k--", lw=1,
            label="thesis (5.3) 0.078 ᾱ² + 0.1442")  # fmt: skip
    ax.set(xlabel="ᾱ² ((rad/s²)²)", ylabel="σ²_acc (deg²)",
           title="Accelerometer noise variance against the sharpness")  # fmt: skip
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    figs.append(
        Figure(
            "Fig. 26",
            "Relation between noise variance and the sharpness parameter",
            png_data_uri(fig),
            f"{len(a2)} oscillations (0.15–0.9 Hz, 40 s each); ᾱ² (5.2, mean over samples, "
            f"gyro noise removed), weighted least squares, R² = {sm.r2:.3f}.",
            "poise.calibrate.sharpness_regression(errors, gyros, dt)",
        )
    )
    note = "regression on 6 simulated oscillations (poise.calibrate.sharpness_regression)"
    comps = [
        Comparison(
            "σ²_acc slope (deg² per (rad/s²)²)",
            THESIS_SHARPNESS_SLOPE,
            slope,
            "(5.3), Fig. 26",
            note,
        ),  # fmt: skip
        Comparison(
            "σ²_acc at rest (deg²)", THESIS_SHARPNESS_INTERCEPT, icpt, "(5.3), Fig. 26", note
        ),  # fmt: skip
    ]
    return figs, comps, {"slope_deg2": slope, "intercept_deg2": icpt, "r2": sm.r2}


def calibration_section(seed: int = 0) -> tuple[Section, GyroCalibrationRun]:
    """Thesis 5.1–5.2 on simulated runs: Figs 21–26, Tables 1–2, the numbers beside the thesis's.

    Parameters
    ----------
    seed : int, default 0
        Base noise seed of the simulated recordings.

    Returns
    -------
    section : Section
        Key ``"calibration"``.
    gyro : GyroCalibrationRun
        The gyro constants found (the fusion section calibrates with them).
    """
    from poise.sensors.presets import (
        THESIS_GYRO_BIAS_DEG_S,
        THESIS_GYRO_SCALE,
        THESIS_GYRO_VARIANCE_DEG2_S2,
    )

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="poise-report-") as d:
        tmp = Path(d)
        gyro, gfigs = _gyro(seed, tmp)
        afigs, tables, adata = _accel(seed, tmp)
    sfigs, scomps, sdata = _sharpness(seed)
    how = "simulated 30 s rest of the thesis IMU (poise.calibrate.gyro_bias_from_rest)"
    comps = [
        Comparison(
            "gyro bias on y (°/s)", THESIS_GYRO_BIAS_DEG_S, gyro.bias[1] * R2D, "5.1, Fig. 21", how
        ),  # fmt: skip
        Comparison(
            "gyro noise variance σ² ((°/s)²)",
            THESIS_GYRO_VARIANCE_DEG2_S2,
            gyro.variance[1] * R2D**2,
            "5.1, Fig. 21",
            how,
        ),  # fmt: skip
        Comparison(
            "90° turn integrated (°)",
            91.5,
            gyro.turn_measured * R2D,
            "5.1, Fig. 22",
            "bias-corrected gyro over the simulated turn",
        ),  # fmt: skip
        Comparison(
            "gyro scale Δscal",
            THESIS_GYRO_SCALE,
            gyro.scale,
            "5.1, Fig. 22",
            "poise.calibrate.gyro_scale_from_rotation",
            5,
        ),  # fmt: skip
        *scomps,
    ]
    section = Section(
        "calibration",
        "Sensor calibration and noise (thesis 5.1–5.2, Figs 21–26, Tables 1–2)",
        "The thesis's error model X_meas = Δscal (X_real + Δsteady) (5.1) with its own figures "
        "is poise's preset of the prototype IMUs (poise.sensors.thesis_prototype_imu). Each "
        "procedure of 5.1–5.2 is simulated on it with exact truth and calibrated by "
        "poise.calibrate: the numbers below are what poise recovers, beside what the thesis "
        "measured. Agreement checks the procedures (a recovered figure equals the one put in, "
        "within its noise); it is not a second measurement of the prototype.",
        figures=gfigs + afigs + sfigs,
        tables=tables,
        comparisons=comps,
        data={
            "gyro": {
                "bias_rad_s": gyro.bias.tolist(),
                "variance_rad2_s2": gyro.variance.tolist(),
                "turn_rad": gyro.turn_measured,
                "scale": gyro.scale,
            },
            **adata,
            "sharpness": sdata,
        },  # fmt: skip
        seconds=time.perf_counter() - t0,
    )
    return section, gyro
