r"""LTI analysis (thesis 4.4–4.19) on top of python-control, with independent cross-checks.

python-control builds the models (``control.ss``, ``control.tf``, ``control.feedback``); this
module adds what it leaves to the user: input checks with clear messages, a stability
*classification* (asymptotic / marginal / unstable, 4.15–4.19) that handles repeated
imaginary-axis eigenvalues, and the state transition matrix (4.11–4.14). Controllability and
observability (4.20–4.21) are in :mod:`poise.control.structure`.

**Thesis slips corrected.**

- After (4.19): a pole on the imaginary axis gives marginal stability only if it is simple
  (a semisimple eigenvalue of ``A``); ``1/s²`` is unstable. (4.19) itself holds for simple
  poles of a strictly proper ``H``.
- (4.14) integrates ``u(τ) dτ``, not ``u(t)``.
- (4.33), the PID loop's characteristic equation, has ``K_d s`` where ``K_d s²`` belongs
  (``s(s² + 2ζω_n s + ω_n²) + K_d s² + K_p s + K_i = 0``); (4.34) is right.
"""

from __future__ import annotations

import math
import warnings
from enum import Enum
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

import control
from poise.control.errors import as_matrix
from poise.errors import InputShapeError

__all__ = [
    "Stability",
    "state_space",
    "plant_state_space",
    "transfer_function",
    "poles",
    "classify_stability",
    "closed_loop_tf",
    "state_transition_matrix",
    "state_transition_series",
]


class Stability(Enum):
    """Stability class of an LTI system (4.15–4.16)."""

    ASYMPTOTIC = "asymptotic"
    MARGINAL = "marginal"
    UNSTABLE = "unstable"


def _check_dt(dt: float | None) -> float | None:
    if dt is None:
        return None
    if not (math.isfinite(dt) and dt > 0):
        raise InputShapeError(
            f"dt must be None (continuous) or a positive sample time in s; got {dt!r}"
        )
    return float(dt)


def state_space(
    A: ArrayLike,
    B: ArrayLike,
    C: ArrayLike | None = None,
    D: ArrayLike | None = None,
    dt: float | None = None,
) -> control.StateSpace:
    """A checked :class:`control.StateSpace` ``ẋ = Ax + Bu, y = Cx + Du`` (4.7).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    C : array_like, shape (p, n), optional
        Default: the identity (all states measured).
    D : array_like, shape (p, m), optional
        Default: zeros.
    dt : float, optional
        Sample time in s for a discrete-time model; ``None`` for continuous time.
    """
    Am = as_matrix(A, "A")
    n = Am.shape[0]
    if Am.shape != (n, n):
        raise InputShapeError(f"A must be square; got {Am.shape}")
    Bm = as_matrix(B, "B", (n, None))
    Cm = np.eye(n) if C is None else as_matrix(C, "C", (None, n))
    Dm = (
        np.zeros((Cm.shape[0], Bm.shape[1]))
        if D is None
        else as_matrix(D, "D", (Cm.shape[0], Bm.shape[1]))
    )
    dt = _check_dt(dt)
    return control.ss(Am, Bm, Cm, Dm, 0 if dt is None else dt)


def plant_state_space(
    plant: Any, x0: ArrayLike | None = None, u0: float = 0.0, C: ArrayLike | None = None
) -> control.StateSpace:
    """The linearisation of a :class:`poise.plants.Plant` as a continuous ``StateSpace``.

    Parameters
    ----------
    plant : Plant
    x0, u0 : optional
        Operating point (default the plant's equilibrium).
    C : array_like, optional
        Output matrix (default ``plant.output_matrix()``).
    """
    if x0 is None:
        x0, u0 = plant.equilibrium()
    A, B = plant.linearize(x0, u0)
    return state_space(A, B, plant.output_matrix() if C is None else C)


def _trim_leading(num: NDArray[np.float64]) -> NDArray[np.float64]:
    """Drop leading numerator coefficients that are round-off (< 1e-12 of the largest)."""
    num = np.atleast_1d(num).astype(float)
    scale = np.abs(num).max() if num.size else 0.0
    k = 0
    while k < num.size - 1 and abs(num[k]) <= 1e-12 * scale:
        k += 1
    return num[k:]


