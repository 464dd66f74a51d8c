r"""Structural properties of LTI systems (thesis 4.20–4.21): controllability and observability
matrices and ranks with a sound numerical rank test, the PBH test naming the modes that fail,
stabilisability and detectability.

**Thesis slips corrected.** (4.21) writes the controllability matrix as
``(B AB … A^{n−1}B)^T``; it is the ``n × nm`` block *row* ``[B, AB, …, A^{n−1}B]`` (no
transpose), and full rank is necessary *and* sufficient. (4.20) stacks ``C, CA, …`` as block
rows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

import control
from poise.control.errors import as_matrix
from poise.control.lti import _check_dt
from poise.errors import InputShapeError

__all__ = [
    "RankReport",
    "numerical_rank",
    "controllability_matrix",
    "observability_matrix",
    "controllability",
    "observability",
    "uncontrollable_modes",
    "unobservable_modes",
    "is_stabilizable",
    "is_detectable",
]


@dataclass(frozen=True)
class RankReport:
    """Result of an SVD rank test.

    Attributes
    ----------
    rank : int
        Number of singular values above ``tol``.
    size : int
        The full rank that was required (``n`` for controllability/observability).
    singular_values : ndarray
        All singular values, largest first.
    tol : float
        Absolute threshold used: ``rtol · σ_max``.
    """

    rank: int
    size: int
    singular_values: NDArray[np.float64]
    tol: float

    @property
    def full(self) -> bool:
        """True when ``rank == size``."""
        return self.rank == self.size


def numerical_rank(M: ArrayLike, rtol: float | None = None, size: int | None = None) -> RankReport:
    """Rank by SVD: singular values above ``rtol · σ_max`` count.

    Parameters
    ----------
    M : array_like, shape (r, c)
    rtol : float, optional
        Relative tolerance; default ``max(r, c) · ε`` (numpy's ``matrix_rank`` rule).
    size : int, optional
        The rank that counts as "full" (default ``min(r, c)``).
    """
    Mm = as_matrix(M, "M")
    sv = np.linalg.svd(Mm, compute_uv=False)
    if rtol is None:
        rtol = max(Mm.shape) * np.finfo(np.float64).eps
    if not (math.isfinite(rtol) and rtol > 0):
        raise InputShapeError(f"rtol must be a positive number; got {rtol!r}")
    tol = rtol * (sv[0] if sv.size else 0.0)
    rank = int(np.sum(sv > tol)) if sv.size and sv[0] > 0 else 0
    return RankReport(
        rank=rank, size=min(Mm.shape) if size is None else size, singular_values=sv, tol=tol
    )


def _ab(A: ArrayLike, B: ArrayLike, bname: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    Am = as_matrix(A, "A")
    n = Am.shape[0]
    if Am.shape != (n, n):
        raise InputShapeError(f"A must be square; got {Am.shape}")
    if bname == "B":
        return Am, as_matrix(B, "B", (n, None))
    return Am, as_matrix(B, bname, (None, n))


def controllability_matrix(A: ArrayLike, B: ArrayLike) -> NDArray[np.float64]:
    """``[B, AB, …, A^{n−1}B]`` via ``control.ctrb`` (corrected 4.21).

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    B : array_like, shape (n, m)
        Input matrix.

    Returns
    -------
    ndarray, shape (n, n·m)
    """
    Am, Bm = _ab(A, B, "B")
    return np.asarray(control.ctrb(Am, Bm))


def observability_matrix(A: ArrayLike, C: ArrayLike) -> NDArray[np.float64]:
    """``[C; CA; …; CA^{n−1}]`` via ``control.obsv`` (4.20).

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    C : array_like, shape (p, n)
        Output matrix.

    Returns
    -------
    ndarray, shape (n·p, n)
    """
    Am, Cm = _ab(A, C, "C")
    return np.asarray(control.obsv(Am, Cm))


def controllability(A: ArrayLike, B: ArrayLike, rtol: float | None = None) -> RankReport:
    """Rank of the controllability matrix (4.21); ``report.full`` means controllable.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    B : array_like, shape (n, m)
        Input matrix.
    rtol : float, optional
        Relative SVD tolerance (default ``max(r, c) · ε``, see :func:`numerical_rank`).

    Returns
    -------
    RankReport
        ``size = n``.
    """
    n = as_matrix(A, "A").shape[0]
    return numerical_rank(controllability_matrix(A, B), rtol, size=n)


def observability(A: ArrayLike, C: ArrayLike, rtol: float | None = None) -> RankReport:
    """Rank of the observability matrix (4.20); ``report.full`` means observable.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    C : array_like, shape (p, n)
        Output matrix.
    rtol : float, optional
        Relative SVD tolerance (default ``max(r, c) · ε``, see :func:`numerical_rank`).

    Returns
    -------
    RankReport
        ``size = n``.
    """
    n = as_matrix(A, "A").shape[0]
    return numerical_rank(observability_matrix(A, C), rtol, size=n)


def _pbh_modes(A: NDArray[np.float64], M: NDArray[np.float64], rtol: float, stack: str) -> NDArray:
    n = A.shape[0]
    eig = np.linalg.eigvals(A)
    scale = max(
        1.0, float(np.linalg.norm(np.hstack([A, M]) if stack == "h" else np.vstack([A, M]), 2))
    )
    bad = []
    for lam in eig:
        T = (
            np.hstack([A - lam * np.eye(n), M])
            if stack == "h"
            else np.vstack([A - lam * np.eye(n), M])
        )
        sv = np.linalg.svd(T, compute_uv=False)
        if np.sum(sv > rtol * scale) < n:
            bad.append(lam)
    return np.array(bad, dtype=complex)


def uncontrollable_modes(A: ArrayLike, B: ArrayLike, rtol: float = 1e-9) -> NDArray[np.complex128]:
    """Eigenvalues ``λ`` of ``A`` with ``rank [A − λI, B] < n`` (the PBH test).

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    B : array_like, shape (n, m)
        Input matrix.
    rtol : float, default 1e-9
        A singular value of the PBH matrix counts when above ``rtol · max(1, ‖[A, B]‖₂)``.

    Returns
    -------
    ndarray of complex
        The uncontrollable eigenvalues (empty when (A, B) is controllable).
    """
    Am, Bm = _ab(A, B, "B")
    return _pbh_modes(Am, Bm, rtol, "h")


def unobservable_modes(A: ArrayLike, C: ArrayLike, rtol: float = 1e-9) -> NDArray[np.complex128]:
    """Eigenvalues ``λ`` of ``A`` with ``rank [A − λI; C] < n`` (the PBH test).

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    C : array_like, shape (p, n)
        Output matrix.
    rtol : float, default 1e-9
        A singular value of the PBH matrix counts when above ``rtol · max(1, ‖[A; C]‖₂)``.

    Returns
    -------
    ndarray of complex
        The unobservable eigenvalues (empty when (A, C) is observable).
    """
    Am, Cm = _ab(A, C, "C")
    return _pbh_modes(Am, Cm, rtol, "v")


def _unstable(modes: NDArray[np.complex128], discrete: bool, tol: float = 1e-9) -> NDArray:
    return modes[(np.abs(modes) >= 1.0 - tol) if discrete else (modes.real >= -tol)]


def is_stabilizable(A: ArrayLike, B: ArrayLike, dt: float | None = None) -> bool:
    """True when every uncontrollable mode is asymptotically stable.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    B : array_like, shape (n, m)
        Input matrix.
    dt : float, optional
        Sample time in s when ``A`` is discrete (stable means ``|λ| < 1``); default ``None``:
        continuous (``Re λ < 0``).

    Returns
    -------
    bool
    """
    return _unstable(uncontrollable_modes(A, B), _check_dt(dt) is not None).size == 0


def is_detectable(A: ArrayLike, C: ArrayLike, dt: float | None = None) -> bool:
    """True when every unobservable mode is asymptotically stable.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    C : array_like, shape (p, n)
        Output matrix.
    dt : float, optional
        Sample time in s when ``A`` is discrete (stable means ``|λ| < 1``); default ``None``:
        continuous (``Re λ < 0``).

    Returns
    -------
    bool
    """
    return _unstable(unobservable_modes(A, C), _check_dt(dt) is not None).size == 0
