"""``poise demo``: the digital twin of the thesis prototype, PID vs LQR, estimators in the loop.

Prints (1) the twin (plant, sensors, rates, gains), (2) PID against LQR on the twin —
recovery from a tilt and a tap, over several noise seeds, with the capture regions (the
thesis's future work, ch. 6), (3) the Kalman, complementary and adaptive filters in the loop,
and (4) unless ``--no-measurement``, the measurement and gyro-integration tables on a
synthetic 3-D motion. Writes OUT/demo.json (or ``--json FILE``) and OUT/demo.png (and
OUT/demo-measurement.png; ``--no-figures`` for none). Progress by stage goes to stderr.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click
import numpy as np

from poise.cli._common import (
    Number,
    PoiseCommand,
    check_paths,
    check_writable,
    echo_result,
    emit_json,
    json_option,
    json_to_stdout,
    note,
    wrote,
)

if TYPE_CHECKING:  # the twin and python-control load only when the demo runs
    from poise.sim.comparison import Summary
    from poise.sim.experiments import DemoResult, ErrorRow, TwinDemoResult

#: Report sections the demo leaves to `poise report` (the platform twin compiles for ~40 s cold).
DEMO_LEAVES_OUT = ("platform",)


def demo_report_sections() -> tuple[str, ...]:
    """The report sections ``poise demo`` writes: all of ``poise report``'s but
    :data:`DEMO_LEAVES_OUT`, in report order."""
    from poise.report.thesis import SECTIONS

    return tuple(k for k in SECTIONS if k not in DEMO_LEAVES_OUT)


def _table(title: str, rows: list[ErrorRow], timing: bool) -> str:
    head = f"{'':<38}{'roll':>8}{'pitch':>8}{'yaw':>8}{'total':>8}{'max':>8}{'final':>8}"
    if timing:
        head += f"{'ns/sample':>11}"
    lines = [title, head, f"{'':<38}{'RMSE, degrees':^32}{'degrees':^16}"]
    for r in rows:
        line = (
            f"{r.name:<38}{r.roll_rmse_deg:>8.3f}{r.pitch_rmse_deg:>8.3f}{r.yaw_rmse_deg:>8.3f}"
            f"{r.total_rmse_deg:>8.3f}{r.total_max_deg:>8.3f}{r.final_deg:>8.3f}"
        )
        if timing:
            line += f"{r.ns_per_sample:>11.1f}"
        lines.append(line)
    return "\n".join(lines)


def render_report(result: DemoResult) -> str:
    """The measurement experiment's text report: setup and the three error tables."""
    sp, nz = result.motion.spec, result.noise
    setup = (
        f"Measurement on a seeded synthetic 3-D motion (seed {result.seed}): {sp.duration:g} s at "
        f"{sp.rate_hz:g} Hz, roll ±{sp.roll_amplitude:.2f} rad, pitch ±{sp.pitch_amplitude:.2f} "
        f"rad, yaw drifting {sp.yaw_rate:.2f} rad/s, translation ±{sp.translation_amplitude} m; "
        f"field dip {sp.inclination:.2f} rad, declination {sp.declination:.2f} rad.\n"
        f"Sensors: gyro noise {nz.gyr_noise} rad/s + bias σ {nz.gyr_bias} rad/s per axis, "
        f"accelerometer noise {nz.acc_noise} m/s², magnetometer noise {nz.mag_noise} µT. "
        f"Earth frame ENU; Euler angles intrinsic Z-Y-X."
    )
    return "\n\n".join(
        [
            setup,
            _table("Attitude from single samples (thesis 3.3–3.10)", result.single_sample, False),
            _table("Gyro integration, ideal gyro (rate at mid-step)", result.gyro_ideal, True),
            _table("Gyro integration, noisy and biased gyro", result.gyro_noisy, True),
        ]
    )


