"""Orientation CSV: one row per sample, ``t, qw, qx, qy, qz, roll_deg, pitch_deg, yaw_deg``.

The quaternion is the orientation of the body in the chosen Earth frame (body → Earth,
``[w, x, y, z]``); the Euler angles are poise's default intrinsic Z-Y-X
(``R = Rz(yaw) Ry(pitch) Rx(roll)``), in degrees. Writing is atomic
(:func:`poise.io._atomic.atomic_write`): the target is replaced only by a complete file, keeps
its permission bits, and an error or a signal leaves no temporary file behind.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.errors import InputShapeError, PoiseError
from poise.io._atomic import atomic_write

__all__ = [
    "ORIENTATION_COLUMNS",
    "OrientationTable",
    "OrientationCsvError",
    "write_orientation_csv",
    "read_orientation_csv",
]

Array = NDArray[np.float64]

#: The header of an orientation CSV, in order.
ORIENTATION_COLUMNS = ("t", "qw", "qx", "qy", "qz", "roll_deg", "pitch_deg", "yaw_deg")


class OrientationCsvError(PoiseError):
    """An orientation CSV cannot be read (wrong header or a corrupt row)."""


@dataclass(frozen=True)
class OrientationTable:
    """The contents of an orientation CSV.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times in s.
    quat : ndarray, shape (N, 4)
        Orientation ``[w, x, y, z]``, body → Earth frame.
    rpy_deg : ndarray, shape (N, 3)
        ``[roll, pitch, yaw]`` in degrees (intrinsic Z-Y-X).
    extra : dict of str to ndarray, shape (N,)
        Further columns after the standard eight (e.g. the covariance columns of
        ``poise fuse --covariance``), by name.
    """

    t: Array
    quat: Array
    rpy_deg: Array
    extra: dict[str, Array] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t)


def _euler_rpy_deg(quat: Array) -> Array:
    """[roll, pitch, yaw] in degrees; NaN rows (no estimate) stay NaN."""
    from poise.rotation import euler_from_quaternion

    q = np.ascontiguousarray(quat, dtype=np.float64)
    n2 = np.einsum("ij,ij->i", q, q)  # NaN for a row holding NaN/Inf
    with np.errstate(invalid="ignore"):
        good = n2 > 0.0
        unit = bool(good.all()) and float(np.abs(n2 - 1.0).max()) <= 1e-12
    if unit:  # a filter's output: every row a unit quaternion, no copies
        ypr, _gimbal = euler_from_quaternion(q, "ZYX", return_flags=True)
        out = ypr[:, ::-1]
        return np.degrees(out, out=np.empty_like(out))
    out = np.full((len(q), 3), np.nan)
    idx = np.flatnonzero(good)
    if idx.size:
        qq = q[idx] / np.sqrt(n2[idx])[:, None]
        ypr, _gimbal = euler_from_quaternion(qq, "ZYX", return_flags=True)
        out[idx] = np.degrees(ypr[:, ::-1])
    return out


def write_orientation_csv(
    path: str | Path,
    t: ArrayLike,
    quat: ArrayLike,
    *,
    precision: int = 9,
    extra: Mapping[str, ArrayLike] | None = None,
) -> Path:
    """Write orientations as CSV (``t, qw, qx, qy, qz, roll_deg, pitch_deg, yaw_deg``), atomically.

    Parameters
    ----------
    path : str or Path
        Output file; its directory must exist. Replaced only once the new file is complete
        (an existing file's permission bits are kept).
    t : array_like, shape (N,)
        Sample times in s.
    quat : array_like, shape (N, 4)
        Orientations ``[w, x, y, z]``, body → Earth frame (the frame is the caller's choice);
        non-finite rows are written as ``nan`` (with ``nan`` angles).
    precision : int, default 9
        Decimal places of the quaternion components and of ``t``; angles get
        ``max(precision - 3, 3)``.
    extra : mapping of str to array_like, shape (N,), optional
        Further columns, written after the standard eight in the mapping's order with
        ``%.6e`` (names must not repeat a standard column or contain a comma).

    Returns
    -------
    Path
        The written file.

    Raises
    ------
    InputShapeError
        ``t`` is not (N,) or ``quat`` not (N, 4).
    FileNotFoundError
        The output directory does not exist.
    """
    tt = np.asarray(t, dtype=np.float64)
    q = np.asarray(quat, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 4:
        raise InputShapeError(f"quat must have shape (N, 4); got {q.shape}")
    if tt.shape != (len(q),):
        raise InputShapeError(f"t must have shape ({len(q)},) to match quat; got {tt.shape}")
    p = Path(path)
    if not p.parent.is_dir():
        raise FileNotFoundError(f"output directory does not exist: {p.parent}")
    names = list(ORIENTATION_COLUMNS)
    cols = []
    for name, col in (extra or {}).items():
        c = np.asarray(col, dtype=np.float64)
        if c.shape != (len(q),):
            raise InputShapeError(
                f"extra column {name!r} must have shape ({len(q)},); got {c.shape}"
            )
        if name in names or "," in name or not name:
            raise ValueError(f"extra column name {name!r} is empty, repeated or has a comma")
        names.append(name)
        cols.append(c)
    rpy = _euler_rpy_deg(q)
    table = np.column_stack([tt, q, rpy, *cols])
    qd, ad = int(precision), max(int(precision) - 3, 3)
    fmt = [f"%.{qd}f"] * 5 + [f"%.{ad}f"] * 3 + ["%.6e"] * len(cols)
    with atomic_write(p, "w", newline="") as f:
        np.savetxt(f, table, fmt=fmt, delimiter=",", header=",".join(names), comments="")
    return p


def read_orientation_csv(path: str | Path) -> OrientationTable:
    """Read an orientation CSV written by :func:`write_orientation_csv`.

    Parameters
    ----------
    path : str or Path
        The CSV file; blank lines are skipped.

    Returns
    -------
    OrientationTable
        Times, quaternions and roll/pitch/yaw as stored (nothing is recomputed).

    Raises
    ------
    FileNotFoundError
        The file does not exist.
    OrientationCsvError
        The header does not start with ``t, qw, qx, qy, qz, roll_deg, pitch_deg, yaw_deg`` or
        repeats a name, or a row is corrupt (naming its line).
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"orientation CSV not found: {p}")
    lines = p.read_text().splitlines()
    first = 0  # leading '#' lines: the provenance of poise.io.orientation.write_orientation
    while first < len(lines) and lines[first].startswith("#"):
        first += 1
    if first == len(lines):
        raise OrientationCsvError(f"{p.name}: empty file")
    header = tuple(c.strip() for c in lines[first].split(","))
    ncol = len(header)
    if header[: len(ORIENTATION_COLUMNS)] != ORIENTATION_COLUMNS or len(set(header)) != ncol:
        raise OrientationCsvError(
            f"{p.name} line {first + 1}: header {', '.join(header)!r}; "
            f"expected {', '.join(ORIENTATION_COLUMNS)} (then any further, distinct columns)"
        )
    rows = []
    for i, line in enumerate(lines[first + 1 :], start=first + 2):
        if not line.strip():
            continue
        cells = line.split(",")
        if len(cells) != ncol:
            raise OrientationCsvError(f"{p.name} line {i}: {len(cells)} fields, expected {ncol}")
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            raise OrientationCsvError(f"{p.name} line {i}: a field is not a number") from None
    data = np.asarray(rows, dtype=np.float64).reshape(-1, ncol)
    return OrientationTable(
        t=data[:, 0].copy(),
        quat=np.ascontiguousarray(data[:, 1:5]),
        rpy_deg=np.ascontiguousarray(data[:, 5:8]),
        extra={name: data[:, 8 + j].copy() for j, name in enumerate(header[8:])},
    )
