"""Simulation: synthetic rigid-body motions, the digital twin, and the experiments run on them.

Modules:

- the seeded synthetic 3-D rigid-body motion with an analytic truth is
  :mod:`poise.sensors.motion` (re-exported here for compatibility: :class:`Motion`,
  :class:`MotionSpec`, :func:`synthetic_motion`);
- :mod:`poise.sim.closed_loop` — a generic fixed-rate loop: plant, sampled sensors,
  estimator, controller, sensing and actuation delays, events;
- :mod:`poise.sim.twin` — the digital twin of the thesis prototype
  (:class:`~poise.sim.twin.DigitalTwin`, :class:`~poise.sim.twin.TwinConfig`, and the
  :class:`~poise.sim.twin.Scenario` helpers :func:`~poise.sim.twin.recovery` and
  :func:`~poise.sim.twin.tap`);
- :mod:`poise.sim.twin_sensors` — the twin's two IMUs at their lever arms and wheel encoder;
- :mod:`poise.sim.twin_control` — the twin's estimator chain, controllers, gains and PWM;
- :mod:`poise.sim.comparison` — PID against LQR and the estimators in the loop, on the twin;
- :mod:`poise.sim.experiments` — the experiments behind ``poise demo``;
- :mod:`poise.sim.platform_twin` — the three-axis air-bearing platform's twin
  (:class:`~poise.sim.platform_twin.PlatformTwin`, :class:`~poise.sim.platform_twin.
  PlatformConfig`; plant, IMU, encoders, MEKF and controller compiled in one loop) and
  :mod:`poise.sim.platform_run` (:class:`~poise.sim.platform_run.PlatformRun`, its result).

Only the motion is imported here; import the twin from :mod:`poise.sim.twin` (importing it
here would load the whole twin, plants and control with ``import poise.sim``).
"""

from __future__ import annotations

from poise.sensors.motion import Motion, MotionSpec, synthetic_motion

__all__ = ["Motion", "MotionSpec", "synthetic_motion"]
