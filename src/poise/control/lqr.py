r"""LQR and pole placement (thesis 4.37–4.47), on python-control.

Sign convention: ``u = −K x`` (python-control's). The thesis's (4.8)/(4.44) write ``u = K x``
with ``K = −R⁻¹BᵀP``; the gains here are the negatives of those.

The gains come from ``control.lqr`` / ``control.dlqr`` / ``control.place`` (the observer
gains, ``lqe``/``dlqe``, are in :mod:`poise.control.observer`). What this module adds: checks
of ``Q`` and ``R`` (shape, symmetry, (semi)definiteness) and of the pair — stabilisable, and
no mode on the stability boundary hidden from ``Q`` — so the Riccati solver is only called on
problems that have a stabilising solution, with an error naming the culprit otherwise; and a
residual check of the algebraic Riccati equation (4.46) on the result.

**Thesis slips corrected.** (4.43) differentiates ``2xᵀPBu + uᵀRu`` as ``2uᵀR + xᵀPB``;
the derivative is ``2uᵀR + 2xᵀPB``, which is what makes (4.44) ``u = −R⁻¹BᵀPx`` right.
After (4.37) ``Q`` need not be positive definite: positive *semi-definite* suffices, provided
no mode on the stability boundary is hidden from it (checked here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

import control
from poise.control.errors import (
    UncontrollableError,
    UnobservableError,
    WeightMatrixError,
    as_matrix,
    describe_modes,
)
from poise.control.structure import uncontrollable_modes, unobservable_modes
from poise.errors import InputShapeError

__all__ = [
    "LQRDesign",
    "check_weights",
    "bryson_weights",
    "discretize",
    "lqr",
    "dlqr",
    "augment_integral",
    "lqr_integral",
    "place_poles",
]


@dataclass(frozen=True)
class LQRDesign:
    """A state-feedback design ``u = −K x``.

    Attributes
    ----------
    K : ndarray, shape (m, n)
        Gain (for an integral design the last columns act on the integrator states).
    S : ndarray, shape (n, n)
        Riccati solution (the cost-to-go ``xᵀ S x``); zeros for pole placement.
    poles : ndarray, shape (n,)
        Closed-loop eigenvalues of ``A − B K`` (discrete: of ``A_d − B_d K``).
    A, B : ndarray
        The model the gain was designed on (discretised and/or augmented when so).
    Q, R : ndarray
        Weights used (zeros for pole placement).
    dt : float or None
        Sample time in s of a discrete design; ``None`` when continuous.
    n_integrators : int
        Number of integrator states appended to the plant state.
    """

    K: NDArray[np.float64]
    S: NDArray[np.float64]
    poles: NDArray[np.complex128]
    A: NDArray[np.float64]
    B: NDArray[np.float64]
    Q: NDArray[np.float64]
    R: NDArray[np.float64]
    dt: float | None = None
    n_integrators: int = 0


def _symmetric_psd(M: NDArray[np.float64], name: str, definite: bool) -> NDArray[np.float64]:
    scale = max(1.0, float(np.abs(M).max()))
    asym = float(np.abs(M - M.T).max())
    if asym > 1e-10 * scale:
        raise WeightMatrixError(f"{name} must be symmetric; max |{name} − {name}ᵀ| = {asym:.3g}")
    Ms = 0.5 * (M + M.T)
    eig = np.linalg.eigvalsh(Ms)
    lo = float(eig.min())
    if definite and lo <= 1e-14 * scale:
        raise WeightMatrixError(
            f"{name} must be positive definite; its smallest eigenvalue is {lo:.6g}"
        )
    if not definite and lo < -1e-12 * scale:
        raise WeightMatrixError(
            f"{name} must be positive semidefinite; its smallest eigenvalue is {lo:.6g}"
        )
    return Ms


def check_weights(
    Q: ArrayLike, R: ArrayLike, n: int, m: int, *, q_name: str = "Q", r_name: str = "R"
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Check LQR weights: ``Q`` (n, n) symmetric PSD, ``R`` (m, m) symmetric PD.

    Scalars are accepted for 1×1 weights.

    Parameters
    ----------
    Q : array_like, shape (n, n)
        State weight (or noise covariance), symmetric positive semidefinite.
    R : array_like, shape (m, m)
        Input weight (or noise covariance), symmetric positive definite.
    n, m : int
        Expected sizes of ``Q`` and ``R``.
    q_name, r_name : str, default "Q", "R"
        Names used in the error messages (e.g. "QN", "RN" for an observer).

    Returns
    -------
    Q, R : ndarray
        The symmetrised weights, shapes (n, n) and (m, m).

    Raises
    ------
    InputShapeError
        A wrong shape.
    WeightMatrixError
        Asymmetry (beyond 1e-10 relative), ``Q`` indefinite or ``R`` not definite.
    """
    Qm = as_matrix(Q, q_name, (n, n))
    Rm = as_matrix(R, r_name, (m, m))
    return _symmetric_psd(Qm, q_name, definite=False), _symmetric_psd(Rm, r_name, definite=True)


