r"""Runtime discrete state feedback ``u = −K (x − x_ref) − K_z z`` with optional observer.

One :meth:`StateFeedbackController.step` per period ``dt``:

1. the state estimate: the measured state itself, or, with a :class:`DiscreteObserver`
   (current-estimator form of the steady-state Kalman filter, LQG),
   ``x̂⁻ = A x̂ + B u_prev``, ``x̂ = x̂⁻ + M (y − C x̂⁻)``;
2. the output ``v = −K (x̂ − x_ref) − K_z z`` and ``u = sat(v)``;
3. the integrators ``z ← z + dt (C_int x̂ − r_int)``, frozen while the output saturates in
   the direction the integration would push (clamping anti-windup).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.control.errors import ControllerConfigError, as_matrix

__all__ = ["DiscreteObserver", "StateFeedbackController"]


@dataclass
class DiscreteObserver:
    """Current-estimator observer ``x̂⁻ = A x̂ + B u``, ``x̂ = x̂⁻ + M (y − C x̂⁻)``.

    Attributes
    ----------
    A, B, C : ndarray
        Discrete model (n, n), (n, m), (p, n).
    M : ndarray, shape (n, p)
        Measurement-update gain (e.g. :attr:`poise.control.ObserverDesign.M`).
    x_hat : ndarray, shape (n,)
        Current estimate.
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]
    M: NDArray[np.float64]
    x_hat: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        self.A = as_matrix(self.A, "A")
        n = self.A.shape[0]
        if self.A.shape != (n, n):
            raise ControllerConfigError(f"observer A must be square; got {self.A.shape}")
        self.B = as_matrix(self.B, "B", (n, None))
        self.C = as_matrix(self.C, "C", (None, n))
        self.M = as_matrix(self.M, "M", (n, self.C.shape[0]))
        self.x_hat = np.zeros(n) if self.x_hat.size == 0 else np.asarray(self.x_hat, float).copy()
        self._first = True

    def reset(self, x_hat0: ArrayLike | None = None) -> None:
        """Restart the estimate; the first :meth:`update` then skips the prediction.

        Parameters
        ----------
        x_hat0 : array_like, shape (n,), optional
            Initial estimate, in the model's state units (default zeros).
        """
        n = self.A.shape[0]
        self.x_hat = np.zeros(n) if x_hat0 is None else np.asarray(x_hat0, float).reshape(n).copy()
        self._first = True

    def update(self, y: ArrayLike, u_prev: ArrayLike) -> NDArray[np.float64]:
        """Predict with the previous input, correct with measurement ``y``.

        Parameters
        ----------
        y : array_like, shape (p,)
            Measured output, in the model's output units.
        u_prev : array_like, shape (m,)
            Input applied over the last period (ignored on the first update after a reset).

        Returns
        -------
        ndarray, shape (n,)
            The corrected estimate ``x̂`` (also kept in :attr:`x_hat`).
        """
        yv = np.asarray(y, dtype=float).reshape(self.C.shape[0])
        up = np.asarray(u_prev, dtype=float).reshape(self.B.shape[1])
        prior = self.x_hat if self._first else self.A @ self.x_hat + self.B @ up
        self._first = False
        self.x_hat = prior + self.M @ (yv - self.C @ prior)
        return self.x_hat


class StateFeedbackController:
    """Fixed-rate state feedback with saturation, optional integral action and observer.

    Parameters
    ----------
    K : array_like, shape (m, n) or (m, n + q)
        Gain for ``u = −K x``; with integral action the last ``q`` columns are ``K_z``.
    dt : float
        Period in s.
    u_min, u_max : float
        Output limits (same for every input), default ±inf.
    x_ref : array_like, shape (n,), optional
        State setpoint (default zeros).
    C_int : array_like, shape (q, n), optional
        Outputs integrated by the integral action (needs ``K`` with ``n + q`` columns).
    observer : DiscreteObserver, optional
        If given, :meth:`step` takes the measurement ``y`` instead of the full state.
    """

    def __init__(
        self,
        K: ArrayLike,
        dt: float,
        *,
        u_min: float = -math.inf,
        u_max: float = math.inf,
        x_ref: ArrayLike | None = None,
        C_int: ArrayLike | None = None,
        observer: DiscreteObserver | None = None,
    ) -> None:
        Km = as_matrix(K, "K")
        if not (math.isfinite(dt) and dt > 0):
            raise ControllerConfigError(f"dt must be a positive period in s; got {dt!r}")
        if math.isnan(u_min) or math.isnan(u_max) or not u_min < u_max:
            raise ControllerConfigError(f"need u_min < u_max; got {u_min!r}, {u_max!r}")
        self.dt, self.u_min, self.u_max = float(dt), float(u_min), float(u_max)
        if C_int is not None:
            Ci = as_matrix(C_int, "C_int")
            n = Ci.shape[1]
            q = Ci.shape[0]
            if Km.shape[1] != n + q:
                raise ControllerConfigError(
                    f"K must have n + q = {n + q} columns with integral action; got {Km.shape[1]}"
                )
            self.C_int: NDArray[np.float64] | None = Ci
        else:
            n, q = Km.shape[1], 0
            self.C_int = None
        self.n, self.q, self.m = n, q, Km.shape[0]
        self.K_x, self.K_z = Km[:, :n], Km[:, n:]
        self.x_ref = np.zeros(n) if x_ref is None else as_matrix(x_ref, "x_ref", (n, 1)).ravel()
        if observer is not None and observer.A.shape[0] != n:
            raise ControllerConfigError(f"observer has {observer.A.shape[0]} states; K has {n}")
        self.observer = observer
        self.reset()

    def reset(self, x_hat0: ArrayLike | None = None) -> None:
        """Zero the integrators and the last output; restart the observer.

        Parameters
        ----------
        x_hat0 : array_like, shape (n,), optional
            Initial observer estimate (default zeros); ignored without an observer.
        """
        self.z = np.zeros(self.q)
        self.u = np.zeros(self.m)
        if self.observer is not None:
            self.observer.reset(x_hat0)

    def step(self, measurement: ArrayLike, r_int: ArrayLike | None = None) -> float | NDArray:
        """One period: returns ``u`` (a float for one input, else shape ``(m,)``).

        Parameters
        ----------
        measurement : array_like
            The state ``x`` (n,), or the output ``y`` (p,) when an observer is attached.
        r_int : array_like, shape (q,), optional
            Setpoint of the integrated outputs (default zeros).
        """
        meas = np.asarray(measurement, dtype=float)
        if not np.all(np.isfinite(meas)):
            raise ControllerConfigError("measurement holds NaN or Inf")
        if self.observer is not None:
            x = self.observer.update(meas, self.u)
        else:
            if meas.shape != (self.n,):
                raise ControllerConfigError(f"state must have shape ({self.n},); got {meas.shape}")
            x = meas
        v = -self.K_x @ (x - self.x_ref) - self.K_z @ self.z
        u = np.clip(v, self.u_min, self.u_max)
        if self.C_int is not None:
            r = np.zeros(self.q) if r_int is None else np.asarray(r_int, float).reshape(self.q)
            dz = self.dt * (self.C_int @ x - r)
            # Clamp: skip an integrator update that drives a saturated output further out.
            du = -self.K_z @ dz
            sat_hi, sat_lo = v > self.u_max, v < self.u_min
            if not np.any((sat_hi & (du > 0)) | (sat_lo & (du < 0))):
                self.z = self.z + dz
        self.u = u
        return float(u[0]) if self.m == 1 else u.copy()
