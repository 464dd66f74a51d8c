"""``poise fuse INPUT --filter NAME -o OUT.csv``: orientation from an IMU log.

INPUT is a CSV IMU log (``docs/imu-csv.md``) or a BROAD trial (``.mat``/``.hdf5``). The output
has one row per input sample: ``t, qw, qx, qy, qz, roll_deg, pitch_deg, yaw_deg``, the body →
Earth orientation in ``--frame`` (ENU by default). With per-sample timestamps the filters
integrate every sample over its own period ``t[k] - t[k-1]`` (the first over the median), so
jitter costs no accuracy; a period above ``max_gap`` (5 median periods) is a gap: it is
reported on stderr, the sample's rate is integrated over ``max_gap`` only and the sample is
flagged ``gap`` (no sample is invented or dropped). Without timestamps, or with ``--rate``,
the period is fixed (``1 / rate``). Samples with NaN/Inf are kept: the filter skips their
correction and flags them (counts on stderr); a gyro dropout is bridged with the last valid
rate for up to 0.1 s. Long inputs show progress on
stderr; online filters run in chunks with the state handed over (identical to one run).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import click
import numpy as np
from numpy.typing import NDArray

from poise.cli._fusion_common import (
    filter_class,
    filter_names,
    filter_params_text,
    friendly,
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


@dataclass(frozen=True)
class FuseInput:
    """IMU data for :func:`run_filter` (SI units; ``mag`` None if the input has none)."""

    t: Array
    gyr: Array
    acc: Array
    mag: Array | None
    dt: float
    kind: str
    periods: Array | None = None  # per-sample periods in s (from timestamps), else fixed dt


def load_fuse_input(
    path: Path,
    *,
    rate_hz: float | None = None,
    skip_bad_rows: bool = False,
    max_gap: float | None = None,
) -> FuseInput:
    """Read a CSV IMU log or a BROAD trial.

    The nominal period is ``1 / rate_hz`` or the median of the timestamps; a CSV log with
    timestamps (and no ``rate_hz``) also gives the per-sample periods (``periods``).
    ``max_gap`` (s) is only used in the note about gaps (default ``DEFAULT_GAP_PERIODS``
    nominal periods, as the filters).
    """
    from poise.fusion.base import DEFAULT_GAP_PERIODS
    from poise.io.broad import load_broad_trial
    from poise.io.imu_csv import read_imu_csv

    if path.suffix.lower() in _BROAD_SUFFIXES:
        tr = load_broad_trial(path)
        rate = float(rate_hz) if rate_hz is not None else tr.rate_hz
        t = np.arange(len(tr)) / rate
        return FuseInput(t, tr.gyr, tr.acc, tr.mag, 1.0 / rate, "BROAD trial")
    log = read_imu_csv(path, rate_hz=rate_hz, skip_bad_rows=skip_bad_rows)
    dt = 1.0 / rate_hz if rate_hz is not None else 1.0 / log.rate_hz
    periods = log.dt if log.source["timestamps"] and rate_hz is None else None
    if log.source["gaps"]:
        if periods is None:
            progress(
                f"note: --rate: the filter uses the fixed period {dt * 1e3:.4g} ms for every "
                "sample, also across the gaps; the corrections pull the estimate back"
            )
        else:
            gap = DEFAULT_GAP_PERIODS * dt if max_gap is None else max_gap
            long = int(np.count_nonzero(periods > gap))
            progress(
                "note: each sample is integrated over its own period from the timestamps; "
                f"{long} period(s) longer than {gap * 1e3:.4g} ms ({gap / dt:.3g}× "
                f"the median {dt * 1e3:.4g} ms) are integrated over {gap * 1e3:.4g} ms only "
                "and flagged 'gap'; the corrections pull the estimate back"
            )
    return FuseInput(
        log.t, log.get("gyr"), log.get("acc"), log.mag, dt, "CSV IMU log", periods=periods
    )


def apply_calibration(data: FuseInput, path: Path, *, quiet: bool = False) -> FuseInput:
    """``data`` with the calibration file at ``path`` applied (sensors it lacks unchanged).

    Parameters
    ----------
    data : FuseInput
        Raw samples in SI units.
    path : Path
        A calibration file written by ``poise calibrate``
        (:class:`~poise.calibrate.ImuCalibration`).
    quiet : bool, default False
        Do not say on stderr which sensors were calibrated.

    Returns
    -------
    FuseInput

    Raises
    ------
    click.ClickException
        The file is missing or is not a calibration file poise can read.
    """
    import json

    from poise.calibrate.calibfile import ImuCalibration

    if not path.is_file():
        raise click.ClickException(f"calibration file not found: {path}")
    try:
        cal = ImuCalibration.load(path)
    except (ValueError, KeyError, TypeError, json.JSONDecodeError) as exc:
        raise click.ClickException(f"{path.name}: {exc}") from None
    out = cal.apply(gyr=data.gyr, acc=data.acc, mag=data.mag)
    done = [k for k in ("gyr", "acc", "mag") if getattr(cal, k) is not None]
    if not quiet:
        progress(f"calibration {path.name}: " + (", ".join(done) if done else "no sensors"))
    return replace(data, gyr=out["gyr"], acc=out["acc"], mag=out.get("mag"))


def is_offline(cls: type) -> bool:
    """True for a filter whose outputs use the whole batch (``offline = True``; a smoother)."""
    flag = getattr(cls, "offline", None)
    if flag is None:  # filters that do not declare it: the registry name tells
        return "smooth" in str(getattr(cls, "name", ""))
    return bool(flag)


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
) -> tuple[Array, dict[str, NDArray[np.bool_]], dict[str, Array]]:
    """Run filter class ``cls``; returns quaternions (N, 4) in ``frame``, the flags and, with
    ``keep_extra``, the result's per-sample ``extra`` arrays (e.g. the MEKF's covariance;
    chunks concatenated), else an empty dict (they cost ≈ 100 bytes per sample).

    The filter integrates each sample over ``data.periods`` when given (else ``data.dt``).
    Online filters are run in chunks (state carried) when the input is long, printing
    progress; an offline filter (class attribute ``offline = True``, e.g. a smoother) runs in
    one call (:func:`is_offline`). ``max_gap`` and ``gyr_hold_max`` (s) go to the filter's
    constructor (None: its defaults).
    """
    extra: dict[str, float] = {}
    if max_gap is not None:
        extra["max_gap"] = max_gap
    if gyr_hold_max is not None:
        extra["gyr_hold_max"] = gyr_hold_max
    f = cls(params, data.dt, frame=frame, **extra)
    mag = data.mag if use_mag else None
    per = data.periods
    n = len(data.gyr)
    show = n > PROGRESS_MIN if show_progress is None else show_progress
    offline = is_offline(cls)
    if offline or not show:
        if show:
            progress(f"fuse: {n} samples in one offline pass …")
        res = f.run(data.gyr, data.acc, mag, dt=per)
        ext = {k: v for k, v in res.extra.items() if getattr(v, "shape", (0,))[0] == n}
        return res.quat, dict(res.flags), ext if keep_extra else {}
    quats: list[Array] = []
    flags: dict[str, list[NDArray[np.bool_]]] = {}
    extras: dict[str, list[Array]] = {}
    t0 = time.perf_counter()
    for start in range(0, n, CHUNK):
        stop = min(start + CHUNK, n)
        res = f.run(
            data.gyr[start:stop],
            data.acc[start:stop],
            None if mag is None else mag[start:stop],
            dt=None if per is None else per[start:stop],
        )
        quats.append(res.quat)
        for k, v in res.flags.items():
            flags.setdefault(k, []).append(np.asarray(v, dtype=bool))
        for k, v in res.extra.items() if keep_extra else ():
            if getattr(v, "shape", (0,))[0] == stop - start:
                extras.setdefault(k, []).append(v)
        el = time.perf_counter() - t0
        progress(f"fuse: {stop}/{n} samples ({100 * stop / n:.0f} %, {el:.1f} s)")
    nchunks = len(quats)
    return (
        np.concatenate(quats),
        {k: np.concatenate(v) for k, v in flags.items()},
        {k: np.concatenate(v) for k, v in extras.items() if len(v) == nchunks},
    )


def covariance_columns(extra: dict[str, Array], frame: Any) -> dict[str, Array]:
    """The ``--covariance`` output columns from a run's ``extra`` arrays.

    ``cov_xx … cov_zz`` (rad²): the attitude error covariance about the output frame's axes
    (:func:`poise.fusion.uncertainty.attitude_covariance`); ``mag_offset_x/y/z`` (the
    magnetometer's units) when the run estimated a hard-iron offset. Empty when the filter
    reports no covariance.

    Parameters
    ----------
    extra : dict of str to ndarray
        The ``extra`` arrays of a run (:func:`run_filter`).
    frame : Frame
        Output frame of the run.

    Returns
    -------
    dict of str to ndarray, shape (N,)
    """
    from poise.fusion.base import FilterResult
    from poise.fusion.uncertainty import attitude_covariance

    ext = extra
    if "p_diag" not in ext or "p_att_offdiag" not in ext:
        return {}
    n = len(ext["p_diag"])
    c = attitude_covariance(FilterResult(np.zeros((n, 4)), frame=frame, extra=ext))
    cols = {}
    for i, a in enumerate("xyz"):
        for j in range(i, 3):
            cols[f"cov_{a}{'xyz'[j]}"] = c[:, i, j]
    if "mag_offset" in ext:
        for i, a in enumerate("xyz"):
            cols[f"mag_offset_{a}"] = ext["mag_offset"][:, i]
    return cols


def _hint(args: list[str]) -> str | None:
    """The ``--filter`` value in raw arguments (for ``--help``), if any."""
    for i, a in enumerate(args):
        if a == "--filter" and i + 1 < len(args):
            return args[i + 1]
        if a.startswith("--filter="):
            return a.split("=", 1)[1]
    return None


class _FuseCommand(click.Command):
    """``--help`` lists the filters, and the parameters of the one named by ``--filter``."""

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        ctx.meta["poise_filter_hint"] = _hint(args)
        return super().parse_args(ctx, args)

    def format_epilog(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        super().format_epilog(ctx, formatter)
        with formatter.section("Filters"):
            formatter.write_text(", ".join(filter_names()))
        name = ctx.meta.get("poise_filter_hint")
        if name:
            try:
                text = filter_params_text(name)
            except click.BadParameter as exc:
                text = f"  {exc.message}"
            with formatter.section(f"Parameters of {name} (--param KEY=VALUE)"):
                formatter.write(text + "\n")
        else:
            formatter.write_paragraph()
            formatter.write_text("poise fuse --filter NAME --help lists NAME's parameters.")


@click.command("fuse", cls=_FuseCommand)
@click.argument("input_path", metavar="INPUT", type=click.Path(path_type=Path))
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
    "-o", "--output", type=click.Path(dir_okay=False, path_type=Path), help="Orientation CSV."
)
@click.option("--rate", type=float, default=None, help="Sample rate in Hz [default: from t].")
@click.option(
    "--max-gap",
    type=float,
    default=None,
    metavar="SECONDS",
    help="Longest period integrated in full; longer ones are gaps [default: 5 periods].",
)
@click.option(
    "--gyr-hold-max",
    type=float,
    default=None,
    metavar="SECONDS",
    help="How long a missing gyro sample is predicted with the last valid rate [default: 0.1].",
)
@click.option(
    "--calib",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    metavar="FILE",
    help="Apply this calibration file (poise calibrate) to the raw samples first.",
)
@click.option("--skip-bad-rows", is_flag=True, help="Skip corrupt CSV rows (listed) instead.")
@click.option(
    "--covariance",
    is_flag=True,
    help="Add the attitude covariance columns cov_xx … cov_zz (rad², about the output frame's "
    "axes) and, when estimated, mag_offset_x/y/z (mekf, mekf-smooth).",
)
@click.option("--list-params", is_flag=True, help="Print the filter's parameters and exit.")
@click.option("--quiet", "-q", is_flag=True, help="No progress or summary on stderr.")
@friendly
def fuse(
    input_path: Path,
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
    covariance: bool,
    list_params: bool,
    quiet: bool,
) -> None:
    """Estimate the orientation of every sample of INPUT (CSV IMU log or BROAD trial)."""
    from poise.fusion.base import FLAG_NAMES
    from poise.fusion.params import ParameterError, params_from_strings
    from poise.io.orientation_csv import write_orientation_csv
    from poise.rotation.frames import Frame

    if filter_name is None:
        raise click.UsageError(f"--filter NAME is required; one of {', '.join(filter_names())}")
    cls = filter_class(filter_name)
    if list_params:
        click.echo(f"{filter_name} parameters (--param KEY=VALUE):")
        click.echo(filter_params_text(filter_name))
        return
    if output is None:
        raise click.UsageError("-o/--output OUT.csv is required")
    if not input_path.is_file():
        raise click.ClickException(f"input not found: {input_path}")
    if rate is not None and not (np.isfinite(rate) and rate > 0):
        raise click.BadParameter(f"must be a positive rate in Hz; got {rate}", param_hint="--rate")
    for value, hint in ((max_gap, "--max-gap"), (gyr_hold_max, "--gyr-hold-max")):
        if value is not None and not (np.isfinite(value) and value >= 0):
            raise click.BadParameter(f"must be a time >= 0 in s; got {value}", param_hint=hint)
    try:
        p = params_from_strings(cls.params_type, params)
    except ParameterError as exc:
        raise click.BadParameter(str(exc), param_hint="'--param'") from None
    with warnings_to_stderr():
        data = load_fuse_input(
            input_path, rate_hz=rate, skip_bad_rows=skip_bad_rows, max_gap=max_gap
        )
        if calib is not None:
            data = apply_calibration(data, calib, quiet=quiet)
        use_mag = not no_mag and data.mag is not None
        if not no_mag and data.mag is None and not quiet:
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
        )
        secs = time.perf_counter() - t0
    cols = None
    if covariance:
        cols = covariance_columns(ext, Frame(frame.lower()))
        if not cols:
            raise click.UsageError(f"--covariance: {filter_name} reports no covariance")
    write_orientation_csv(output, data.t, quat, extra=cols)
    if not quiet:
        n = len(data.t)
        counts = [
            f"{k} {int(np.count_nonzero(flags[k]))}"
            for k in FLAG_NAMES
            if k in flags and np.any(flags[k])
        ]
        if counts:
            progress("flagged samples: " + ", ".join(counts))
        timing = "per-sample periods, median" if data.periods is not None else "fixed period,"
        progress(
            f"{filter_name} ({'9-D' if use_mag else '6-D'}) on {n} samples ({timing} "
            f"{1.0 / data.dt:.6g} Hz) in {secs:.3g} s"
        )
    click.echo(f"wrote {output} ({len(data.t)} rows, frame {frame.upper()})")
