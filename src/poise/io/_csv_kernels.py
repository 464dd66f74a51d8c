"""A numba kernel that parses delimited decimal numbers straight into sensor blocks.

The CSV IMU log is plain numbers, so a parser that knows only numbers is faster than a general
one and needs no intermediate table: :func:`parse_rows` reads one chunk of the file's bytes and
writes each mapped field into its (N, k) block, converting as it goes. It understands what
loggers write — optional spaces, a sign, digits, a decimal point (or comma), an exponent, an
empty cell or ``nan`` (NaN), ``inf`` — and stops at anything else, leaving the file to the
careful reader, which names the line. Every value is correctly rounded (the same float as
Python's ``float``): a mantissa ≤ 2**53 with a decimal exponent within ±22 by Clinger's fast
path (the common ``-12.345678`` form eight digits at a time, SWAR), any other by C's
``strtod``.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit
from numba.core import cgutils, types
from numba.cpython.unsafe.numbers import trailing_zeros
from numba.extending import intrinsic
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
#: size of the scratch for C's ``strtod``: the longest number (with its terminating 0) the
#: kernel converts itself
STRTOD_BYTES = 1024

_P10 = np.array([10.0**k for k in range(23)])
_NL, _CR, _SP, _TAB, _HASH = 10, 13, 32, 9, 35
_PLUS, _MINUS, _DOT, _COMMA = 43, 45, 46, 44
_E, _e = 69, 101


@njit(cache=True, inline="always")
def _lower(c: int) -> int:
    return c + 32 if 65 <= c <= 90 else c


@intrinsic
def _load8(typingctx, arr, idx):  # noqa: ANN001, ANN202
    """The 8 bytes at ``arr[idx:]`` as one little-endian uint64 (an unaligned load)."""
    sig = types.uint64(arr, idx)

    def codegen(context, builder, sig, args):  # noqa: ANN001, ANN202
        ary = context.make_array(sig.args[0])(context, builder, args[0])
        ptr = builder.gep(ary.data, [args[1]])
        return builder.load(builder.bitcast(ptr, ir.IntType(64).as_pointer()), align=1)

    return sig, codegen


@intrinsic
def _strtod(typingctx, arr):  # noqa: ANN001, ANN202
    """C's ``strtod`` of the NUL-terminated bytes of ``arr`` (correctly rounded, as ``float``)."""
    sig = types.float64(arr)

    def codegen(context, builder, sig, args):  # noqa: ANN001, ANN202
        ary = context.make_array(sig.args[0])(context, builder, args[0])
        cp = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.DoubleType(), [cp, cp.as_pointer()])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "strtod")
        ptr = builder.bitcast(ary.data, cp)
        return builder.call(fn, [ptr, ir.Constant(cp.as_pointer(), None)])

    return sig, codegen


@intrinsic
def _address(typingctx, arr):  # noqa: ANN001, ANN202
    """The address of ``arr``'s first element, as an integer."""
    sig = types.intp(arr)

    def codegen(context, builder, sig, args):  # noqa: ANN001, ANN202
        ary = context.make_array(sig.args[0])(context, builder, args[0])
        return builder.ptrtoint(ary.data, ir.IntType(64))

    return sig, codegen


@intrinsic
def _store(typingctx, addr, value):  # noqa: ANN001, ANN202
    """Write the float64 ``value`` at address ``addr`` (inside a block: see parse_rows)."""
    sig = types.void(addr, value)

    def codegen(context, builder, sig, args):  # noqa: ANN001, ANN202
        ptr = builder.inttoptr(args[0], ir.DoubleType().as_pointer())
        builder.store(args[1], ptr)
        return context.get_dummy_value()

    return sig, codegen


