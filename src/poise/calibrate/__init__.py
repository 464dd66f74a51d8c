"""Calibration and noise characterisation (thesis 5.1–5.2, and beyond).

- :mod:`~poise.calibrate.static` — static-segment detection.
- :mod:`~poise.calibrate.gyro` — gyro bias/noise at rest, scale from known turns.
- :mod:`~poise.calibrate.minmax` — accelerometer min/max (six-position), Tables 1–2.
- :mod:`~poise.calibrate.ellipsoid` — accelerometer and magnetometer ellipsoid fits.
- :mod:`~poise.calibrate.noise` — variance, histogram, Gaussian fit.
- :mod:`~poise.calibrate.allan` — overlapping Allan deviation and its noise terms.
- :mod:`~poise.calibrate.sharpness` — noise against motion sharpness (5.2–5.3).
- :mod:`~poise.calibrate.alignment` — two IMUs' frames from gravity or from motion.
- :mod:`~poise.calibrate.calibfile` — the versioned JSON calibration file.
- :mod:`~poise.calibrate.mass_properties` — an air-bearing platform's inertia tensor and
  centre-of-mass offset from a motion, with confidence intervals, and the balancing moves.
- :mod:`~poise.calibrate.figures` — PNG figures (imported on demand, not here).
"""

from __future__ import annotations

from poise.calibrate.alignment import *  # noqa: F403
from poise.calibrate.alignment import __all__ as _al
from poise.calibrate.allan import *  # noqa: F403
from poise.calibrate.allan import __all__ as _allan
from poise.calibrate.calibfile import *  # noqa: F403
from poise.calibrate.calibfile import __all__ as _cf
from poise.calibrate.ellipsoid import *  # noqa: F403
from poise.calibrate.ellipsoid import __all__ as _ell
from poise.calibrate.gyro import *  # noqa: F403
from poise.calibrate.gyro import __all__ as _gyro
from poise.calibrate.mass_properties import *  # noqa: F403
from poise.calibrate.mass_properties import __all__ as _mp
from poise.calibrate.minmax import *  # noqa: F403
from poise.calibrate.minmax import __all__ as _mm
from poise.calibrate.noise import *  # noqa: F403
from poise.calibrate.noise import __all__ as _noise
from poise.calibrate.sharpness import *  # noqa: F403
from poise.calibrate.sharpness import __all__ as _sh
from poise.calibrate.static import *  # noqa: F403
from poise.calibrate.static import __all__ as _st

__all__ = [*_st, *_gyro, *_mm, *_ell, *_noise, *_allan, *_sh, *_al, *_cf, *_mp]