def _vec(xs: Any) -> str:
    return "[" + ", ".join(f"{float(v):.4g}" for v in np.ravel(xs)) + "]"


def render_twin_description(d: dict[str, Any]) -> str:
    """Section 1: the twin's plant, sensors, loop and gains."""
    p, s, lp, g = d["plant"], d["sensors"], d["loop"], d["gains"]
    pid = g["pid"]
    return "\n".join(
        [
            "The digital twin of the thesis prototype (ch. 5)",
            f"  plant: {p['preset']} — {p['description']}",
            f"    nonlinear reaction-wheel pendulum, {p['input']} drive ±{p['input_limit']:g}, "
            f"back-EMF, current/speed limits, pivot and wheel friction (viscous + Coulomb)",
            f"    unstable pole {p['unstable_pole']:.4f} 1/s (√(M/J) = {p['sqrt_M_over_J']:.4f} "
            f"without friction); falls at {p['fall_angle_deg']:g}°; masses, inertias and motor "
            "are assumptions (thesis gives only μ)",
            f"  sensors: 2 IMUs at d1 = {s['d1']:.4g} m, d2 = {s['d2']:.3g} m (μ = {s['mu']:.3g}), "
            f"{s['imu_rate_hz']:g} Hz, {'noisy' if s['noise'] else 'noise off'}, "
            f"{s['calibration']}; specific force from the plant's motion (gravity, tangential, "
            "centripetal)",
            f"    gyro bias {s['gyro_bias_deg_s']:.3f} °/s, σ {s['gyro_sigma_deg_s']:.4f} °/s "
            f"(σ² 0.1166), scale {s['gyro_scale']:.4f}; accelerometer σ "
            f"{s['acc_sigma_at_rest']:.3f} m/s² at rest + motion-dependent (5.3), Tables 1–2 "
            f"bias/scale; dual-accelerometer tilt σ {s['dual_accel_angle_sigma_deg']:.3f}° at rest",
            f"    wheel encoder {s['encoder_cpr']} counts/rev (speed step "
            f"{s['encoder_speed_quantum']:.3f} rad/s); {lp['pwm_bits']}-bit PWM "
            f"({lp['pwm_step']:.4f} V steps)",
            f"  loop: control every {lp['control_dt'] * 1e3:g} ms, RK4 "
            f"{lp['substeps_per_imu_sample']} steps per IMU sample, sensing delay "
            f"{lp['sensing_delay_samples']} samples, "
            f"actuation delay {lp['actuation_delay_ticks']} ticks; body held 1 s (estimator "
            "warm-up), released and armed at t = 0",
            f"  estimator: {d['estimator']} (dual-accelerometer tilt (5.5) fused with the gyro)",
            f"  gains: LQR K = {_vec(g['lqr_K'])} (poise design lqr); PID = inner PD Kp "
            f"{pid['kp']:.4g} V/rad, Kd {pid['kd']:.4g} V·s/rad (poise design pid) + outer "
            f"wheel-speed loop θ_ref = −{pid['k_w']:.3g} φ̇ (slowest pole "
            f"{pid['slowest_pole_s']:.2f} 1/s)",
        ]
    )


def _pm(s: Summary, key: str, fmt: str = ".2f") -> str:
    m, sd = s.mean[key], s.std[key]
    if not math.isfinite(m):
        return "—"
    count = {"settling_5pct": s.settled_5pct, "settling_2pct": s.settled_2pct}.get(key, s.n_up)
    text = f"{m:{fmt}}±{sd:{fmt}}" if count > 1 else f"{m:{fmt}}"
    return text if count == s.n_up else f"{text} ({count})"


