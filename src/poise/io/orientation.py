"""Orientation output that says what it is: CSV or Parquet, with provenance, flags and bias.

:func:`write_orientation` writes one row per sample — ``t, qw, qx, qy, qz, roll_deg,
pitch_deg, yaw_deg`` (the layout of :mod:`poise.io.orientation_csv`) — followed by

* one 0/1 column per diagnostic flag, ``flag_<name>`` (``flag_invalid_gyr`` …, the names of
  :data:`poise.fusion.base.FLAG_NAMES`), when flags are given;
* the gyro bias estimate ``bias_x_rad_s, bias_y_rad_s, bias_z_rad_s`` when the filter has one;
* any further columns (e.g. the covariance columns of ``poise fuse --covariance``).

What produced the file goes in front of the data: in a CSV as ``#`` comment lines, the first
``# poise orientation`` and one ``# meta: {...}`` line of JSON (poise version, filter,
parameters, frame, input, sample count, rate); in Parquet as the schema's ``poise`` metadata.
The format follows the suffix (``.parquet`` or anything else for CSV). The CSV's numbers are
formatted by a compiled kernel (:mod:`poise.io._format_kernels`; 5M rows in seconds, not
minutes): ``t`` and the quaternion with 9 decimals (as the CSV always had), the angles with 6,
flags as 0/1, the other columns as ``%.6e``; Parquet keeps every value exactly. Both are
written atomically (:mod:`poise.io._atomic`) and read back by :func:`read_orientation`.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.errors import InputShapeError
from poise.io._atomic import atomic_write
from poise.io.orientation_csv import (
    ORIENTATION_COLUMNS,
    OrientationCsvError,
    OrientationTable,
    _euler_rpy_deg,
    read_orientation_csv,
)

__all__ = [
    "write_orientation",
    "read_orientation",
    "read_orientation_meta",
    "read_orientation_columns",
    "BIAS_COLUMNS",
]

Array = NDArray[np.float64]

#: Column names of the gyro bias estimate.
BIAS_COLUMNS = ("bias_x_rad_s", "bias_y_rad_s", "bias_z_rad_s")
_MAGIC = "# poise orientation"


def _columns(
    t: ArrayLike,
    quat: ArrayLike,
    flags: Mapping[str, ArrayLike] | None,
    bias: ArrayLike | None,
    extra: Mapping[str, ArrayLike] | None,
) -> dict[str, NDArray[Any]]:
    q = np.asarray(quat, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 4:
        raise InputShapeError(f"quat must have shape (N, 4); got {q.shape}")
    n = len(q)
    tt = np.asarray(t, dtype=np.float64)
    if tt.shape != (n,):
        raise InputShapeError(f"t must have shape ({n},) to match quat; got {tt.shape}")
    rpy = _euler_rpy_deg(q)
    cols: dict[str, NDArray[Any]] = {"t": tt}
    for i, c in enumerate(("qw", "qx", "qy", "qz")):
        cols[c] = q[:, i]
    for i, c in enumerate(("roll_deg", "pitch_deg", "yaw_deg")):
        cols[c] = rpy[:, i]
    for name, v in (flags or {}).items():
        a = np.asarray(v, dtype=bool)
        if a.shape != (n,):
            raise InputShapeError(f"flag {name!r} must have shape ({n},); got {a.shape}")
        cols[f"flag_{name}"] = a.astype(np.int8)
    if bias is not None:
        b = np.asarray(bias, dtype=np.float64)
        if b.shape != (n, 3):
            raise InputShapeError(f"bias must have shape ({n}, 3); got {b.shape}")
        for i, c in enumerate(BIAS_COLUMNS):
            cols[c] = b[:, i]
    for name, v in (extra or {}).items():
        a = np.asarray(v, dtype=np.float64)
        if a.shape != (n,):
            raise InputShapeError(f"extra column {name!r} must have shape ({n},); got {a.shape}")
        if name in cols or "," in name or not name:
            raise ValueError(f"extra column name {name!r} is empty, repeated or has a comma")
        cols[name] = a
    return cols


def write_orientation(
    path: str | Path,
    t: ArrayLike,
    quat: ArrayLike,
    *,
    flags: Mapping[str, ArrayLike] | None = None,
    bias: ArrayLike | None = None,
    extra: Mapping[str, ArrayLike] | None = None,
    meta: Mapping[str, Any] | None = None,
) -> Path:
    """Write orientations with their flags, bias and provenance, as CSV or Parquet.

    Parameters
    ----------
    path : str or Path
        Output file; ``.parquet`` writes Parquet, anything else CSV. Its directory must exist.
    t : array_like, shape (N,)
        Sample times in s.
    quat : array_like, shape (N, 4)
        Orientation ``[w, x, y, z]``, body → Earth frame.
    flags : mapping of str to array_like of bool, shape (N,), optional
        Per-sample diagnostics (written as ``flag_<name>`` 0/1 columns).
    bias : array_like, shape (N, 3), optional
        Gyro bias estimate in rad/s, body frame.
    extra : mapping of str to array_like, shape (N,), optional
        Further float columns (e.g. ``cov_xx`` …).
    meta : mapping, optional
        What produced the file (JSON-serialisable after :func:`poise._jsonio.json_safe`).

    Returns
    -------
    Path
    """
    from poise._jsonio import json_safe

    p = Path(path)
    if not p.parent.is_dir():
        raise FileNotFoundError(f"output directory does not exist: {p.parent}")
    cols = _columns(t, quat, flags, bias, extra)
    meta_json = json.dumps(json_safe(dict(meta or {})), separators=(",", ":"))
    if p.suffix.lower() == ".parquet":
        _write_parquet(p, cols, meta_json)
        return p
    with atomic_write(p, "wb") as f:
        f.write(f"{_MAGIC}\n# meta: {meta_json}\n{','.join(cols)}\n".encode())
        _write_csv_rows(f, cols)
    return p


#: Decimals of the fixed-point columns of the CSV (the rest: flags 0/1, ``%.6e``).
_DECIMALS = {"t": 9, "qw": 9, "qx": 9, "qy": 9, "qz": 9}
_ROWS_PER_BLOCK = 1 << 16


def _write_csv_rows(f: Any, cols: dict[str, NDArray[Any]]) -> None:
    """The data rows, formatted by :func:`poise.io._format_kernels.format_rows` in blocks.

    ``t`` and the quaternion with 9 decimals, the angles with 6, flags as 0/1, every other
    column (bias, covariance, offsets) as ``%.6e``.
    """
    from poise.io import _format_kernels as F

    names = list(cols)
    style = np.array(
        [
            F.FLAG
            if n.startswith("flag_")
            else F.FIXED
            if n in _DECIMALS or n.endswith("_deg")
            else F.SCI
            for n in names
        ],
        dtype=np.int64,
    )
    decimals = np.array([_DECIMALS.get(n, 6) for n in names], dtype=np.int64)
    n = len(cols["t"])
    bufs = [np.empty(_ROWS_PER_BLOCK * len(names) * 32, dtype=np.uint8) for _ in range(2)]

    def fmt(a: int, buf: NDArray[np.uint8]) -> int:
        b = min(a + _ROWS_PER_BLOCK, n)
        block = np.empty((b - a, len(names)))
        for j, v in enumerate(cols.values()):
            block[:, j] = v[a:b]
        return int(F.format_rows(block, style, decimals, buf))  # releases the GIL

    starts = list(range(0, n, _ROWS_PER_BLOCK))
    if len(starts) < 2:
        for a in starts:
            f.write(memoryview(bufs[0])[: fmt(a, bufs[0])])
        return
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(2) as pool:  # two blocks at a time, written in order
        for k in range(0, len(starts), 2):
            futs = [pool.submit(fmt, a, bufs[i]) for i, a in enumerate(starts[k : k + 2])]
            for i, fut in enumerate(futs):
                f.write(memoryview(bufs[i])[: fut.result()])


def _write_parquet(p: Path, cols: dict[str, NDArray[Any]], meta_json: str) -> None:
    """The columns as Parquet, the provenance in the schema metadata ``poise``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    # from the buffers: pa.table / pa.array on numpy import pandas (≈ 0.3 s of start-up)
    arrays = [
        pa.Array.from_buffers(
            pa.int8() if v.dtype == np.int8 else pa.float64(),
            len(v),
            [None, pa.py_buffer(np.ascontiguousarray(v))],
        )
        for v in cols.values()
    ]
    table = pa.Table.from_arrays(arrays, names=list(cols))
    table = table.replace_schema_metadata({"poise": meta_json})
    with atomic_write(p, "wb") as f:
        pq.write_table(table, f)


