"""``poise fuse INPUT --filter NAME -o OUT.csv``: orientation from an IMU log.

INPUT is anything :func:`poise.io.read_imu` reads (``docs/formats.md``): a CSV IMU log, a
BROAD trial, a ROS bag, a Parquet table, a ``poise record`` run file, or any delimited file
through ``--columns``. The
output (:func:`poise.io.orientation.write_orientation`) has one row per input sample:
``t, qw, qx, qy, qz, roll_deg, pitch_deg, yaw_deg``, the body → Earth orientation in
``--frame`` (ENU by default), then the flags and the gyro bias, after a ``# meta:`` line
saying what made it. With per-sample timestamps the filters
integrate every sample over its own period ``t[k] - t[k-1]`` (the first over the median), so
jitter costs no accuracy; a period above ``max_gap`` (5 median periods) is a gap: it is
reported on stderr, the sample's rate is integrated over ``max_gap`` only and the sample is
flagged ``gap`` (no sample is invented or dropped). Without timestamps, or with ``--rate``,
the period is fixed (``1 / rate``). Samples with NaN/Inf are kept: the filter skips their
correction and flags them (counts on stderr); a gyro dropout is bridged with the last valid
rate for up to 0.1 s. Long inputs show progress with the time left on stderr; online filters
run in chunks with the state handed over (identical to one run). ``--plot FILE.png`` draws the
angles, the flags and the gyro bias over time; ``--json FILE`` writes the run's summary. The
output may not be the input (nor the calibration file).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import click
import numpy as np
from numpy.typing import NDArray

from poise.cli._common import (
    Number,
    check_paths,
    check_writable,
    delimiter_char,
    emit_json,
    is_quiet,
    json_option,
    wrote,
)
from poise.cli._fuse_input import FuseInput, apply_calibration, load_fuse_input
from poise.cli._fuse_parts import (
    FuseCommand,
    check_input,
    covariance_columns,
    params_dict,
    rpy_deg,
)
from poise.cli._fusion_common import (
    filter_class,
    filter_names,
    filter_params_text,
    progress,
    warnings_to_stderr,
)

__all__ = [
    "fuse",
    "FuseInput",
    "load_fuse_input",
    "apply_calibration",
    "run_filter",
    "is_offline",
]

Array = NDArray[np.float64]
_BROAD_SUFFIXES = (".mat", ".hdf5", ".h5")
#: Inputs longer than this many samples are run in chunks of :data:`CHUNK` with progress.
PROGRESS_MIN = 200_000
CHUNK = 100_000


def is_offline(cls: type) -> bool:
    """True for a filter whose outputs use the whole batch (``offline = True``; a smoother)."""
    return bool(getattr(cls, "offline", False))


def run_filter(
    cls: type,
    params: Any,
    data: FuseInput,
    *,
    frame: Any,
    use_mag: bool,
    show_progress: bool | None = None,
    max_gap: float | None = None,
    gyr_hold_max: float | None = None,
    keep_extra: bool = False,
    keep_bias: bool = False,
) -> tuple[Array, dict[str, NDArray[np.bool_]], dict[str, Array]]:
    """Run filter class ``cls``; returns quaternions (N, 4) in ``frame``, the flags and, with
    ``keep_extra``, the result's per-sample ``extra`` arrays (e.g. the MEKF's covariance;
    chunks concatenated), else an empty dict (they cost ≈ 100 bytes per sample).

    With ``keep_bias``, the filter's gyro bias estimate (N, 3), rad/s in the body frame, is
    added to that dict as ``"gyr_bias"`` when the filter reports one (``FilterResult.bias``).
    The filter integrates each sample over ``data.periods`` when given (else ``data.dt``).
    Online filters are run in chunks (state carried) when the input is long, showing
    progress with the time left; an offline filter (class attribute ``offline = True``, e.g.
    a smoother) runs in one call (:func:`is_offline`). ``max_gap`` and ``gyr_hold_max`` (s) go
    to the filter's constructor (None: its defaults).
    """
    from poise.cli._progress import Progress

    extra: dict[str, float] = {}
    if max_gap is not None:
        extra["max_gap"] = max_gap
    if gyr_hold_max is not None:
        extra["gyr_hold_max"] = gyr_hold_max
    f = cls(params, data.dt, frame=frame, **extra)
    if keep_extra and hasattr(f, "covariance"):
        f.covariance = True  # the filter's actual error covariance, computed beside it
    mag = data.mag if use_mag else None
    per = data.periods
    n = len(data.gyr)
    show = n > PROGRESS_MIN if show_progress is None else show_progress
    offline = is_offline(cls)
    if offline or not show:
        if show:
            progress(f"fuse: {n} samples in one offline pass …")
        res = f.run(data.gyr, data.acc, mag, dt=per, check_units=False)  # read_imu checked
        ext = {k: v for k, v in res.extra.items() if getattr(v, "shape", (0,))[0] == n}
        ext = ext if keep_extra else {}
        if keep_bias and res.bias is not None:
            ext["gyr_bias"] = np.asarray(res.bias)
        return res.quat, dict(res.flags), ext
    quats: list[Array] = []
    flags: dict[str, list[NDArray[np.bool_]]] = {}
    extras: dict[str, list[Array]] = {}
    biases: list[Array] = []
    bar = Progress(n, "fuse", unit=" samples")
    for start in range(0, n, CHUNK):
        stop = min(start + CHUNK, n)
        res = f.run(
            data.gyr[start:stop],
            data.acc[start:stop],
            None if mag is None else mag[start:stop],
            dt=None if per is None else per[start:stop],
            check_units=False,  # read_imu checked the units
        )
        quats.append(res.quat)
        for k, v in res.flags.items():
            flags.setdefault(k, []).append(np.asarray(v, dtype=bool))
        for k, v in res.extra.items() if keep_extra else ():
            if getattr(v, "shape", (0,))[0] == stop - start:
                extras.setdefault(k, []).append(v)
        if keep_bias and res.bias is not None:
            biases.append(np.asarray(res.bias))
        bar.update(stop)
    bar.close()
    nchunks = len(quats)
    ext = {k: np.concatenate(v) for k, v in extras.items() if len(v) == nchunks}
    if biases and len(biases) == nchunks:
        ext["gyr_bias"] = np.concatenate(biases)
    return np.concatenate(quats), {k: np.concatenate(v) for k, v in flags.items()}, ext


_RATE = Number(gt=0, what="a finite rate in Hz")
_TIME = Number(ge=0, what="a finite time in s")


@click.command("fuse", cls=FuseCommand)
@click.argument(
    "input_path", metavar="INPUT", required=False, type=click.Path(path_type=Path)
)  # not required with --list-params
@click.option("--filter", "filter_name", metavar="NAME", help="Estimator (see Filters below).")
@click.option(
    "--param",
    "-p",
    "params",
    multiple=True,
    metavar="KEY=VALUE",
    help="Set a filter parameter (repeatable); see --list-params.",
)
@click.option(
    "--frame",
    type=click.Choice(["enu", "ned", "nwu"], case_sensitive=False),
    default="enu",
    show_default=True,
    help="Earth frame of the output orientation.",
)
@click.option("--no-mag", is_flag=True, help="6-D: ignore the magnetometer.")
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Orientation file: CSV, or Parquet for a .parquet name.",
)
@click.option(
    "--rate", type=_RATE, default=None, metavar="HZ", help="Sample rate in Hz [default: from t]."
)
@click.option(
    "--max-gap",
    type=_TIME,
    default=None,
    metavar="SECONDS",
    help="Longest period integrated in full; longer ones are gaps [default: 5 periods].",
)
@click.option(
    "--gyr-hold-max",
    type=_TIME,
    default=None,
    metavar="SECONDS",
    help="How long a missing gyro sample is predicted with the last valid rate [default: 0.1].",
)
@click.option(
    "--calib",
    type=click.Path(path_type=Path),
    default=None,
    metavar="FILE",
    help="Apply this calibration file (poise calibrate) to the raw samples first.",
)
@click.option("--skip-bad-rows", is_flag=True, help="Skip corrupt CSV rows (listed) instead.")
@click.option(
    "--columns",
    default=None,
    metavar="MAP",
    help="Read any delimited file through a column map, e.g. "
    "'t=0[ms],gyr=4:7[deg/s],acc=1:4[g],mag=7:10[arb]' (0-based field indices a:b or header "
    "names joined by +; units optional, SI by default).",
)
@click.option(
    "--delimiter",
    default=None,
    metavar="CHAR",
    help="Field separator of a text INPUT ('\\t' for TAB) [default: guessed from the header].",
)
@click.option("--imu-topic", default=None, metavar="TOPIC", help="ROS bag: the Imu topic.")
@click.option(
    "--mag-topic", default=None, metavar="TOPIC", help="ROS bag: the MagneticField topic."
)
@click.option(
    "--covariance",
    is_flag=True,
    help="Add the attitude error covariance columns cov_xx … cov_zz (rad², about the output "
    "frame's axes: the filter's actual error covariance, computed beside it, about 4× the run "
    "time) and, when estimated, mag_offset_x/y/z (mekf, mekf-smooth).",
)
@click.option(
    "--plot",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    metavar="FILE.png",
    help="Also draw roll, pitch and yaw over time, the flagged samples and the gyro bias "
    "(when the filter estimates it) as a PNG.",
)
@json_option("the run's summary (filter, parameters, samples, rate, flag counts, time)")
@click.option("--list-params", is_flag=True, help="Print the filter's parameters and exit.")
def fuse(
    input_path: Path | None,
    filter_name: str | None,
    params: tuple[str, ...],
    frame: str,
    no_mag: bool,
    output: Path | None,
    rate: float | None,
    max_gap: float | None,
    gyr_hold_max: float | None,
    calib: Path | None,
    skip_bad_rows: bool,
    columns: str | None,
    delimiter: str | None,
    imu_topic: str | None,
    mag_topic: str | None,
    covariance: bool,
    plot: Path | None,
    json_path: Path | None,
    list_params: bool,
) -> None:
    """Estimate the orientation of every sample of INPUT.

    INPUT is a CSV IMU log (docs/imu-csv.md), a BROAD trial (.mat, .hdf5), a ROS bag (.bag,
    .mcap, .db3 or a ROS 2 bag directory), a .parquet table, a poise recording
    (.poiserun, from poise record), or any delimited file read through --columns
    (docs/formats.md). The output (CSV, or Parquet by its suffix) holds the
    orientation, the flags and the gyro bias of every sample, and says what made it. INPUT is
    not needed with --list-params.
    """
    from poise import __version__
    from poise.fusion.base import FLAG_NAMES
    from poise.fusion.params import ParameterError, params_from_strings
    from poise.io.orientation import write_orientation
    from poise.rotation.frames import Frame

    if filter_name is None:
        raise click.UsageError(f"--filter NAME is required; one of {', '.join(filter_names())}")
    cls = filter_class(filter_name)
    if list_params:
        click.echo(f"{filter_name} parameters (--param KEY=VALUE):")
        click.echo(filter_params_text(filter_name))
        return
    if input_path is None:
        raise click.UsageError("Missing argument 'INPUT' (the IMU log to fuse).")
    if output is None:
        raise click.UsageError("-o/--output OUT.csv is required")
    check_input(input_path, _BROAD_SUFFIXES)
    check_paths(
        {"-o/--output": output, "--plot": plot, "--json": json_path},
        {"INPUT": input_path, "--calib": calib},
    )
    for path in (output, plot, json_path):
        if path is not None and str(path) != "-":
            check_writable(path)
    try:
        p = params_from_strings(cls.params_type, params)
    except ParameterError as exc:
        raise click.BadParameter(str(exc), param_hint="'--param'") from None
    quiet = is_quiet()
    with warnings_to_stderr():
        data = load_fuse_input(
            input_path,
            rate_hz=rate,
            skip_bad_rows=skip_bad_rows,
            max_gap=max_gap,
            columns=columns,
            delimiter=delimiter_char(delimiter),
            imu_topic=imu_topic,
            mag_topic=mag_topic,
        )
        if calib is not None:
            data = apply_calibration(data, calib, quiet=quiet)
        use_mag = not no_mag and data.mag is not None
        if not no_mag and data.mag is None:
            progress("note: no magnetometer columns: 6-D fusion (the heading drifts)")
        t0 = time.perf_counter()
        quat, flags, ext = run_filter(
            cls,
            p,
            data,
            frame=Frame(frame.lower()),
            use_mag=use_mag,
            show_progress=False if quiet else None,
            max_gap=max_gap,
            gyr_hold_max=gyr_hold_max,
            keep_extra=covariance,
            keep_bias=True,
        )
        secs = time.perf_counter() - t0
    cols = None
    if covariance:
        cols = covariance_columns(ext, Frame(frame.lower()))
        if not cols:
            raise click.UsageError(f"--covariance: {filter_name} reports no covariance")
    n = len(data.t)
    counts = {k: int(np.count_nonzero(flags[k])) for k in FLAG_NAMES if k in flags}
    meta = {
        "poise": __version__,
        "command": "fuse",
        "filter": filter_name,
        "params": params_dict(p),
        "frame": frame.upper(),
        "dims": 9 if use_mag else 6,
        "input": str(input_path),
        "input_kind": data.kind,
        "input_source": data.source,
        "samples": n,
        "rate_hz": 1.0 / data.dt,
        "timing": "per-sample periods" if data.periods is not None else "fixed period",
        "calibration": None if calib is None else str(calib),
        "flag_counts": counts,
    }
    write_orientation(
        output,
        data.t,
        quat,
        flags={k: flags[k] for k in FLAG_NAMES if k in flags},
        bias=ext.get("gyr_bias"),
        extra=cols,
        meta=meta,
    )
    shown = [f"{k} {c}" for k, c in counts.items() if c]
    if shown:
        progress("flagged samples: " + ", ".join(shown))
    timing = "per-sample periods, median" if data.periods is not None else "fixed period,"
    progress(
        f"{filter_name} ({'9-D' if use_mag else '6-D'}) on {n} samples ({timing} "
        f"{1.0 / data.dt:.6g} Hz) in {secs:.3g} s"
    )
    wrote(output, f"{n} rows, frame {frame.upper()}")
    if plot is not None:
        from poise.report.figures import orientation_figure

        title = f"poise fuse {input_path.name} --filter {filter_name} ({frame.upper()})"
        bias = ext.get("gyr_bias")
        wrote(orientation_figure(data.t, rpy_deg(quat), plot, flags=flags, bias=bias, title=title))
    summary = {
        "input": str(input_path), "output": str(output), "input_kind": data.kind,
        "filter": filter_name, "params": params_dict(p), "frame": frame.upper(),
        "dims": 9 if use_mag else 6, "samples": n, "rate_hz": 1.0 / data.dt,
        "timing": "per-sample periods" if data.periods is not None else "fixed period",
        "calibration": None if calib is None else str(calib), "flag_counts": counts,
        "seconds": secs, "samples_per_s": n / secs if secs > 0 else None,
        "columns": _output_columns(output),
    }  # fmt: skip
    emit_json(json_path, summary)


def _output_columns(path: Path) -> list[str]:
    """The column names of the orientation file just written."""
    from poise.io.orientation import read_orientation_columns

    return read_orientation_columns(path)
