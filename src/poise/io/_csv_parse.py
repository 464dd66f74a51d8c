"""Numeric tables from delimited text files: the header, the careful reader, the dispatch.

Both the CSV IMU log and the generic delimited reader call :func:`read_columns`: it returns
groups of columns of a delimited file as float64 blocks. It tries the fast paths of
:mod:`poise.io._csv_fast` first (the numba kernel, then pyarrow; memory ≈ the blocks
themselves). A file they cannot take — ragged rows, a decimal comma in some cells only, a
cell that is not a number — is read here, row by row, naming the line of every problem and
optionally skipping corrupt rows.
"""

from __future__ import annotations

import io
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from poise.errors import PoiseError

__all__ = ["Table", "HeaderInfo", "find_header", "read_columns", "sniff_delimiter"]

Array = NDArray[np.float64]
_NAN_CELLS = frozenset({"", "nan", "+nan", "-nan", "na", "null", "none"})
_CANDIDATES = (",", ";", "\t", "|")
_NUMBER = re.compile(r"^\s*[-+]?(\d+([.,]\d*)?|[.,]\d+)([eE][-+]?\d+)?\s*$")


@dataclass(frozen=True)
class HeaderInfo:
    """Where the data of a delimited file starts.

    Attributes
    ----------
    cells : list of str
        The header's cells (stripped), trailing empty cells removed; empty without a header.
    line_no : int
        1-based line number of the header (0 without a header: the data starts at
        ``first_data_line``).
    offset : int
        Byte offset of the first line after the header (or of the first data line).
    delimiter : str
        Field separator.
    trailing : int
        Number of empty cells the header ends with (a trailing delimiter).
    comments : list of str
        ``#`` lines before the header (without the ``#``).
    next_line : int
        1-based line number of the line at ``offset``.
    """

    cells: list[str]
    line_no: int
    offset: int
    delimiter: str
    trailing: int = 0
    comments: list[str] = field(default_factory=list)
    next_line: int = 1


@dataclass
class Table:
    """Column groups read from a file, with the line number of every row kept.

    ``blocks[g]`` has shape (n, len(groups[g])), C-contiguous, float64.
    """

    blocks: list[Array]
    n: int
    line_numbers: Sequence[int]
    skipped: list[int]


def sniff_delimiter(line: str) -> str:
    """The separator among ``, ; TAB |`` that splits ``line`` into the most fields.

    Parameters
    ----------
    line : str
        A header or data line.

    Returns
    -------
    str
        The delimiter (``","`` when none splits the line).
    """
    best, count = ",", 0
    for d in _CANDIDATES:
        c = line.count(d)
        if c > count:
            best, count = d, c
    return best


def _is_numeric_row(cells: list[str]) -> bool:
    vals = [c for c in cells if c.strip()]
    return bool(vals) and all(
        _NUMBER.match(c) or c.strip().lower() in _NAN_CELLS | {"inf", "-inf", "+inf"} for c in vals
    )


def find_header(
    path: Path, delimiter: str | None, *, header: bool | None = True, name: str = ""
) -> HeaderInfo:
    """Locate the header row (the first line that is not blank or a ``#`` comment).

    Parameters
    ----------
    path : Path
        The file.
    delimiter : str or None
        Field separator; None sniffs it from the header line (:func:`sniff_delimiter`).
    header : bool or None, default True
        True: that line is the header. False: the file has no header (it is data). None:
        it is the header unless every cell is a number.
    name : str
        The file's name for messages.

    Returns
    -------
    HeaderInfo
    """
    offset = 0
    line_no = 0
    comments: list[str] = []
    with open(path, "rb") as f:
        for line_no, raw in enumerate(f, start=1):
            start = offset
            offset += len(raw)
            try:
                text = raw.decode("utf-8")
            except UnicodeDecodeError as exc:
                raise PoiseError(
                    f"{name or path.name} line {line_no}: not a UTF-8 text file ({exc})"
                ) from None
            if line_no == 1:
                text = text.lstrip("\ufeff")
            s = text.strip()
            if not s:
                continue
            if s.startswith("#"):
                comments.append(s[1:].strip())
                continue
            d = delimiter if delimiter is not None else sniff_delimiter(s)
            cells = [c.strip().strip('"').strip() for c in s.split(d)]
            is_header = header if header is not None else not _is_numeric_row(cells)
            if not is_header:
                return HeaderInfo([], 0, start, d, 0, comments, line_no)
            trailing = 0
            while cells and not cells[-1]:
                cells.pop()
                trailing += 1
            return HeaderInfo(cells, line_no, offset, d, trailing, comments, line_no + 1)
    return HeaderInfo([], -1, offset, delimiter or ",", 0, comments, line_no + 1)


