"""Input checks shared by the checked public functions.

Each public function in poise wraps an unchecked numba kernel; these helpers turn bad input into
the exceptions of :mod:`poise.errors` with a message that names the argument and the problem.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.errors import InputShapeError, NonFiniteInputError, NotUnitQuaternionError

__all__ = ["as_batch", "check_finite", "check_unit_quaternions", "restore", "UNIT_NORM_ATOL"]

#: Tolerance on ``| |q| - 1 |`` above which a quaternion is refused as "not unit".
UNIT_NORM_ATOL = 1e-6


def _shape_text(tail: tuple[int, ...]) -> str:
    inner = ", ".join(str(t) for t in tail)
    return f"({inner},) or (N, {inner})" if len(tail) == 1 else f"({inner}) or (N, {inner})"


def as_batch(
    x: ArrayLike, name: str, tail: tuple[int, ...], *, finite: bool = True
) -> tuple[NDArray[np.float64], bool]:
    """Return ``x`` as a C-contiguous float64 batch of shape ``(N, *tail)``.

    Parameters
    ----------
    x : array_like, shape ``tail`` or ``(N, *tail)``
        The input.
    name : str
        Argument name used in error messages.
    tail : tuple of int
        Shape of one element, e.g. ``(4,)`` for a quaternion or ``(3, 3)`` for a matrix.
    finite : bool, default True
        Refuse NaN and Inf.

    Returns
    -------
    batch : ndarray, shape ``(N, *tail)``
    single : bool
        True when ``x`` had shape ``tail`` (so the caller returns one element).
    """
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputShapeError(f"{name} must be a numeric array; got {type(x).__name__}") from exc
    n_tail = len(tail)
    if arr.shape == tail:
        single = True
        arr = arr.reshape((1, *tail))
    elif arr.ndim == n_tail + 1 and arr.shape[1:] == tail:
        single = False
    else:
        raise InputShapeError(f"{name} must have shape {_shape_text(tail)}; got {arr.shape}")
    if finite:
        check_finite(arr, name)
    return np.ascontiguousarray(arr), single


def check_finite(arr: NDArray[np.float64], name: str) -> None:
    """Raise :class:`NonFiniteInputError` naming the first sample that holds NaN or Inf.

    Parameters
    ----------
    arr : ndarray, shape (N,) or (N, ...)
        Float array to check; axis 0 indexes the samples named in the message.
    name : str
        Argument name used in the error message.

    Raises
    ------
    NonFiniteInputError
        If any element of ``arr`` is NaN or ±Inf; the message gives the number of bad samples
        and the index of the first.
    """
    with np.errstate(all="ignore"):
        if np.isfinite(arr.sum()):  # fast path: a NaN or Inf makes the sum non-finite
            return
    ok = np.isfinite(arr)
    if not ok.all():
        flat = ok.reshape(len(arr), -1).all(axis=1) if arr.ndim > 1 else ok
        bad = np.flatnonzero(~flat)
        raise NonFiniteInputError(
            f"{name} holds NaN or Inf in {bad.size} sample(s), first at index {bad[0]}"
        )


def check_unit_quaternions(q: NDArray[np.float64], name: str, atol: float = UNIT_NORM_ATOL) -> None:
    """Raise :class:`NotUnitQuaternionError` if any row of ``q`` (N, 4) is not unit norm.

    Parameters
    ----------
    q : ndarray, shape (N, 4)
        Quaternions ``[w, x, y, z]``, one per row (as returned by :func:`as_batch`).
    name : str
        Argument name used in the error message.
    atol : float, default ``UNIT_NORM_ATOL`` (1e-6)
        Largest accepted ``| |q| - 1 |``.

    Raises
    ------
    NotUnitQuaternionError
        If some row's norm differs from 1 by more than ``atol``; the message names the worst
        row.
    """
    err = np.abs(np.sqrt(np.einsum("ij,ij->i", q, q)) - 1.0)
    if err.size and err.max() > atol:
        i = int(np.argmax(err))
        raise NotUnitQuaternionError(
            f"{name} must hold unit quaternions: |q| - 1 = {err[i]:.3g} at index {i} "
            f"(tolerance {atol:g}); normalise with poise.rotation.quat_normalize first"
        )


def restore(out: NDArray[np.float64], single: bool) -> NDArray[np.float64]:
    """Undo :func:`as_batch`: return ``out[0]`` for a single input, else ``out``.

    Parameters
    ----------
    out : ndarray, shape (N, ...)
        Batched result.
    single : bool
        The ``single`` flag returned by :func:`as_batch` for the input.

    Returns
    -------
    ndarray, shape (...) or (N, ...)
        ``out[0]`` if ``single``, else ``out`` itself (not copied).
    """
    return out[0] if single else out
