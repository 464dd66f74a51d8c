r"""The DC motor that drives the reaction wheel, with its drive's current, voltage and speed limits.

Armature circuit and torque (SI units, so the torque constant equals the back-EMF constant,
``K_t`` in N·m/A = ``K_e`` in V·s/rad, for an ideal motor):

.. math::

    V = R i + L \frac{di}{dt} + K_e \omega, \qquad \tau = K_t i

with ``ω`` the rotor speed *relative to the stator* (the wheel speed relative to the body).

Two drives (:class:`DriveMode`):

- ``CURRENT`` — a current-controlled drive (as on the Cubli): the input is the commanded
  current; the current loop is taken as ideal (``L`` does not matter), but the current cannot
  exceed the limit ``i_max`` nor what the supply voltage can push against the back-EMF:
  ``(−V_max − K_e ω)/R ≤ i ≤ (V_max − K_e ω)/R``.
- ``VOLTAGE`` — a PWM H-bridge (as on an Arduino): the input is the terminal voltage, clipped
  to ``±V_max``. With ``L = 0`` the current is ``(V − K_e ω)/R`` (clipped to ``±i_max`` by the
  driver); with ``L > 0`` the current is a state obeying the equation above.

In both, the drive cuts any torque that would push ``|ω|`` beyond the speed limit
``ω_max`` (torque that slows the wheel is always allowed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from poise.plants.base import ParameterError, check_nonnegative, check_positive, unit_field

__all__ = [
    "DriveMode",
    "DCMotorParams",
    "motor_current",
    "current_rate",
    "speed_limited_torque",
]


class DriveMode(Enum):
    """What the plant's input means: the commanded current (A) or the terminal voltage (V)."""

    CURRENT = "current"
    VOLTAGE = "voltage"

    @classmethod
    def parse(cls, value: str | DriveMode) -> DriveMode:
        """``DriveMode`` from a name such as ``"current"`` (for CLI edges).

        Parameters
        ----------
        value : str or DriveMode
            ``"current"`` or ``"voltage"`` (any case), or a ``DriveMode`` (returned as is).

        Returns
        -------
        DriveMode

        Raises
        ------
        ParameterError
            Any other name.
        """
        if isinstance(value, DriveMode):
            return value
        try:
            return cls(str(value).lower())
        except ValueError as exc:
            names = ", ".join(m.value for m in cls)
            raise ParameterError(f"unknown drive mode {value!r}; expected one of {names}") from exc


@dataclass(frozen=True)
class DCMotorParams:
    """DC motor and drive parameters (SI units).

    Attributes
    ----------
    torque_constant : float
        ``K_t`` in N·m/A (> 0).
    resistance : float
        Terminal resistance ``R`` in Ω (> 0).
    current_limit : float
        Drive current limit ``i_max`` in A (> 0).
    voltage_limit : float
        Supply voltage ``V_max`` in V (> 0).
    speed_limit : float
        Wheel speed limit ``ω_max`` relative to the body in rad/s (> 0).
    inductance : float
        Terminal inductance ``L`` in H (≥ 0; default 0, the current follows the voltage
        instantly). Used only by the ``VOLTAGE`` drive.
    back_emf_constant : float or None
        ``K_e`` in V·s/rad (> 0); default ``None`` means ``K_e = K_t`` (exact in SI for an
        ideal motor).
    """

    torque_constant: float = unit_field("N·m/A", doc="torque constant K_t")
    resistance: float = unit_field("Ω", doc="terminal resistance R")
    current_limit: float = unit_field("A", doc="current limit i_max")
    voltage_limit: float = unit_field("V", doc="supply voltage limit V_max")
    speed_limit: float = unit_field("rad/s", doc="wheel speed limit ω_max (relative to body)")
    inductance: float = unit_field("H", 0.0, "terminal inductance L (0: neglected)")
    back_emf_constant: float | None = unit_field("V·s/rad", None, "back-EMF K_e (None: = K_t)")

    def __post_init__(self) -> None:
        check_positive(
            self, "torque_constant", "resistance", "current_limit", "voltage_limit", "speed_limit"
        )
        check_nonnegative(self, "inductance")
        if self.back_emf_constant is not None:
            check_positive(self, "back_emf_constant")

    @property
    def k_e(self) -> float:
        """Back-EMF constant in V·s/rad (``K_t`` unless given)."""
        return self.torque_constant if self.back_emf_constant is None else self.back_emf_constant

    @property
    def stall_current(self) -> float:
        """Largest current at zero speed, ``min(i_max, V_max/R)``, in A."""
        return min(self.current_limit, self.voltage_limit / self.resistance)

    @property
    def stall_torque(self) -> float:
        """Largest torque at zero speed, ``K_t · min(i_max, V_max/R)``, in N·m."""
        return self.torque_constant * self.stall_current

    @property
    def no_load_speed(self) -> float:
        """Speed at which the back-EMF equals the supply, ``V_max/K_e``, in rad/s."""
        return self.voltage_limit / self.k_e


