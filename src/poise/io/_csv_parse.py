"""Numeric tables from delimited text files: a fast pyarrow path and a careful fallback.

Both the CSV IMU log and the generic delimited reader call :func:`read_columns`: it returns
the requested columns of a delimited file as float64 arrays. The fast path streams the file
through ``pyarrow.csv`` into arrays allocated once (memory ≈ the arrays themselves). A file
that path cannot take — comment lines between the rows, ragged rows, a decimal comma, a cell
that is not a number — is read by the fallback, row by row, which names the line of every
problem and can skip corrupt rows.
"""

from __future__ import annotations

import io
import math
import os
import re
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from poise.errors import PoiseError

__all__ = ["Table", "HeaderInfo", "find_header", "read_columns", "sniff_delimiter"]

Array = NDArray[np.float64]
_NAN_CELLS = frozenset({"", "nan", "+nan", "-nan", "na", "null", "none"})
_ARROW_NULLS = ["", "nan", "NaN", "NAN", "+nan", "-nan", "NA", "null", "None"]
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
    fast: bool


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


def _count_lines(path: Path, offset: int) -> int:
    """Number of lines after byte ``offset`` (a last line without a newline counts)."""
    n = 0
    last = b"\n"
    with open(path, "rb") as f:
        f.seek(offset)
        while chunk := f.read(1 << 24):
            n += chunk.count(b"\n")
            last = chunk[-1:]
    return n + (last != b"\n")


def _read_fast(
    path: Path,
    hdr: HeaderInfo,
    ncol: int,
    groups: list[list[int]],
    progress: Callable[[int], None] | None,
    decimal_point: str = ".",
) -> Table | None:
    """The pyarrow path into blocks allocated once; None when the file needs the careful one."""
    try:
        import pyarrow as pa
        import pyarrow.csv as pacsv
    except ImportError:  # pragma: no cover - pyarrow is a dependency
        return None
    nlines = _count_lines(path, hdr.offset)
    names = [f"c{i}" for i in range(ncol)]
    want = sorted({i for g in groups for i in g})
    types = {names[i]: pa.float64() for i in want}
    blocks = [np.empty((nlines, len(g)), dtype=np.float64) for g in groups]
    dest: dict[int, list[tuple[Array, int]]] = {i: [] for i in want}
    for blk, g in zip(blocks, groups, strict=True):
        for a, i in enumerate(g):
            dest[i].append((blk, a))
    pos = 0
    try:
        with open(path, "rb") as f:
            f.seek(hdr.offset)
            reader = pacsv.open_csv(
                f,
                read_options=pacsv.ReadOptions(column_names=names, block_size=1 << 22),
                parse_options=pacsv.ParseOptions(delimiter=hdr.delimiter),
                convert_options=pacsv.ConvertOptions(
                    column_types=types,
                    include_columns=[names[i] for i in want],
                    null_values=_ARROW_NULLS,
                    strings_can_be_null=False,
                    decimal_point=decimal_point,
                ),
            )
            for batch in reader:
                m = batch.num_rows
                if pos + m > nlines:
                    return None
                for j, i in enumerate(want):
                    col = _float_values(batch.column(j))
                    for b, a in dest[i]:
                        b[pos : pos + m, a] = col
                pos += m
                if progress is not None:
                    progress(pos)
    except (pa.ArrowInvalid, pa.ArrowTypeError, ValueError):
        return None
    start = hdr.next_line
    if pos == nlines:
        lines: Sequence[int] = range(start, start + pos)
    else:  # blank lines were skipped: find the line of every row
        lines = _data_line_numbers(path, hdr.offset, start, pos)
    return Table([b[:pos] for b in blocks], pos, lines, [], True)


def _float_values(arr: Any) -> Array:
    """A pyarrow float64 array as numpy, nulls as NaN (a view when it has none).

    Read from the buffers directly: ``Array.to_numpy`` with nulls imports pandas (≈ 0.3 s).
    """
    validity, data = arr.buffers()[:2]
    n, off = len(arr), arr.offset
    out = np.frombuffer(data, dtype=np.float64, count=n, offset=8 * off)
    if arr.null_count:
        bits = np.unpackbits(np.frombuffer(validity, dtype=np.uint8), bitorder="little")
        out = np.where(bits[off : off + n].astype(bool), out, np.nan)
    return out


#: Bytes read per chunk by the kernel path (the memory above the arrays while reading).
CHUNK_BYTES = 1 << 24


