"""Any delimited text file, read through a column map given on the command line.

Logs from other tools rarely follow poise's header convention (``docs/imu-csv.md``). A column
map says where each quantity is and in which unit, without editing the file::

    t=0[ms],gyr=4:7[deg/s],acc=1:4[g],mag=7:10[arb]
    t=Timestamp[us],acc=AccX+AccY+AccZ[m/s2],gyr=GyrX+GyrY+GyrZ

Each entry is ``KEY=COLUMNS[UNIT]``: ``KEY`` one of ``t``, ``gyr``, ``acc``, ``mag``,
``gyr2``, ``acc2``, ``mag2``; ``COLUMNS`` 0-based field indices as a half-open range
``a:b`` (``4:7`` is fields 4, 5, 6) or a ``+``-separated list of indices or header names
(case-insensitive); ``[UNIT]`` optional (default SI: s, rad/s, m/s², µT; any spelling of
:mod:`poise.io.units`, e.g. ``deg/s``, ``dps``, ``g``, ``mG``, ``arb``). A sensor takes three
columns (x, y, z of the body frame), the time one.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from poise.errors import PoiseError
from poise.io._csv_parse import find_header, read_columns
from poise.io._timing import resolve_timing
from poise.io.recording import SENSORS, ImuRecording
from poise.io.units import Unit, parse_unit

__all__ = ["ColumnMap", "ColumnMapError", "parse_column_map", "read_delimited"]

Array = NDArray[np.float64]
_ENTRY = re.compile(r"^\s*([a-z]+2?)\s*=\s*([^\[\]]+?)\s*(?:\[([^\[\]]*)\])?\s*$", re.I)
_KEYS = ("t", *SENSORS)


class ColumnMapError(PoiseError):
    """A column map that cannot be parsed or does not fit the file's columns."""


@dataclass(frozen=True)
class ColumnMap:
    """Where each quantity is in a table and in which unit (see the module docstring).

    Attributes
    ----------
    entries : dict of str to (list of str, Unit)
        Key (``t``, ``gyr``, …) → its column references as written (indices or names) and
        its unit.
    text : str
        The map as given.
    """

    entries: dict[str, tuple[list[str], Unit]]
    text: str

    def resolve(self, names: Sequence[str], ncol: int) -> dict[str, tuple[list[int], Unit]]:
        """Column references → 0-based indices for a table with header ``names``.

        Parameters
        ----------
        names : sequence of str
            The header cells (empty without a header: indices only).
        ncol : int
            Number of columns of the table.

        Returns
        -------
        dict of str to (list of int, Unit)

        Raises
        ------
        ColumnMapError
            An index out of range, a name not in the header, or the wrong number of columns.
        """
        lower = {n.strip().lower(): i for i, n in enumerate(names)}
        out: dict[str, tuple[list[int], Unit]] = {}
        for key, (refs, unit) in self.entries.items():
            idx: list[int] = []
            for r in refs:
                if re.fullmatch(r"\d+", r):
                    idx.append(int(r))
                elif r.lower() in lower:
                    idx.append(lower[r.lower()])
                else:
                    have = ", ".join(repr(n) for n in names[:12]) if names else "none (no header)"
                    raise ColumnMapError(
                        f"--columns {key}: no column {r!r}; the header's columns: {have}"
                    )
            for i in idx:
                if not 0 <= i < ncol:
                    raise ColumnMapError(
                        f"--columns {key}: column index {i} is out of range (the file has "
                        f"{ncol} columns, 0 to {ncol - 1})"
                    )
            out[key] = (idx, unit)
        return out


def _refs(key: str, spec: str) -> list[str]:
    m = re.fullmatch(r"(\d+)\s*:\s*(\d+)", spec)
    if m:
        a, b = int(m.group(1)), int(m.group(2))
        return [str(i) for i in range(a, b)]
    return [p.strip() for p in spec.split("+") if p.strip()]


def parse_column_map(text: str) -> ColumnMap:
    """Parse a column map such as ``t=0[ms],gyr=4:7[deg/s],acc=1:4[g]``.

    Parameters
    ----------
    text : str
        Comma-separated ``KEY=COLUMNS[UNIT]`` entries (module docstring).

    Returns
    -------
    ColumnMap

    Raises
    ------
    ColumnMapError
        An entry that does not parse, an unknown key or unit, a key given twice, a sensor
        without exactly three columns or a time with more than one, or no gyr/acc entry.
    """
    entries: dict[str, tuple[list[str], Unit]] = {}
    for raw in _split_entries(text):
        m = _ENTRY.match(raw)
        if not m:
            raise ColumnMapError(
                f"--columns: cannot read {raw.strip()!r}; write KEY=COLUMNS[UNIT], e.g. "
                "gyr=4:7[deg/s] or t=Time[ms]"
            )
        key, spec, unit_text = m.group(1).lower(), m.group(2), m.group(3)
        if key not in _KEYS:
            raise ColumnMapError(f"--columns: unknown key {key!r}; use {', '.join(_KEYS)}")
        if key in entries:
            raise ColumnMapError(f"--columns: {key} is given twice")
        try:
            unit = parse_unit(key, unit_text)
        except PoiseError as exc:
            raise ColumnMapError(f"--columns {key}: {exc}") from None
        refs = _refs(key, spec)
        want = 1 if key == "t" else 3
        if len(refs) != want:
            raise ColumnMapError(
                f"--columns {key}: {len(refs)} column(s) given, {key} takes {want}"
                + (" (x, y, z; e.g. 4:7 or AccX+AccY+AccZ)" if want == 3 else "")
            )
        entries[key] = (refs, unit)
    if not entries:
        raise ColumnMapError("--columns: the map is empty")
    return ColumnMap(entries, text)


