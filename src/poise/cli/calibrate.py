"""``poise calibrate gyro|accel|mag|align INPUT -o calib.json`` (and ``platform RUN``).

INPUT is anything :func:`poise.io.read_imu` reads (``docs/formats.md``): a CSV IMU log
(``docs/imu-csv.md``), a BROAD trial, a ROS bag, a Parquet table, a ``poise record`` run file,
or any delimited file through ``--columns``. Each command
prints its table (stdout) and writes PNG figures next to the output file (or into
``--figures DIR``), unless ``--no-figures``. An existing output file is updated: only the
calibrated sensor's section is replaced (a file there that is not a calibration is an error,
not overwritten). The output may not be INPUT. ``poise noise`` is in :mod:`poise.cli.noise`;
``poise calibrate platform`` (an air-bearing platform's mass properties) in
:mod:`poise.cli.calibrate_platform`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click
import numpy as np

from poise.cli._calib_common import (
    FIG,
    IN,
    NOFIG,
    OUT,
    R2D,
    check_outputs,
    fig_path,
    load_output,
    read_log,
    static,
    static_options,
)
from poise.cli._common import POSITIVE, CliError, Number, PoiseGroup, note, wrote
from poise.conventions import GRAVITY
from poise.errors import PoiseError

# poise.calibrate (SciPy) is imported inside each command, so `poise --help` stays fast.

__all__ = ["calibrate"]


@click.group("calibrate", cls=PoiseGroup)
def calibrate() -> None:
    """Calibrate a sensor from an IMU log: CSV (docs/imu-csv.md), a poise recording, or any
    format of poise.io.read_imu (docs/formats.md)."""


@calibrate.command("gyro")
@IN
@OUT
@click.option(
    "--angle-deg",
    type=Number(nonzero=True, what="a finite angle in degrees"),
    multiple=True,
    help="True angle (°, signed) of a turn in the log: once for one turn between the first "
    "and the last rest, or once per turn between consecutive rests, in order.",
)
@click.option(
    "--axis", type=click.Choice(["x", "y", "z"]), default=None, help="Axis of a single turn."
)
@static_options
@FIG
@NOFIG
def gyro_cmd(
    input_path: Path,
    output: Path,
    angle_deg: tuple[float, ...],
    axis: str | None,
    window_s: float,
    gyr_std: float,
    acc_std: float,
    min_static_s: float,
    fig_dir: Path | None,
    no_figures: bool,
) -> None:
    """Gyro bias and noise from the rests in INPUT; scale from known turns (--angle-deg)."""
    from poise.calibrate.calibfile import TriadCalibration
    from poise.calibrate.gyro import (
        gyro_bias_from_rest,
        gyro_scale_from_rotation,
        gyro_scale_from_rotations,
        integrate_rate,
    )
    from poise.calibrate.noise import noise_statistics

    names = [] if no_figures else ["gyro-noise"] + (["gyro-angle"] if angle_deg else [])
    check_outputs(input_path, output, [fig_path(output, fig_dir, n) for n in names], fig_dir)
    base = load_output(output, input_path)  # a corrupt file there: an error now, not after
    log = read_log(input_path)
    gyr = log.get("gyr")
    dt = 1.0 / log.rate_hz
    st = static(log, window_s, gyr_std, acc_std, min_static_s)
    gb = gyro_bias_from_rest(gyr, st.mask)
    ns = noise_statistics(gyr[st.mask])
    click.echo(f"Gyroscope at rest: {gb.n} samples in {len(st.segments)} static segment(s)")
    click.echo(f"{'axis':<6}{'bias (°/s)':>12}{'σ² ((°/s)²)':>14}{'σ (°/s)':>10}")
    for i, a in enumerate("xyz"):
        click.echo(
            f"{a:<6}{gb.bias[i] * R2D:>12.4f}{gb.variance[i] * R2D**2:>14.4f}"
            f"{gb.std[i] * R2D:>10.4f}"
        )
    matrix = np.eye(3)
    quality: dict[str, Any] = {"variance_rad2_s2": gb.variance, "n_static": gb.n}
    method = "static bias"
    raw_angle = cal_angle = None
    ref_deg: float | None = None
    fig_axis = 0
    segs = st.segments
    if len(angle_deg) == 1:
        ax = None if axis is None else "xyz".index(axis)
        # integrate between the first and the last rest (noise and bias error stay small)
        turn = slice(segs[0][1], segs[-1][0]) if len(segs) > 1 else slice(None)
        sc = gyro_scale_from_rotation(
            gyr[turn], dt, np.deg2rad(angle_deg[0]), axis=ax, bias=gb.bias
        )
        k = int(np.flatnonzero(sc.calibrated)[0])
        matrix[k, k] = 1.0 / sc.scale[k]
        quality["scale"] = sc.scale
        method += f" + {angle_deg[0]:g}° turn"
        click.echo(
            f"Turn about {'xyz'[k]}: integrated {sc.measured[0, k] * R2D:.2f}° for "
            f"{angle_deg[0]:g}° → scale {sc.scale[k]:.4f}"
        )
        ref_deg, fig_axis = angle_deg[0], k
    elif len(angle_deg) > 1:
        if axis is not None:
            raise click.UsageError("--axis applies to a single turn; each turn's axis is found")
        if len(angle_deg) != len(segs) - 1:
            raise CliError(
                f"{len(angle_deg)} angles given but the log has {len(segs) - 1} turn(s) between "
                f"its {len(segs)} rests: give one --angle-deg per turn, or a single one"
            )
        pieces, rots = [], []
        for j, a_deg in enumerate(angle_deg):
            g = gyr[segs[j][1] : segs[j + 1][0]]
            k = int(np.argmax(np.abs(integrate_rate(g, dt, gb.bias)[-1])))
            pieces.append(g)
            rots.append(np.eye(3)[k] * np.deg2rad(a_deg))
        sc = gyro_scale_from_rotations(pieces, rots, dt, gb.bias)
        if sc.matrix is not None:
            matrix = np.linalg.inv(sc.matrix)
        else:
            for k in np.flatnonzero(sc.calibrated):
                matrix[k, k] = 1.0 / sc.scale[k]
        quality["scale"] = sc.scale
        quality["scale_residual_rad"] = sc.residual
        method += f" + {len(angle_deg)} turns" + (" (full gain)" if sc.matrix is not None else "")
        click.echo(f"{'turn':<6}{'axis':>6}{'true (°)':>10}{'integrated (°)':>16}")
        for j, (rot, m) in enumerate(zip(sc.true, sc.measured, strict=True)):
            k = int(np.argmax(np.abs(rot)))
            click.echo(f"{j + 1:<6}{'xyz'[k]:>6}{rot[k] * R2D:>10.2f}{m[k] * R2D:>16.2f}")
        click.echo(
            "scale per axis: "
            + ", ".join(
                f"{'xyz'[k]} {sc.scale[k]:.4f}" if sc.calibrated[k] else f"{'xyz'[k]} —"
                for k in range(3)
            )
            + f" (residual {sc.residual * R2D:.3f}°)"
        )
        fig_axis = int(np.argmax(np.abs(sc.true).sum(axis=0)))
    if angle_deg:
        ang = integrate_rate(gyr, dt, gb.bias)
        raw_angle = ang[:, fig_axis] * R2D
        cal_angle = (ang @ matrix.T)[:, fig_axis] * R2D
    cal = base.with_sensor("gyr", TriadCalibration(gb.bias, matrix, method, quality))
    cal.save(output)
    wrote(output)
    if not no_figures:
        from poise.calibrate.figures import gyro_angle_figure, noise_figure

        p = noise_figure(
            log.t[st.mask],
            gyr[st.mask],
            ns,
            fig_path(output, fig_dir, "gyro-noise"),
            unit="°/s",
            scale=R2D,
        )
        wrote(p)
        if raw_angle is not None:
            p = gyro_angle_figure(
                log.t, raw_angle, cal_angle, ref_deg, fig_path(output, fig_dir, "gyro-angle")
            )
            wrote(p)


@calibrate.command("accel")
@IN
@OUT
@click.option(
    "--method",
    type=click.Choice(["auto", "minmax", "ellipsoid"]),
    default="auto",
    show_default=True,
    help="auto: both where possible; the file keeps the ellipsoid when the samples cover the "
    "sphere, else min/max.",
)
@click.option("--g", "g", type=POSITIVE, default=GRAVITY, show_default=True, help="Gravity, m/s².")
@click.option(
    "--smooth", type=Number(integer=True, ge=1), default=15, show_default=True,
    help="Min/max smoothing (samples).",
)  # fmt: skip
@click.option(
    "--poses",
    type=click.Choice(["auto", "static", "continuous"]),
    default="auto",
    show_default=True,
    help="static: use the means of the rests (six-position / many poses); continuous: every "
    "sample of a slow rotation; auto: static when the log has ≥ 6 rests.",
)
@static_options
@FIG
@NOFIG
def accel_cmd(
    input_path: Path,
    output: Path,
    method: str,
    g: float,
    smooth: int,
    poses: str,
    window_s: float,
    gyr_std: float,
    acc_std: float,
    min_static_s: float,
    fig_dir: Path | None,
    no_figures: bool,
) -> None:
    """Accelerometer zero-state error and scale (Tables 1–2) and/or a full ellipsoid fit."""
    from poise.calibrate.calibfile import TriadCalibration
    from poise.calibrate.ellipsoid import calibrate_accel_ellipsoid
    from poise.calibrate.minmax import accel_minmax
    from poise.calibrate.static import detect_static

    names = [] if no_figures else ["accel-minmax", "accel-sphere"]
    check_outputs(input_path, output, [fig_path(output, fig_dir, n) for n in names], fig_dir)
    base = load_output(output, input_path)  # a corrupt file there: an error now, not after
    log = read_log(input_path)
    acc = log.get("acc")
    if poses != "continuous":
        st = detect_static(
            log.sensors.get("gyr"),
            acc,
            log.rate_hz,
            window_s=window_s,
            gyr_std=gyr_std,
            acc_std=acc_std,
            min_duration_s=min_static_s,
            require=poses == "static",
        )
        if poses == "static" and len(st.segments) < 6:
            raise CliError(
                f"too few poses: {len(st.segments)} rest(s) found, the static method needs ≥ 6 "
                "(each axis up and down)"
            )
        use_static = len(st.segments) >= 6
    else:
        use_static = False
    if use_static:
        data = st.means(acc)
        click.echo(f"Using the means of {len(data)} static poses")
        mm_kw: dict[str, Any] = {"smooth": 1, "refine": False}
    else:
        data = acc
        click.echo(f"Using all {len(acc)} samples as a slow rotation")
        mm_kw = {"smooth": smooth}
    mm = ell = None
    errors = []
    if method in ("auto", "minmax"):
        try:
            mm = accel_minmax(data, g=g, **mm_kw)
            click.echo(mm.format_table("Acc"))
            if np.all(np.isfinite(mm.zero_state_error_std)):
                click.echo(
                    "  (1σ: zero state "
                    f"{np.array2string(mm.zero_state_error_std, precision=4)} m/s², "
                    f"scale {np.array2string(mm.scale_std, precision=5)})"
                )
        except PoiseError as exc:
            if method == "minmax":
                raise
            errors.append(f"min/max: {exc}")
    if method in ("auto", "ellipsoid"):
        try:
            ell = calibrate_accel_ellipsoid(data, g=g)
            click.echo("Ellipsoid fit (y = diag(scale)·M·x + bias):")
            click.echo(f"  bias (m/s²)        {np.array2string(ell.bias, precision=4)}")
            click.echo(f"  scale              {np.array2string(ell.scale, precision=5)}")
            click.echo(
                "  misalignment (°)   "
                f"{np.array2string(ell.misalignment_angles * R2D, precision=3)} [yx, zx, zy]"
            )
            click.echo(
                f"  residual RMS       {ell.fit.rms:.4g} m/s², coverage {ell.fit.coverage:.3f}"
            )
        except PoiseError as exc:
            if method == "ellipsoid":
                raise
            errors.append(f"ellipsoid: {exc}")
    if mm is None and ell is None:
        raise CliError("no accelerometer calibration possible — " + "; ".join(errors))
    for e in errors:
        note(f"note: {e}")
    if ell is not None:
        tc = TriadCalibration(
            ell.bias,
            ell.correction,
            "ellipsoid",
            {
                "rms_m_s2": ell.fit.rms,
                "coverage": ell.fit.coverage,
                "misalignment_rad": ell.misalignment_angles,
                "poses": len(data) if use_static else None,
            },
        )
    else:
        assert mm is not None
        tc = TriadCalibration(
            mm.bias,
            mm.correction,
            "min/max (six-position)",
            {
                "positive_m_s2": mm.positive,
                "negative_m_s2": mm.negative,
                "zero_state_error_std_m_s2": mm.zero_state_error_std,
                "poses": len(data) if use_static else None,
            },
        )
    base.with_sensor("acc", tc).save(output)
    wrote(output)
    if not no_figures:
        from poise.calibrate.figures import ellipsoid_figure, minmax_figure

        if mm is not None:
            wrote(minmax_figure(log.t, acc, mm, fig_path(output, fig_dir, "accel-minmax")))
        p = ellipsoid_figure(
            data, tc.apply(data), g, fig_path(output, fig_dir, "accel-sphere"), unit="m/s²"
        )
        wrote(p)


@calibrate.command("mag")
@IN
@OUT
@click.option("--field-ut", type=POSITIVE, default=None, help="Known field strength, µT.")
@FIG
@NOFIG
def mag_cmd(
    input_path: Path, output: Path, field_ut: float | None, fig_dir: Path | None, no_figures: bool
) -> None:
    """Magnetometer hard- and soft-iron ellipsoid fit, field strength and residuals."""
    from poise.calibrate.calibfile import TriadCalibration
    from poise.calibrate.ellipsoid import calibrate_mag_ellipsoid

    names = [] if no_figures else ["mag-sphere"]
    check_outputs(input_path, output, [fig_path(output, fig_dir, n) for n in names], fig_dir)
    base = load_output(output, input_path)  # a corrupt file there: an error now, not after
    log = read_log(input_path)
    mag = log.get("mag")
    mc = calibrate_mag_ellipsoid(mag, field_strength=field_ut)
    click.echo("Magnetometer ellipsoid fit (calibrated = soft_iron @ (raw − hard_iron)):")
    click.echo(f"  hard iron (µT)     {np.array2string(mc.hard_iron, precision=3)}")
    click.echo(
        "  soft iron          "
        + np.array2string(mc.soft_iron, precision=4).replace("\n", "\n                     ")
    )
    click.echo(f"  field strength     {mc.field_strength:.3f} µT")
    click.echo(
        f"  residual RMS       {mc.rms:.4g} µT ({100 * mc.rms / mc.field_strength:.3g} %),"
        f" coverage {mc.fit.coverage:.3f}"
    )
    tc = TriadCalibration(
        mc.hard_iron,
        mc.soft_iron,
        "ellipsoid (hard + soft iron)",
        {"field_strength_uT": mc.field_strength, "rms_uT": mc.rms, "coverage": mc.fit.coverage},
    )
    base.with_sensor("mag", tc).save(output)
    wrote(output)
    if not no_figures:
        from poise.calibrate.figures import ellipsoid_figure

        p = ellipsoid_figure(
            mag,
            tc.apply(mag),
            mc.field_strength,
            fig_path(output, fig_dir, "mag-sphere"),
            unit="µT",
        )
        wrote(p)


@calibrate.command("align")
@IN
@OUT
@click.option(
    "--from",
    "source",
    type=click.Choice(["gravity", "motion"]),
    default="gravity",
    show_default=True,
    help="gravity: acc vs acc2 in static poses (thesis 5.2); motion: gyr vs gyr2.",
)
@static_options
@FIG
@NOFIG
def align_cmd(
    input_path: Path,
    output: Path,
    source: str,
    window_s: float,
    gyr_std: float,
    acc_std: float,
    min_static_s: float,
    fig_dir: Path | None,
    no_figures: bool,
) -> None:
    """Rotation from IMU 2's frame (columns *2_*) to IMU 1's, written as ``alignment``."""
    from poise.calibrate.alignment import align_from_gravity, align_from_motion
    from poise.calibrate.calibfile import ImuCalibration

    check_outputs(input_path, output, [] if no_figures else [fig_path(output, fig_dir, "align")],
                  fig_dir)  # fmt: skip
    base = load_output(output, input_path)  # a corrupt file there: an error now, not after
    log = read_log(input_path)
    if source == "gravity":
        st = static(log, window_s, gyr_std, acc_std, min_static_s)
        res = align_from_gravity(log.get("acc"), log.get("acc2"), log.rate_hz, segments=st)
        what = f"gravity in {len(st.segments)} static poses"
    else:
        res = align_from_motion(log.get("gyr"), log.get("gyr2"))
        what = "gyro rates while moving"
    from poise.rotation.axis_angle import rotvec_from_quaternion

    rv = rotvec_from_quaternion(res.q_ab)
    click.echo(f"Alignment IMU 2 → IMU 1 from {what}:")
    click.echo(f"  q_ab [w x y z]     {np.array2string(res.q_ab, precision=6)}")
    click.echo(
        f"  angle              {np.linalg.norm(rv) * R2D:.3f}° about "
        f"{np.array2string(rv / max(np.linalg.norm(rv), 1e-15), precision=3)}"
    )
    click.echo(f"  residual RMS       {res.residual * R2D:.4f}°")
    cal = base
    al = {
        "q_ab": res.q_ab,
        "from": "imu2",
        "to": "imu1",
        "method": source,
        "residual_rad": res.residual,
    }
    ImuCalibration(cal.gyr, cal.acc, cal.mag, al, cal.metadata).save(output)
    wrote(output)
    if not no_figures:
        from poise.calibrate.figures import alignment_figure

        p = alignment_figure(
            res.residuals,
            fig_path(output, fig_dir, "align"),
            what="static pose" if source == "gravity" else "moving sample",
        )
        wrote(p)


def _register_platform() -> None:
    from poise.cli.calibrate_platform import platform_cmd

    calibrate.add_command(platform_cmd)


_register_platform()
