"""Attitude from single measurements: tilt, heading, vector pairs, dual accelerometers.

Thesis 3.1.1–3.1.2 (eqs 3.1–3.10) and 5.2 (eqs 5.4–5.5), with their sign slips corrected.

- :mod:`~poise.measure.tilt` — roll and pitch from the accelerometer.
- :mod:`~poise.measure.magnetic` — the reference field from inclination/declination, and the
  measured dip angle as a disturbance check.
- :mod:`~poise.measure.heading` — tilt-compensated yaw and compass heading, and conversions.
- :mod:`~poise.measure.vector_pair` — full attitude: TRIAD (accelerometer + magnetometer),
  accelerometer alone, Wahba's problem for any weighted vector pairs.
- :mod:`~poise.measure.dual_accel` — the pendulum angle from two accelerometers.
- :mod:`~poise.measure.accel_array` — gravity from M accelerometers on a rigid body (3-D).
- :mod:`~poise.measure.alignment` — the rotation between two sensors' frames.
- :mod:`~poise.measure.geomag` — inclination/declination/strength from the IGRF (optional
  extra ``geomag``).

Every function takes one sample or a batch ((3,) or (N, 3)), works in SI units and a
:class:`poise.rotation.Frame` (ENU by default), and raises :mod:`poise.errors` exceptions on
bad input (wrong shape, NaN/Inf, zero-norm vectors, undetermined geometry) — never a silent NaN.
"""

from __future__ import annotations

from poise.measure.accel_array import *  # noqa: F403
from poise.measure.accel_array import __all__ as _arr
from poise.measure.alignment import *  # noqa: F403
from poise.measure.alignment import __all__ as _al
from poise.measure.dual_accel import *  # noqa: F403
from poise.measure.dual_accel import __all__ as _dual
from poise.measure.geomag import *  # noqa: F403
from poise.measure.geomag import __all__ as _geo
from poise.measure.heading import *  # noqa: F403
from poise.measure.heading import __all__ as _head
from poise.measure.magnetic import *  # noqa: F403
from poise.measure.magnetic import __all__ as _mag
from poise.measure.tilt import *  # noqa: F403
from poise.measure.tilt import __all__ as _tilt
from poise.measure.vector_pair import *  # noqa: F403
from poise.measure.vector_pair import __all__ as _vp

__all__ = [*_tilt, *_mag, *_head, *_vp, *_dual, *_arr, *_al, *_geo]
