"""Exceptions of the control package, and the matrix checks that raise them.

They subclass the exceptions of :mod:`poise.errors`, so ``except ValueError`` still works.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.errors import DegenerateInputError, InputShapeError, NonFiniteInputError, PoiseError

__all__ = [
    "WeightMatrixError",
    "UncontrollableError",
    "UnobservableError",
    "ControllerConfigError",
    "as_matrix",
]


class WeightMatrixError(PoiseError):
    """A weight or covariance matrix is not symmetric, or not positive (semi)definite."""


class UncontrollableError(DegenerateInputError):
    """The pair (A, B) cannot do what was asked (uncontrollable or unstabilisable modes)."""


class UnobservableError(DegenerateInputError):
    """The pair (A, C) — or (A, Q^½) — hides a mode the design needs to see."""


class ControllerConfigError(PoiseError):
    """A runtime controller was configured with inconsistent or non-physical settings."""


def as_matrix(
    M: ArrayLike,
    name: str,
    shape: tuple[int | None, int | None] | None = None,
) -> NDArray[np.float64]:
    """Return ``M`` as a finite 2-D float64 array, checking its shape.

    Parameters
    ----------
    M : array_like
        A scalar (taken as 1×1), a vector (a column when ``shape`` asks for as many rows as
        it has elements and one or any number of columns, else a row) or a matrix.
    name : str
        Name used in error messages.
    shape : tuple of int or None, optional
        Required ``(rows, cols)``; ``None`` in a slot accepts any size.

    Raises
    ------
    InputShapeError, NonFiniteInputError
    """
    try:
        arr = np.asarray(M, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputShapeError(f"{name} must be a numeric matrix; got {type(M).__name__}") from exc
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        column = shape is not None and shape[0] == arr.size and shape[1] in (None, 1)
        arr = arr.reshape(-1, 1) if column else arr.reshape(1, -1)
    if arr.ndim != 2:
        raise InputShapeError(f"{name} must be 2-D; got shape {arr.shape}")
    if shape is not None:
        rows, cols = shape
        if (rows is not None and arr.shape[0] != rows) or (
            cols is not None and arr.shape[1] != cols
        ):
            want = f"({'any' if rows is None else rows}, {'any' if cols is None else cols})"
            raise InputShapeError(f"{name} must have shape {want}; got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise NonFiniteInputError(f"{name} holds NaN or Inf")
    return arr


def describe_modes(modes: Any) -> str:
    """Format eigenvalues for error messages: ``λ = 1.2, λ = -0.5±3j``."""
    out = []
    for lam in np.atleast_1d(modes):
        lam = complex(lam)
        out.append(f"λ = {lam.real:.6g}" if abs(lam.imag) < 1e-12 else f"λ = {lam:.6g}")
    return ", ".join(out)