_U0F = np.uint64(0x0F0F0F0F0F0F0F0F)
_UF0 = np.uint64(0xF0F0F0F0F0F0F0F0)
_U06 = np.uint64(0x0606060606060606)
_U33 = np.uint64(0x3333333333333333)
_U2E = np.uint64(0x2E2E2E2E2E2E2E2E)
_U53 = np.uint64(0x5353535353535353)
_U46 = np.uint64(0x4646464646464646)
_U7F = np.uint64(0x7F7F7F7F7F7F7F7F)
_U80 = np.uint64(0x8080808080808080)
_UFF = np.uint64(0x00FF00FF00FF00FF)
_UFFFF = np.uint64(0x0000FFFF0000FFFF)
_U32 = np.uint64(0xFFFFFFFF)
_M1 = np.uint64(2561)  # 10 * 2**8 + 1
_M2 = np.uint64(6553601)  # 100 * 2**16 + 1
_M3 = np.uint64(42949672960001)  # 10000 * 2**32 + 1
_S3, _S4, _S8 = np.uint64(3), np.uint64(4), np.uint64(8)
_S16, _S32, _S63 = np.uint64(16), np.uint64(32), np.uint64(63)
#: _LOW[n]: the low n bytes of a uint64 set (n = 0 … 8).
_LOW = np.array([(1 << (8 * n)) - 1 for n in range(9)], dtype=np.uint64)
_I10 = np.array([10**k for k in range(19)], dtype=np.int64)
_TWO53 = 1 << 53
_FULL_PATH = -2


@njit(cache=True, inline="always")
def _bytes_n(m: np.uint64) -> int:
    """Index of the first byte whose high bit is set in ``m`` (8 when none: cttz(0) = 64)."""
    return np.int64(trailing_zeros(m) >> _S3)


@njit(cache=True, inline="always")
def _bytes_n2(m0: np.uint64, m1: np.uint64) -> int:
    """:func:`_bytes_n` of the 16 bytes ``m0``, ``m1`` (16 when none), without a branch."""
    n0 = _bytes_n(m0)
    return n0 + (n0 == 8) * _bytes_n(m1)


@njit(cache=True, inline="always")
def _nondigits(x: np.uint64) -> np.uint64:
    """High bit of every byte of ``x`` that is not an ASCII digit."""
    z = ((x & _UF0) | (((x + _U06) & _UF0) >> _S4)) ^ _U33  # 0 for a digit
    return (((z & _U7F) + _U7F) | z) & _U80


@njit(cache=True, inline="always")
def _dots(x: np.uint64) -> np.uint64:
    """High bit of every byte of ``x`` that is ``.``."""
    z = x ^ _U2E
    return ~(((z & _U7F) + _U7F) | z) & _U80


@njit(cache=True, inline="always")
def _outside(x: np.uint64) -> np.uint64:
    """High bit of every byte of ``x`` outside ``-`` … ``9`` (what ends a plain number)."""
    y = x & _U7F
    inside = (y + _U53) & ~(y + _U46) & ~x & _U80
    return inside ^ _U80


@njit(cache=True, inline="always")
def _eight(x: np.uint64, n: int) -> int:
    """The value of the first ``n`` (0 … 8) bytes of ``x``, all digits (SWAR)."""
    d = ((x & _LOW[n]) & _U0F) << (np.uint64(64 - 8 * n) & _S63)
    d = ((d * _M1) >> _S8) & _UFF
    d = ((d * _M2) >> _S16) & _UFFFF
    d = (d * _M3) >> _S32
    return np.int64(d & _U32)