def read_orientation_meta(path: str | Path) -> dict[str, Any]:
    """The provenance of an orientation file written by :func:`write_orientation`.

    Parameters
    ----------
    path : str or Path
        A CSV or Parquet orientation file.

    Returns
    -------
    dict
        The ``meta`` mapping it was written with (empty for a file without one).
    """
    p = Path(path)
    if p.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        md = pq.read_schema(p).metadata or {}
        raw = md.get(b"poise")
        return json.loads(raw) if raw else {}
    with open(p, encoding="utf-8") as f:
        for line in f:
            if not line.startswith("#"):
                break
            if line.startswith("# meta:"):
                try:
                    return dict(json.loads(line[len("# meta:") :]))
                except json.JSONDecodeError as exc:
                    raise OrientationCsvError(f"{p.name}: corrupt meta line ({exc})") from None
    return {}


def read_orientation_columns(path: str | Path) -> list[str]:
    """The column names of an orientation file, without reading its rows.

    Parameters
    ----------
    path : str or Path
        A CSV or Parquet orientation file.

    Returns
    -------
    list of str
    """
    p = Path(path)
    if p.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        return list(pq.read_schema(p).names)
    with open(p, encoding="utf-8") as f:
        for line in f:
            if not line.startswith("#") and line.strip():
                return [c.strip() for c in line.split(",")]
    return []


def read_orientation(path: str | Path) -> OrientationTable:
    """Read an orientation CSV or Parquet file (:func:`write_orientation`).

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    OrientationTable
        ``extra`` holds every column after the standard eight (flags as 0/1 floats, bias,
        covariance …).
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"orientation file not found: {p}")
    if p.suffix.lower() != ".parquet":
        return read_orientation_csv(p)
    import pyarrow.parquet as pq

    table = pq.read_table(p)
    names = table.column_names
    if tuple(names[:8]) != ORIENTATION_COLUMNS:
        raise OrientationCsvError(
            f"{p.name}: columns {', '.join(names[:8])}; expected {', '.join(ORIENTATION_COLUMNS)}"
        )

    def col(name: str) -> Array:
        return np.asarray(table.column(name).to_numpy(zero_copy_only=False), dtype=np.float64)

    return OrientationTable(
        t=col("t"),
        quat=np.column_stack([col(c) for c in ("qw", "qx", "qy", "qz")]),
        rpy_deg=np.column_stack([col(c) for c in ("roll_deg", "pitch_deg", "yaw_deg")]),
        extra={n: col(n) for n in names[8:]},
    )
