"""Simulation: synthetic rigid-body motions and the experiments run on them."""

from __future__ import annotations

from poise.sim.motion import Motion, MotionSpec, synthetic_motion

__all__ = ["Motion", "MotionSpec", "synthetic_motion"]
