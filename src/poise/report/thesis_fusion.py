"""The report's fusion sections: the filter comparison (thesis Fig 28) and running times (Fig 29).

Fig 28: the twin's two IMUs (:class:`poise.sim.twin_sensors.TwinSensors`, the thesis's errors,
lever arms d1, d2 with μ = 4.17) read a hand-like motion of the face — a rest, a smooth swing,
a sharp shake, a rest — and the angle is taken from the accelerometer pair (5.5), from the
gyroscope alone (raw and calibrated), and from the complementary (c = 0.97, 3.37–3.40) and
Kalman (5.6–5.9) filters, calibrated with the constants the calibration section found.

Fig 29: the running time of one step of each filter, in Python (poise's numba kernels, and the
per-sample ``update`` call) and on the simulated ATmega328P of the Arduino UNO (the firmware's
Timer1 cycle counts on simavr, :mod:`poise.hardware.cycles`). Without the AVR toolchain the
section says so instead of failing.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from poise.report.model import Comparison, Figure, Section, Table, png_data_uri  # noqa: E402

__all__ = ["filter_comparison_section", "timing_section", "hand_motion", "THESIS_RATIO"]

R2D = 180.0 / math.pi
DT = 0.01
#: Thesis Fig. 29: the Kalman filter's running time over the complementary filter's.
THESIS_RATIO = 3.24


def hand_motion(duration: float = 30.0, fine_hz: float = 1000.0) -> tuple[np.ndarray, ...]:
    """The face moved by hand: rest, a smooth ±20° swing at 0.25 Hz, a sharp ±8° shake at 2 Hz.

    Parameters
    ----------
    duration : float, default 30
        Length in s (the swing spans 12–48 % of it, the shake 55–75 %).
    fine_hz : float, default 1000
        Rate of the fine grid the derivatives are taken on, Hz (sampled down to 100 Hz).

    Returns
    -------
    t, theta, rate, accel : ndarray, shape (N,)
        Times (s, 100 Hz) and the tilt from the upright (rad), its rate (rad/s) and
        angular acceleration (rad/s²).
    """
    tf = np.arange(int(round(duration * fine_hz))) / fine_hz

    def window(a: float, b: float) -> np.ndarray:
        x = np.clip((tf - a * duration) / ((b - a) * duration), 0.0, 1.0)
        return np.sin(math.pi * x) ** 2

    th = np.radians(20.0) * window(0.12, 0.48) * np.sin(2 * math.pi * 0.25 * tf)
    th += np.radians(8.0) * window(0.55, 0.75) * np.sin(2 * math.pi * 2.0 * tf)
    rate = np.gradient(th, 1 / fine_hz)
    acc = np.gradient(rate, 1 / fine_hz)
    k = slice(None, None, int(round(fine_hz * DT)))
    return tf[k], th[k], rate[k], acc[k]


def _rmse_deg(x: np.ndarray, ref: np.ndarray) -> float:
    return float(np.sqrt(np.mean((x - ref) ** 2)) * R2D)


def filter_comparison_section(
    seed: int = 0,
    gyro_bias: float | None = None,
    gyro_scale: float | None = None,
    acc_cal: dict | None = None,
) -> Section:
    """Fig 28: angle from the accelerometers, the gyroscope, and the two filters.

    Parameters
    ----------
    seed : int, default 0
        Sensor-noise seed.
    gyro_bias : float, optional
        Gyro y bias in rad/s used for the calibration (default: the thesis's, −1.764 °/s).
    gyro_scale : float, optional
        Gyro y scale (default the thesis's 1.0167).
    acc_cal : dict, optional
        ``{"acc1": {"zero_state_error": [3], "scale": [3]}, "acc2": …}`` (m/s², –) from the
        calibration section (default: the thesis's tables).

    Returns
    -------
    Section
        Key ``"fusion"``.
    """
    from poise.fusion.complementary1d import Complementary1D, Complementary1DParams
    from poise.fusion.kalman1d import ThetaBiasKF, ThetaBiasKFParams
    from poise.measure.dual_accel import pendulum_angle_dual_accel
    from poise.sensors.presets import THESIS_GYRO_BIAS_DEG_S, THESIS_GYRO_SCALE, thesis_accel_table
    from poise.sim.twin import DigitalTwin, TwinConfig
    from poise.sim.twin_control import dual_accel_angle_std
    from poise.sim.twin_sensors import TwinSensors

    t0 = time.perf_counter()
    twin = DigitalTwin(TwinConfig(calibration="raw"))
    spec = twin.sensor_spec
    sensors = TwinSensors(spec, twin.preset.params.gravity)
    sensors.reset(seed)
    t, th, rate, acc = hand_motion()
    z = np.zeros(3)
    y = np.array(
        [
            sensors.sample(tk, np.array([a, b, 0.0]), np.array([b, c, 0.0]), z)
            for tk, a, b, c in zip(t, th, rate, acc, strict=True)
        ]  # fmt: skip
    )
    gb = math.radians(THESIS_GYRO_BIAS_DEG_S) if gyro_bias is None else gyro_bias
    gs = THESIS_GYRO_SCALE if gyro_scale is None else gyro_scale
    cal = []
    for which, cols in ((1, slice(0, 3)), (2, slice(3, 6))):
        if acc_cal is not None:
            b = np.asarray(acc_cal[f"acc{which}"]["zero_state_error"])
            s = np.asarray(acc_cal[f"acc{which}"]["scale"])
        else:
            s, b = thesis_accel_table(which)
        cal.append((y[:, cols] - b) / s)
    mu = spec.d1 / spec.d2
    theta_acc = pendulum_angle_dual_accel(cal[0], cal[1], mu).theta - math.pi
    theta_acc = (theta_acc + math.pi) % (2 * math.pi) - math.pi
    w_raw = y[:, 7]
    w = (w_raw - gb) / gs
    gyro_raw = np.concatenate([[0.0], np.cumsum(w_raw[1:]) * DT])
    gyro_cal = np.concatenate([[0.0], np.cumsum(w[1:]) * DT])
    comp = Complementary1D(Complementary1DParams(gain=0.97), dt=DT).run(w, theta_acc).angle
    kf = ThetaBiasKF(ThetaBiasKFParams(accel_angle_std=dual_accel_angle_std(mu)), dt=DT)
    kal = kf.run(w, theta_acc).angle
    fig, ax = plt.subplots(2, 1, figsize=(10, 6.2), constrained_layout=True, sharex=True,
                           gridspec_kw={"height_ratios": (2.2, 1)})  # fmt: skip
    ax[0].plot(t, np.degrees(theta_acc), color="0.65", lw=0.6, label="accelerometer pair (5.5)")
    ax[0].plot(t, np.degrees(gyro_raw), "C3", lw=1.0, label="gyroscope, raw (integrated)")
    ax[0].plot(t, np.degrees(gyro_cal), "C1", lw=1.0, label="gyroscope, calibrated")
    ax[0].plot(t, np.degrees(comp), "C0", lw=1.1, label="complementary c = 0.97")
    ax[0].plot(t, np.degrees(kal), "C2", lw=1.1, ls="--", label="Kalman [θ, b]")
    ax[0].plot(t, np.degrees(th), "k", lw=0.8, label="truth")
    ax[0].set(ylabel="tilt (°)", ylim=(-35, 35),
              title="Angle of the face moved by hand (twin IMUs, thesis errors)")  # fmt: skip
    ax[0].legend(fontsize=7, ncol=3, loc="upper left")
    ax[1].plot(t, np.degrees(comp - th), "C0", lw=0.8, label="complementary − truth")
    ax[1].plot(t, np.degrees(kal - th), "C2", lw=0.8, label="Kalman − truth")
    ax[1].set(xlabel="t (s)", ylabel="error (°)")
    ax[1].legend(fontsize=7)
    for a in ax:
        a.grid(True, alpha=0.3)
    segs = {"whole run": slice(None), "smooth swing": (t > 3.6) & (t < 14.4),
            "sharp shake": (t > 16.5) & (t < 22.5)}  # fmt: skip
    series = (("accelerometer pair (5.5)", theta_acc), ("gyroscope, raw", gyro_raw),
              ("gyroscope, calibrated", gyro_cal), ("complementary c = 0.97", comp),
              ("Kalman [θ, b] (5.6–5.9)", kal))  # fmt: skip
    rows = tuple(
        (name, *(f"{_rmse_deg(x[m], th[m]):.3f}" for m in segs.values())) for name, x in series
    )
    cmd = "poise report --section fusion"
    return Section(
        "fusion",
        "Kalman against complementary filter (thesis 5.2–5.3, Fig. 28)",
        "The twin's two IMUs at d1 and d2 (μ = d1/d2 = 4.17) with the thesis's errors read a "
        "motion of the face moved by hand; they are calibrated with the constants of the "
        "calibration section, and the tilt is taken from the accelerometer pair (5.5), from the "
        "integrated gyroscope, and from the complementary (c = 0.97) and Kalman filters.",
        figures=[
            Figure(
                "Fig. 28",
                "Angle by accelerometers, gyroscope, complementary filter and Kalman filter",
                png_data_uri(fig),
                f"The raw gyroscope drifts by its bias ({np.degrees(gyro_raw[-1] - th[-1]):.1f}° "
                f"after {t[-1]:.0f} s; the thesis saw 2.5° after 25 s from a residual bias); the "
                "accelerometer pair is noisy and noisier in the shake (5.3) but free of the "
                "tangential and centripetal terms; both filters follow the truth, the "
                "complementary filter with a slightly larger lag in the shake.",
                cmd,
            )
        ],
        tables=[
            Table(
                "Fig. 28 errors",
                "Tilt RMSE against the truth (°)",
                ("estimate", *segs),
                rows,
                "Over the whole run, the smooth swing and the sharp shake.",
                cmd,
            )
        ],
        comparisons=[
            Comparison(
                "complementary filter gain c",
                0.97,
                0.97,
                "5.2",
                "used as the thesis chose it (tuned by trial and error there)",
            ),  # fmt: skip
        ],
        data={
            "rmse_deg": {r[0]: dict(zip(segs, map(float, r[1:]), strict=True)) for r in rows},
            "mu": mu,
            "seed": seed,
        },  # fmt: skip
        seconds=time.perf_counter() - t0,
    )


def _best(fn: Callable[[], object], repeat: int) -> float:
    fn()
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def python_timings(n: int = 200_000, n_update: int = 2000) -> dict[str, float]:
    """Running time of each filter in Python, per sample.

    Parameters
    ----------
    n : int, default 200000
        Samples of the batch runs (numba kernels behind ``run``; compiled before timing).
    n_update : int, default 2000
        Calls of the per-sample ``update`` method (Python overhead included).

    Returns
    -------
    dict
        ``{"kalman_run_ns", "complementary_run_ns", "kalman_update_us",
        "complementary_update_us"}``: best of 3, per sample.
    """
    from poise.fusion.complementary1d import Complementary1D
    from poise.fusion.kalman1d import ThetaBiasKF

    rng = np.random.default_rng(7)
    tt = np.arange(n) * DT
    w = 0.8 * np.cos(1.3 * tt) + 0.02 + rng.normal(0, 0.006, n)
    z = 0.6 * np.sin(1.3 * tt) + rng.normal(0, 0.01, n)
    out: dict[str, float] = {}
    for name, cls in (("kalman", ThetaBiasKF), ("complementary", Complementary1D)):
        out[f"{name}_run_ns"] = _best(lambda c=cls: c(dt=DT).run(w, z), 3) / n * 1e9
        f = cls(dt=DT)
        wu, zu = w[:n_update].tolist(), z[:n_update].tolist()

        def loop(f: object = f, wu: list = wu, zu: list = zu) -> None:
            for a, b in zip(wu, zu, strict=True):
                f.update(a, b)  # type: ignore[attr-defined]

        out[f"{name}_update_us"] = _best(loop, 3) / n_update * 1e6
    return out


def _firmware_cycles(samples: int, seed: int) -> tuple[object | None, str]:
    """The firmware's cycle report on simavr, or None and why not."""
    try:
        from poise.hardware import SimulatedDevice, ToolchainMissingError, build_firmware
        from poise.hardware.cycles import measure_cycles, twin_sensor_samples
    except ImportError as e:  # pragma: no cover - the hardware package is part of poise
        return None, f"poise.hardware could not be imported ({e})"
    try:
        b = build_firmware()
    except ToolchainMissingError as e:
        return None, str(e)
    except Exception as e:  # noqa: BLE001 - any build failure is reported, not raised
        return None, f"the firmware build failed: {e}"
    data = twin_sensor_samples(max(samples * DT, 1.0), seed)[:samples]
    try:
        with SimulatedDevice(b) as dev:
            return measure_cycles(dev, data), ""
    except Exception as e:  # noqa: BLE001
        return None, f"simavr could not run the firmware: {e}"


def timing_section(*, quick: bool = False, firmware: bool = True, seed: int = 0) -> Section:
    """Fig 29: running times of the Kalman and complementary filters, Python and ATmega328P.

    Parameters
    ----------
    quick : bool, default False
        Fewer samples (Python 20,000 instead of 200,000; firmware 100 instead of 400).
    firmware : bool, default True
        Measure the firmware on simavr (when the AVR toolchain is present).
    seed : int, default 0
        Sensor-noise seed of the firmware's twin samples.

    Returns
    -------
    Section
        Key ``"timing"``.
    """
    from poise.hardware.cycles import F_CPU

    t0 = time.perf_counter()
    py = python_timings(20_000 if quick else 200_000, 500 if quick else 2000)
    rep, why = _firmware_cycles(100 if quick else 400, seed) if firmware else (None, "")
    if not firmware:
        why = "not asked for (--no-firmware)"
    groups = [("Python, numba kernel (ns/sample)", py["kalman_run_ns"], py["complementary_run_ns"]),
              ("Python, update() call (µs/sample)", py["kalman_update_us"],
               py["complementary_update_us"])]  # fmt: skip
    comps = [
        Comparison("Kalman / complementary time, Python numba kernel", THESIS_RATIO,
                   py["kalman_run_ns"] / py["complementary_run_ns"], "5.3, Fig. 29",
                   "poise's batch kernels on this machine (a desktop CPU, not the UNO)", 3),
    ]  # fmt: skip
    data: dict = {"python": py}
    if rep is not None and rep.measured:  # type: ignore[attr-defined]
        st = rep.steps  # type: ignore[attr-defined]
        us = {k: v.mean / F_CPU * 1e6 for k, v in st.items()}
        groups.append(("ATmega328P, filter step (µs)", us["kalman"], us["complementary"]))
        groups.append(("ATmega328P, angle (5.5) + filter (µs)", us["angle"] + us["kalman"],
                       us["angle"] + us["complementary"]))  # fmt: skip
        comps += [
            Comparison("Kalman / complementary time, ATmega328P, filter step", THESIS_RATIO,
                       rep.filter_ratio, "5.3, Fig. 29",  # type: ignore[attr-defined]
                       "firmware Timer1 cycles on simavr @ 16 MHz (exact)", 3),
            Comparison("Kalman / complementary time, ATmega328P, angle + filter", THESIS_RATIO,
                       rep.ratio_with_angle, "5.3, Fig. 29",  # type: ignore[attr-defined]
                       "the dual-accelerometer angle (5.5) counted in both, as a whole "
                       "estimation step", 3),
        ]  # fmt: skip
        data["atmega328p_us"] = us
        fw_note = (
            "ATmega328P: poise's firmware (firmware/) on simavr, the cycle counts of its Timer1 "
            "at 16 MHz over the twin's raw sensor samples (poise firmware bench)."
        )
    else:
        fw_note = (
            f"ATmega328P: not measured in this run — {why}. With the AVR toolchain "
            "(apt-get install gcc-avr avr-libc binutils-avr simavr libsimavr-dev libelf-dev "
            "pkg-config) poise report measures the firmware's cycle counts on simavr."
        )
        comps.append(Comparison("Kalman / complementary time, ATmega328P", THESIS_RATIO,
                                math.nan, "5.3, Fig. 29", "not measured: " + why, 3))  # fmt: skip
    fig, ax = plt.subplots(1, len(groups), figsize=(2.6 * len(groups) + 1, 3.4),
                           constrained_layout=True, squeeze=False)  # fmt: skip
    for a, (title, k, c) in zip(ax[0], groups, strict=True):
        a.bar(["Kalman", "compl."], [k, c], color=["C2", "C0"])
        a.set_title(title, fontsize=9)
        a.text(0.5, 0.92, f"ratio {k / c:.2f}", transform=a.transAxes, ha="center", fontsize=9)
        a.grid(True, axis="y", alpha=0.3)
    return Section(
        "timing",
        "Running times (thesis 5.3, Fig. 29)",
        "The thesis measured the Kalman filter taking 3.24 times the complementary filter's time "
        "on the Arduino UNO. poise times both filters in Python and, on the simulated "
        "ATmega328P, the firmware that runs them on the board.",
        figures=[
            Figure(
                "Fig. 29",
                "Running times for the Kalman and complementary filters",
                png_data_uri(fig),
                "Python: best of 3 on this machine. " + fw_note,
                "poise firmware bench  (ATmega328P);  python benchmarks/bench_fusion1d.py (Python)",
            )
        ],
        comparisons=comps,
        notes=[fw_note],
        data=data,
        seconds=time.perf_counter() - t0,
    )