@njit(cache=True, inline="always")
def _number(buf: NDArray[np.uint8], s: int, end: int, delim: int) -> tuple[float, int]:
    """The common field (``-12.345678``: an optional minus, at most 8 digits, a point, at most
    8 digits, then the separator or the line's end; or an empty cell), 16 bytes at a time.

    Returns (value, index after it), or (0, :data:`_FULL_PATH`) for anything else, or where
    the bytes for the loads are not there: :func:`_number_full` takes it. Few branches that
    depend on the digits, so the fields' conversions overlap. Exact: a mantissa ≤ 2**53
    over at most 10**8 (Clinger's fast path).
    """
    if s + 24 > buf.shape[0]:
        return 0.0, _FULL_PATH
    x0 = _load8(buf, s)
    x1 = _load8(buf, s + 8)
    n = _bytes_n2(_outside(x0), _outside(x1))  # bytes of the number
    if n == 16:
        return 0.0, _FULL_PATH
    e = s + n
    if e > end:
        return 0.0, _FULL_PATH
    if e < end:
        c = buf[e]
        if c != delim and c != _NL and c != _CR:
            return 0.0, _FULL_PATH
    if n == 0:
        return np.nan, e  # an empty cell
    neg = np.int64(buf[s] == _MINUS)
    y = _load8(buf, s + neg)  # the digits and the point
    m = n - neg  # their bytes
    p = min(_bytes_n(_dots(y) & _LOW[min(m, 8)]), m)  # where the point is (m: none)
    nf = max(m - p - 1, 0)
    nd = p + nf
    if nd == 0 or (p == 8 and m > 8 and buf[s + neg + 8] != _DOT):  # no point in 9 bytes
        return 0.0, _FULL_PATH
    if nd <= 8:  # one SWAR conversion of the digits, the point taken out
        y2 = _load8(buf, s + neg + 1)
        z = (y & _LOW[p]) | (y2 & ~_LOW[p])
        if _nondigits(z) & _LOW[nd]:
            return 0.0, _FULL_PATH
        mant = _eight(z, nd)
    else:  # up to 8 + 8 digits
        if nf > 8:
            return 0.0, _FULL_PATH
        xf = _load8(buf, s + neg + p + 1)
        if (_nondigits(y) & _LOW[p]) | (_nondigits(xf) & _LOW[nf]):
            return 0.0, _FULL_PATH
        mant = _eight(y, p) * _I10[nf] + _eight(xf, nf)
        if mant > _TWO53:
            return 0.0, _FULL_PATH
    v = float(mant) / _P10[nf]
    return v * (1.0 - 2.0 * neg), e


@njit(cache=True)
def _number_full(
    buf: NDArray[np.uint8], i: int, end: int, delim: int, dec: int, tmp: NDArray[np.uint8]
) -> tuple[float, int]:
    """Any field: spaces, a sign, digits, a decimal point or comma, an exponent, an empty
    cell, ``nan``/``inf``; returns (value, index after it) or (0, -1) if bad. ``tmp`` is
    scratch for C's ``strtod`` (a number longer than it is left to the careful reader: -1)."""
    while i < end and (buf[i] == _SP or buf[i] == _TAB) and buf[i] != delim:
        i += 1
    if i >= end or buf[i] == delim or buf[i] == _NL or buf[i] == _CR:
        return np.nan, i  # an empty cell
    ns = i  # where the number starts (for strtod)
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
    lost = False  # a nonzero digit beyond the 18 taken into mant
    while i < end and 48 <= buf[i] <= 57:
        seen = True
        if digits < 18:
            if mant or buf[i] != 48:
                mant = mant * 10 + (buf[i] - 48)
                digits += mant > 0
        else:
            exp10 += 1
            lost = lost or buf[i] != 48
        i += 1
    if i < end and (buf[i] == _DOT or (buf[i] == dec and dec != delim)):
        i += 1
        while i < end and 48 <= buf[i] <= 57:
            seen = True
            if digits < 18:
                mant = mant * 10 + (buf[i] - 48)
                digits += mant > 0
                exp10 -= 1
            else:
                lost = lost or buf[i] != 48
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
    ne = i
    while i < end and (buf[i] == _SP or buf[i] == _TAB) and buf[i] != delim:
        i += 1
    if mant == 0:
        v = 0.0
    elif not lost and mant <= _TWO53 and -22 <= exp10 <= 22:  # Clinger: exact
        v = float(mant)
        v = v * _P10[exp10] if exp10 >= 0 else v / _P10[-exp10]
    else:  # C's strtod on the number (a decimal comma made a point): correctly rounded
        if ne - ns + 1 > tmp.shape[0]:
            return 0.0, -1
        for k in range(ne - ns):
            c = buf[ns + k]
            tmp[k] = _DOT if c == dec else c
        tmp[ne - ns] = 0
        return _strtod(tmp), i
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
    dst: NDArray[np.int64],
    step: NDArray[np.int64],
    tmp: NDArray[np.uint8],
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
    dst, step : ndarray of int64, shape (ncol,) or (1,) when ``ncol`` is 0
        Scratch: the address where each read field goes (its column's first element) and the
        step from one row to the next (every block has the rows of ``b0``: they are made
        together). Given by the caller so that the kernel allocates nothing.
    tmp : ndarray of uint8
        Scratch for C's ``strtod`` (:data:`STRTOD_BYTES`; a longer number is a
        :data:`BAD_FIELD`, which sends the file to the careful reader).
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
    out = _parse_rows_into(
        buf, end, delim, dec, ncol, trailing, col_block, col_axis, row0, dst, step, tmp,
        b0, b1, b2, b3, b4, b5, b6, b7,
    )  # fmt: skip
    dst[:] = 0  # the scratch keeps no addresses of this call
    return out


