"""The fast paths of :func:`poise.io._csv_parse.read_columns`: the numba kernel and pyarrow.

:func:`read_kernel` maps the file (no copy into a buffer; each 16 MB chunk's pages are given
back once parsed, so the memory is the blocks') and has
:func:`poise.io._csv_kernels.parse_rows` write every field of each chunk of whole lines into
its block, on two GIL-free threads, with no counting pass (the rows are estimated from the
first MB; the blocks grow if that is short). A file that cannot be mapped is read in 16 MB
buffers instead. :func:`read_arrow` streams the file through ``pyarrow.csv`` (it skips blank
lines, which the kernel leaves alone to keep line numbers right). Both return None for a file
they cannot take, and the careful reader takes over.
"""

from __future__ import annotations

import contextlib
import mmap
import os
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from poise._jit import kernel_ref
from poise.io._csv_parse import HeaderInfo, Table

__all__ = ["read_kernel", "read_arrow", "CHUNK_BYTES"]

Array = NDArray[np.float64]
_CSV_KERNELS = "poise.io._csv_kernels"
#: the kernels of :mod:`poise.io._csv_kernels` by name, with its status codes (pinned equal
#: by a test): called through their native object code (:mod:`poise._native`) while numba
#: has not started, the module (which needs numba at import for its intrinsics) is imported
#: only when numba is needed
_KERNELS = SimpleNamespace(
    parse_rows=kernel_ref(_CSV_KERNELS, "parse_rows"),
    count_newlines=kernel_ref(_CSV_KERNELS, "count_newlines"),
    last_newline=kernel_ref(_CSV_KERNELS, "last_newline"),
    OK=0,
    FULL=4,
    STRTOD_BYTES=1024,
)
_ARROW_NULLS = ["", "nan", "NaN", "NAN", "+nan", "-nan", "NA", "null", "None"]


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


def read_arrow(
    path: Path,
    hdr: HeaderInfo,
    ncol: int,
    groups: list[list[int]],
    decimal_point: str = ".",
) -> Table | None:
    """The pyarrow path into blocks allocated once; None when the file needs the careful one.

    Parameters
    ----------
    path : Path
        The file.
    hdr : HeaderInfo
        Where its data start (:func:`poise.io._csv_parse.find_header`).
    ncol : int
        Fields per row (the header's, a trailing delimiter included).
    groups : list of list of int
        Field indices, grouped into the blocks to return (as
        :func:`poise.io._csv_parse.read_columns`).
    decimal_point : str, default "."
        The decimal separator of every cell.

    Returns
    -------
    Table or None
    """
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
    except (pa.ArrowInvalid, pa.ArrowTypeError, ValueError):
        return None
    start = hdr.next_line
    if pos == nlines:
        lines: Sequence[int] = range(start, start + pos)
    else:  # blank lines were skipped: find the line of every row
        lines = _data_line_numbers(path, hdr.offset, start, pos)
    return Table([b[:pos] for b in blocks], pos, lines, [])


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


#: Bytes per chunk of the kernel path (the memory above the arrays while reading).
CHUNK_BYTES = 1 << 24


def read_kernel(
    path: Path,
    hdr: HeaderInfo,
    ncol: int,
    groups: list[list[int]],
) -> Table | None:
    """The numba path (:mod:`poise.io._csv_kernels`); None when the file needs another one.

    Parameters
    ----------
    path : Path
        The file.
    hdr : HeaderInfo
        Where its data start (:func:`poise.io._csv_parse.find_header`).
    ncol : int
        Fields per row (the header's, a trailing delimiter included).
    groups : list of list of int
        Field indices, grouped into the blocks to return (as
        :func:`poise.io._csv_parse.read_columns`).

    Returns
    -------
    Table or None
    """
    K = _KERNELS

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
    fmt = (delim, dec, ncol, hdr.trailing, col_block, col_axis)
    threads = max(1, min(_THREADS, os.cpu_count() or 1))

    def parse(buf: NDArray[np.uint8], end: int, row: int) -> int:
        """Rows of ``buf[:end]`` from row ``row`` (the blocks grown if short), or < 0."""
        nonlocal cap, blocks, args
        rows = _collect(K, _submit(K, pool, threads, buf, end, row, fmt, args), row)
        while rows == _FULL:  # more rows than estimated: grow, parse the chunk again
            cap = int(cap * 1.5) + K.count_newlines(buf, 0, end) + 2
            blocks = [_grown(b, row, cap) for b in blocks]
            args = [*blocks, *pad]
            rows = _collect(K, _submit(K, pool, threads, buf, end, row, fmt, args), row)
        return rows

    row = 0
    with open(path, "rb") as f, ThreadPoolExecutor(threads) as pool:
        mm = _map(f)
        if mm is not None:  # the file's pages themselves: no copy, each released once parsed
            try:
                row = _read_mapped(K, mm, hdr.offset, parse)
            finally:
                with contextlib.suppress(BufferError):  # a view in an exception's frame
                    mm.close()
            if row < 0:
                return None
        else:
            row = _read_buffered(K, f, hdr.offset, parse)
            if row < 0:
                return None
    lines: Sequence[int] = range(hdr.next_line, hdr.next_line + row)
    return Table([b[:row] for b in blocks], row, lines, [])