def transfer_function(sys: control.StateSpace) -> control.TransferFunction:
    """``H(s) = C (sI − A)⁻¹ B + D`` (4.10) via ``control.ss2tf``, checked pointwise.

    Leading numerator coefficients below 1e-12 of the largest (round-off of the conversion)
    are removed, so the numerator degree is the true one.

    The result is cross-checked against a direct solve of ``(sI − A) X = B`` at three points
    off the spectrum; a mismatch beyond 1e-6 (relative) raises ``RuntimeError``.

    Parameters
    ----------
    sys : control.StateSpace
        Continuous or discrete model (for a discrete one, ``H(z)``).

    Returns
    -------
    control.TransferFunction
        With the same sample time as ``sys``.

    Raises
    ------
    InputShapeError
        ``sys`` is not a ``control.StateSpace``.
    RuntimeError
        The conversion fails the pointwise check (ill-conditioned model).
    """
    if not isinstance(sys, control.StateSpace):
        raise InputShapeError(f"sys must be a control.StateSpace; got {type(sys).__name__}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scipy warns about the round-off leading terms cut below
        tf = control.ss2tf(sys)
        nums = [[_trim_leading(np.asarray(n)) for n in row] for row in tf.num]
        tf = control.tf(nums, tf.den, tf.dt)
    A, B, C, D = (np.asarray(M) for M in (sys.A, sys.B, sys.C, sys.D))
    eig = np.linalg.eigvals(A) if A.size else np.zeros(0)
    radius = 1.0 + (np.abs(eig).max() if eig.size else 0.0)
    for s in radius * np.array([1.3 + 0.7j, -0.4 + 1.9j, 2.1j]):
        if sys.isdtime(strict=True):
            s = np.exp(s / radius)  # a point off the unit circle's eigenvalues
        ref = C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) + D if A.size else D
        got = np.asarray(tf(s)).reshape(ref.shape)
        if not np.allclose(got, ref, rtol=1e-6, atol=1e-9 * max(1.0, np.abs(ref).max())):
            raise RuntimeError(
                "ss2tf disagrees with C(sI − A)⁻¹B + D; the model is ill-conditioned"
            )
    return tf


def poles(sys: control.StateSpace | control.TransferFunction | ArrayLike) -> NDArray[np.complex128]:
    """Poles of a system, or eigenvalues of a square matrix ``A`` (they coincide, 4.19).

    Parameters
    ----------
    sys : StateSpace, TransferFunction or array_like, shape (n, n)
        A python-control system, or a state matrix.

    Returns
    -------
    ndarray of complex
        The poles (1/s, or z-plane values for a discrete system), in no particular order.

    Raises
    ------
    InputShapeError
        A matrix that is not square.
    """
    if isinstance(sys, control.StateSpace | control.TransferFunction):
        return np.asarray(sys.poles())
    A = as_matrix(sys, "A")
    if A.shape[0] != A.shape[1]:
        raise InputShapeError(f"A must be square; got {A.shape}")
    return np.linalg.eigvals(A)


