r"""The twin sensors' random stream, drawn fast and exactly (see :mod:`poise.sim.compiled`).

The object loop draws its sensor noise from ``numpy.random.default_rng([seed, 0x7717])``: the
encoder phase (one ``uniform``) and then standard normals. NumPy's
``Generator.standard_normal`` is the ziggurat method on the PCG64 bit generator's 64-bit
words: one word per normal in about 98 % of the draws, a few more on the rare rejection
paths. Drawing the words in one ``bit_generator.random_raw`` call (about 2.5 ns a word) and
running the same ziggurat in a numba kernel (:func:`normals_from_raw`) gives the very same
normals about twice as fast as ``standard_normal`` itself (measured here: 315 015 normals in
1.9 ms against 3.4 ms, 20 s of the 1 kHz twin).

The ziggurat's tables are NumPy's (``ki``, ``wi``, ``fi``, 256 entries each, the tail start
``r``), as numba ships them for its own ``Generator`` support; the tests pin the output
against ``standard_normal`` for many seeds and lengths, rejection paths included. How many
words the normals need is not known in advance: :func:`standard_normals` draws a margin and,
should the words run out (never seen), draws the normals again the plain way from the same
state.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

try:  # numba's private copy of NumPy's tables; without it every draw is the plain one
    from numba.np.random._constants import (
        fi_double,
        ki_double,
        wi_double,
        ziggurat_nor_inv_r,
        ziggurat_nor_r,
    )
except ImportError:  # pragma: no cover - depends on the numba release
    fi_double = ki_double = wi_double = np.zeros(256)
    ziggurat_nor_inv_r = ziggurat_nor_r = 0.0
    _TABLES = False
else:
    _TABLES = True

__all__ = ["normals_from_raw", "standard_normals"]

Array = NDArray[np.float64]

_TWO53_INV = 1.0 / 9007199254740992.0  # next_double: the top 53 bits of a word, in [0, 1)
_M52 = np.uint64(0x000FFFFFFFFFFFFF)
_U1, _U8, _U11, _UFF = np.uint64(1), np.uint64(8), np.uint64(11), np.uint64(0xFF)


@numba.njit(cache=True)
def _ziggurat(raw: NDArray[np.uint64], k: int, r: np.uint64) -> tuple[float, int]:
    """NumPy's ``random_standard_normal`` from the word ``r`` (the words after it from
    ``raw[k]``): ``(normal, next k)``, or ``(0, -1)`` if ``raw`` runs out."""
    m = raw.shape[0]
    while True:
        idx = np.intp(r & _UFF)
        r >>= _U8
        rabs = (r >> _U1) & _M52
        # NumPy: x = rabs * wi[idx], negated if the sign bit is set. The product with ±1 is
        # the same negation without a branch that fails half the time (4x faster here);
        # rabs < 2**52 converts exactly through int64, in one instruction.
        sign = 1.0 - 2.0 * float(np.int64(r & _U1))
        x = float(np.int64(rabs)) * wi_double[idx] * sign
        if rabs < ki_double[idx]:
            return x, k
        if idx == 0:  # the tail beyond r
            while True:
                if k + 1 >= m:
                    return 0.0, -1
                d0 = float(np.int64(raw[k] >> _U11)) * _TWO53_INV
                d1 = float(np.int64(raw[k + 1] >> _U11)) * _TWO53_INV
                k += 2
                xx = -ziggurat_nor_inv_r * np.log1p(-d0)
                yy = -np.log1p(-d1)
                if yy + yy > xx * xx:
                    if (rabs >> _U8) & _U1:
                        return -(ziggurat_nor_r + xx), k
                    return ziggurat_nor_r + xx, k
        if k >= m:
            return 0.0, -1
        d = float(np.int64(raw[k] >> _U11)) * _TWO53_INV
        k += 1
        if (fi_double[idx - 1] - fi_double[idx]) * d + fi_double[idx] < np.exp(-0.5 * x * x):
            return x, k
        if k >= m:
            return 0.0, -1
        r = raw[k]
        k += 1


@numba.njit(cache=True)
def normals_from_raw(raw: NDArray[np.uint64], out: Array) -> int:
    """Fill ``out`` with the standard normals NumPy's ``Generator.standard_normal`` makes
    from the 64-bit words ``raw`` of its bit generator (the ziggurat of
    ``random_standard_normal`` in NumPy's ``distributions.c``, operation for operation).

    Parameters
    ----------
    raw : ndarray of uint64, shape (m,)
        The bit generator's next words, in order (``bit_generator.random_raw(m)``).
    out : ndarray, shape (n,)
        Filled with the normals (dimensionless).

    Returns
    -------
    int
        The number of words used, or −1 if ``raw`` ran out before ``out`` was full.
    """
    m = raw.shape[0]
    k = 0
    for i in range(out.shape[0]):
        if k >= m:
            return -1
        r = raw[k]
        k += 1
        # the fast path (one word, ~99 % of the draws) written out; the rest in _ziggurat
        idx = np.intp(r & _UFF)
        rabs = (r >> _U8 >> _U1) & _M52
        if rabs < ki_double[idx]:
            sign = 1.0 - 2.0 * float(np.int64((r >> _U8) & _U1))
            out[i] = float(np.int64(rabs)) * wi_double[idx] * sign
        else:
            out[i], k = _ziggurat(raw, k, r)
            if k < 0:
                return -1
    return k


_same_as_numpy: list[bool] = []


def _port_agrees() -> bool:
    """Once per process: do :func:`normals_from_raw` and this NumPy's ``standard_normal``
    give the same normals (8192 of them, the rejection paths included)? If not (another
    NumPy release), every draw is the plain one, so the compiled loop still matches the
    object loop."""
    if not _same_as_numpy:
        ok = _TABLES
        if ok:
            a, b = np.random.default_rng(20261218), np.random.default_rng(20261218)
            want = a.standard_normal(8192)
            got = np.empty(8192)
            used = normals_from_raw(b.bit_generator.random_raw(8192 + 1024), got)
            ok = used > 0 and want.tobytes() == got.tobytes()
        _same_as_numpy.append(ok)
    return _same_as_numpy[0]


def standard_normals(rng: np.random.Generator, out: Array) -> None:
    """``rng.standard_normal(out=out)``, faster, with the same values and the same final
    state of ``rng`` (a PCG64 generator; any other bit generator draws the plain way).

    Parameters
    ----------
    rng : numpy.random.Generator
        A Generator (any bit generator); advanced as ``standard_normal`` would.
    out : ndarray, shape (n,)
        Filled with standard normals.
    """
    n = out.shape[0]
    bg = rng.bit_generator
    if n == 0:
        return
    # one word per step is PCG64's (advance() below); the port must match this NumPy
    if not isinstance(bg, np.random.PCG64) or not _port_agrees():
        rng.standard_normal(out=out)
        return
    start = bg.state
    raw = bg.random_raw(n + n // 16 + 64)
    used = normals_from_raw(raw, out)
    bg.state = start
    if used < 0:  # not enough words (never seen): the plain way from the same state
        rng.standard_normal(out=out)
    else:
        bg.advance(used)