def _map(f: Any) -> mmap.mmap | None:
    """The file mapped copy-on-write (writable views, never written), or None when it cannot
    be (empty, not a regular file, no MADV_DONTNEED): the buffered reader takes it."""
    if not hasattr(mmap, "MADV_DONTNEED"):  # pragma: no cover - Linux and macOS have it
        return None
    try:
        if os.fstat(f.fileno()).st_size == 0:
            return None
        return mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_COPY)
    except (OSError, ValueError):  # pragma: no cover - a pipe, a special file
        return None


def _read_mapped(K: Any, mm: mmap.mmap, offset: int, parse: Any) -> int:
    """:func:`_read_buffered` on the mapped file: chunks of whole lines parsed in place, and
    their pages given back once parsed (the memory stays that of the blocks)."""
    data = np.frombuffer(mm, dtype=np.uint8)
    size = len(data)
    pos = offset
    released = 0
    row = 0
    while pos < size:
        stop = pos
        end = 0
        while end <= 0:  # whole lines (more than a chunk for a longer line)
            stop = min(stop + CHUNK_BYTES, size)
            end = stop - pos if stop == size else K.last_newline(data[pos:stop], stop - pos) + 1
        rows = parse(data[pos : pos + end], end, row)
        if rows < 0:
            return -1
        row += rows
        pos += end
        done = pos // mmap.PAGESIZE * mmap.PAGESIZE
        if done > released:
            mm.madvise(mmap.MADV_DONTNEED, released, done - released)
            released = done
    return row


def _read_buffered(K: Any, f: Any, offset: int, parse: Any) -> int:
    """Read ``f`` from ``offset`` in chunks of whole lines; ``parse(buf, end, row)`` each
    (rows, or < 0 to stop). Returns the rows, or -1."""
    buf = np.empty(CHUNK_BYTES, dtype=np.uint8)
    spare = np.empty(CHUNK_BYTES, dtype=np.uint8)
    row = 0
    f.seek(offset)

    def fill(b: NDArray[np.uint8], carry: int) -> tuple[int, bool]:
        got = f.readinto(memoryview(b)[carry:])
        return carry + (got or 0), not got

    total, eof = fill(buf, 0)
    while True:
        end = total if eof else K.last_newline(buf, total) + 1
        if end <= 0 and not eof:  # no newline yet: a line longer than the buffer
            if total == len(buf):
                buf = np.concatenate([buf, np.empty(len(buf), dtype=np.uint8)])
            total, eof = fill(buf, total)
            continue
        rows = parse(buf, end, row)
        if rows < 0:
            return -1
        row += rows
        if eof:
            return row
        carry = total - end
        if len(spare) < len(buf):
            spare = np.empty(len(buf), dtype=np.uint8)
        spare[:carry] = buf[end:total]
        buf, spare = spare, buf
        total, eof = fill(buf, carry)


#: Threads of the kernel path (the kernel releases the GIL; each parses part of a chunk).
_THREADS = 2


def _submit(
    K: Any,
    pool: ThreadPoolExecutor,
    n: int,
    buf: NDArray[np.uint8],
    end: int,
    row: int,
    fmt: tuple[Any, ...],
    args: list[Array],
) -> list[Future[tuple[int, int, int]]]:
    """Start parsing ``buf[:end]`` in ``n`` pieces split at newlines, one per thread of
    ``pool`` (results: :func:`_collect`).

    Each piece's task first counts the newlines before its piece (in parallel with the other
    pieces' parsing) to know its first row.
    """
    cuts = [0]
    for k in range(1, n):
        c = K.last_newline(buf, max(cuts[-1], (end * k) // n)) + 1
        cuts.append(max(c, cuts[-1]))
    cuts.append(end)

    def task(a: int, b: int) -> tuple[int, int, int]:
        r0 = row + (K.count_newlines(buf, 0, a) if a else 0)
        ncol = max(fmt[2], 1)
        scratch = (
            np.zeros(ncol, np.int64),
            np.zeros(ncol, np.int64),
            np.empty(K.STRTOD_BYTES, np.uint8),
        )
        rows, status, _pos = K.parse_rows(buf[a:b], b - a, *fmt, r0, *scratch, *args)
        return r0, rows, status

    return [pool.submit(task, a, b) for a, b in zip(cuts[:-1], cuts[1:], strict=True) if b > a]


def _collect(K: Any, futs: list[Future[tuple[int, int, int]]], row: int) -> int:
    """The rows parsed by the tasks of :func:`_submit` from row ``row``: :data:`_FULL` when
    the blocks are too short, or -1 when the kernel gave up (the caller takes another path)."""
    total, nxt, full, bad = 0, row, False, False
    for fut in futs:
        r0, rows, status = fut.result()
        full = full or status == K.FULL
        bad = bad or (status != K.OK and status != K.FULL) or r0 != nxt
        nxt = r0 + rows
        total += rows
    if full and not any(f.result()[2] not in (K.OK, K.FULL) for f in futs):
        return _FULL  # (a piece after a full one starts beyond the blocks: its rows are off)
    if bad:
        return -1
    return total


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
