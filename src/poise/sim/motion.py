"""Moved: the synthetic motion is :mod:`poise.sensors.motion` (below ``sim`` in the layout).

Kept so that ``from poise.sim.motion import MotionSpec, synthetic_motion`` still works.
"""

from __future__ import annotations

from poise.sensors.motion import Motion, MotionSpec, synthetic_motion

__all__ = ["Motion", "MotionSpec", "synthetic_motion"]
