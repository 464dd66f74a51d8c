r"""General linear Kalman filter (thesis 3.28–3.36) and the Rauch–Tung–Striebel smoother.

Model, for samples :math:`k = 0 \dots N-1` starting from :math:`(x_{-1}, P_{-1}) = (x_0, P_0)`
of :class:`LinearKalmanParams`:

.. math::

    x_k = A_k x_{k-1} + B_k u_k + w_k,\ w_k \sim \mathcal N(0, Q_k) \quad (3.28), \qquad
    z_k = H_k x_k + v_k,\ v_k \sim \mathcal N(0, R_k) \quad (3.31)

Each step predicts, :math:`x^-_k = A_k x_{k-1} + B_k u_k` (3.32),
:math:`P^-_k = A_k P_{k-1} A_k^T + Q_k` (3.33), then corrects with
:math:`S_k = H_k P^-_k H_k^T + R_k`, :math:`K_k = P^-_k H_k^T S_k^{-1}` (3.35),
:math:`x_k = x^-_k + K_k (z_k - H_k x^-_k)` (3.34) and the Joseph form

.. math::

    P_k = (I - K_k H_k) P^-_k (I - K_k H_k)^T + K_k R_k K_k^T,

equal to (3.36) :math:`(I - K_k H_k) P^-_k` in exact arithmetic but symmetric and positive
semi-definite in floating point for any gain. The input :math:`u_k` is the one applied over
:math:`(t_{k-1}, t_k]` (the thesis's (3.32) indexes it :math:`u_{k-1}`: pass it shifted for
that convention). (3.35) writes a matrix "fraction"; it is :math:`S_k^{-1}` on the right,
computed here by a Cholesky solve, never an explicit inverse.

Missing measurements: NaN/Inf components of :math:`z_k` are left out of that correction
(the rows of :math:`H_k`, rows and columns of :math:`R_k` dropped); an all-NaN :math:`z_k`
skips it (:math:`x_k = x^-_k`, :math:`P_k = P^-_k`). Flags ``"missing"`` (any component) and
``"skipped"`` (no correction) report them.

Matrices are time-invariant (from the params) or, in :meth:`LinearKalmanFilter.run`, given
per step as stacks of shape ``(N, …)``.

The RTS smoother (:func:`rts_smooth`) runs backwards over a filtered batch:
:math:`C_k = P_k A_{k+1}^T (P^-_{k+1})^{-1}`,
:math:`x^s_k = x_k + C_k (x^s_{k+1} - x^-_{k+1})`,
:math:`P^s_k = P_k + C_k (P^s_{k+1} - P^-_{k+1}) C_k^T`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.errors import DegenerateInputError, InputShapeError, NonFiniteInputError
from poise.fusion._linear_kalman_kernels import _MISSING, _SKIPPED, _lkf_impl, _rts_impl

__all__ = [
    "LinearKalmanParams",
    "LinearKalmanState",
    "LinearKalmanResult",
    "SmoothResult",
    "LinearKalmanFilter",
    "rts_smooth",
]

Array = NDArray[np.float64]


def _matrix(m: ArrayLike, name: str, shape: tuple[int, int]) -> Array:
    arr = np.asarray(m, dtype=np.float64)
    if arr.shape != shape:
        raise InputShapeError(f"{name} must have shape {shape}; got {arr.shape}")
    if not np.isfinite(arr).all():
        raise NonFiniteInputError(f"{name} holds NaN or Inf")
    return np.ascontiguousarray(arr)


def _stack(m: ArrayLike, name: str, shape: tuple[int, int], n: int) -> Array:
    """``m`` as a (1, r, c) or (N, r, c) stack (time-invariant or per step)."""
    arr = np.asarray(m, dtype=np.float64)
    if arr.shape == shape:
        arr = arr.reshape((1, *shape))
    elif arr.shape != (n, *shape) and arr.shape != (1, *shape):
        raise InputShapeError(
            f"{name} must have shape {shape} or ({n}, {shape[0]}, {shape[1]}) (one per step); "
            f"got {arr.shape}"
        )
    if not np.isfinite(arr).all():
        raise NonFiniteInputError(f"{name} holds NaN or Inf")
    return np.ascontiguousarray(arr)


@dataclass(frozen=True)
class LinearKalmanParams:
    """Model of :class:`LinearKalmanFilter` (any consistent units).

    Attributes
    ----------
    A : array_like, shape (n, n)
        State transition (3.28).
    H : array_like, shape (p, n)
        Measurement matrix (3.31).
    Q : array_like, shape (n, n)
        Process noise covariance per step (3.29).
    R : array_like, shape (p, p)
        Measurement noise covariance.
    B : array_like, shape (n, m), optional
        Input matrix; None for no input.
    x0 : array_like, shape (n,), optional
        Initial state (before the first sample); default zeros.
    P0 : array_like, shape (n, n), optional
        Initial covariance; default the identity.
    """

    A: Array
    H: Array
    Q: Array
    R: Array
    B: Array | None = None
    x0: Array | None = None
    P0: Array | None = None

    def __post_init__(self) -> None:
        a = np.asarray(self.A, dtype=np.float64)
        if a.ndim != 2 or a.shape[0] != a.shape[1]:
            raise InputShapeError(f"A must be square (n, n); got {a.shape}")
        n = a.shape[0]
        h = np.asarray(self.H, dtype=np.float64)
        if h.ndim != 2 or h.shape[1] != n:
            raise InputShapeError(f"H must have shape (p, {n}); got {h.shape}")
        p = h.shape[0]
        s = object.__setattr__
        s(self, "A", _matrix(a, "A", (n, n)))
        s(self, "H", _matrix(h, "H", (p, n)))
        s(self, "Q", _matrix(self.Q, "Q", (n, n)))
        s(self, "R", _matrix(self.R, "R", (p, p)))
        if self.B is not None:
            b = np.asarray(self.B, dtype=np.float64)
            if b.ndim == 1:
                b = b.reshape(n, 1) if b.shape == (n,) else b
            if b.ndim != 2 or b.shape[0] != n:
                raise InputShapeError(f"B must have shape ({n}, m); got {b.shape}")
            s(self, "B", _matrix(b, "B", b.shape))
        x0 = np.zeros(n) if self.x0 is None else self.x0
        s(self, "x0", np.asarray(x0, dtype=np.float64).reshape(-1).copy())
        if self.x0.shape != (n,) or not np.isfinite(self.x0).all():
            raise InputShapeError(f"x0 must be a finite array of shape ({n},)")
        s(self, "P0", _matrix(np.eye(n) if self.P0 is None else self.P0, "P0", (n, n)))

    @property
    def n(self) -> int:
        """State dimension."""
        return self.A.shape[0]

    @property
    def p(self) -> int:
        """Measurement dimension."""
        return self.H.shape[0]

    @property
    def m(self) -> int:
        """Input dimension (0 without ``B``)."""
        return 0 if self.B is None else self.B.shape[1]


@dataclass
class LinearKalmanState:
    """State of :class:`LinearKalmanFilter`: mean ``x`` (n,) and covariance ``P`` (n, n)."""

    x: Array
    P: Array

    def copy(self) -> LinearKalmanState:
        return LinearKalmanState(self.x.copy(), self.P.copy())


@dataclass
class LinearKalmanResult:
    """Output of :meth:`LinearKalmanFilter.run`.

    Attributes
    ----------
    x, P : ndarray, shape (N, n) and (N, n, n)
        Posterior (filtered) mean and covariance after each sample.
    x_prior, P_prior : ndarray, shape (N, n) and (N, n, n)
        Predicted mean and covariance before each correction.
    innovation : ndarray, shape (N, p)
        :math:`z_k - H_k x^-_k`; NaN for components left out.
    flags : dict of str to ndarray of bool, shape (N,)
        ``"missing"`` (some component of z NaN/Inf), ``"skipped"`` (no correction).
    A : ndarray, shape (1, n, n) or (N, n, n)
        Transitions used (for :func:`rts_smooth`).
    """

    x: Array
    P: Array
    x_prior: Array
    P_prior: Array
    innovation: Array
    flags: dict[str, NDArray[np.bool_]] = field(default_factory=dict)
    A: Array | None = None


@dataclass
class SmoothResult:
    """Output of :func:`rts_smooth`: smoothed mean ``x`` (N, n) and covariance ``P`` (N, n, n)."""

    x: Array
    P: Array


# ---------------------------------------------------------------------------------------------
# class
# ---------------------------------------------------------------------------------------------
class LinearKalmanFilter:
    """Linear Kalman filter with Joseph-form update and missing-measurement handling.

    Parameters
    ----------
    params : LinearKalmanParams
        The model (A, H, Q, R, optional B) and the initial mean and covariance.
    """

    def __init__(self, params: LinearKalmanParams) -> None:
        if not isinstance(params, LinearKalmanParams):
            raise TypeError(f"params must be LinearKalmanParams; got {type(params).__name__}")
        self.params = params
        self._state = self._initial_state()

    def _initial_state(self) -> LinearKalmanState:
        return LinearKalmanState(self.params.x0.copy(), self.params.P0.copy())

    @property
    def x(self) -> Array:
        """Current mean, shape (n,) (a copy)."""
        return self._state.x.copy()

    @property
    def P(self) -> Array:
        """Current covariance, shape (n, n) (a copy)."""
        return self._state.P.copy()

    def update(
        self,
        z: ArrayLike,
        u: ArrayLike | None = None,
        *,
        A: ArrayLike | None = None,
        B: ArrayLike | None = None,
        H: ArrayLike | None = None,
        Q: ArrayLike | None = None,
        R: ArrayLike | None = None,
    ) -> Array:
        """One predict + correct step; returns the posterior mean (n,).

        Parameters
        ----------
        z : array_like, shape (p,)
            Measurement (NaN components are left out; all NaN skips the correction).
        u : array_like, shape (m,), optional
            Input over this step (needs ``B``).
        A, B, H, Q, R : array_like, optional
            Matrices for this step only (default the params').
        """
        zz = np.asarray(z, dtype=np.float64).reshape(1, -1)
        uu = None if u is None else np.asarray(u, dtype=np.float64).reshape(1, -1)
        self.run(zz, uu, A=A, B=B, H=H, Q=Q, R=R)
        return self.x

    def predict(self, u: ArrayLike | None = None, **matrices: ArrayLike | None) -> Array:
        """Prediction only (3.32–3.33); returns the prior mean (n,).

        Parameters
        ----------
        u : array_like, shape (m,), optional
            Input over this step (needs ``B``); default zero.
        **matrices : array_like, optional
            ``A`` (n, n), ``B`` (n, m) and ``Q`` (n, n) for this step only (default, or None:
            the params'). No other key is accepted.

        Returns
        -------
        ndarray, shape (n,)
            The prior mean :math:`x^-_k`; the state advances to :math:`(x^-_k, P^-_k)`.

        Raises
        ------
        TypeError
            If ``matrices`` holds a key other than ``A``, ``B``, ``Q``.
        """
        unknown = set(matrices) - {"A", "B", "Q"}
        if unknown:
            raise TypeError(
                f"predict() got unexpected matrices {sorted(unknown)}; it takes A, B, Q"
            )
        return self.update(np.full(self.params.p, np.nan), u, **matrices)

    def correct(
        self, z: ArrayLike, *, H: ArrayLike | None = None, R: ArrayLike | None = None
    ) -> Array:
        """Correction only (3.34–3.36) with measurement ``z`` (p,); returns the mean (n,).

        Parameters
        ----------
        z : array_like, shape (p,)
            Measurement; NaN/Inf components are left out, an all-NaN ``z`` changes nothing.
        H : array_like, shape (p, n), optional
            Measurement matrix for this step only; default the params'.
        R : array_like, shape (p, p), optional
            Measurement noise covariance for this step only; default the params'.

        Returns
        -------
        ndarray, shape (n,)
            The posterior mean.

        Raises
        ------
        DegenerateInputError
            If the innovation covariance is not positive definite (state unchanged).
        """
        n = self.params.n
        B = None if self.params.B is None else np.zeros_like(self.params.B)
        return self.update(z, None, A=np.eye(n), B=B, H=H, Q=np.zeros((n, n)), R=R)

    def run(
        self,
        z: ArrayLike,
        u: ArrayLike | None = None,
        *,
        A: ArrayLike | None = None,
        B: ArrayLike | None = None,
        H: ArrayLike | None = None,
        Q: ArrayLike | None = None,
        R: ArrayLike | None = None,
    ) -> LinearKalmanResult:
        """Filter a batch from the current state (the state advances).

        Parameters
        ----------
        z : array_like, shape (N, p), or (N,) when p = 1
            Measurements; NaN/Inf components are missing.
        u : array_like, shape (N, m), or (N,) when m = 1, optional
            Inputs (needs ``B``); default zero.
        A, B, H, Q, R : array_like, optional
            Time-invariant ``(r, c)`` or per-step ``(N, r, c)`` matrices replacing the
            params' for this batch.

        Returns
        -------
        LinearKalmanResult

        Raises
        ------
        DegenerateInputError
            If an innovation covariance is not positive definite (the state is then left
            unchanged).
        """
        prm = self.params
        n, p = prm.n, prm.p
        zz = np.asarray(z, dtype=np.float64)
        if zz.ndim == 1 and p == 1:
            zz = zz.reshape(-1, 1)
        if zz.ndim != 2 or zz.shape[1] != p:
            raise InputShapeError(f"z must have shape (N, {p}); got {zz.shape}")
        N = zz.shape[0]
        Bm = prm.B if B is None else np.asarray(B, dtype=np.float64)
        if Bm is not None and Bm.shape == (n,):
            Bm = Bm.reshape(n, 1)
        if Bm is not None and Bm.ndim not in (2, 3):
            raise InputShapeError(f"B must have shape ({n}, m) or (N, {n}, m); got {Bm.shape}")
        m = 0 if Bm is None else Bm.shape[-1]
        As = _stack(prm.A if A is None else A, "A", (n, n), N)
        Bs = np.zeros((1, n, 0)) if Bm is None else _stack(Bm, "B", (n, m), N)
        Hs = _stack(prm.H if H is None else H, "H", (p, n), N)
        Qs = _stack(prm.Q if Q is None else Q, "Q", (n, n), N)
        Rs = _stack(prm.R if R is None else R, "R", (p, p), N)
        if u is None:
            uu = np.zeros((N, m))
        else:
            if m == 0:
                raise InputShapeError("u given but the model has no input matrix B")
            uu = np.asarray(u, dtype=np.float64)
            if uu.ndim == 1 and m == 1:
                uu = uu.reshape(-1, 1)
            if uu.shape != (N, m):
                raise InputShapeError(f"u must have shape ({N}, {m}); got {uu.shape}")
            if not np.isfinite(uu).all():
                raise NonFiniteInputError("u holds NaN or Inf")
        x = self._state.x.copy()
        P = self._state.P.copy()
        xs, xp = np.empty((N, n)), np.empty((N, n))
        Ps, Pp = np.empty((N, n, n)), np.empty((N, n, n))
        innov = np.empty((N, p))
        flags = np.empty(N, dtype=np.uint8)
        bad = _lkf_impl(
            np.ascontiguousarray(zz), np.ascontiguousarray(uu), As, Bs, Hs, Qs, Rs,
            x, P, xs, Ps, xp, Pp, innov, flags,
        )  # fmt: skip
        if bad >= 0:
            raise DegenerateInputError(
                f"innovation covariance H P- H^T + R is not positive definite at sample {bad}; "
                f"check R (must be positive definite) and P0/Q"
            )
        self._state = LinearKalmanState(x, P)
        return LinearKalmanResult(
            xs,
            Ps,
            xp,
            Pp,
            innov,
            {"missing": (flags & _MISSING) != 0, "skipped": (flags & _SKIPPED) != 0},
            As,
        )

    def smooth(self, result: LinearKalmanResult) -> SmoothResult:
        """RTS smoothing of a batch from :meth:`run` (see :func:`rts_smooth`).

        Parameters
        ----------
        result : LinearKalmanResult
            One batch from :meth:`run`; smoothed with the transitions it used.

        Returns
        -------
        SmoothResult
        """
        return rts_smooth(result)

    def get_state(self) -> LinearKalmanState:
        """A copy of the state, for :meth:`set_state` on this or another instance."""
        return self._state.copy()

    def set_state(self, state: LinearKalmanState) -> None:
        """Restore a state from :meth:`get_state`.

        Parameters
        ----------
        state : LinearKalmanState
            The state to restore, with ``x`` of shape (n,) and ``P`` of shape (n, n); copied,
            so the source stays valid.

        Raises
        ------
        TypeError
            If ``state`` is not a :class:`LinearKalmanState`.
        InputShapeError
            If its ``x`` or ``P`` does not match this filter's state dimension ``n``.
        """
        if not isinstance(state, LinearKalmanState):
            raise TypeError(f"state must be LinearKalmanState; got {type(state).__name__}")
        n = self.params.n
        if state.x.shape != (n,) or state.P.shape != (n, n):
            raise InputShapeError(f"state must hold x ({n},) and P ({n}, {n})")
        self._state = state.copy()

    def reset(self) -> None:
        """Back to ``x0``, ``P0``."""
        self._state = self._initial_state()


def rts_smooth(result: LinearKalmanResult, A: ArrayLike | None = None) -> SmoothResult:
    """Rauch–Tung–Striebel smoother over a filtered batch.

    Parameters
    ----------
    result : LinearKalmanResult
        From :meth:`LinearKalmanFilter.run` (one batch; filtered and predicted moments).
    A : array_like, shape (n, n) or (N, n, n), optional
        Transitions, ``A[k]`` mapping sample k-1 to k; default ``result.A``.

    Returns
    -------
    SmoothResult
        Smoothed means (N, n) and covariances (N, n, n); the last sample equals the filter's.

    Raises
    ------
    DegenerateInputError
        If a predicted covariance is not positive definite (e.g. Q = 0 with singular P).
    """
    N, n = result.x.shape
    As = _stack(result.A if A is None else A, "A", (n, n), N)
    xs = np.empty_like(result.x)
    Ps = np.empty_like(result.P)
    bad = _rts_impl(
        np.ascontiguousarray(result.x),
        np.ascontiguousarray(result.P),
        np.ascontiguousarray(result.x_prior),
        np.ascontiguousarray(result.P_prior),
        As,
        xs,
        Ps,
    )
    if bad >= 0:
        raise DegenerateInputError(
            f"predicted covariance P-[{bad}] is not positive definite; the RTS gain needs its "
            f"inverse (use Q > 0)"
        )
    return SmoothResult(xs, Ps)
