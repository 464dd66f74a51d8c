"""Shared options and helpers of the calibration commands (:mod:`poise.cli.calibrate`)."""

from __future__ import annotations

from collections.abc import Callable
from functools import wraps
from pathlib import Path
from typing import Any, TypeVar

import click
import numpy as np

from poise.calibrate.calibfile import ImuCalibration
from poise.calibrate.static import StaticSegments, detect_static
from poise.errors import PoiseError
from poise.io.imu_csv import ImuLog, read_imu_csv

__all__ = [
    "R2D",
    "IN",
    "OUT",
    "FIG",
    "NOFIG",
    "friendly",
    "read_log",
    "load_output",
    "fig_path",
    "static",
    "static_options",
]

F = TypeVar("F", bound=Callable[..., Any])
R2D = 180.0 / np.pi
IN = click.argument("input_path", type=click.Path(exists=True, dir_okay=False, path_type=Path))
OUT = click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    default=Path("calib.json"),
    show_default=True,
    help="Calibration file to write (updated if it exists).",
)
FIG = click.option(
    "--figures",
    "fig_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Directory for the PNG figures [default: next to the output].",
)
NOFIG = click.option("--no-figures", is_flag=True, help="Skip the PNG figures.")


def friendly(fn: F) -> F:
    """Turn poise's input errors into a one-line click error (exit code 1)."""

    @wraps(fn)
    def run(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except (PoiseError, ValueError) as exc:
            raise click.ClickException(str(exc)) from exc

    return run  # type: ignore[return-value]


def read_log(path: Path) -> ImuLog:
    """The log in SI units; every sample must be finite (a calibration needs them all)."""
    return read_imu_csv(path, require=(), allow_nonfinite=False)


def load_output(path: Path, log_path: Path) -> ImuCalibration:
    cal = ImuCalibration.load(path) if path.exists() else ImuCalibration()
    meta = dict(cal.metadata)
    meta.setdefault("sources", [])
    if str(log_path) not in meta["sources"]:
        meta["sources"] = [*meta["sources"], str(log_path)]
    return ImuCalibration(cal.gyr, cal.acc, cal.mag, cal.alignment, meta)


def fig_path(output: Path, fig_dir: Path | None, name: str) -> Path:
    d = fig_dir if fig_dir is not None else (output.parent if str(output.parent) else Path("."))
    return d / f"{output.stem}-{name}.png"


def static(
    log: ImuLog, window_s: float, gyr_std: float, acc_std: float, min_s: float
) -> StaticSegments:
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
    fn = click.option("--min-static-s", default=1.0, show_default=True, help="Shortest rest, s.")(
        fn
    )
    fn = click.option(
        "--acc-std", default=0.15, show_default=True, help="Rest threshold, accelerometer m/s²."
    )(fn)
    fn = click.option(
        "--gyr-std", default=0.02, show_default=True, help="Rest threshold, gyro rad/s."
    )(fn)
    return click.option(
        "--window-s", default=0.5, show_default=True, help="Rest-detection window, s."
    )(fn)