def bryson_weights(
    x_max: ArrayLike, u_max: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Bryson's rule (4.47): ``Q = diag(1/x̃ᵢ²)``, ``R = diag(1/ũⱼ²)``.

    Parameters
    ----------
    x_max : array_like, shape (n,)
        Largest acceptable value of each state, in its unit (> 0; ``inf`` gives weight 0,
        "don't care").
    u_max : array_like, shape (m,) or float
        Largest acceptable value of each input, in its unit (finite, > 0).
    """
    x = np.atleast_1d(np.asarray(x_max, dtype=np.float64))
    u = np.atleast_1d(np.asarray(u_max, dtype=np.float64))
    if x.ndim != 1 or u.ndim != 1:
        raise InputShapeError("x_max and u_max must be 1-D")
    if np.any(np.isnan(x)) or np.any(x <= 0):
        raise WeightMatrixError(f"x_max must be > 0 (inf allowed for 'no weight'); got {x}")
    if not np.all(np.isfinite(u)) or np.any(u <= 0):
        raise WeightMatrixError(f"u_max must be finite and > 0; got {u}")
    return np.diag(1.0 / x**2), np.diag(1.0 / u**2)


def discretize(
    A: ArrayLike, B: ArrayLike, dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Zero-order-hold discretisation ``(A_d, B_d) = (e^{A dt}, ∫₀^{dt} e^{As} ds B)``.

    Computed from the exponential of the block matrix ``[[A, B], [0, 0]] dt``.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    B : array_like, shape (n, m)
        Input matrix.
    dt : float
        Sample time in s (finite, > 0).

    Returns
    -------
    A_d : ndarray, shape (n, n)
    B_d : ndarray, shape (n, m)

    Raises
    ------
    InputShapeError
        Wrong shapes, or ``dt`` not a positive finite time.
    """
    Am = as_matrix(A, "A")
    n = Am.shape[0]
    Bm = as_matrix(B, "B", (n, None))
    if not (math.isfinite(dt) and dt > 0):
        raise InputShapeError(f"dt must be a positive sample time in s; got {dt!r}")
    m = Bm.shape[1]
    blk = np.zeros((n + m, n + m))
    blk[:n, :n], blk[:n, n:] = Am, Bm
    E = scipy.linalg.expm(blk * dt)
    return E[:n, :n], E[:n, n:]


def _check_pair(
    A: NDArray[np.float64], B: NDArray[np.float64], Q: NDArray[np.float64], discrete: bool
) -> None:
    tol = 1e-9
    bad = uncontrollable_modes(A, B)
    unstable = bad[(np.abs(bad) >= 1 - tol) if discrete else (bad.real >= -tol)]
    if unstable.size:
        where = "on or outside the unit circle" if discrete else "in the closed right half-plane"
        raise UncontrollableError(
            f"(A, B) is not stabilisable: uncontrollable mode(s) {where}: "
            f"{describe_modes(unstable)}; no state feedback can move them"
        )
    # (A, Q^½) must have no unobservable mode on the stability boundary.
    w, V = np.linalg.eigh(Q)
    Qh = (V * np.sqrt(np.clip(w, 0, None))) @ V.T
    hidden = unobservable_modes(A, Qh) if np.any(w > 0) else np.linalg.eigvals(A)
    edge = hidden[
        (np.abs(np.abs(hidden) - 1) <= 1e-7) if discrete else (np.abs(hidden.real) <= 1e-7)
    ]
    if edge.size:
        raise UnobservableError(
            f"Q leaves mode(s) {describe_modes(edge)} on the stability boundary unweighted "
            "((A, Q^½) is not detectable there), so the Riccati equation has no stabilising "
            "solution; put weight on the states of that mode"
        )


def _ab(A: ArrayLike, B: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    Am = as_matrix(A, "A")
    n = Am.shape[0]
    if Am.shape != (n, n):
        raise InputShapeError(f"A must be square; got {Am.shape}")
    return Am, as_matrix(B, "B", (n, None))


def lqr(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike) -> LQRDesign:
    """Continuous-time LQR (4.38–4.46) by ``control.lqr``: minimises ∫ xᵀQx + uᵀRu dt.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    Q : array_like, shape (n, n)
        Symmetric positive semidefinite state weight.
    R : array_like, shape (m, m)
        Symmetric positive definite input weight.

    Returns
    -------
    LQRDesign
        ``K = R⁻¹BᵀS`` with ``AᵀS + SA − SBR⁻¹BᵀS + Q = 0`` (4.46); ``u = −K x``.

    Raises
    ------
    InputShapeError, WeightMatrixError, UncontrollableError, UnobservableError
    """
    Am, Bm = _ab(A, B)
    Qm, Rm = check_weights(Q, R, Am.shape[0], Bm.shape[1])
    _check_pair(Am, Bm, Qm, discrete=False)
    K, S, E = control.lqr(Am, Bm, Qm, Rm)
    K, S = np.asarray(K), np.asarray(S)
    res = Am.T @ S + S @ Am - S @ Bm @ np.linalg.solve(Rm, Bm.T @ S) + Qm
    if np.abs(res).max() > 1e-6 * max(1.0, np.abs(Qm).max(), np.abs(S).max()):
        raise RuntimeError(f"the CARE residual is {np.abs(res).max():.3g}: ill-conditioned problem")
    return LQRDesign(K=K, S=S, poles=np.asarray(E), A=Am, B=Bm, Q=Qm, R=Rm)


def dlqr(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike, dt: float) -> LQRDesign:
    """Discrete-time LQR by ``control.dlqr`` for ``x[k+1] = A x[k] + B u[k]``.

    Minimises ``Σ x[k]ᵀQx[k] + u[k]ᵀRu[k]``. Pass a model already discretised (e.g. with
    :func:`discretize`); ``dt`` (s) is recorded in the result.

    Parameters
    ----------
    A : array_like, shape (n, n)
        Discrete state matrix.
    B : array_like, shape (n, m)
        Discrete input matrix.
    Q : array_like, shape (n, n)
        Symmetric positive semidefinite state weight.
    R : array_like, shape (m, m)
        Symmetric positive definite input weight.
    dt : float
        Sample time in s (> 0).

    Returns
    -------
    LQRDesign
        ``K = (R + BᵀSB)⁻¹BᵀSA`` with ``S`` the DARE solution; ``u[k] = −K x[k]``; poles in
        the z-plane.

    Raises
    ------
    InputShapeError, WeightMatrixError, UncontrollableError, UnobservableError
    """
    Am, Bm = _ab(A, B)
    if not (math.isfinite(dt) and dt > 0):
        raise InputShapeError(f"dt must be a positive sample time in s; got {dt!r}")
    Qm, Rm = check_weights(Q, R, Am.shape[0], Bm.shape[1])
    _check_pair(Am, Bm, Qm, discrete=True)
    K, S, E = control.dlqr(Am, Bm, Qm, Rm)
    K, S = np.asarray(K), np.asarray(S)
    G = Rm + Bm.T @ S @ Bm
    res = Am.T @ S @ Am - S - Am.T @ S @ Bm @ np.linalg.solve(G, Bm.T @ S @ Am) + Qm
    if np.abs(res).max() > 1e-6 * max(1.0, np.abs(Qm).max(), np.abs(S).max()):
        raise RuntimeError(f"the DARE residual is {np.abs(res).max():.3g}: ill-conditioned problem")
    return LQRDesign(K=K, S=S, poles=np.asarray(E), A=Am, B=Bm, Q=Qm, R=Rm, dt=float(dt))


def augment_integral(
    A: ArrayLike, B: ArrayLike, C_int: ArrayLike, dt: float | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Append integrators ``ż = C_int x`` (discrete: ``z[k+1] = z[k] + dt C_int x[k]``).

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix (continuous for ``dt=None``, else already discretised).
    B : array_like, shape (n, m)
        Input matrix (likewise).
    C_int : array_like, shape (q, n)
        Outputs to integrate.
    dt : float, optional
        Sample time in s of a discrete model (default ``None``: continuous).

    Returns
    -------
    A_a : ndarray, shape (n + q, n + q)
        State matrix of ``[x, z]``.
    B_a : ndarray, shape (n + q, m)
        ``[B; 0]``.

    Raises
    ------
    InputShapeError
        Shapes that do not fit together.
    """
    Am, Bm = _ab(A, B)
    n, m = Bm.shape
    Ci = as_matrix(C_int, "C_int", (None, n))
    q = Ci.shape[0]
    if dt is None:
        Aa = np.block([[Am, np.zeros((n, q))], [Ci, np.zeros((q, q))]])
    else:
        Aa = np.block([[Am, np.zeros((n, q))], [dt * Ci, np.eye(q)]])
    return Aa, np.vstack([Bm, np.zeros((q, m))])


def lqr_integral(
    A: ArrayLike,
    B: ArrayLike,
    C_int: ArrayLike,
    Q: ArrayLike,
    R: ArrayLike,
    dt: float | None = None,
) -> LQRDesign:
    """LQR with integral action on ``C_int x`` (continuous if ``dt`` is None, else discrete).

    ``A``, ``B`` are continuous for ``dt=None`` and already discretised otherwise. ``Q`` is
    the ``(n + q, n + q)`` weight of the augmented state ``[x, z]``. The gain's last ``q``
    columns act on the integrator states: ``u = −K_x x − K_z z``.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    B : array_like, shape (n, m)
        Input matrix.
    C_int : array_like, shape (q, n)
        Outputs to integrate (and so to hold at their setpoint without steady error).
    Q : array_like, shape (n + q, n + q)
        Symmetric positive semidefinite weight of ``[x, z]``.
    R : array_like, shape (m, m)
        Symmetric positive definite input weight.
    dt : float, optional
        Sample time in s of a discrete design (default ``None``: continuous).

    Returns
    -------
    LQRDesign
        ``K`` of shape (m, n + q), ``n_integrators = q``.

    Raises
    ------
    InputShapeError, WeightMatrixError, UncontrollableError, UnobservableError
        As :func:`lqr` / :func:`dlqr` on the augmented model; :class:`UncontrollableError`
        typically when ``C_int x`` has a zero at s = 0 (z = 1).
    """
    Aa, Ba = augment_integral(A, B, C_int, dt)
    try:
        design = lqr(Aa, Ba, Q, R) if dt is None else dlqr(Aa, Ba, Q, R, dt)
    except UncontrollableError as exc:
        raise UncontrollableError(
            f"{exc}. With integral action this usually means the integrated output C_int x "
            "has a zero at s = 0 (z = 1): the plant cannot hold it at a constant non-zero "
            "value, so its integral cannot be regulated"
        ) from exc
    q = Aa.shape[0] - as_matrix(A, "A").shape[0]
    return LQRDesign(**{**design.__dict__, "n_integrators": q})


def place_poles(A: ArrayLike, B: ArrayLike, poles: ArrayLike, dt: float | None = None) -> LQRDesign:
    """Pole placement by ``control.place``: ``K`` with ``eig(A − B K) = poles``.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    B : array_like, shape (n, m)
        Input matrix.
    poles : array_like, shape (n,)
        Desired closed-loop eigenvalues, closed under complex conjugation (1/s, or z-plane
        values for a discrete model).
    dt : float, optional
        Sample time in s, recorded in the result when ``A``, ``B`` are discrete (default
        ``None``: continuous).

    Returns
    -------
    LQRDesign
        ``K`` with ``u = −K x``; ``S``, ``Q`` and ``R`` are zeros.

    Raises
    ------
    UncontrollableError
        (A, B) is not controllable.
    InputShapeError
        A wrong number of poles, or a set not closed under complex conjugation.
    """
    Am, Bm = _ab(A, B)
    n, m = Bm.shape
    p = np.atleast_1d(np.asarray(poles, dtype=complex))
    if p.shape != (n,):
        raise InputShapeError(f"poles must hold {n} values; got {p.shape}")
    if not np.allclose(np.sort_complex(p), np.sort_complex(p.conj()), atol=1e-12):
        raise InputShapeError("poles must be closed under complex conjugation")
    bad = uncontrollable_modes(Am, Bm)
    if bad.size:
        raise UncontrollableError(
            f"(A, B) is not controllable: uncontrollable mode(s) {describe_modes(bad)}"
        )
    K = np.asarray(control.place(Am, Bm, p))
    z = np.zeros
    return LQRDesign(
        K=K,
        S=z((n, n)),
        poles=np.linalg.eigvals(Am - Bm @ K),
        A=Am,
        B=Bm,
        Q=z((n, n)),
        R=z((m, m)),
        dt=dt,
    )
