r"""1-D complementary filter on a gyroscope rate and an accelerometer angle (thesis 3.37–3.40).

One angle :math:`\theta` (e.g. a pendulum's tilt) is estimated from the gyroscope rate
:math:`\omega_k` (rad/s) about the same axis and the angle :math:`\theta_{acc,k}` (rad) computed
from the accelerometer(s) (e.g. :func:`poise.measure.roll_pitch_from_accel` or the
dual-accelerometer angle (5.5)):

.. math::

    \theta_k = c\,(\theta_{k-1} + \Delta t_k\,\omega_k) + (1 - c)\,\theta_{acc,k}
             = \theta^-_k + (1 - c)(\theta_{acc,k} - \theta^-_k), \qquad
    c = \frac{\tau}{\tau + \Delta t} \quad (3.39,\ 3.40)

with :math:`\theta^-_k = \theta_{k-1} + \Delta t_k\,\omega_k` and :math:`\tau` the time
constant in s (:math:`\tau = c\,\Delta t / (1 - c)`; the thesis's :math:`c = 0.97` is
:math:`\tau \approx 32.3\,\Delta t`). The rate is the sample :math:`\omega_k` taken with
:math:`\theta_{acc,k}` (rectangle rule over :math:`(t_{k-1}, t_k]`, as in (5.8)); (3.39) writes
:math:`\omega_{k-1}` — shift the gyro by one sample for that variant.

Transfer functions. With :math:`\Delta t\,\Omega(z) = (1 - z^{-1})\,\Theta_{gyro}(z)`,

.. math::

    \Theta(z) = \underbrace{\frac{c\,(1 - z^{-1})}{1 - c z^{-1}}}_{H_{high}}\Theta_{gyro}(z)
              + \underbrace{\frac{1 - c}{1 - c z^{-1}}}_{H_{low}}\Theta_{acc}(z),
    \qquad H_{high} + H_{low} = 1,

the backward-Euler images (:math:`s \to (1 - z^{-1})/\Delta t`) of
:math:`G_{low}(s) = 1/(1 + \tau s)` and :math:`G_{high}(s) = \tau s/(1 + \tau s)`: the gyro
angle is high-passed, the accelerometer angle low-passed, crossover :math:`1/(2\pi\tau)` Hz.

Thesis slips corrected: (3.37) writes :math:`G_{low} = \alpha/(1 + \alpha s)` (DC gain
:math:`\alpha`, not 1, and the gain :math:`\alpha` used as a time constant): it is
:math:`1/(1 + \tau s)`; (3.38) applies :math:`G_{low}` to the gyro angle — the gyro angle gets
:math:`G_{high}` and the accelerometer angle :math:`G_{low}`, as the prose says; and the prose's
"gyroscope data has more desirable properties at low frequencies" should read *high*.

Angle wrapping: by default angles are not wrapped (a pendulum's angle is continuous and may
pass ±π); ``wrap=True`` takes the innovation :math:`\theta_{acc} - \theta^-` modulo
:math:`2\pi` into :math:`(-\pi, \pi]` and reports :math:`\theta` in :math:`(-\pi, \pi]`, which
is right for a heading-like angle that crosses ±π.

The result type and the input checks shared by the 1-D estimators are in
:mod:`poise.fusion._filter1d` (:class:`Angle1DResult` is re-exported here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._gyro_units import GYRO_PEAK_LIMIT
from poise._jit import njit
from poise.fusion._filter1d import (
    FLAG_INVALID_ACC,
    FLAG_INVALID_GYR,
    Angle1DResult,
    check_period,
    check_units,
    flag_dict,
    prepare_inputs,
    scalar_sample,
    wrap_pi,
)

__all__ = [
    "Angle1DResult",
    "Complementary1DParams",
    "Complementary1DState",
    "Complementary1D",
    "complementary_transfer_functions",
    "THESIS_GAIN",
    "GYRO_DEGREES_THRESHOLD",
]

Array = NDArray[np.float64]

#: The thesis's complementary gain c (5.2: "97 % of the measurement comes from the gyroscope").
THESIS_GAIN = 0.97
#: ``|ω|`` in rad/s above which a gyroscope is suspected to be in °/s (35 rad/s ≈ 2000 °/s, the
#: largest common MEMS full scale): :data:`poise._gyro_units.GYRO_PEAK_LIMIT`.
GYRO_DEGREES_THRESHOLD = GYRO_PEAK_LIMIT


# ---------------------------------------------------------------------------------------------
# complementary filter
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Complementary1DParams:
    """Tuning of :class:`Complementary1D`.

    Give the gain ``gain`` *or* the time constant ``tau``; with neither, the thesis's
    ``gain = 0.97`` (at the filter's nominal ``dt``) is used.

    Attributes
    ----------
    gain : float or None, default None (→ 0.97)
        Gyro weight :math:`c \\in [0, 1)` at the nominal sample period (3.39). With per-sample
        periods it is converted once to :math:`\\tau = c\\,\\Delta t/(1 - c)` and each sample
        uses :math:`c_k = \\tau/(\\tau + \\Delta t_k)`.
    tau : float or None, default None
        Time constant :math:`\\tau` in s, >= 0 (3.40); 0 follows the accelerometer only.
    wrap : bool, default False
        Take the innovation modulo 2π and report angles in (-π, π] (headings); off for a
        continuous angle such as a pendulum's.
    init_from_acc : bool, default True
        Start at the first finite accelerometer angle (before it, the gyro integrates from
        ``theta0``); False starts at ``theta0``.
    theta0 : float, default 0.0
        Initial angle in rad.
    """

    gain: float | None = None
    tau: float | None = None
    wrap: bool = False
    init_from_acc: bool = True
    theta0: float = 0.0

    def __post_init__(self) -> None:
        if self.gain is not None and self.tau is not None:
            raise ValueError("give the gain or the time constant tau, not both")
        if self.gain is not None and not (0.0 <= self.gain < 1.0):
            raise ValueError(f"gain must be in [0, 1); got {self.gain!r}")
        if self.tau is not None and not (math.isfinite(self.tau) and self.tau >= 0.0):
            raise ValueError(f"tau must be a finite time constant >= 0 s; got {self.tau!r}")
        if not math.isfinite(self.theta0):
            raise ValueError(f"theta0 must be finite; got {self.theta0!r}")

    def tau_for(self, dt: float) -> float:
        """Time constant τ in s: ``tau``, or ``c dt / (1 - c)`` from the gain (3.40).

        Parameters
        ----------
        dt : float
            Sample period in s at which ``gain`` (or the default 0.97) applies; unused when
            ``tau`` is set.

        Returns
        -------
        float
            τ in s, ≥ 0.
        """
        if self.tau is not None:
            return float(self.tau)
        c = THESIS_GAIN if self.gain is None else float(self.gain)
        return c * dt / (1.0 - c)

    def gain_for(self, dt: float) -> float:
        """Gain c = τ / (τ + dt) at sample period ``dt`` in s (3.40).

        Parameters
        ----------
        dt : float
            Sample period in s, > 0.

        Returns
        -------
        float
            c in [0, 1); equal to ``gain`` when ``gain`` is set.
        """
        tau = self.tau_for(dt)
        return tau / (tau + dt)


@dataclass
class Complementary1DState:
    """State of :class:`Complementary1D`: angle ``theta`` (rad) and whether it is initialised."""

    theta: float = 0.0
    initialized: bool = False


def complementary_transfer_functions(gain: float, dt: float) -> dict[str, tuple[Array, Array]]:
    r"""Discrete transfer functions of the complementary filter, in powers of :math:`z^{-1}`.

    Parameters
    ----------
    gain : float
        Gain :math:`c \in [0, 1)` (3.39).
    dt : float
        Sample period in s, > 0.

    Returns
    -------
    dict
        ``"high"``: :math:`H_{high}(z) = c(1 - z^{-1})/(1 - c z^{-1})` from the gyro angle;
        ``"low"``: :math:`H_{low}(z) = (1 - c)/(1 - c z^{-1})` from the accelerometer angle;
        ``"rate"``: :math:`c\,\Delta t/(1 - c z^{-1})` from the rate ω. Each is
        ``(b, a)`` for :func:`scipy.signal.lfilter` / :func:`scipy.signal.freqz`.
        :math:`H_{high} + H_{low} = 1`.
    """
    if not (0.0 <= gain < 1.0):
        raise ValueError(f"gain must be in [0, 1); got {gain!r}")
    dt = check_period(dt)
    a = np.array([1.0, -gain])
    return {
        "high": (np.array([gain, -gain]), a),
        "low": (np.array([1.0 - gain, 0.0]), a.copy()),
        "rate": (np.array([gain * dt, 0.0]), a.copy()),
    }


@njit(cache=True)
def _complementary_impl(
    omega: Array,
    theta_acc: Array,
    dt: Array,
    tau: float,
    wrap: bool,
    theta: float,
    initialized: bool,
    out: Array,
    flags: NDArray[np.uint8],
) -> tuple[float, bool]:
    """Run (3.39) in innovation form over all samples; returns the final state."""
    n = omega.shape[0]
    per_sample = dt.shape[0] > 1
    h = dt[0]
    g = h / (tau + h)  # 1 - c
    for k in range(n):
        if per_sample:
            h = dt[k]
            g = h / (tau + h)
        w = omega[k]
        z = theta_acc[k]
        f = 0
        if math.isfinite(w):
            theta += h * w
        else:
            f |= FLAG_INVALID_GYR
        if math.isfinite(z):
            if initialized:
                e = z - theta
                if wrap:
                    e = wrap_pi(e)
                theta += g * e
            else:
                theta = z
                initialized = True
        else:
            f |= FLAG_INVALID_ACC
        if wrap:
            theta = wrap_pi(theta)
        out[k] = theta
        flags[k] = f
    return theta, initialized


class Complementary1D:
    """Complementary filter on one angle (thesis 3.37–3.40).

    Parameters
    ----------
    params : Complementary1DParams, optional
        Tuning; defaults to the thesis's gain 0.97.
    dt : float, default 0.01
        Nominal sample period in s, > 0 (used when ``run``/``update`` get no ``dt``).

    Notes
    -----
    Bad input: a NaN/Inf rate holds the angle for that sample (no propagation), a NaN/Inf
    accelerometer angle skips the correction; both are flagged. A rate in °/s (a peak above
    35 rad/s, or an integrated rate that turns the angle 57× more than θ_acc changes:
    :func:`poise._gyro_units.angle_rate_unit_evidence`) or an accelerometer angle beyond 2π
    raises :class:`poise.errors.UnitsWarning`, at most once per instance. Per-sample periods
    ``dt`` handle jitter and gaps; ``dt <= 0`` is refused.
    """

    def __init__(self, params: Complementary1DParams | None = None, dt: float = 0.01) -> None:
        self.params = Complementary1DParams() if params is None else params
        if not isinstance(self.params, Complementary1DParams):
            raise TypeError(f"params must be Complementary1DParams; got {type(params).__name__}")
        self.dt = check_period(dt)
        self.tau = self.params.tau_for(self.dt)
        self._state = self._initial_state()
        self._units_checked = False

    def _initial_state(self) -> Complementary1DState:
        return Complementary1DState(self.params.theta0, not self.params.init_from_acc)

    @property
    def angle(self) -> float:
        """Current angle estimate in rad."""
        return self._state.theta

    def update(self, omega: float, theta_acc: float, dt: float | None = None) -> float:
        """Process one sample and return the new angle in rad.

        Parameters
        ----------
        omega : float
            Gyroscope rate in rad/s (NaN: hold).
        theta_acc : float
            Accelerometer angle in rad (NaN: no correction).
        dt : float, optional
            Period ending at this sample in s, > 0; default the nominal ``dt``.
        """
        w = np.array([scalar_sample(omega, "omega")])
        z = np.array([scalar_sample(theta_acc, "theta_acc")])
        return float(self.run(w, z, None if dt is None else float(dt)).angle[0])

    def run(
        self, omega: ArrayLike, theta_acc: ArrayLike, dt: ArrayLike | None = None
    ) -> Angle1DResult:
        """Filter a batch from the current state (the state advances).

        Parameters
        ----------
        omega : array_like, shape (N,)
            Gyroscope rates in rad/s (NaN/Inf allowed: flagged, angle held).
        theta_acc : array_like, shape (N,)
            Accelerometer angles in rad (NaN/Inf allowed: flagged, no correction).
        dt : float or array_like, shape (N,), optional
            Sample period, or the period ending at each sample, in s (> 0); default the
            nominal ``dt``.

        Returns
        -------
        Angle1DResult
            ``angle`` and ``flags`` (no bias or variances).
        """
        w, z, h = prepare_inputs(omega, theta_acc, dt, self.dt)
        if not self._units_checked:
            self._units_checked = check_units(w, z, h)
        out = np.empty(len(w))
        flags = np.empty(len(w), dtype=np.uint8)
        s = self._state
        theta, init = _complementary_impl(
            w, z, h, self.tau, self.params.wrap, s.theta, s.initialized, out, flags
        )
        self._state = Complementary1DState(float(theta), bool(init))
        return Angle1DResult(out, flags=flag_dict(flags))

    def get_state(self) -> Complementary1DState:
        """A copy of the state, for :meth:`set_state` on this or another instance."""
        return replace(self._state)

    def set_state(self, state: Complementary1DState) -> None:
        """Restore a state from :meth:`get_state`.

        Parameters
        ----------
        state : Complementary1DState
            The state to restore; copied, so the source stays valid.

        Raises
        ------
        TypeError
            If ``state`` is not a :class:`Complementary1DState`.
        """
        if not isinstance(state, Complementary1DState):
            raise TypeError(f"state must be Complementary1DState; got {type(state).__name__}")
        self._state = replace(state)

    def reset(self) -> None:
        """Back to the state right after construction."""
        self._state = self._initial_state()