def render_controller_table(res: TwinDemoResult) -> str:
    """Section 2: PID vs LQR."""
    head = (
        f"{'scenario':<24}{'controller':<14}{'up':>5}{'settle 5% s':>17}{'settle 2% s':>17}"
        f"{'overshoot %':>14}{'peak|u| V':>12}{'RMS u V':>12}{'∫u²dt V²s':>13}"
        f"{'jitter °':>12}{'capture °':>11}"
    )
    lines = [
        f"PID vs LQR on the twin (thesis ch. 6), mean ± std over {len(res.seeds)} seeds "
        f"{res.seeds[0]}…{res.seeds[-1]}, {res.description['estimator']} estimator",
        head,
    ]
    label = {"pid": "PID cascade", "lqr": "LQR"}
    for sc in res.scenarios:
        for s in (r for r in res.controllers if r.scenario == sc.name):
            cap = f"{s.capture_deg:.2f}" if math.isfinite(s.capture_deg) else ""
            lines.append(
                f"{sc.name:<24}{label.get(s.label, s.label):<14}{f'{s.n_up}/{s.n}':>5}"
                f"{_pm(s, 'settling_5pct'):>17}{_pm(s, 'settling_2pct'):>17}"
                f"{_pm(s, 'overshoot_pct', '.1f'):>14}{_pm(s, 'u_peak'):>12}{_pm(s, 'u_rms'):>12}"
                f"{_pm(s, 'u_energy'):>13}{_pm(s, 'residual_tilt_rms_deg', '.3f'):>12}{cap:>11}"
            )
    lines.append(
        "  settle: time until |θ| stays within 5 % / 2 % of the initial (tap: peak) tilt, mean "
        "over the seeds that settled; overshoot: crossing of the upright; jitter: tilt RMS over "
        "the last second; (k): only k seeds settled; capture: largest recovered initial tilt (seed "
        f"{res.seeds[0]}), physical limit "
        f"{res.description.get('physical_limit_deg', float('nan')):.2f}°"
    )
    return "\n".join(lines)


def render_estimator_table(res: TwinDemoResult) -> str:
    """Section 3: the estimators in the loop."""
    label = {"kalman": "Kalman [θ, b] (5.6–5.9)", "complementary": "complementary c = 0.97",
             "adaptive": "adaptive Kalman (5.3)"}  # fmt: skip
    lines = [
        f"Estimators in the loop (LQR, {res.scenarios[0].name}, {len(res.seeds)} seeds)",
        f"{'estimator':<28}{'tilt RMSE °':>14}{'max |err| °':>14}{'rate RMSE °/s':>16}"
        f"{'settle 5% s':>17}{'jitter °':>12}",
    ]
    for s in res.estimators:
        lines.append(
            f"{label.get(s.label, s.label):<28}{_pm(s, 'est_rmse_deg', '.3f'):>14}"
            f"{_pm(s, 'est_max_deg', '.3f'):>14}{_pm(s, 'rate_rmse_deg_s', '.3f'):>16}"
            f"{_pm(s, 'settling_5pct'):>17}{_pm(s, 'residual_tilt_rms_deg', '.3f'):>12}"
        )
    return "\n".join(lines)


def _summary_json(res: TwinDemoResult) -> dict[str, Any]:
    return {
        "twin": res.description,
        "seeds": res.seeds,
        "scenarios": [asdict(s) for s in res.scenarios],
        "controllers": [s.as_dict() for s in res.controllers],
        "estimators": [s.as_dict() for s in res.estimators],
    }


def _check_out(out_dir: Path | None, files: list[Path]) -> None:
    """Before the runs: OUT (None: not used) and the files can be written (not only after a
    minute of simulation)."""
    check_paths({f"{p.name}": p for p in files})
    if out_dir is not None:
        check_writable(out_dir, directory=True, create=True)
    for p in files:
        check_writable(p, create=out_dir is not None and out_dir in p.parents)