def _read_kernel(
    path: Path,
    hdr: HeaderInfo,
    ncol: int,
    groups: list[list[int]],
    progress: Callable[[int], None] | None,
) -> Table | None:
    """The numba path (:mod:`poise.io._csv_kernels`); None when the file needs another one."""
    from poise.io import _csv_kernels as K

    fields = [i for g in groups for i in g]
    if len(groups) > 8 or len(set(fields)) != len(fields) or len(hdr.delimiter) != 1:
        return None
    cap = _row_estimate(path, hdr.offset)
    blocks = [np.empty((cap, len(g)), dtype=np.float64) for g in groups]
    col_block = np.full(ncol, -1, dtype=np.int64)
    col_axis = np.zeros(ncol, dtype=np.int64)
    for b, g in enumerate(groups):
        for a, i in enumerate(g):
            col_block[i], col_axis[i] = b, a
    if not blocks:
        return None
    pad = [np.empty((0, 1))] * (8 - len(blocks))  # unused destinations
    args = [*blocks, *pad]
    delim = ord(hdr.delimiter)
    dec = ord(",") if hdr.delimiter != "," else ord(".")
    buf = np.empty(CHUNK_BYTES, dtype=np.uint8)
    carry = 0
    row = 0
    threads = max(1, min(_THREADS, os.cpu_count() or 1))
    with open(path, "rb") as f, ThreadPoolExecutor(threads) as pool:
        f.seek(hdr.offset)
        while True:
            if carry == len(buf):  # one line longer than the buffer
                buf = np.concatenate([buf, np.empty(len(buf), dtype=np.uint8)])
            got = f.readinto(memoryview(buf)[carry:])
            total = carry + (got or 0)
            eof = not got
            end = total if eof else K.last_newline(buf, total) + 1
            if end <= 0 and not eof:
                carry = total
                continue
            fmt = (delim, dec, ncol, hdr.trailing, col_block, col_axis)
            rows = _parse_parallel(K, pool, threads, buf, end, row, fmt, args)
            while rows == _FULL:  # more rows than estimated: grow, parse the chunk again
                cap = int(cap * 1.5) + K.count_newlines(buf, 0, end) + 2
                blocks = [_grown(b, row, cap) for b in blocks]
                args = [*blocks, *pad]
                rows = _parse_parallel(K, pool, threads, buf, end, row, fmt, args)
            if rows < 0:
                return None
            row += rows
            if progress is not None:
                progress(row)
            if eof:
                break
            carry = total - end
            buf[:carry] = buf[end:total].copy()
    lines: Sequence[int] = range(hdr.next_line, hdr.next_line + row)
    return Table([b[:row] for b in blocks], row, lines, [], True)


#: Threads of the kernel path (the kernel releases the GIL; each parses part of a chunk).
_THREADS = 2


def _parse_parallel(
    K: Any,
    pool: ThreadPoolExecutor,
    n: int,
    buf: NDArray[np.uint8],
    end: int,
    row: int,
    fmt: tuple[Any, ...],
    args: list[Array],
) -> int:
    """Parse ``buf[:end]`` in ``n`` pieces split at newlines, one per thread of ``pool``.

    Each piece's task first counts the newlines before its piece (in parallel with the other
    pieces' parsing) to know its first row. Returns the rows parsed, :data:`_FULL` when the
    blocks are too short, or -1 when the kernel gave up (the caller takes another path).
    """
    cuts = [0]
    for k in range(1, n):
        c = K.last_newline(buf, max(cuts[-1], (end * k) // n)) + 1
        cuts.append(max(c, cuts[-1]))
    cuts.append(end)

    def task(a: int, b: int) -> tuple[int, int, int]:
        r0 = row + (K.count_newlines(buf, 0, a) if a else 0)
        rows, status, _pos = K.parse_rows(buf[a:b], b - a, *fmt, r0, *args)
        return r0, rows, status

    futs = [pool.submit(task, a, b) for a, b in zip(cuts[:-1], cuts[1:], strict=True) if b > a]
    total, nxt, full = 0, row, False
    for fut in futs:
        r0, rows, status = fut.result()
        full = full or status == K.FULL
        if (status != K.OK and status != K.FULL) or r0 != nxt:
            return -1
        nxt = r0 + rows
        total += rows
    return _FULL if full else total


_FULL = -2


def _row_estimate(path: Path, offset: int) -> int:
    """Rows to allocate for the data after ``offset``: its size over the mean line length of
    its first 1 MB, plus 5 % (the blocks grow if it is short; untouched pages cost nothing)."""
    size = path.stat().st_size - offset
    with open(path, "rb") as f:
        f.seek(offset)
        head = f.read(1 << 20)
    if not head:
        return 16
    lines = head.count(b"\n") or 1
    return int(size / (len(head) / lines) * 1.05) + 16


def _grown(block: Array, rows: int, cap: int) -> Array:
    """``block`` with room for ``cap`` rows, its first ``rows`` kept."""
    out = np.empty((cap, block.shape[1]), dtype=np.float64)
    out[:rows] = block[:rows]
    return out


def _data_line_numbers(path: Path, offset: int, start: int, n: int) -> NDArray[np.int64]:
    """Line numbers of the non-blank lines after ``offset`` (the first being line ``start``)."""
    out = np.empty(n, dtype=np.int64)
    k = 0
    with open(path, "rb") as f:
        f.seek(offset)
        for i, raw in enumerate(f):
            if raw.strip() and k < n:
                out[k] = start + i
                k += 1
    return out[:k]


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
        False,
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
    progress: Callable[[int], None] | None = None,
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
    progress : callable, optional
        Called with the number of rows read so far (fast path only).

    Returns
    -------
    Table
        Empty cells and ``nan`` are NaN; ``inf`` is kept (the filters flag it).
    """
    table = _read_kernel(path, hdr, ncol, groups, progress)
    if table is None:  # blank or comment lines between the rows, or an unusual cell
        table = _read_fast(path, hdr, ncol, groups, progress)
    if table is None and hdr.delimiter != ",":  # a decimal comma throughout
        table = _read_fast(path, hdr, ncol, groups, progress, decimal_point=",")
    if table is None:
        table = _read_careful(path, hdr, ncol, groups, skip_bad_rows, name or path.name, error)
    return table
