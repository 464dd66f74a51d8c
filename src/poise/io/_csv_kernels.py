"""A numba kernel that parses delimited decimal numbers straight into sensor blocks.

The CSV IMU log is plain numbers, so a parser that knows only numbers is faster than a general
one and needs no intermediate table: :func:`parse_rows` reads one chunk of the file's bytes and
writes each mapped field into its (N, k) block, converting as it goes. It understands what
loggers write — optional spaces, a sign, digits, a decimal point (or comma), an exponent, an
empty cell or ``nan`` (NaN), ``inf`` — and stops at anything else, leaving the file to the
careful reader, which names the line. Values with at most 15 significant digits and a
decimal exponent within ±22 are converted exactly (correctly rounded, Clinger's fast path);
longer ones, and other exponents, to within a few ulp (subnormals lose digits).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

__all__ = [
    "parse_rows",
    "last_newline",
    "count_newlines",
    "OK",
    "BAD_FIELD",
    "BAD_COUNT",
    "SKIPPED_LINE",
    "FULL",
]

#: Status codes of :func:`parse_rows`.
OK, BAD_FIELD, BAD_COUNT, SKIPPED_LINE, FULL = 0, 1, 2, 3, 4

_P10 = np.array([10.0**k for k in range(23)])
_NL, _CR, _SP, _TAB, _HASH = 10, 13, 32, 9, 35
_PLUS, _MINUS, _DOT, _COMMA = 43, 45, 46, 44
_E, _e = 69, 101


@njit(cache=True, inline="always")
def _lower(c: int) -> int:
    return c + 32 if 65 <= c <= 90 else c


@njit(cache=True, inline="always")
def _number(buf: NDArray[np.uint8], i: int, end: int, delim: int, dec: int) -> tuple[float, int]:
    """Parse one field starting at ``i``; returns (value, index after it) or (0, -1) if bad.

    The common form (``-12.345``: an optional minus, at most 18 digits, a point, nothing else
    before the separator) takes a short path; anything else goes to :func:`_number_full`.
    """
    s0 = i
    neg = False
    if i < end and buf[i] == _MINUS:
        neg = True
        i += 1
    mant = 0
    s = i
    while i < end and 48 <= buf[i] <= 57:
        mant = mant * 10 + (buf[i] - 48)
        i += 1
    nd = i - s
    exp10 = 0
    if i < end and buf[i] == _DOT:
        i += 1
        f = i
        while i < end and 48 <= buf[i] <= 57:
            mant = mant * 10 + (buf[i] - 48)
            i += 1
        exp10 = f - i
        nd += i - f
    if (
        nd == 0
        or nd > 18
        or exp10 < -22
        or (i < end and buf[i] != delim and buf[i] != _NL and buf[i] != _CR)
    ):
        return _number_full(buf, s0, end, delim, dec)
    v = float(mant)
    if exp10 < 0:
        v = v / _P10[-exp10]
    return (-v if neg else v), i


@njit(cache=True)
def _number_full(
    buf: NDArray[np.uint8], i: int, end: int, delim: int, dec: int
) -> tuple[float, int]:
    """Any field: spaces, a sign, digits, a decimal point or comma, an exponent, an empty
    cell, ``nan``/``inf``; returns (value, index after it) or (0, -1) if bad."""
    while i < end and (buf[i] == _SP or buf[i] == _TAB) and buf[i] != delim:
        i += 1
    if i >= end or buf[i] == delim or buf[i] == _NL or buf[i] == _CR:
        return np.nan, i  # an empty cell
    neg = False
    if buf[i] == _PLUS or buf[i] == _MINUS:
        neg = buf[i] == _MINUS
        i += 1
    c = _lower(buf[i]) if i < end else 0
    if c == 110 or c == 105:  # 'n' (nan) or 'i' (inf, infinity)
        j = i
        while j < end and 97 <= _lower(buf[j]) <= 122:
            j += 1
        n = j - i
        if c == 110 and n == 3 and _lower(buf[i + 1]) == 97 and _lower(buf[i + 2]) == 110:
            v = np.nan
        elif c == 105 and (n == 3 or n == 8) and _lower(buf[i + 1]) == 110:
            v = -np.inf if neg else np.inf
        else:
            return 0.0, -1
        while j < end and (buf[j] == _SP or buf[j] == _TAB) and buf[j] != delim:
            j += 1
        return v, j
    mant = 0
    digits = 0  # significant digits taken into mant
    exp10 = 0
    seen = False
    while i < end and 48 <= buf[i] <= 57:
        seen = True
        if digits < 18:
            if mant or buf[i] != 48:
                mant = mant * 10 + (buf[i] - 48)
                digits += mant > 0
        else:
            exp10 += 1
        i += 1
    if i < end and (buf[i] == _DOT or (buf[i] == dec and dec != delim)):
        i += 1
        while i < end and 48 <= buf[i] <= 57:
            seen = True
            if digits < 18:
                mant = mant * 10 + (buf[i] - 48)
                digits += mant > 0
                exp10 -= 1
            i += 1
    if not seen:
        return 0.0, -1
    if i < end and (buf[i] == _E or buf[i] == _e):
        i += 1
        eneg = False
        if i < end and (buf[i] == _PLUS or buf[i] == _MINUS):
            eneg = buf[i] == _MINUS
            i += 1
        if i >= end or not (48 <= buf[i] <= 57):
            return 0.0, -1
        e = 0
        while i < end and 48 <= buf[i] <= 57:
            if e < 10000:
                e = e * 10 + (buf[i] - 48)
            i += 1
        exp10 += -e if eneg else e
    while i < end and (buf[i] == _SP or buf[i] == _TAB) and buf[i] != delim:
        i += 1
    v = float(mant)
    if mant == 0:
        v = 0.0
    elif exp10 >= 0:
        v = v * _P10[exp10] if exp10 <= 22 else v * 10.0**exp10
    elif exp10 >= -22:
        v = v / _P10[-exp10]
    elif exp10 >= -330:
        v = (v / 1e22) / 10.0 ** (-exp10 - 22)
    else:
        v = 0.0
    return (-v if neg else v), i


@njit(cache=True, nogil=True)
def parse_rows(
    buf: NDArray[np.uint8],
    end: int,
    delim: int,
    dec: int,
    ncol: int,
    trailing: int,
    col_block: NDArray[np.int64],
    col_axis: NDArray[np.int64],
    row0: int,
    b0: NDArray[np.float64],
    b1: NDArray[np.float64],
    b2: NDArray[np.float64],
    b3: NDArray[np.float64],
    b4: NDArray[np.float64],
    b5: NDArray[np.float64],
    b6: NDArray[np.float64],
    b7: NDArray[np.float64],
) -> tuple[int, int, int]:
    """Parse the complete lines of ``buf[:end]`` into the blocks, from row ``row0``.

    Parameters
    ----------
    buf : ndarray of uint8
        File bytes; ``buf[:end]`` holds whole lines (the last may lack its newline only at
        the end of the file).
    end : int
        Number of bytes to parse.
    delim, dec : int
        Byte of the field separator and of the decimal separator (``.``, or ``,`` when the
        separator is not a comma; a ``.`` is always accepted).
    ncol : int
        Fields per row (a row may have ``ncol - trailing`` when the header ends with
        ``trailing`` empty cells).
    trailing : int
        Empty cells at the end of the header.
    col_block, col_axis : ndarray of int64, shape (ncol,)
        For each field, the block (0–7; -1: not read) and the column in it.
    row0 : int
        Row index of the first line in the blocks.
    b0 … b7 : ndarray, shape (N, k)
        The destination blocks (unused ones may be empty).

    Returns
    -------
    rows : int
        Rows parsed (complete ones).
    status : int
        :data:`OK`, or why it stopped: :data:`BAD_FIELD` (not a number), :data:`BAD_COUNT`
        (wrong number of fields), :data:`SKIPPED_LINE` (a blank or ``#`` line: the careful
        reader keeps the line numbers right), :data:`FULL` (more rows than the blocks hold).
    pos : int
        Byte offset where it stopped.
    """
    i = 0
    row = row0
    cap = b0.shape[0]
    while i < end:
        # a blank or comment line: leave it to the careful reader (line numbers)
        j = i
        while j < end and (buf[j] == _SP or buf[j] == _TAB or buf[j] == _CR):
            j += 1
        if j >= end or buf[j] == _NL or buf[j] == _HASH:
            if j >= end:
                return row - row0, OK, i
            return row - row0, SKIPPED_LINE, i
        if row >= cap:
            return row - row0, FULL, i
        f = 0
        k = i
        while True:
            if f < ncol and col_block[f] >= 0:
                v, k2 = _number(buf, k, end, delim, dec)
                if k2 < 0:
                    return row - row0, BAD_FIELD, i
                k = k2
                blk = col_block[f]
                ax = col_axis[f]
                if blk == 0:
                    b0[row, ax] = v
                elif blk == 1:
                    b1[row, ax] = v
                elif blk == 2:
                    b2[row, ax] = v
                elif blk == 3:
                    b3[row, ax] = v
                elif blk == 4:
                    b4[row, ax] = v
                elif blk == 5:
                    b5[row, ax] = v
                elif blk == 6:
                    b6[row, ax] = v
                else:
                    b7[row, ax] = v
            else:  # an unread field (or one too many): skip to the next separator
                while k < end and buf[k] != delim and buf[k] != _NL:
                    k += 1
            f += 1
            if k >= end or buf[k] == _NL or buf[k] == _CR:
                break
            if buf[k] != delim:
                return row - row0, BAD_FIELD, i
            k += 1
        if not (f == ncol or (trailing > 0 and f == ncol - trailing)):
            return row - row0, BAD_COUNT, i
        if f < ncol:  # a row without the header's trailing delimiter: those cells are empty
            for g in range(f, ncol):
                if col_block[g] >= 0:
                    return row - row0, BAD_COUNT, i
        while k < end and buf[k] != _NL:
            k += 1
        i = k + 1
        row += 1
    return row - row0, OK, end


@njit(cache=True, nogil=True)
def count_newlines(buf: NDArray[np.uint8], start: int, end: int) -> int:
    """Number of ``\\n`` in ``buf[start:end]``."""
    n = 0
    for i in range(start, end):
        n += buf[i] == _NL
    return n


@njit(cache=True)
def last_newline(buf: NDArray[np.uint8], end: int) -> int:
    """Index of the last ``\\n`` in ``buf[:end]``, or -1."""
    for i in range(end - 1, -1, -1):
        if buf[i] == _NL:
            return i
    return -1