def _split_entries(text: str) -> list[str]:
    """Split on commas outside ``[...]`` (a unit never holds one, but be safe)."""
    out, depth, cur = [], 0, []
    for ch in text:
        if ch == "[":
            depth += 1
        elif ch == "]":
            depth -= 1
        if ch == "," and depth == 0:
            out.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
    out.append("".join(cur))
    return [e for e in out if e.strip()]


def read_delimited(
    path: str | Path,
    columns: str | ColumnMap,
    *,
    delimiter: str | None = None,
    header: bool | None = None,
    rate_hz: float | None = None,
    skip_bad_rows: bool = False,
    require: Sequence[str] = ("gyr", "acc"),
) -> ImuRecording:
    """Read a delimited text file through a column map.

    Parameters
    ----------
    path : str or Path
        The file: one sample per line, ``#`` comment lines and blank lines skipped.
    columns : str or ColumnMap
        Where the quantities are (module docstring).
    delimiter : str, optional
        Field separator; default guessed from the first line (``,`` ``;`` TAB ``|``). With
        a separator other than ``,``, decimal commas are read.
    header : bool, optional
        Whether the first non-comment line is a header; default: it is unless every cell is
        a number.
    rate_hz : float, optional
        Sample rate in Hz; required without a ``t`` entry (as for the CSV log).
    skip_bad_rows : bool, default False
        Skip rows with the wrong number of fields or a non-numeric mapped cell.
    require : sequence of str, default ("gyr", "acc")
        Keys the map must have.

    Returns
    -------
    ImuRecording
        ``source["format"]`` is ``"delimited"``.

    Raises
    ------
    FileNotFoundError
        No such file.
    ColumnMapError
        The map does not parse, lacks a required key or does not fit the file.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"no such file: {p}")
    cmap = columns if isinstance(columns, ColumnMap) else parse_column_map(columns)
    missing = [k for k in require if k not in cmap.entries]
    if missing:
        raise ColumnMapError(f"--columns: no {' / '.join(missing)} entry (e.g. gyr=1:4[rad/s])")
    hdr = find_header(p, delimiter, header=header, name=p.name)
    if hdr.line_no < 0:
        raise ColumnMapError(f"{p.name}: no data")
    ncol = len(hdr.cells) + hdr.trailing
    if not hdr.cells:  # no header: count the first data line's fields
        with open(p, "rb") as f:
            f.seek(hdr.offset)
            first = f.readline().decode("utf-8", "replace").strip()
        ncol = len(first.split(hdr.delimiter))
    where = cmap.resolve(hdr.cells, ncol)
    keys = list(where)
    table = read_columns(
        p,
        hdr,
        ncol,
        [where[k][0] for k in keys],
        skip_bad_rows=skip_bad_rows,
        name=p.name,
        error=ColumnMapError,
    )
    if not table.n:
        raise ColumnMapError(f"{p.name}: no data rows")
    if table.skipped:
        warnings.warn(
            f"{p.name}: skipped {len(table.skipped)} corrupt row(s), first at line "
            f"{table.skipped[0]}",
            UserWarning,
            stacklevel=2,
        )
    arrays: dict[str, Array | None] = dict.fromkeys(SENSORS)
    units: dict[str, str] = {}
    t_raw = None
    for key, block in zip(keys, table.blocks, strict=True):
        unit = where[key][1]
        units[key] = unit.name
        if unit.factor != 1.0:
            block *= unit.factor
        if key == "t":
            t_raw = block[:, 0]
        else:
            arrays[key] = block
    lines = table.line_numbers
    timing = resolve_timing(
        t_raw,
        table.n,
        rate_hz=rate_hz,
        name=p.name,
        error=ColumnMapError,
        line_of=lambda k: f"line {lines[k]}",
    )
    source = {
        "path": str(p),
        "format": "delimited",
        "columns": cmap.text,
        "delimiter": hdr.delimiter,
        "header": list(hdr.cells),
        "skipped_lines": table.skipped,
        "gaps": timing.gaps,
        "jitter": timing.jitter,
        "median_dt": timing.median_dt,
        "timestamps": timing.timestamps,
        "line_numbers": lines,
    }
    return ImuRecording(t=timing.t, rate_hz=timing.rate_hz, source=source, units=units, **arrays)
