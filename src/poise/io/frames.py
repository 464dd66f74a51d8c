"""Recordings from data already in memory: pandas DataFrames, arrays, Parquet tables.

A DataFrame is read like a CSV log: its column names follow the header convention
(``gyr_x_deg_s``, ``acc_x_g``, ``mag_x_uT``, ``t_s``; ``docs/imu-csv.md``), or a column map
says where the quantities are (:mod:`poise.io.delimited`). A time column or an index named
``t_<unit>`` gives the timestamps. :meth:`ImuRecording.to_pandas` writes frames this reads
back.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.errors import InputShapeError, PoiseError
from poise.io._timing import resolve_timing
from poise.io.delimited import ColumnMap, parse_column_map
from poise.io.recording import SENSORS, ImuRecording, as_array3
from poise.io.units import parse_unit

__all__ = ["from_arrays", "from_dataframe", "read_parquet"]

Array = NDArray[np.float64]


def from_arrays(
    *,
    gyr: ArrayLike | None,
    acc: ArrayLike | None,
    mag: ArrayLike | None = None,
    t: ArrayLike | None = None,
    rate_hz: float | None = None,
    units: Mapping[str, str] | None = None,
    gyr2: ArrayLike | None = None,
    acc2: ArrayLike | None = None,
    mag2: ArrayLike | None = None,
    ref_quat: ArrayLike | None = None,
    name: str = "arrays",
) -> ImuRecording:
    """A recording from arrays.

    Parameters
    ----------
    gyr, acc : array_like, shape (N, 3), or None
        Angular rate and specific force (units: ``units``, default rad/s and m/s²).
    mag : array_like, shape (N, 3), optional
        Magnetic field (default µT; ``units={"mag": "arb"}`` for arbitrary units).
    t : array_like, shape (N,), optional
        Timestamps (default s); without them ``rate_hz`` is required.
    rate_hz : float, optional
        Sample rate in Hz (the nominal rate with timestamps).
    units : mapping, optional
        Unit per key (``t``, ``gyr``, ``acc``, ``mag``, …) in any spelling of
        :mod:`poise.io.units`, e.g. ``{"gyr": "deg/s", "acc": "g"}``.
    gyr2, acc2, mag2 : array_like, shape (N, 3), optional
        A second IMU.
    ref_quat : array_like, shape (N, 4), optional
        Reference orientation, body → ENU.
    name : str, default "arrays"
        Name used in messages.

    Returns
    -------
    ImuRecording
        ``source["format"]`` is ``"arrays"``.
    """
    u = dict(units or {})
    raw = {"gyr": gyr, "acc": acc, "mag": mag, "gyr2": gyr2, "acc2": acc2, "mag2": mag2}
    n = None
    arrays: dict[str, Array | None] = {}
    unit_names: dict[str, str] = {}
    for s in SENSORS:
        a = as_array3(raw[s], s, n)
        if a is not None:
            n = len(a)
            unit = parse_unit(s, u.get(s, u.get(s.rstrip("2"))))
            if unit.factor != 1.0:
                a = a * unit.factor
            unit_names[s] = unit.name
        arrays[s] = a
    if n is None:
        raise InputShapeError(f"{name}: no sensor arrays (give gyr and acc, each (N, 3))")
    t_raw = None
    if t is not None:
        t_raw = np.asarray(t, dtype=np.float64)
        if t_raw.shape != (n,):
            raise InputShapeError(f"t must have shape ({n},); got {t_raw.shape}")
        unit = parse_unit("t", u.get("t"))
        t_raw = t_raw * unit.factor
        unit_names["t"] = unit.name
    timing = resolve_timing(t_raw, n, rate_hz=rate_hz, name=name)
    q = None
    if ref_quat is not None:
        q = np.ascontiguousarray(np.asarray(ref_quat, dtype=np.float64))
        if q.shape != (n, 4):
            raise InputShapeError(f"ref_quat must have shape ({n}, 4); got {q.shape}")
    source = {
        "format": "arrays",
        "gaps": timing.gaps,
        "jitter": timing.jitter,
        "median_dt": timing.median_dt,
        "timestamps": timing.timestamps,
    }
    return ImuRecording(
        t=timing.t,
        rate_hz=timing.rate_hz,
        source=source,
        units=unit_names,
        ref_quat=q,
        **arrays,
    )


def _table_recording(
    names: Sequence[str],
    column: Any,
    n: int,
    *,
    index: tuple[str, Array] | None,
    columns: str | ColumnMap | None,
    rate_hz: float | None,
    name: str,
    fmt: str,
) -> ImuRecording:
    """Shared by DataFrames and Parquet: ``column(i)`` gives field ``i`` as float64."""
    from poise.io.imu_csv import ImuCsvError, _parse_header

    arrays: dict[str, Array | None] = dict.fromkeys(SENSORS)
    units: dict[str, str] = {}
    t_raw = None
    if columns is not None:
        cmap = columns if isinstance(columns, ColumnMap) else parse_column_map(columns)
        for key, (idx, unit) in cmap.resolve(list(names), len(names)).items():
            units[key] = unit.name
            if key == "t":
                t_raw = column(idx[0]) * unit.factor
            else:
                arrays[key] = np.column_stack([column(i) * unit.factor for i in idx])
    else:
        try:
            layout, _ = _parse_header([str(c) for c in names], 1, name)
        except ImuCsvError as exc:
            raise PoiseError(str(exc).replace(" line 1", "")) from None
        for s in SENSORS:
            cols = layout[s]
            if cols is not None:
                arrays[s] = np.column_stack([column(cols[a][0]) * cols[a][1] for a in range(3)])
                units[s] = cols[0][2]
        if layout["time"] is not None:
            i, factor = layout["time"]
            t_raw = column(i) * factor
            units["t"] = layout["units"][str(names[i])]
    if t_raw is None and index is not None:
        try:
            (iname, ivals) = index
            unit = parse_unit("t", iname[2:]) if iname.lower().startswith("t_") else None
        except PoiseError:
            unit = None
        if unit is not None:
            t_raw = np.asarray(ivals, dtype=np.float64) * unit.factor
            units["t"] = unit.name
    if arrays["gyr"] is None or arrays["acc"] is None:
        shown = ", ".join(repr(str(c)) for c in list(names)[:12])
        raise PoiseError(
            f"{name}: no gyr and acc columns (named like gyr_x_rad_s, acc_x_g; or give a column "
            f"map, columns='gyr=GyrX+GyrY+GyrZ[deg/s],…'); its columns: {shown}"
        )
    timing = resolve_timing(t_raw, n, rate_hz=rate_hz, name=name)
    source = {
        "format": fmt,
        "gaps": timing.gaps,
        "jitter": timing.jitter,
        "median_dt": timing.median_dt,
        "timestamps": timing.timestamps,
        "columns": [str(c) for c in names],
    }
    return ImuRecording(t=timing.t, rate_hz=timing.rate_hz, source=source, units=units, **arrays)


def from_dataframe(
    df: Any,
    *,
    columns: str | ColumnMap | None = None,
    rate_hz: float | None = None,
    name: str = "DataFrame",
) -> ImuRecording:
    """A recording from a pandas DataFrame.

    Parameters
    ----------
    df : pandas.DataFrame
        One row per sample; columns named as in a CSV log header, or mapped by ``columns``.
        An index named ``t_<unit>`` (as :meth:`ImuRecording.to_pandas` writes) gives the
        timestamps when no column does.
    columns : str or ColumnMap, optional
        A column map (:mod:`poise.io.delimited`) using the frame's column names or positions.
    rate_hz : float, optional
        Sample rate in Hz; required without timestamps.
    name : str, default "DataFrame"
        Name used in messages.

    Returns
    -------
    ImuRecording
        ``source["format"]`` is ``"dataframe"``.
    """
    names = list(df.columns)

    def column(i: int) -> Array:
        try:
            return np.asarray(df.iloc[:, i].to_numpy(dtype=np.float64, na_value=np.nan))
        except (TypeError, ValueError) as exc:
            raise PoiseError(f"{name}: column {names[i]!r} is not numeric ({exc})") from None

    idx = df.index
    index = (str(idx.name), np.asarray(idx)) if idx.name is not None else None
    return _table_recording(
        names,
        column,
        len(df),
        index=index,
        columns=columns,
        rate_hz=rate_hz,
        name=name,
        fmt="dataframe",
    )


def read_parquet(
    path: str | Path,
    *,
    columns: str | ColumnMap | None = None,
    rate_hz: float | None = None,
) -> ImuRecording:
    """A recording from a Parquet file (columns as in a CSV log header, or a column map).

    Parameters
    ----------
    path : str or Path
        The ``.parquet`` file.
    columns : str or ColumnMap, optional
        A column map using the file's column names or positions.
    rate_hz : float, optional
        Sample rate in Hz; required without timestamps.

    Returns
    -------
    ImuRecording
        ``source["format"]`` is ``"parquet"``.
    """
    import pyarrow.parquet as pq

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"no such file: {p}")
    try:
        table = pq.read_table(p)
    except Exception as exc:  # pyarrow raises several types for a corrupt file
        raise PoiseError(f"{p.name}: not a readable Parquet file ({exc})") from None
    names = table.column_names

    def column(i: int) -> Array:
        return np.asarray(table.column(i).to_numpy(zero_copy_only=False), dtype=np.float64).copy()

    meta = table.schema.pandas_metadata or {}
    index = None
    for iname in meta.get("index_columns", []):
        if isinstance(iname, str) and iname in names:
            index = (iname, column(names.index(iname)))
    rec = _table_recording(
        names,
        column,
        table.num_rows,
        index=index,
        columns=columns,
        rate_hz=rate_hz,
        name=p.name,
        fmt="parquet",
    )
    rec.source["path"] = str(p)
    return rec