@click.command(cls=PoiseCommand)
@click.option("--seed", type=int, default=0, show_default=True, help="First noise seed.")
@click.option(
    "--seeds", "n_seeds", type=click.IntRange(min=1, max=100), default=None,
    help="Number of noise seeds per comparison [default: 5, or 2 with --quick].",
)  # fmt: skip
@click.option(
    "--duration", type=Number(ge=1.0, le=60.0, what="a finite time in s"), default=None,
    help="Simulated time of each twin run in s, 1 to 60 [default: 4, or 3 with --quick].",
)  # fmt: skip
@click.option(
    "--rate", "rate_hz", type=Number(ge=10.0, le=10000.0, what="a finite rate in Hz"),
    default=100.0, show_default=True,
    help="IMU sample rate in Hz (a multiple of the 100 Hz control rate; also the rate of the "
    "synthetic motion).",
)  # fmt: skip
@click.option(
    "--tilt-deg", type=Number(gt=-90, lt=90, nonzero=True, what="a finite angle in degrees"),
    default=3.0, show_default=True,
    help="Initial tilt of the recovery scenario (degrees, 0 < |tilt| < 90).",
)  # fmt: skip
@click.option("--tap", "tap_mnms", type=Number(what="a finite impulse in mN·m·s"), default=2.0,
              show_default=True, help="Impulse of the tap scenario in mN·m·s.")  # fmt: skip
@click.option(
    "--estimator", type=click.Choice(["kalman", "complementary", "adaptive"]), default="kalman",
    show_default=True, help="Estimator of the PID-vs-LQR comparison.",
)  # fmt: skip
@click.option(
    "--measurement/--no-measurement", default=True, show_default=True,
    help="Also run the measurement and gyro-integration experiment on a synthetic 3-D motion.",
)  # fmt: skip
@click.option(
    "--motion-duration", type=Number(ge=1.0, le=3600.0, what="a finite time in s"), default=None,
    help="Length of the synthetic motion in s, 1 to 3600 [default: 60, or 10 with --quick].",
)  # fmt: skip
@click.option(
    "--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
    default=Path("poise-demo"), show_default=True,
    help="Directory for demo.png and demo.json (created).",
)  # fmt: skip
@json_option("the summary", default_text="OUT/demo.json")
@click.option("--quick", is_flag=True, help="Fewer seeds, shorter runs, coarse capture search.")
@click.option("--no-figures", "--no-figure", "no_figure", is_flag=True,
              help="Skip the PNG figures (and the report).")  # fmt: skip
