r"""Runtime PID (thesis 4.29) for a fixed-rate loop: one ``step`` per sample, state kept.

Control law (Åström & Hägglund's two-degree-of-freedom form):

.. math::

    u = K_p (b\,r - y) + K_i \int (r - y)\,dt + K_d \frac{d}{dt}
        \frac{c\,r - y}{1 + T_f s}

- **Derivative on measurement** with setpoint weight ``c`` (default 0, so a setpoint step
  causes no derivative kick) and a first-order filter of time constant ``T_f``.
- **Setpoint weighting** ``b`` on the proportional term (default 1).
- **Output limits** ``[u_min, u_max]`` and **anti-windup**: conditional integration
  (clamping) or back-calculation with tracking time ``T_t``.
- **Bumpless enable**: while disabled the output is a manual value and the derivative
  filter keeps tracking the measurement; on enable the integral is set so the first
  automatic output equals the last manual one.

Discretisation at period ``dt`` (what :meth:`PID.step` does, and what
:meth:`PIDParams.discrete_tf` returns for analysis):

.. math::

    P_k &= K_p (b r_k - y_k), \qquad
    D_k = \frac{T_f D_{k-1} + K_d (e^d_k - e^d_{k-1})}{T_f + dt},\ e^d = c r - y
    \ \text{(backward Euler)}, \\
    u_k &= \mathrm{sat}(P_k + I_k + D_k), \qquad
    I_{k+1} = I_k + K_i\,dt\,(r_k - y_k) + \min(1, \tfrac{dt}{T_t})(u_k - v_k)
    \ \text{(forward Euler; back-calculation)}

so that for ``b = c = 1`` and no saturation
``C(z) = K_p + K_i dt/(z − 1) + K_d (z − 1)/((T_f + dt) z − T_f)``.
Gains may be negative (a plant with a negative input gain, such as the reaction-wheel
pendulum driven by motor current, needs negative gains).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass
from enum import Enum

import control
from poise.control.errors import ControllerConfigError

__all__ = ["AntiWindup", "PIDParams", "PIDState", "PID"]


class AntiWindup(Enum):
    """How the integrator is kept from winding up while the output saturates."""

    NONE = "none"
    CLAMPING = "clamping"
    BACK_CALCULATION = "back_calculation"


@dataclass(frozen=True)
class PIDParams:
    """PID parameters. Units: ``[u]`` is the output's unit, ``[y]`` the measurement's.

    Attributes
    ----------
    kp : float
        Proportional gain in [u]/[y].
    ki : float
        Integral gain in [u]/([y]·s). Default 0.
    kd : float
        Derivative gain in [u]·s/[y]. Default 0.
    dt : float
        Sample period in s (> 0). Default 0.01 s.
    derivative_filter : float
        Time constant ``T_f`` of the derivative filter in s (≥ 0; 0 = unfiltered difference).
        Default 0.
    setpoint_weight : float
        ``b`` in [0, 1] on the proportional term. Default 1.
    derivative_setpoint_weight : float
        ``c`` in [0, 1] on the derivative term. Default 0 (derivative on measurement).
    u_min, u_max : float
        Output limits in [u]. Default ±inf.
    anti_windup : AntiWindup
        Default ``BACK_CALCULATION``.
    tracking_time : float or None
        Back-calculation time constant ``T_t`` in s (> 0). Default ``None``:
        ``√(T_i T_d)`` with ``T_i = K_p/K_i``, ``T_d = K_d/K_p`` when both exist, else
        ``T_i``, else ``dt``.
    """

    kp: float
    ki: float = 0.0
    kd: float = 0.0
    dt: float = 0.01
    derivative_filter: float = 0.0
    setpoint_weight: float = 1.0
    derivative_setpoint_weight: float = 0.0
    u_min: float = -math.inf
    u_max: float = math.inf
    anti_windup: AntiWindup = AntiWindup.BACK_CALCULATION
    tracking_time: float | None = None

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd"):
            v = getattr(self, name)
            if not (isinstance(v, numbers.Real) and math.isfinite(v)):
                raise ControllerConfigError(f"PIDParams.{name} must be a finite number; got {v!r}")
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ControllerConfigError(
                f"PIDParams.dt must be a positive period in s; got {self.dt!r}"
            )
        if not (math.isfinite(self.derivative_filter) and self.derivative_filter >= 0):
            raise ControllerConfigError(
                f"PIDParams.derivative_filter must be >= 0 s; got {self.derivative_filter!r}"
            )
        for name in ("setpoint_weight", "derivative_setpoint_weight"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v <= 1.0):
                raise ControllerConfigError(f"PIDParams.{name} must lie in [0, 1]; got {v!r}")
        if math.isnan(self.u_min) or math.isnan(self.u_max) or not self.u_min < self.u_max:
            raise ControllerConfigError(
                f"PIDParams needs u_min < u_max; got u_min={self.u_min!r}, u_max={self.u_max!r}"
            )
        if not isinstance(self.anti_windup, AntiWindup):
            raise ControllerConfigError(
                f"anti_windup must be an AntiWindup; got {self.anti_windup!r}"
            )
        if self.tracking_time is not None and not (
            math.isfinite(self.tracking_time) and self.tracking_time > 0
        ):
            raise ControllerConfigError(
                f"PIDParams.tracking_time must be > 0 s; got {self.tracking_time!r}"
            )

    @property
    def effective_tracking_time(self) -> float:
        """``T_t`` in s actually used by back-calculation (see ``tracking_time``)."""
        if self.tracking_time is not None:
            return self.tracking_time
        if self.ki != 0 and self.kp != 0:
            ti = abs(self.kp / self.ki)
            if self.kd != 0:
                return math.sqrt(ti * abs(self.kd / self.kp))
            return ti
        return self.dt

    def continuous_tf(self) -> control.TransferFunction:
        """``C(s) = K_p + K_i/s + K_d s/(T_f s + 1)`` (error feedback, ``b = c = 1``)."""
        s = control.tf("s")
        return self.kp + self.ki / s + self.kd * s / (self.derivative_filter * s + 1)

    def discrete_tf(self) -> control.TransferFunction:
        """The ``C(z)`` that :meth:`PID.step` implements when unsaturated (``b = c = 1``)."""
        tf_, dt = self.derivative_filter, self.dt
        prop = control.tf([self.kp], [1.0], dt)
        integ = control.tf([self.ki * dt], [1.0, -1.0], dt)
        deriv = control.tf([self.kd, -self.kd], [tf_ + dt, -tf_], dt)
        return prop + integ + deriv


@dataclass
class PIDState:
    """Mutable state of a :class:`PID` (can be saved with ``copy`` and restored).

    Attributes
    ----------
    integral : float
        Integral term ``I_k`` in [u].
    derivative : float
        Filtered derivative term ``D_{k−1}`` in [u].
    previous_error_d : float or None
        ``c r − y`` at the previous step in [y] (None before the first step).
    output : float
        Last output ``u`` in [u].
    enabled : bool
        Automatic (True) or manual (False) mode.
    manual_output : float
        Output in manual mode, in [u].
    bumpless_pending : bool
        Set on enable: the next step initialises the integral for a bumpless transfer.
    """

    integral: float = 0.0
    derivative: float = 0.0
    previous_error_d: float | None = None
    output: float = 0.0
    enabled: bool = True
    manual_output: float = 0.0
    bumpless_pending: bool = False


class PID:
    """Fixed-rate PID controller; call :meth:`step` once per period ``params.dt``.

    Parameters
    ----------
    params : PIDParams
    """

    def __init__(self, params: PIDParams) -> None:
        if not isinstance(params, PIDParams):
            raise ControllerConfigError(f"params must be PIDParams; got {type(params).__name__}")
        self.params = params
        self.state = PIDState()

    def reset(self, integral: float = 0.0) -> None:
        """Forget all history (keeps the enabled/manual mode); optionally preset ``I``.

        Parameters
        ----------
        integral : float, default 0
            Initial integral term ``I`` in [u] (e.g. the output needed to hold a load).
        """
        self.state = dataclasses.replace(
            PIDState(), enabled=self.state.enabled, manual_output=self.state.manual_output,
            integral=float(integral),
        )  # fmt: skip

    def disable(self, manual_output: float | None = None) -> None:
        """Switch to manual: ``step`` returns ``manual_output`` until :meth:`enable`.

        Parameters
        ----------
        manual_output : float, optional
            Output in [u] while disabled (default: the last output, so the switch is
            bumpless).
        """
        st = self.state
        st.manual_output = st.output if manual_output is None else float(manual_output)
        st.enabled = False

    def set_manual_output(self, value: float) -> None:
        """Set the output used in manual mode.

        Parameters
        ----------
        value : float
            Manual output in [u] (takes effect whether or not the PID is disabled yet).
        """
        self.state.manual_output = float(value)

    def enable(self) -> None:
        """Switch to automatic; the next output continues from the manual one (bumpless)."""
        if not self.state.enabled:
            self.state.enabled = True
            self.state.bumpless_pending = True

    def _saturate(self, v: float) -> float:
        return min(max(v, self.params.u_min), self.params.u_max)

    def step(self, setpoint: float, measurement: float, feedforward: float = 0.0) -> float:
        """One control period: returns the output ``u`` in [u] to apply until the next call.

        Parameters
        ----------
        setpoint : float
            Reference ``r`` in [y].
        measurement : float
            Measured output ``y`` in [y].
        feedforward : float, default 0
            Added to the output before saturation, in [u].
        """
        r, y, ff = float(setpoint), float(measurement), float(feedforward)
        if not (math.isfinite(r) and math.isfinite(y) and math.isfinite(ff)):
            raise ControllerConfigError(f"PID.step needs finite inputs; got r={r}, y={y}, ff={ff}")
        p, st = self.params, self.state
        e_d = p.derivative_setpoint_weight * r - y
        prev = e_d if st.previous_error_d is None else st.previous_error_d
        # The derivative filter runs in manual mode too, so it is warm on enable.
        st.derivative = (p.derivative_filter * st.derivative + p.kd * (e_d - prev)) / (
            p.derivative_filter + p.dt
        )
        st.previous_error_d = e_d
        if not st.enabled:
            st.output = self._saturate(st.manual_output)
            return st.output
        prop = p.kp * (p.setpoint_weight * r - y)
        if st.bumpless_pending:
            st.integral = st.manual_output - prop - st.derivative - ff
            st.bumpless_pending = False
        v = prop + st.integral + st.derivative + ff
        u = self._saturate(v)
        increment = p.ki * p.dt * (r - y)
        if p.anti_windup is AntiWindup.BACK_CALCULATION:
            increment += min(1.0, p.dt / p.effective_tracking_time) * (u - v)
        elif p.anti_windup is AntiWindup.CLAMPING and (
            (v > p.u_max and increment > 0) or (v < p.u_min and increment < 0)
        ):
            increment = 0.0
        st.integral += increment
        st.output = u
        return u