def _clip(v: float, lo: float, hi: float) -> float:
    return min(max(v, lo), hi)


def motor_current(params: DCMotorParams, mode: DriveMode, u: float, omega: float) -> float:
    """Armature current (A) for input ``u`` at relative speed ``omega`` (rad/s), ``L = 0``.

    Parameters
    ----------
    params : DCMotorParams
    mode : DriveMode
        ``CURRENT``: ``u`` is the commanded current in A; ``VOLTAGE``: ``u`` is the terminal
        voltage in V.
    u : float
        Input (A or V).
    omega : float
        Rotor speed relative to the stator in rad/s.

    Returns
    -------
    float
        The current the drive delivers, after the voltage and current limits.
    """
    ke, r = params.k_e, params.resistance
    if mode is DriveMode.CURRENT:
        i = _clip(
            u, (-params.voltage_limit - ke * omega) / r, (params.voltage_limit - ke * omega) / r
        )
    else:
        v = _clip(u, -params.voltage_limit, params.voltage_limit)
        i = (v - ke * omega) / r
    return _clip(i, -params.current_limit, params.current_limit)


def current_rate(params: DCMotorParams, voltage: float, current: float, omega: float) -> float:
    """``di/dt = (V − R i − K_e ω)/L`` in A/s, with the drive's current limit (``L > 0``).

    The voltage is clipped to ``±V_max``; at ``|i| ≥ i_max`` a rate that would increase
    ``|i|`` is set to zero.

    Parameters
    ----------
    params : DCMotorParams
        Motor and drive (``inductance`` must be > 0).
    voltage : float
        Commanded terminal voltage in V (clipped to ``±V_max``).
    current : float
        Armature current in A.
    omega : float
        Rotor speed relative to the stator in rad/s.

    Returns
    -------
    float
        ``di/dt`` in A/s.

    Raises
    ------
    ParameterError
        ``params.inductance`` is 0.
    """
    if params.inductance <= 0:
        raise ParameterError("current_rate needs an inductance > 0")
    v = _clip(voltage, -params.voltage_limit, params.voltage_limit)
    rate = (v - params.resistance * current - params.k_e * omega) / params.inductance
    if (current >= params.current_limit and rate > 0) or (
        current <= -params.current_limit and rate < 0
    ):
        rate = 0.0
    return rate


def speed_limited_torque(params: DCMotorParams, torque: float, omega: float) -> float:
    """Zero the torque (N·m) if it would push ``|omega|`` (rad/s) beyond the speed limit.

    Parameters
    ----------
    params : DCMotorParams
        Motor and drive (``speed_limit`` is used).
    torque : float
        Motor torque in N·m.
    omega : float
        Rotor speed relative to the stator in rad/s.

    Returns
    -------
    float
        ``torque``, or 0 when ``|omega| ≥ ω_max`` and the torque would speed the wheel up.

    Raises
    ------
    ParameterError
        ``torque`` is not finite (and not cut by the limit).
    """
    if (omega >= params.speed_limit and torque > 0) or (
        omega <= -params.speed_limit and torque < 0
    ):
        return 0.0
    if not math.isfinite(torque):
        raise ParameterError(f"torque must be finite; got {torque}")
    return torque
