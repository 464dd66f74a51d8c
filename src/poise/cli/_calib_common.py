"""Shared options and helpers of the calibration commands (:mod:`poise.cli.calibrate`)."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import click
import numpy as np

from poise.cli._common import NON_NEGATIVE, POSITIVE, check_paths, check_writable

if TYPE_CHECKING:  # poise.calibrate loads SciPy: only when a command runs, not for --help
    from poise.calibrate.calibfile import ImuCalibration
    from poise.calibrate.static import StaticSegments
    from poise.io.imu_csv import ImuLog

__all__ = [
    "R2D",
    "IN",
    "OUT",
    "FIG",
    "NOFIG",
    "read_log",
    "load_output",
    "fig_path",
    "check_outputs",
    "static",
    "static_options",
]

F = TypeVar("F", bound=Callable[..., Any])
R2D = 180.0 / np.pi


def _store_read_option(ctx: click.Context, param: click.Parameter, value: Any) -> Any:
    """Keep a reading option (``--columns``, ``--delimiter``) for :func:`read_log`."""
    ctx.meta.setdefault("poise_read", {})[param.name] = value
    return value


def IN(fn: F) -> F:  # noqa: N802 - used as a decorator beside OUT, FIG
    """INPUT (any format of :func:`poise.io.read_imu`) with ``--columns`` and ``--delimiter``."""
    fn = click.option(
        "--delimiter",
        default=None,
        metavar="CHAR",
        expose_value=False,
        callback=_store_read_option,
        help="Field separator of a text INPUT [default: guessed from the header].",
    )(fn)
    fn = click.option(
        "--columns",
        default=None,
        metavar="MAP",
        expose_value=False,
        callback=_store_read_option,
        help="Read any delimited file through a column map, e.g. "
        "'t=0[ms],gyr=4:7[deg/s],acc=1:4[g]' (docs/formats.md).",
    )(fn)
    return click.argument("input_path", type=click.Path(exists=True, path_type=Path))(fn)


OUT = click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    default=Path("calib.json"),
    show_default=True,
    help="Calibration file to write (updated if it exists; may not be INPUT).",
)
FIG = click.option(
    "--figures",
    "fig_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Directory for the PNG figures (created) [default: next to the output].",
)
NOFIG = click.option("--no-figures", is_flag=True, help="Skip the PNG figures.")


def read_log(path: Path) -> ImuLog:
    """The log in SI units (any format of :func:`poise.io.read_imu`); every sample must be
    finite (a calibration needs them all)."""
    from poise.cli._common import delimiter_char
    from poise.io.read import read_imu

    ctx = click.get_current_context(silent=True)
    opts = ctx.meta.get("poise_read", {}) if ctx is not None else {}
    return read_imu(
        path,
        require=(),
        allow_nonfinite=False,
        columns=opts.get("columns"),
        delimiter=delimiter_char(opts.get("delimiter")),
    )


def load_output(path: Path, log_path: Path) -> ImuCalibration:
    """The calibration in ``path`` to update (empty if none) with ``log_path`` as a source.

    A file there that is not a calibration raises (its message names it): it is not
    overwritten.
    """
    from poise.calibrate.calibfile import ImuCalibration

    cal = ImuCalibration.load(path) if path.exists() else ImuCalibration()
    meta = dict(cal.metadata)
    meta.setdefault("sources", [])
    if str(log_path) not in meta["sources"]:
        meta["sources"] = [*meta["sources"], str(log_path)]
    return ImuCalibration(cal.gyr, cal.acc, cal.mag, cal.alignment, meta)


def fig_path(output: Path, fig_dir: Path | None, name: str) -> Path:
    """The figure ``name`` of a calibration written to ``output`` (in ``fig_dir`` if given)."""
    d = fig_dir if fig_dir is not None else (output.parent if str(output.parent) else Path("."))
    return d / f"{output.stem}-{name}.png"


def check_outputs(
    input_path: Path,
    output: Path | None,
    figures: Iterable[Path] = (),
    fig_dir: Path | None = None,
) -> None:
    """Before any work: no output is INPUT, and the output and figure directories can be
    written (missing directories are created later).

    Parameters
    ----------
    input_path : Path
        The log read.
    output : Path or None
        The calibration file written (None: none).
    figures : iterable of Path
        The figure files written.
    fig_dir : Path, optional
        The ``--figures`` directory.
    """
    figs = list(figures)
    outs: dict[str, Path | None] = {"-o/--output": output}
    outs.update({f"figure {p.name}": p for p in figs})
    check_paths(outs, {"INPUT": input_path})
    if output is not None:
        check_writable(output, create=True)
    if fig_dir is not None:
        check_writable(fig_dir, directory=True, create=True)
    for p in figs:
        check_writable(p, create=True)


def static(
    log: ImuLog, window_s: float, gyr_std: float, acc_std: float, min_s: float
) -> StaticSegments:
    from poise.calibrate.static import detect_static

    return detect_static(
        log.sensors.get("gyr"),
        log.sensors.get("acc"),
        log.rate_hz,
        window_s=window_s,
        gyr_std=gyr_std,
        acc_std=acc_std,
        min_duration_s=min_s,
    )


def static_options(fn: F) -> F:
    """The rest-detection options (window, thresholds, shortest rest), checked finite > 0."""
    fn = click.option(
        "--min-static-s", type=NON_NEGATIVE, default=1.0, show_default=True,
        help="Shortest rest, s.",
    )(fn)  # fmt: skip
    fn = click.option(
        "--acc-std", type=POSITIVE, default=0.15, show_default=True,
        help="Rest threshold, accelerometer m/s².",
    )(fn)  # fmt: skip
    fn = click.option(
        "--gyr-std", type=POSITIVE, default=0.02, show_default=True,
        help="Rest threshold, gyro rad/s.",
    )(fn)  # fmt: skip
    return click.option(
        "--window-s", type=POSITIVE, default=0.5, show_default=True,
        help="Rest-detection window, s.",
    )(fn)  # fmt: skip
