"""Plants: nonlinear models with analytic linearisations (thesis 4.22, 4.30 and ch. 5).

- :mod:`~poise.plants.base` — the :class:`Plant` protocol, parameter checks, helpers;
- :mod:`~poise.plants.mass_spring_damper` — (4.1–4.2, 4.30–4.31);
- :mod:`~poise.plants.inverted_pendulum` — the simple inverted pendulum (4.22–4.28);
- :mod:`~poise.plants.motor` — DC motor and drive limits;
- :mod:`~poise.plants.reaction_wheel` — the reaction-wheel pendulum (Lagrange derivation);
- :mod:`~poise.plants.presets` — the Cubli 1-D module and the thesis prototype;
- :mod:`~poise.plants.air_bearing` — a rigid body on a spherical air bearing with reaction
  wheels (3-D); :mod:`~poise.plants.wheel_array` — wheel geometries and drive limits;
  :mod:`~poise.plants.platform_presets` — a CubeSat-class platform;
  :mod:`~poise.plants.actuators3d` — on/off cold-gas thrusters (couples, pulse-width
  modulation, fuel); :mod:`~poise.plants.magnetorquers` — dipole saturation and ``m × B``;
- :mod:`~poise.plants.integrate` — fixed-step RK4 with a sampled controller, and DOP853.
"""

from __future__ import annotations

from poise.plants.actuators3d import *  # noqa: F403
from poise.plants.actuators3d import __all__ as _act_all
from poise.plants.air_bearing import *  # noqa: F403
from poise.plants.air_bearing import __all__ as _ab_all
from poise.plants.air_bearing_params import *  # noqa: F403
from poise.plants.air_bearing_params import __all__ as _abp_all
from poise.plants.base import *  # noqa: F403
from poise.plants.base import __all__ as _base_all
from poise.plants.integrate import *  # noqa: F403
from poise.plants.integrate import __all__ as _integrate_all
from poise.plants.inverted_pendulum import *  # noqa: F403
from poise.plants.inverted_pendulum import __all__ as _ip_all
from poise.plants.magnetorquers import *  # noqa: F403
from poise.plants.magnetorquers import __all__ as _mag_all
from poise.plants.mass_spring_damper import *  # noqa: F403
from poise.plants.mass_spring_damper import __all__ as _msd_all
from poise.plants.motor import *  # noqa: F403
from poise.plants.motor import __all__ as _motor_all
from poise.plants.platform_presets import *  # noqa: F403
from poise.plants.platform_presets import __all__ as _pp_all
from poise.plants.presets import *  # noqa: F403
from poise.plants.presets import __all__ as _presets_all
from poise.plants.reaction_wheel import *  # noqa: F403
from poise.plants.reaction_wheel import __all__ as _rw_all
from poise.plants.wheel_array import *  # noqa: F403
from poise.plants.wheel_array import __all__ as _wa_all

__all__ = [
    *_ab_all,
    *_abp_all,
    *_act_all,
    *_mag_all,
    *_pp_all,
    *_wa_all,
    *_base_all,
    *_integrate_all,
    *_ip_all,
    *_msd_all,
    *_motor_all,
    *_presets_all,
    *_rw_all,
]