@click.option(
    "--report/--no-report", "with_report", default=True, show_default=True,
    help="Also write OUT/report.html: the thesis reproduced (as poise report, with "
    "500 Monte Carlo draws, or 100 with --quick).",
)  # fmt: skip
def demo(
    seed: int, n_seeds: int | None, duration: float | None, rate_hz: float, tilt_deg: float,
    tap_mnms: float, estimator: str, measurement: bool, motion_duration: float | None,
    out_dir: Path, json_path: Path | None, quick: bool, no_figure: bool, with_report: bool,
) -> None:  # fmt: skip
    """Run the digital twin of the thesis prototype: PID vs LQR, and the estimators in the loop.

    The twin is the nonlinear reaction-wheel pendulum (voltage-driven motor, friction,
    limits) with the prototype's two noisy IMUs at their lever arms, a wheel encoder, 8-bit
    PWM and the thesis's estimators, sampled at 100 Hz. No hardware needed. Writes
    OUT/demo.json (or --json FILE) and OUT/demo.png, then the thesis reproduced as one HTML
    file, OUT/report.html (poise report), and prints its path.
    """
    from poise.sensors.motion import MotionSpec
    from poise.sim.experiments import run_measurement_experiment, run_twin_demo

    ratio = rate_hz / 100.0
    if abs(ratio - round(ratio)) > 1e-9:
        raise click.BadParameter(
            f"the IMU rate must be a multiple of the 100 Hz control rate; got {rate_hz:g} Hz",
            param_hint="--rate",
        )
    json_file = out_dir / "demo.json" if json_path is None else json_path
    figs = [] if no_figure else [out_dir / "demo.png"]
    if measurement and not no_figure:
        figs.append(out_dir / "demo-measurement.png")
    report_file = out_dir / "report.html" if with_report and not no_figure else None
    files = [*figs, *([] if json_to_stdout(json_file) else [json_file])]
    files += [] if report_file is None else [report_file]
    uses_out = any(out_dir in p.parents for p in files)
    _check_out(out_dir if uses_out else None, files)
    n = n_seeds if n_seeds is not None else (2 if quick else 5)
    dur = duration if duration is not None else (3.0 if quick else 4.0)
    stages = (2 if measurement else 1) + (report_file is not None)
    t0 = time.perf_counter()
    note(f"demo [1/{stages}]: simulating the twin: {n} seeds from {seed}, {dur:g} s runs …")
    from poise.cli._progress import Progress

    bar: Progress | None = None

    def show(done: int, total: int, label: str) -> None:
        nonlocal bar
        if bar is None:
            bar = Progress(total, "demo twin", unit=" steps")
        bar.update(done, item=label)

    res = run_twin_demo(
        seed=seed, n_seeds=n, duration=dur, imu_rate_hz=rate_hz, tilt_deg=tilt_deg,
        tap_impulse=tap_mnms * 1e-3, estimator=estimator,
        capture_resolution_deg=0.5 if quick else 0.1, progress=show,
    )  # fmt: skip
    if bar is not None:
        bar.close()
    echo_result(
        "\n\n".join(
            [
                f"poise demo — digital twin, seed {seed}",
                render_twin_description(res.description),
                render_controller_table(res),
                render_estimator_table(res),
            ]
        )
    )
    summary: dict[str, Any] = {"seed": seed, **_summary_json(res)}
    meas = None
    if measurement:
        mdur = motion_duration if motion_duration is not None else (10.0 if quick else 60.0)
        note(f"demo [2/{stages}]: measurement on a {mdur:g} s synthetic motion "
             f"({time.perf_counter() - t0:.1f} s so far) …")  # fmt: skip
        meas = run_measurement_experiment(MotionSpec(duration=mdur, rate_hz=rate_hz), seed=seed)
        echo_result("\n" + render_report(meas))
        summary["measurement"] = {
            "spec": asdict(meas.motion.spec),
            "noise": asdict(meas.noise),
            "single_sample": [asdict(r) for r in meas.single_sample],
            "gyro_ideal": [asdict(r) for r in meas.gyro_ideal],
            "gyro_noisy": [asdict(r) for r in meas.gyro_noisy],
        }
    if report_file is None:
        note(f"demo: done in {time.perf_counter() - t0:.1f} s")
    if uses_out:
        out_dir.mkdir(parents=True, exist_ok=True)
    emit_json(json_file, summary)
    if not no_figure:
        from poise.report.figures import demo_figure, twin_figure

        wrote(twin_figure(res, figs[0]))
        if meas is not None:
            wrote(demo_figure(meas, figs[1]))
    if report_file is not None:
        from poise.cli.report import make_report

        note(f"demo [{stages}/{stages}]: the thesis report ({time.perf_counter() - t0:.1f} s so "
             "far) …")  # fmt: skip
        # The platform section stays in `poise report`: its twin's first compilation (about
        # 40 s on a cold cache, 2 cores) would take the demo past its 90 s budget.
        sections = demo_report_sections()
        make_report(report_file, quick=quick, n_seeds=100 if quick else 500, seed=seed,
                    sections=sections, firmware=True, command="poise demo" + (" --quick" if quick
                                                                              else ""))  # fmt: skip
        note(
            "demo: the air-bearing platform's section is in `poise report` "
            "(or `poise simulate platform`)"
        )
        note(f"demo: done in {time.perf_counter() - t0:.1f} s")
        wrote(report_file, "the thesis reproduced; open it in a browser")
        echo_result(f"\nreport: {report_file}")
