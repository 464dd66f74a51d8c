r"""The Kalman observer gain for LQG (the dual of LQR), on python-control.

``control.lqe`` / ``control.dlqe`` compute the gains; this module checks the noise weights
(:func:`poise.control.lqr.check_weights`) and detectability first, naming the unobservable modes
that are not asymptotically stable when there is no observer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

import control
from poise.control.errors import UnobservableError, as_matrix, describe_modes
from poise.control.lqr import check_weights
from poise.control.structure import unobservable_modes
from poise.errors import InputShapeError

__all__ = ["ObserverDesign", "lqe", "dlqe"]


@dataclass(frozen=True)
class ObserverDesign:
    """An observer gain.

    Attributes
    ----------
    L : ndarray, shape (n, p)
        Continuous: ``x̂̇ = A x̂ + B u + L (y − C x̂)``. Discrete: the *predictor* gain of
        ``control.dlqe``, ``x̂[k+1] = A x̂[k] + B u[k] + L (y[k] − C x̂[k])``.
    P : ndarray, shape (n, n)
        Error covariance (discrete: the a-priori covariance).
    poles : ndarray, shape (n,)
        Eigenvalues of ``A − L C``.
    M : ndarray or None, shape (n, p)
        Discrete only: the measurement-update (*current estimator*) gain
        ``M = P Cᵀ (C P Cᵀ + R_N)⁻¹``, with ``L = A M``.
    dt : float or None
    """

    L: NDArray[np.float64]
    P: NDArray[np.float64]
    poles: NDArray[np.complex128]
    M: NDArray[np.float64] | None = None
    dt: float | None = None


def _observer_inputs(
    A: ArrayLike, G: ArrayLike, C: ArrayLike, QN: ArrayLike, RN: ArrayLike
) -> tuple[NDArray[np.float64], ...]:
    Am = as_matrix(A, "A")
    n = Am.shape[0]
    if Am.shape != (n, n):
        raise InputShapeError(f"A must be square; got {Am.shape}")
    Gm = as_matrix(G, "G", (n, None))
    Cm = as_matrix(C, "C", (None, n))
    QNm, RNm = check_weights(QN, RN, Gm.shape[1], Cm.shape[0], q_name="QN", r_name="RN")
    return Am, Gm, Cm, QNm, RNm


def _check_detectable(A: NDArray, C: NDArray, discrete: bool) -> None:
    bad = unobservable_modes(A, C)
    unstable = bad[(np.abs(bad) >= 1 - 1e-9) if discrete else (bad.real >= -1e-9)]
    if unstable.size:
        raise UnobservableError(
            f"(A, C) is not detectable: unobservable mode(s) {describe_modes(unstable)} are not "
            "asymptotically stable, so no observer can track them"
        )


def lqe(A: ArrayLike, G: ArrayLike, C: ArrayLike, QN: ArrayLike, RN: ArrayLike) -> ObserverDesign:
    """Continuous steady-state Kalman gain by ``control.lqe`` (for LQG).

    Model ``ẋ = Ax + Bu + Gw``, ``y = Cx + v`` with ``E[wwᵀ] = QN`` (PSD) and ``E[vvᵀ] = RN``
    (PD).

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    G : array_like, shape (n, k)
        Process-noise input matrix.
    C : array_like, shape (p, n)
        Output matrix.
    QN : array_like, shape (k, k)
        Process-noise intensity, symmetric positive semidefinite.
    RN : array_like, shape (p, p)
        Measurement-noise intensity, symmetric positive definite.

    Returns
    -------
    ObserverDesign
        ``L`` (n, p), error covariance ``P`` and the poles of ``A − L C``.

    Raises
    ------
    InputShapeError, WeightMatrixError
        Wrong shapes, or noise matrices not symmetric (semi)definite.
    UnobservableError
        (A, C) is not detectable.
    """
    Am, Gm, Cm, QNm, RNm = _observer_inputs(A, G, C, QN, RN)
    _check_detectable(Am, Cm, discrete=False)
    L, P, E = control.lqe(Am, Gm, Cm, QNm, RNm)
    return ObserverDesign(L=np.asarray(L), P=np.asarray(P), poles=np.asarray(E))


def dlqe(
    A: ArrayLike, G: ArrayLike, C: ArrayLike, QN: ArrayLike, RN: ArrayLike, dt: float
) -> ObserverDesign:
    """Discrete steady-state Kalman gains by ``control.dlqe``: predictor ``L`` and update ``M``.

    Model ``x[k+1] = A x[k] + B u[k] + G w[k]``, ``y[k] = C x[k] + v[k]``. ``M`` is the gain
    of the measurement update ``x̂[k|k] = x̂[k|k−1] + M (y[k] − C x̂[k|k−1])``; ``L = A M``.

    Parameters
    ----------
    A : array_like, shape (n, n)
        Discrete state matrix.
    G : array_like, shape (n, k)
        Process-noise input matrix.
    C : array_like, shape (p, n)
        Output matrix.
    QN : array_like, shape (k, k)
        Covariance of ``w[k]``, symmetric positive semidefinite.
    RN : array_like, shape (p, p)
        Covariance of ``v[k]``, symmetric positive definite.
    dt : float
        Sample time in s (> 0), recorded in the result.

    Returns
    -------
    ObserverDesign
        ``L``, ``M`` (both (n, p)), the a-priori covariance ``P`` and the poles of
        ``A − L C``.

    Raises
    ------
    InputShapeError, WeightMatrixError
        Wrong shapes, bad noise matrices, or ``dt`` not a positive finite time.
    UnobservableError
        (A, C) is not detectable.
    """
    Am, Gm, Cm, QNm, RNm = _observer_inputs(A, G, C, QN, RN)
    if not (math.isfinite(dt) and dt > 0):
        raise InputShapeError(f"dt must be a positive sample time in s; got {dt!r}")
    _check_detectable(Am, Cm, discrete=True)
    L, P, E = control.dlqe(Am, Gm, Cm, QNm, RNm)
    P = np.asarray(P)
    M = P @ Cm.T @ np.linalg.inv(Cm @ P @ Cm.T + RNm)
    return ObserverDesign(L=np.asarray(L), P=P, poles=np.asarray(E), M=M, dt=float(dt))
