"""Named reaction-wheel pendulum presets: the Cubli 1-D module and the thesis prototype.

``"cubli"`` — the 1-D Cubli module of Gajamohan, Merz, Thommen and D'Andrea, *The Cubli: a
cube that can jump up and balance* (IROS 2012; thesis ref. [18]). Masses, inertias,
distances, friction coefficients, torque constant, current limit and speed limit are the
public values of that module. The paper does not give the supply voltage or the winding
resistance; ``V_max = 24 V`` and ``R = 1 Ω`` are **assumptions** chosen so that neither binds
before the current and speed limits do (no-load speed 956 rad/s > 548.7 rad/s).

``"thesis"`` — the prototype of the thesis (ch. 5): a 3D-printed face on a ball bearing, a
motor-driven reaction wheel in a central hole, two IMUs on brackets at ``d1`` and ``d2`` from
the pivot with ``μ = d1/d2 = 4.17`` (5.5), an Arduino UNO driving the motor through a PWM
H-bridge. The thesis gives no masses, inertias or motor data: **every value except μ is an
assumption** for a build of that size, listed in :attr:`PlantPreset.assumptions`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from poise.plants.base import ParameterError
from poise.plants.motor import DCMotorParams, DriveMode
from poise.plants.reaction_wheel import ReactionWheelParams, ReactionWheelPendulum

__all__ = [
    "PlantPreset",
    "cubli_module",
    "thesis_prototype",
    "PRESET_NAMES",
    "get_preset",
    "make_plant",
]


@dataclass(frozen=True)
class PlantPreset:
    """A named plant with its provenance.

    Attributes
    ----------
    name : str
        Short name (``"cubli"``, ``"thesis"``).
    description : str
        One line.
    params : ReactionWheelParams
        The plant's parameters.
    fall_angle : float
        Tilt in rad at which the body is considered fallen (it rests on the ground or
        passes the horizontal); the upper end of capture-region searches.
    sample_time : float
        Suggested controller period in s.
    source : str
        Where the values come from.
    assumptions : tuple of str
        Values that are assumed rather than published.
    imu_distances : tuple of float or None
        ``(d1, d2)`` in m: pivot-to-IMU distances of the dual-accelerometer layout (5.4–5.5).
    """

    name: str
    description: str
    params: ReactionWheelParams
    fall_angle: float
    sample_time: float
    source: str
    assumptions: tuple[str, ...] = ()
    imu_distances: tuple[float, float] | None = None

    def plant(self) -> ReactionWheelPendulum:
        """A fresh :class:`ReactionWheelPendulum` with these parameters."""
        return ReactionWheelPendulum(self.params)


def cubli_module() -> PlantPreset:
    """The Cubli 1-D module (public values; supply voltage and resistance assumed)."""
    motor = DCMotorParams(
        torque_constant=25.1e-3,
        resistance=1.0,
        current_limit=5.0,
        voltage_limit=24.0,
        speed_limit=548.7,
    )
    params = ReactionWheelParams(
        body_mass=0.419,
        body_inertia=3.34e-3,
        body_com_distance=0.075,
        wheel_mass=0.204,
        wheel_inertia=0.57e-3,
        wheel_distance=0.085,
        motor=motor,
        drive=DriveMode.CURRENT,
        pivot_viscous=1.02e-3,
        wheel_viscous=0.05e-3,
    )
    return PlantPreset(
        name="cubli",
        description="Cubli 1-D module (Gajamohan et al., IROS 2012), current drive",
        params=params,
        fall_angle=math.pi / 4,  # a square face on its corner rests on a side at 45°
        sample_time=0.005,
        source=(
            "public values of the Cubli 1-D module: m_b 0.419 kg, I_b 3.34e-3 kg·m² about the "
            "pivot, l_b 0.075 m, m_w 0.204 kg, I_w 0.57e-3 kg·m², l_w 0.085 m, C_b 1.02e-3 and "
            "C_w 0.05e-3 kg·m²/s, K_m 25.1 mN·m/A, 5 A, 548.7 rad/s"
        ),
        assumptions=(
            "supply voltage V_max = 24 V (not published)",
            "winding resistance R = 1 Ω (not published)",
            "no Coulomb friction (the paper models viscous friction only)",
            "falls (rests on a side) at 45°",
            "controller period 5 ms",
        ),
    )


def thesis_prototype() -> PlantPreset:
    """The thesis prototype (ch. 5); all values but μ = d1/d2 = 4.17 are assumptions."""
    motor = DCMotorParams(
        torque_constant=15e-3,
        resistance=3.0,
        current_limit=2.0,
        voltage_limit=12.0,
        speed_limit=750.0,
    )
    params = ReactionWheelParams(
        body_mass=0.30,
        body_inertia=2.2e-3,
        body_com_distance=0.070,
        wheel_mass=0.10,
        wheel_inertia=0.20e-3,
        wheel_distance=0.075,
        motor=motor,
        drive=DriveMode.VOLTAGE,
        pivot_viscous=0.2e-3,
        wheel_viscous=0.02e-3,
        pivot_coulomb=1.0e-3,
        wheel_coulomb=2.0e-3,
    )
    d2 = 0.030
    return PlantPreset(
        name="thesis",
        description="thesis prototype (ch. 5): printed face on a bearing, Arduino + H-bridge",
        params=params,
        fall_angle=math.pi / 2,
        sample_time=0.01,
        source="thesis ch. 5 (layout, μ = d1/d2 = 4.17); all other values assumed",
        assumptions=(
            "body (printed face, brackets, 2 IMUs, motor stator): 0.30 kg, l_b 0.070 m, "
            "I_b 2.2e-3 kg·m² about the pivot",
            "wheel with rotor: 0.10 kg, I_w 0.20e-3 kg·m², axis at 0.075 m (central hole)",
            "12 V brushed motor: K_t = K_e = 15 mN·m/A, R = 3 Ω, L neglected, 750 rad/s limit",
            "H-bridge: voltage drive, 12 V supply, 2 A current limit",
            "friction: pivot 0.2e-3 N·m·s + 1.0e-3 N·m Coulomb, wheel 0.02e-3 N·m·s + 2.0e-3 N·m",
            "IMUs at d1 = 0.1251 m and d2 = 0.030 m (only the ratio 4.17 is in the thesis)",
            "falls when it passes the horizontal (90°)",
            "controller period 10 ms (Arduino UNO loop)",
        ),
        imu_distances=(4.17 * d2, d2),
    )


_FACTORIES = {"cubli": cubli_module, "thesis": thesis_prototype}

#: Names accepted by :func:`get_preset`.
PRESET_NAMES: tuple[str, ...] = tuple(_FACTORIES)


def get_preset(name: str) -> PlantPreset:
    """The preset called ``name``.

    Parameters
    ----------
    name : {"cubli", "thesis"}
        Preset name (case-insensitive), one of :data:`PRESET_NAMES`.

    Returns
    -------
    PlantPreset
        A fresh preset (parameters, sample time, fall angle, sources and assumptions).

    Raises
    ------
    ParameterError
        An unknown name.
    """
    key = str(name).lower()
    if key not in _FACTORIES:
        raise ParameterError(f"unknown plant preset {name!r}; expected one of {PRESET_NAMES}")
    return _FACTORIES[key]()


def make_plant(name: str) -> ReactionWheelPendulum:
    """A :class:`ReactionWheelPendulum` for the preset called ``name``.

    Parameters
    ----------
    name : {"cubli", "thesis"}
        Preset name (case-insensitive), see :func:`get_preset`.

    Returns
    -------
    ReactionWheelPendulum

    Raises
    ------
    ParameterError
        An unknown name.
    """
    return get_preset(name).plant()
