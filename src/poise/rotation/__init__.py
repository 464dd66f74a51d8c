"""Rotations: quaternions, matrices, Euler angles, axis–angle, frames, gyro kinematics.

Everything is vectorised over a leading sample axis and re-exported here; the scalar kernels
for use inside numba code live in :mod:`poise.rotation.kernels`.
"""

from __future__ import annotations

from poise.rotation.axis_angle import *  # noqa: F403
from poise.rotation.axis_angle import __all__ as _aa
from poise.rotation.dcm import *  # noqa: F403
from poise.rotation.dcm import __all__ as _dcm
from poise.rotation.euler import *  # noqa: F403
from poise.rotation.euler import __all__ as _eu
from poise.rotation.frames import *  # noqa: F403
from poise.rotation.frames import __all__ as _fr
from poise.rotation.kinematics import *  # noqa: F403
from poise.rotation.kinematics import __all__ as _kin
from poise.rotation.noncommutativity import *  # noqa: F403
from poise.rotation.noncommutativity import __all__ as _nc
from poise.rotation.quaternion import *  # noqa: F403
from poise.rotation.quaternion import __all__ as _q

__all__ = [*_q, *_dcm, *_aa, *_eu, *_fr, *_kin, *_nc]
