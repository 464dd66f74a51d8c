r"""Air-bearing platform presets with documented values.

:func:`cubesat_platform` is a CubeSat-class test bed of a few kilograms on a hemispherical air
bearing, the kind a university lab builds (the thesis's Fig. 2 shows one). The values are chosen
to be typical of that class, not copied from one build; each is documented here so a user can
swap in their own:

- floating mass ``M = 6.0 kg``: a 3U-size payload frame, battery, electronics, wheels and the
  bearing's upper hemisphere;
- inertia about the bearing's centre, body frame (kg·m²)::

      [[0.090, 0.0012, -0.0008],
       [0.0012, 0.110, 0.0015],
       [-0.0008, 0.0015, 0.140]]

  (a frame of about 0.30 × 0.30 × 0.20 m; small products of inertia because no real build is
  perfectly aligned; principal moments 0.0899, 0.1098, 0.1403);
- centre of mass 20 µm below the bearing's centre and 0.5 µm / −0.3 µm off in x / y: what a
  balance with trim masses leaves (``poise calibrate platform`` and
  :func:`poise.calibrate.balance_masses` get a platform there; a manual balance by eye leaves
  about 5 µm, whose level gravity torque, ``M g · 5.8 µm ≈ 3.4e-4 N·m``, would fill the wheels
  in 40 s). The horizontal part makes a level torque of ``M g · 0.58 µm ≈ 3.4e-5 N·m``, which
  fills a wheel in about six minutes — the platform's momentum budget — and sets the
  equilibrium tilt at ``atan(0.58/20) ≈ 1.7°``. The gravity torque at 1° of tilt is
  ``M g r_z sin 1° ≈ 2e-5 N·m`` and the platform swings as a pendulum with period
  ``2π √(J/(M g r_z)) ≈ 55 s`` about x;
- reaction wheels (each): ``I_w = 2.0e-5 kg·m²`` (a 44 mm brass disc), torque limit
  ``4 mN·m``, speed limit ``6000 rpm = 628 rad/s`` (momentum capacity ``12.6 mN·m·s``),
  ``k_t = 6.7 mN·m/A``, current limit 0.6 A, winding 4 Ω, a 12 V supply, viscous friction
  ``1e-7 N·m·s/rad`` and Coulomb friction ``2e-5 N·m`` — a small brushless CubeSat wheel class;
- lab field ``(0, 20, −44) µT`` (ENU, a mid-latitude northern site);
- air-film drag ``2e-5 N·m·s/rad``.

Thrusters and magnetorquers are described with the actuator models in
:mod:`poise.plants.actuators3d`: :func:`~poise.plants.actuators3d.cubesat_magnetorquers`
(0.2 A·m² per axis) and :func:`~poise.plants.actuators3d.cubesat_thrusters` (twelve 50 mN
cold-gas thrusters in six couples at 0.15 m arms, 10 ms minimum on-time, I_sp 60 s).
"""

from __future__ import annotations

import numpy as np

from poise.plants.air_bearing import AirBearingParams, AirBearingPlatform
from poise.plants.base import ParameterError
from poise.plants.wheel_array import WheelArray, WheelSpec

__all__ = ["cubesat_wheel", "cubesat_platform_params", "cubesat_platform"]

_INERTIA = np.array(
    [
        [0.090, 0.0012, -0.0008],
        [0.0012, 0.110, 0.0015],
        [-0.0008, 0.0015, 0.140],
    ]
)


def cubesat_wheel() -> WheelSpec:
    """The preset's reaction wheel (see the module notes for the values)."""
    return WheelSpec(
        inertia=2.0e-5,
        torque_limit=4.0e-3,
        speed_limit=6000.0 * 2.0 * np.pi / 60.0,
        torque_constant=6.7e-3,
        current_limit=0.6,
        resistance=4.0,
        voltage=12.0,
        viscous=1e-7,
        coulomb=2e-5,
        coulomb_speed=0.5,
    )


def cubesat_platform_params(
    wheels: str = "orthogonal", com_offset: tuple[float, float, float] = (0.5e-6, -0.3e-6, -20e-6)
) -> AirBearingParams:
    """Parameters of the CubeSat-class air-bearing platform.

    Parameters
    ----------
    wheels : {"orthogonal", "pyramid", "3+1"}
        Wheel geometry: three on the body axes, four in a 35.26° pyramid, or three plus a skew.
    com_offset : tuple of float
        Centre of mass from the bearing's centre in m, body frame.
    """
    spec = cubesat_wheel()
    if wheels == "orthogonal":
        arr = WheelArray.orthogonal(spec)
    elif wheels == "pyramid":
        arr = WheelArray.pyramid(spec)
    elif wheels == "3+1":
        arr = WheelArray.skew_3p1(spec)
    else:
        raise ParameterError(f"wheels must be 'orthogonal', 'pyramid' or '3+1'; got {wheels!r}")
    return AirBearingParams(
        inertia=_INERTIA.copy(),
        mass=6.0,
        com_offset=np.array(com_offset, dtype=float),
        wheels=arr,
        lab_field=np.array([0.0, 20e-6, -44e-6]),
        bearing_drag=2e-5,
    )


def cubesat_platform(wheels: str = "orthogonal") -> AirBearingPlatform:
    """The CubeSat-class air-bearing platform (see :func:`cubesat_platform_params`).

    Parameters
    ----------
    wheels : {"orthogonal", "pyramid", "3+1"}
        Wheel geometry: three wheels on the body axes, four in a 35.26° pyramid about +z, or
        three on the axes plus a fourth along ``(1, 1, 1)/√3``. Default ``"orthogonal"``.

    Returns
    -------
    AirBearingPlatform
        The platform with the preset's parameters (module notes), its centre of mass at the
        default offset ``(0.5, −0.3, −20) µm`` from the bearing's centre.

    Raises
    ------
    ParameterError
        ``wheels`` is none of the three geometries.
    """
    return AirBearingPlatform(cubesat_platform_params(wheels))
