"""The front door for IMU data: :func:`read_imu` reads any source into an ImuRecording.

Which reader a source needs is decided here, once, for every command and for the filters'
``run``:

======================================  ==================================================
source                                  reader
======================================  ==================================================
:class:`ImuRecording`                   returned as it is
pandas ``DataFrame``                    :func:`poise.io.frames.from_dataframe`
mapping of arrays (``gyr``, ``acc``…)   :func:`poise.io.frames.from_arrays`
``.mat`` / ``.hdf5`` / ``.h5``          BROAD trial (:mod:`poise.io.broad`)
``.bag``, ``.mcap``, ``.db3``, a ROS 2  ROS 1/2 bag (:mod:`poise.io.rosbag`, ``sensor_msgs/Imu``
bag directory                           and ``MagneticField``)
``.parquet``                            :func:`poise.io.frames.read_parquet`
``.poiserun`` (or a file starting       run file of ``poise record`` (:mod:`poise.io.run_file`):
``POISERUN``)                           its IMU records, else its SENSOR frames
any file, with ``columns=``             generic delimited file (:mod:`poise.io.delimited`)
any other file                          CSV IMU log (:mod:`poise.io.imu_csv`)
======================================  ==================================================

A new format is one module plus one branch in :func:`_read_path` (and its suffix in
:func:`detect_format`). Unit checks (a gyro in °/s
labelled rad/s) and the timestamp rules (:mod:`poise.io._timing`) apply to every source.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from poise.errors import PoiseError
from poise.io.recording import ImuRecording

__all__ = ["read_imu", "FORMATS", "detect_format"]

#: Format names :func:`read_imu` accepts in ``format=``.
FORMATS = ("imu-csv", "delimited", "broad", "rosbag", "parquet", "poise-run")
_BROAD = (".mat", ".hdf5", ".h5")
_ROSBAG = (".bag", ".mcap", ".db3")


def detect_format(path: Path, columns: object | None = None) -> str:
    """The format name of file ``path`` (see the module table).

    Parameters
    ----------
    path : Path
        An existing file or directory.
    columns : object, optional
        A column map given by the user (makes a text file ``"delimited"``).

    Returns
    -------
    str
        One of :data:`FORMATS`.

    Raises
    ------
    PoiseError
        A directory that is not a ROS 2 bag.
    """
    suffix = path.suffix.lower()
    if path.is_dir():
        if (path / "metadata.yaml").is_file():
            return "rosbag"
        raise PoiseError(
            f"{path} is a directory; give one file: a CSV IMU log, a BROAD trial (.mat, "
            ".hdf5), a ROS bag (.bag, or a ROS 2 bag directory with metadata.yaml), a "
            ".parquet table, a .poiserun recording, or a delimited file with --columns"
        )
    if suffix in _BROAD:
        return "broad"
    if suffix in _ROSBAG:
        return "rosbag"
    if suffix == ".parquet":
        return "parquet"
    from poise.io.run_file import SUFFIX, is_run_file

    if suffix == SUFFIX or is_run_file(path):
        return "poise-run"
    return "delimited" if columns is not None else "imu-csv"


def read_imu(
    source: Any,
    *,
    format: str | None = None,
    rate_hz: float | None = None,
    columns: str | None = None,
    delimiter: str | None = None,
    skip_bad_rows: bool = False,
    require: Sequence[str] = ("gyr", "acc"),
    allow_nonfinite: bool = True,
    units: Mapping[str, str] | None = None,
    imu_topic: str | None = None,
    mag_topic: str | None = None,
    check_units: bool = True,
) -> ImuRecording:
    """Read IMU data from any supported source into one :class:`ImuRecording` (SI units).

    Parameters
    ----------
    source : str, Path, ImuRecording, pandas.DataFrame or mapping of arrays
        The data (module table).
    format : str, optional
        Force a reader (one of :data:`FORMATS`) instead of guessing from the suffix.
    rate_hz : float, optional
        Sample rate in Hz: required without timestamps; with timestamps it is the nominal
        rate, and with timestamps that do not increase the samples are put at this rate.
    columns : str, optional
        A column map for a delimited file, a DataFrame or a Parquet table,
        e.g. ``"t=0[ms],gyr=4:7[deg/s],acc=1:4[g]"`` (:mod:`poise.io.delimited`).
    delimiter : str, optional
        Field separator of a text file; default ``,`` for a CSV log, else guessed.
    skip_bad_rows : bool, default False
        Skip corrupt rows of a text file (listed) instead of raising.
    require : sequence of str, default ("gyr", "acc")
        Sensors that must be present.
    allow_nonfinite : bool, default True
        Keep empty/NaN/Inf samples (filters flag them); False refuses them (CSV log).
    units : mapping, optional
        Units of a mapping of arrays, e.g. ``{"gyr": "deg/s"}``
        (:func:`~poise.io.frames.from_arrays`).
    imu_topic, mag_topic : str, optional
        Topics of a ROS bag (default: the only ``sensor_msgs/Imu`` / ``MagneticField`` one).
    check_units : bool, default True
        Warn when a gyro labelled rad/s reads like °/s.

    Returns
    -------
    ImuRecording

    Raises
    ------
    FileNotFoundError
        No such file.
    PoiseError
        The source cannot be read; the message names the file and the problem.
    """
    if isinstance(source, ImuRecording):
        rec = source
    elif _is_dataframe(source):
        from poise.io.frames import from_dataframe

        rec = from_dataframe(source, columns=columns, rate_hz=rate_hz)
    elif isinstance(source, Mapping):
        from poise.io.frames import from_arrays

        known = {"t", "gyr", "acc", "mag", "gyr2", "acc2", "mag2", "ref_quat"}
        extra = sorted(set(map(str, source)) - known)
        if extra:
            raise PoiseError(
                f"unknown key(s) {', '.join(extra)} in the mapping; use {', '.join(sorted(known))}"
            )
        rec = from_arrays(
            gyr=source.get("gyr"),
            acc=source.get("acc"),
            **{k: source[k] for k in known - {"gyr", "acc"} if k in source},
            rate_hz=rate_hz,
            units=units,
        )
    elif isinstance(source, str | Path):
        rec = _read_path(
            Path(source),
            format=format,
            rate_hz=rate_hz,
            columns=columns,
            delimiter=delimiter,
            skip_bad_rows=skip_bad_rows,
            require=require,
            allow_nonfinite=allow_nonfinite,
            imu_topic=imu_topic,
            mag_topic=mag_topic,
        )
    else:
        raise TypeError(
            "read_imu takes a path, an ImuRecording, a pandas DataFrame or a mapping of arrays; "
            f"got {type(source).__name__}"
        )
    for s in require:
        rec.get(s)
    if not allow_nonfinite and rec.source.get("format") != "imu-csv":  # the CSV reader names lines
        for s, a in rec.sensors.items():
            bad = np.flatnonzero(~np.all(np.isfinite(a), axis=1))
            if bad.size:
                raise PoiseError(
                    f"{rec.source.get('path', 'the recording')}: {s} has a missing or non-finite "
                    f"value at sample {bad[0]} ({bad.size} such sample(s)); this procedure needs "
                    "every sample"
                )
    if check_units and rec.source.get("format") != "broad":
        from poise.io.imu_csv import warn_units

        warn_units(rec, Path(str(rec.source.get("path", rec.source.get("format", "")))).name)
        rec.source["units_checked"] = True  # AttitudeFilter.run(recording) does not repeat it
    return rec


def _is_dataframe(x: object) -> bool:
    return type(x).__name__ == "DataFrame" and hasattr(x, "iloc")


def _read_path(
    path: Path,
    *,
    format: str | None,
    rate_hz: float | None,
    columns: str | None,
    delimiter: str | None,
    skip_bad_rows: bool,
    require: Sequence[str],
    allow_nonfinite: bool,
    imu_topic: str | None,
    mag_topic: str | None,
) -> ImuRecording:
    if not path.exists():
        raise FileNotFoundError(f"input not found: {path}")
    fmt = format or detect_format(path, columns)
    if fmt not in FORMATS:
        raise ValueError(f"unknown format {fmt!r}; use one of {', '.join(FORMATS)}")
    if fmt == "broad":
        from poise.io.broad import load_broad_trial

        rec = load_broad_trial(path).to_recording(path)
        if rate_hz is not None:
            from dataclasses import replace

            rec = replace(rec, t=rec.t * (rec.rate_hz / rate_hz), rate_hz=float(rate_hz))
        return rec
    if fmt == "rosbag":
        from poise.io.rosbag import read_rosbag

        return read_rosbag(path, imu_topic=imu_topic, mag_topic=mag_topic, rate_hz=rate_hz)
    if fmt == "poise-run":
        from poise.io.run_file import read_run

        return read_run(path).to_recording(rate_hz=rate_hz)
    if fmt == "parquet":
        from poise.io.frames import read_parquet

        return read_parquet(path, columns=columns, rate_hz=rate_hz)
    if fmt == "delimited":
        from poise.io.delimited import read_delimited

        if columns is None:
            raise PoiseError("format 'delimited' needs a column map (--columns)")
        return read_delimited(
            path,
            columns,
            delimiter=delimiter,
            rate_hz=rate_hz,
            skip_bad_rows=skip_bad_rows,
            require=require,
        )
    from poise.io.imu_csv import read_imu_csv

    return read_imu_csv(
        path,
        rate_hz=rate_hz,
        require=require,
        allow_nonfinite=allow_nonfinite,
        skip_bad_rows=skip_bad_rows,
        delimiter=delimiter,
        check_units=False,
    )