def _parse_cell(s: str, decimal_comma: bool) -> float:
    t = s.strip().strip('"').strip()
    if t.lower() in _NAN_CELLS:
        return math.nan
    if decimal_comma and "," in t:
        t = t.replace(",", ".")
    return float(t)


def _read_careful(
    path: Path,
    hdr: HeaderInfo,
    ncol: int,
    groups: list[list[int]],
    skip_bad_rows: bool,
    name: str,
    error: type[PoiseError],
) -> Table:
    """Row by row: ragged rows, comments, decimal commas, with the line of each problem."""
    want = sorted({i for g in groups for i in g})
    decimal_comma = hdr.delimiter != ","
    cols: dict[int, list[float]] = {i: [] for i in want}
    lines: list[int] = []
    skipped: list[int] = []
    start = hdr.next_line
    with open(path, "rb") as fb:
        fb.seek(hdr.offset)
        f = io.TextIOWrapper(fb, encoding="utf-8-sig" if hdr.offset == 0 else "utf-8")
        for line_no, line in enumerate(f, start=start):
            s = line.strip()
            if not s or s.startswith("#"):
                continue
            cells = s.split(hdr.delimiter)
            while len(cells) > ncol and not cells[-1].strip():
                cells.pop()  # a trailing delimiter the header does not have
            if hdr.trailing and len(cells) == ncol - hdr.trailing:
                cells += [""] * hdr.trailing  # rows without the header's trailing delimiter
            try:
                if len(cells) != ncol:
                    raise error(
                        f"{name} line {line_no}: {len(cells)} fields, the header has {ncol}"
                    )
                row = []
                for i in want:
                    try:
                        row.append(_parse_cell(cells[i], decimal_comma))
                    except ValueError:
                        raise error(
                            f"{name} line {line_no}: field {i + 1} ({cells[i].strip()!r}) is "
                            "not a number"
                        ) from None
            except PoiseError:
                if not skip_bad_rows:
                    raise
                skipped.append(line_no)
                continue
            for i, v in zip(want, row, strict=True):
                cols[i].append(v)
            lines.append(line_no)
    arr = {i: np.asarray(v, dtype=np.float64) for i, v in cols.items()}
    return Table(
        [np.column_stack([arr[i] for i in g]) if g else np.empty((len(lines), 0)) for g in groups],
        len(lines),
        np.asarray(lines, dtype=np.int64),
        skipped,
    )


def read_columns(
    path: Path,
    hdr: HeaderInfo,
    ncol: int,
    groups: list[list[int]],
    *,
    skip_bad_rows: bool = False,
    name: str = "",
    error: type[PoiseError] = PoiseError,
) -> Table:
    """Groups of columns (0-based field indices) of the rows after the header, as float64.

    Parameters
    ----------
    path : Path
        The file.
    hdr : HeaderInfo
        From :func:`find_header`.
    ncol : int
        Number of fields per row (the header's, trailing delimiter included).
    groups : list of list of int
        Field indices to return, grouped: each group becomes one (n, len(group)) block
        (e.g. ``[[0], [1, 2, 3]]`` for a time column and a sensor's x, y, z).
    skip_bad_rows : bool, default False
        Skip rows with the wrong number of fields or a non-numeric cell (listed in
        ``Table.skipped``) instead of raising.
    name : str
        File name for messages.
    error : type, default PoiseError
        Exception class for corrupt rows.

    Returns
    -------
    Table
        Empty cells and ``nan`` are NaN; ``inf`` is kept (the filters flag it).
    """
    from poise.io._csv_fast import read_arrow, read_kernel

    table = read_kernel(path, hdr, ncol, groups)
    if table is None:  # blank or comment lines between the rows, or an unusual cell
        table = read_arrow(path, hdr, ncol, groups)
    if table is None and hdr.delimiter != ",":  # a decimal comma throughout
        table = read_arrow(path, hdr, ncol, groups, decimal_point=",")
    if table is None:
        table = _read_careful(path, hdr, ncol, groups, skip_bad_rows, name or path.name, error)
    return table
