"""A numba kernel that formats rows of numbers as CSV text (fixed-point or scientific).

``numpy.savetxt`` formats every value through Python (≈ 1 µs each) and pyarrow's shortest
round-trip form is not much faster on tens of millions of values; orientation output of a long
log spent most of its time there. :func:`format_rows` writes a block of rows into a byte
buffer, each column in its own style: fixed-point with ``d`` decimals (as ``%.{d}f``), an
integer flag, or scientific with 6 decimals (as ``%.6e``). NaN is written ``nan``, ±Inf
``inf``/``-inf``. The last digit is rounded from the double ``|v| · 10**d``, so it can differ
from printf's exact decimal rounding by one unit in a tie.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from poise._jit import njit

__all__ = ["format_rows", "FIXED", "FLAG", "SCI"]

#: Column styles of :func:`format_rows`.
FIXED, FLAG, SCI = 0, 1, 2

_P10 = np.array([10**k for k in range(19)], dtype=np.int64)
_F10 = np.array([10.0**k for k in range(19)])


@njit(cache=True, inline="always")
def _put_int(out: NDArray[np.uint8], p: int, x: int, width: int) -> int:
    """Write the non-negative ``x`` in decimal, zero-padded to ``width`` (0: as long as it is)."""
    n = 1
    while n < 19 and x >= _P10[n]:
        n += 1
    n = max(n, width)
    for k in range(n - 1, -1, -1):
        out[p + k] = 48 + x % 10
        x //= 10
    return p + n


@njit(cache=True, inline="always")
def _put_word(out: NDArray[np.uint8], p: int, v: float) -> int:
    """``nan``, ``inf`` or ``-inf``."""
    if v != v:
        out[p], out[p + 1], out[p + 2] = 110, 97, 110
        return p + 3
    if v < 0:
        out[p] = 45
        p += 1
    out[p], out[p + 1], out[p + 2] = 105, 110, 102
    return p + 3


@njit(cache=True)
def _put_sci(out: NDArray[np.uint8], p: int, v: float) -> int:
    """``v`` as ``%.6e`` (``-1.234567e-05``)."""
    if v != v or v == math.inf or v == -math.inf:
        return _put_word(out, p, v)
    if v < 0 or (v == 0.0 and math.copysign(1.0, v) < 0):
        out[p] = 45
        p += 1
        v = -v
    e = 0
    r = 0
    if v != 0.0:
        e = int(math.floor(math.log10(v)))
        r = int(round(v / 10.0**e * 1e6)) if -300 < e < 300 else int(round(v * 10.0 ** (-e) * 1e6))
        if r >= 10_000_000:
            r = int(round(r / 10))
            e += 1
        elif r < 1_000_000:
            r *= 10
            e -= 1
    out[p] = 48 + r // 1_000_000
    out[p + 1] = 46
    p = _put_int(out, p + 2, r % 1_000_000, 6)
    out[p] = 101
    out[p + 1] = 45 if e < 0 else 43
    return _put_int(out, p + 2, abs(e), 2)


@njit(cache=True)
def _put_fixed(out: NDArray[np.uint8], p: int, v: float, d: int) -> int:
    """``v`` as ``%.{d}f``; values too large for the fixed form go scientific."""
    if v != v or v == math.inf or v == -math.inf:
        return _put_word(out, p, v)
    a = abs(v) * _F10[d]
    if a >= 9.0e18:
        return _put_sci(out, p, v)
    r = int(round(a))
    if v < 0 and r != 0:
        out[p] = 45
        p += 1
    scale = _P10[d]
    p = _put_int(out, p, r // scale, 0)
    if d > 0:
        out[p] = 46
        p = _put_int(out, p + 1, r % scale, d)
    return p


@njit(cache=True, nogil=True)
def format_rows(
    cols: NDArray[np.float64],
    style: NDArray[np.int64],
    decimals: NDArray[np.int64],
    out: NDArray[np.uint8],
) -> int:
    """Format the rows of ``cols`` as comma-separated lines into ``out``.

    Parameters
    ----------
    cols : ndarray, shape (n, k)
        The values, one row per line.
    style : ndarray of int64, shape (k,)
        :data:`FIXED`, :data:`FLAG` (written ``0`` or ``1``: non-zero is 1) or :data:`SCI`.
    decimals : ndarray of int64, shape (k,)
        Decimals of the :data:`FIXED` columns (0–18).
    out : ndarray of uint8
        Output buffer; at least ``n · k · 32`` bytes.

    Returns
    -------
    int
        Bytes written.
    """
    n, k = cols.shape
    p = 0
    for i in range(n):
        for j in range(k):
            if j:
                out[p] = 44
                p += 1
            v = cols[i, j]
            s = style[j]
            if s == FLAG:
                out[p] = 48 + (v != 0.0 and v == v)
                p += 1
            elif s == SCI:
                p = _put_sci(out, p, v)
            else:
                p = _put_fixed(out, p, v, decimals[j])
        out[p] = 10
        p += 1
    return p