def classify_stability(
    sys: control.StateSpace | control.TransferFunction | ArrayLike,
    dt: float | None = None,
    *,
    tol: float = 1e-9,
) -> Stability:
    r"""Classify internal stability as asymptotic, marginal or unstable (4.15–4.19).

    Continuous time: asymptotic iff every eigenvalue has ``Re λ < 0``; marginal iff none has
    ``Re λ > 0`` and every eigenvalue on the imaginary axis is semisimple (its geometric
    multiplicity ``n − rank(A − λI)`` equals its algebraic multiplicity — otherwise a Jordan
    block makes ``t^k e^{λt}`` grow); unstable otherwise. Discrete time: the same with
    ``|λ|`` against 1.

    Parameters
    ----------
    sys : StateSpace, TransferFunction or array_like (n, n)
        A system (a transfer function is realised with ``control.tf2ss``) or a matrix ``A``.
    dt : float, optional
        For a bare matrix, the sample time (discrete) or ``None`` (continuous). Systems carry
        their own.
    tol : float, default 1e-9
        Boundary tolerance, relative to ``max(1, ‖A‖₂)``.
    """
    if isinstance(sys, control.TransferFunction):
        sys = control.tf2ss(sys)
    if isinstance(sys, control.StateSpace):
        A = np.asarray(sys.A, dtype=float)
        discrete = bool(sys.isdtime(strict=True))
    else:
        A = as_matrix(sys, "A")
        discrete = _check_dt(dt) is not None
    n = A.shape[0]
    if A.shape != (n, n):
        raise InputShapeError(f"A must be square; got {A.shape}")
    if n == 0:
        return Stability.ASYMPTOTIC
    scale = max(1.0, float(np.linalg.norm(A, 2)))
    eps = tol * scale
    eig = np.linalg.eigvals(A)
    margin = np.abs(eig) - 1.0 if discrete else eig.real
    if np.any(margin > eps):
        return Stability.UNSTABLE
    boundary = eig[np.abs(margin) <= eps]
    if boundary.size == 0:
        return Stability.ASYMPTOTIC
    # Group boundary eigenvalues into clusters (a defective eigenvalue splits by ~√ε).
    cluster_tol = max(math.sqrt(tol), 1e-6) * scale
    remaining = list(boundary)
    while remaining:
        lam = remaining.pop(0)
        group = [lam] + [mu for mu in remaining if abs(mu - lam) <= cluster_tol]
        remaining = [mu for mu in remaining if abs(mu - lam) > cluster_tol]
        center = complex(np.mean(group))
        sv = np.linalg.svd(A - center * np.eye(n), compute_uv=False)
        rank = int(np.sum(sv > cluster_tol))
        if n - rank < len(group):
            return Stability.UNSTABLE
    return Stability.MARGINAL


def closed_loop_tf(controller: Any, plant: Any) -> Any:
    """``H_cl = C P / (1 + C P)`` (4.6): unity negative feedback around ``C(s) P(s)``.

    Uses ``control.feedback(C * P, 1)``; with state-space arguments every internal mode is
    kept (pole–zero cancellations are not hidden).

    Parameters
    ----------
    controller : control.LTI or float
        ``C(s)`` (or ``C(z)``), a ``TransferFunction`` or ``StateSpace``; a number is a
        static gain.
    plant : control.LTI
        ``P(s)`` (or ``P(z)``, with the same sample time as ``controller``).

    Returns
    -------
    control.LTI
        The closed loop, a ``StateSpace`` if either argument is one, else a
        ``TransferFunction``.
    """
    return control.feedback(controller * plant, 1)


def state_transition_matrix(A: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
    """``Φ(t) = e^{At}`` (4.11–4.12) by ``scipy.linalg.expm``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    t : float or array_like, shape (N,)
        Time(s) in s (negative allowed: ``Φ(−t) = Φ(t)⁻¹``).

    Returns
    -------
    ndarray, shape (n, n) or (N, n, n)
    """
    Am = as_matrix(A, "A")
    if Am.shape[0] != Am.shape[1]:
        raise InputShapeError(f"A must be square; got {Am.shape}")
    ts = np.asarray(t, dtype=np.float64)
    if not np.all(np.isfinite(ts)):
        raise InputShapeError("t must be finite")
    out = scipy.linalg.expm(Am[None, :, :] * ts.reshape(-1)[:, None, None])  # one stacked call
    return out[0] if ts.ndim == 0 else out


def state_transition_series(A: ArrayLike, t: float, terms: int = 30) -> NDArray[np.float64]:
    """The truncated power series ``Σ_{k<terms} (At)^k / k!`` of (4.12) — a reference only.

    Accurate for ``‖At‖`` of order one; use :func:`state_transition_matrix` in practice.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    t : float
        Time in s.
    terms : int, default 30
        Number of terms kept (k = 0 … terms − 1).

    Returns
    -------
    ndarray, shape (n, n)
    """
    Am = as_matrix(A, "A")
    n = Am.shape[0]
    term = np.eye(n)
    total = np.eye(n)
    for k in range(1, terms):
        term = term @ (Am * t) / k
        total = total + term
    return total
