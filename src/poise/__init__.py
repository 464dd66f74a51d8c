"""poise — attitude measurement and control on the Earth's surface.

Subpackages follow the data path: :mod:`poise.rotation` (representations, frames, gyro
kinematics) → :mod:`poise.measure` (attitude from single measurements) → fusion, control,
plants, simulation. Conventions are stated once, in :mod:`poise.conventions`.
"""

from __future__ import annotations

__version__ = "0.1.0"
__all__ = ["__version__"]
