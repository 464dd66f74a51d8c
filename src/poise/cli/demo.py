"""``poise demo``: measure and integrate a seeded synthetic motion, print errors, draw a figure."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import click

from poise.sim.experiments import DemoResult, ErrorRow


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
    """The demo's text report: setup and the three error tables."""
    sp, nz = result.motion.spec, result.noise
    setup = (
        f"poise demo — seeded synthetic motion (seed {result.seed}): {sp.duration:g} s at "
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


@click.command()
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of motion and noise.")
@click.option(
    "--duration",
    type=click.FloatRange(min=1.0, max=3600.0),
    default=None,
    help="Length of the motion in s [default: 60, or 10 with --quick].",
)
@click.option(
    "--rate",
    "rate_hz",
    type=click.FloatRange(min=10.0, max=10000.0),
    default=100.0,
    show_default=True,
    help="Sample rate in Hz.",
)
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("poise-demo"),
    show_default=True,
    help="Directory for demo.png and demo.json.",
)
@click.option("--quick", is_flag=True, help="A 10 s motion (for smoke tests).")
@click.option("--no-figure", is_flag=True, help="Skip the PNG figure.")
def demo(
    seed: int, duration: float | None, rate_hz: float, out_dir: Path, quick: bool, no_figure: bool
) -> None:
    """Measure and integrate a seeded synthetic motion; print the error table, draw a figure.

    Until the digital twin of the prototype lands, the demo generates a smooth rigid-body
    motion with an analytic ground truth, measures roll and pitch from the accelerometer and
    yaw from the magnetometer, integrates the gyroscope five ways, and reports each method's
    error against the truth. Writes OUT/demo.png and OUT/demo.json.
    """
    from poise.sim.experiments import run_measurement_experiment
    from poise.sim.motion import MotionSpec

    dur = duration if duration is not None else (10.0 if quick else 60.0)
    click.echo(f"Simulating {dur:g} s at {rate_hz:g} Hz (seed {seed}) …", err=True)
    result = run_measurement_experiment(MotionSpec(duration=dur, rate_hz=rate_hz), seed=seed)
    click.echo(render_report(result))
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = {
        "seed": seed,
        "spec": asdict(result.motion.spec),
        "noise": asdict(result.noise),
        "single_sample": [asdict(r) for r in result.single_sample],
        "gyro_ideal": [asdict(r) for r in result.gyro_ideal],
        "gyro_noisy": [asdict(r) for r in result.gyro_noisy],
    }
    (out_dir / "demo.json").write_text(json.dumps(summary, indent=2))
    click.echo(f"\nwrote {out_dir / 'demo.json'}")
    if not no_figure:
        from poise.report.figures import demo_figure

        click.echo(f"wrote {demo_figure(result, out_dir / 'demo.png')}")
