"""INPUT of ``poise fuse`` (:mod:`poise.cli.fuse`): reading it, and applying a calibration."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from poise.cli._common import CliError
from poise.cli._fusion_common import progress

__all__ = ["FuseInput", "load_fuse_input", "apply_calibration"]

Array = NDArray[np.float64]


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
    source: dict[str, Any] = field(default_factory=dict)  # the recording's provenance


_KINDS = {
    "imu-csv": "CSV IMU log",
    "broad": "BROAD trial",
    "rosbag": "ROS bag",
    "delimited": "delimited file",
    "parquet": "Parquet table",
    "poise-run": "poise recording",
}


def load_fuse_input(
    path: Path,
    *,
    rate_hz: float | None = None,
    skip_bad_rows: bool = False,
    max_gap: float | None = None,
    columns: str | None = None,
    delimiter: str | None = None,
    imu_topic: str | None = None,
    mag_topic: str | None = None,
) -> FuseInput:
    """Read INPUT through :func:`poise.io.read_imu` (any format it knows).

    The nominal period is ``1 / rate_hz`` or the median of the timestamps; an input with
    timestamps (and no ``rate_hz``) also gives the per-sample periods (``periods``).
    ``max_gap`` (s) is only used in the note about gaps (default ``DEFAULT_GAP_PERIODS``
    nominal periods, as the filters). ``columns``, ``delimiter``, ``imu_topic`` and
    ``mag_topic`` go to the reader.
    """
    from poise.fusion.base import DEFAULT_GAP_PERIODS
    from poise.io.read import read_imu

    rec = read_imu(
        path,
        rate_hz=rate_hz,
        columns=columns,
        delimiter=delimiter,
        skip_bad_rows=skip_bad_rows,
        imu_topic=imu_topic,
        mag_topic=mag_topic,
    )
    dt = 1.0 / rate_hz if rate_hz is not None else 1.0 / rec.rate_hz
    periods = rec.periods if rate_hz is None else None
    if rec.source.get("gaps"):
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
    fmt = str(rec.source.get("format", ""))
    source = {k: v for k, v in rec.source.items() if isinstance(v, str | int | float | bool)}
    source["units"] = dict(rec.units)
    return FuseInput(
        rec.t,
        rec.get("gyr"),
        rec.get("acc"),
        rec.mag,
        dt,
        _KINDS.get(fmt, fmt),
        periods=periods,
        source=source,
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
    CliError
        The file is missing or is not a calibration file poise can read.
    """
    from poise.calibrate.calibfile import ImuCalibration

    if path.is_dir():
        raise CliError(f"--calib {path} is a directory; give the calibration file (JSON)")
    if not path.is_file():
        raise CliError(f"calibration file not found: {path}")
    try:
        cal = ImuCalibration.load(path)  # its errors name the file
    except ValueError as exc:
        raise CliError(str(exc)) from None
    out = cal.apply(gyr=data.gyr, acc=data.acc, mag=data.mag)
    done = [k for k in ("gyr", "acc", "mag") if getattr(cal, k) is not None]
    if not quiet:
        progress(f"calibration {path.name}: " + (", ".join(done) if done else "no sensors"))
    return replace(data, gyr=out["gyr"], acc=out["acc"], mag=out.get("mag"))