@njit(cache=True, nogil=True)
def _parse_rows_into(
    buf: NDArray[np.uint8],
    end: int,
    delim: int,
    dec: int,
    ncol: int,
    trailing: int,
    col_block: NDArray[np.int64],
    col_axis: NDArray[np.int64],
    row0: int,
    dst: NDArray[np.int64],
    step: NDArray[np.int64],
    tmp: NDArray[np.uint8],
    b0: NDArray[np.float64],
    b1: NDArray[np.float64],
    b2: NDArray[np.float64],
    b3: NDArray[np.float64],
    b4: NDArray[np.float64],
    b5: NDArray[np.float64],
    b6: NDArray[np.float64],
    b7: NDArray[np.float64],
) -> tuple[int, int, int]:
    """:func:`parse_rows` itself (its ``dst`` scratch left holding addresses)."""
    dst[:] = 0
    step[:] = 0
    cap = -1
    for g in range(ncol):
        blk = col_block[g]
        if blk < 0:
            continue
        if blk == 0:
            base, st, shape = _address(b0), b0.strides[0], b0.shape
        elif blk == 1:
            base, st, shape = _address(b1), b1.strides[0], b1.shape
        elif blk == 2:
            base, st, shape = _address(b2), b2.strides[0], b2.shape
        elif blk == 3:
            base, st, shape = _address(b3), b3.strides[0], b3.shape
        elif blk == 4:
            base, st, shape = _address(b4), b4.strides[0], b4.shape
        elif blk == 5:
            base, st, shape = _address(b5), b5.strides[0], b5.shape
        elif blk == 6:
            base, st, shape = _address(b6), b6.strides[0], b6.shape
        else:
            base, st, shape = _address(b7), b7.strides[0], b7.shape
        if not 0 <= col_axis[g] < shape[1] or st != 8 * shape[1]:
            raise ValueError("parse_rows: a column outside its block, or a block not C-ordered")
        dst[g] = base + 8 * col_axis[g]
        step[g] = st
        cap = shape[0] if cap < 0 else min(cap, shape[0])  # the rows every block holds
    if cap < 0:  # no field is read
        cap = b0.shape[0]
    i = 0
    row = row0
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
                v, k2 = _number(buf, k, end, delim)
                if k2 == _FULL_PATH:
                    v, k2 = _number_full(buf, k, end, delim, dec, tmp)
                    if k2 < 0:
                        return row - row0, BAD_FIELD, i
                k = k2
                _store(dst[f] + row * step[f], v)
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
