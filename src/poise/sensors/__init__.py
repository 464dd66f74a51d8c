"""Sensor error models, IMU simulation and presets.

- :mod:`~poise.sensors.error_model` — one triad's errors (bias, scale, misalignment, white
  noise, bias instability, random walk, quantisation, saturation; thesis 5.1 as a special case).
- :mod:`~poise.sensors.motion` — rigid-body motion (the truth an IMU reads) and a seeded
  synthetic 3-D motion with an analytic truth.
- :mod:`~poise.sensors.imu` — an IMU sampling a rigid-body motion at a lever arm (tangential
  and centripetal terms), with a magnetic field, sample rate and timing jitter.
- :mod:`~poise.sensors.scenarios` — calibration motions (rests, turns, tumble, oscillation).
- :mod:`~poise.sensors.presets` — the thesis prototype's IMUs and an MPU-6050/9250-class IMU.
- :mod:`~poise.sensors.disturbances` — magnets (body- and Earth-fixed dipoles), field gradients,
  taps, vibration, sample-and-hold and the pendulum, for the synthetic suite.
"""

from __future__ import annotations

from poise.sensors.disturbances import *  # noqa: F403
from poise.sensors.disturbances import __all__ as _dist
from poise.sensors.error_model import *  # noqa: F403
from poise.sensors.error_model import __all__ as _em
from poise.sensors.imu import *  # noqa: F403
from poise.sensors.imu import __all__ as _imu
from poise.sensors.motion import *  # noqa: F403
from poise.sensors.motion import __all__ as _motion
from poise.sensors.presets import *  # noqa: F403
from poise.sensors.presets import __all__ as _pre
from poise.sensors.scenarios import *  # noqa: F403
from poise.sensors.scenarios import __all__ as _sc

__all__ = [*_em, *_motion, *_imu, *_pre, *_sc, *_dist]
