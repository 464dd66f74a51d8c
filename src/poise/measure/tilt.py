r"""Roll and pitch from one accelerometer sample (thesis 3.1.1, eqs 3.1–3.5).

Roll :math:`\phi` and pitch :math:`\theta` are the last two Z-Y-X Euler angles of the
body → Earth orientation, :math:`R = R_z(\psi) R_y(\theta) R_x(\phi)`, in the chosen Earth frame.
At rest an accelerometer measures specific force, :math:`f_B = R^T (g\,\hat u_E)` with
:math:`\hat u_E` the frame's up vector (ENU, NWU: :math:`(0, 0, 1)`; NED: :math:`(0, 0, -1)`).
Writing :math:`s = \hat u_{E,z} = \pm 1` and :math:`v = s f_B`,

.. math::

    v = g\,(-\sin\theta,\ \sin\phi\cos\theta,\ \cos\phi\cos\theta)^T \quad (3.3)

so :math:`\phi = \operatorname{atan2}(v_y, v_z)` (3.4) and
:math:`\theta = \operatorname{atan2}(-v_x, \sqrt{v_y^2 + v_z^2})` (3.5). Yaw does not enter.

Thesis slip corrected: (3.2) writes the reading as :math:`R^T (0, 0, -g)^T`, the gravity
*acceleration*; an accelerometer measures specific force (up axis reads :math:`+g`), which is
what (3.3) actually uses for an up-pointing z axis. In NED (z down) the signs of :math:`v`
flip, i.e. :math:`\phi = \operatorname{atan2}(-f_y, -f_z)`,
:math:`\theta = \operatorname{atan2}(f_x, \sqrt{f_y^2 + f_z^2})`.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._jit import njit
from poise._validate import as_batch, restore
from poise.errors import GimbalLockWarning
from poise.measure._common import check_nonzero, up_sign
from poise.rotation.frames import Frame

__all__ = ["roll_pitch_from_accel", "GIMBAL_TOL"]

Array = NDArray[np.float64]

#: ``cos(pitch)`` at or below which roll is undefined (pitch ±90°): roll is then set to 0.
GIMBAL_TOL = 1e-10


@njit(cache=True)
def _roll_pitch_impl(acc: Array, sign: float, tol: float) -> tuple[Array, NDArray[np.bool_]]:
    n = acc.shape[0]
    out = np.empty((n, 2))
    locked = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        vx = sign * acc[i, 0]
        vy = sign * acc[i, 1]
        vz = sign * acc[i, 2]
        h = math.sqrt(vy * vy + vz * vz)
        norm = math.sqrt(vx * vx + h * h)
        if h <= tol * norm:
            out[i, 0] = 0.0
            locked[i] = True
        else:
            out[i, 0] = math.atan2(vy, vz)
        out[i, 1] = math.atan2(-vx, h)
    return out, locked


def roll_pitch_from_accel(acc: ArrayLike, *, frame: Frame = Frame.ENU) -> Array:
    r"""Roll and pitch (rad) from accelerometer samples (thesis eqs 3.3–3.5, sign-corrected).

    Parameters
    ----------
    acc : array_like, shape (3,) or (N, 3)
        Accelerometer samples (specific force, any unit; only the direction is used), body
        frame. At rest in ENU the body axis that points up reads ``+g``.
    frame : Frame, default Frame.ENU
        Earth frame in which roll and pitch are the Z-Y-X Euler angles of the body → Earth
        orientation, ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    Returns
    -------
    ndarray, shape (2,) or (N, 2)
        ``[roll, pitch]`` in rad; roll in ``(-π, π]``, pitch in ``[-π/2, π/2]``. With the
        yaw from :func:`poise.measure.yaw_from_mag`, ``[yaw, pitch, roll]`` are the Z-Y-X
        Euler angles of the orientation.

    Raises
    ------
    InputShapeError, NonFiniteInputError
        ``acc`` has the wrong shape or holds NaN/Inf.
    DegenerateInputError
        A sample has zero norm (free fall or a dead sensor): there is no gravity direction.

    Warns
    -----
    GimbalLockWarning
        At pitch ±90° (``cos(pitch) <= GIMBAL_TOL``) roll is not determined by gravity; it is
        set to 0 for those samples (yaw then absorbs the rotation about the vertical).

    Notes
    -----
    The formulas hold for a static sensor; under linear acceleration they give the tilt of
    the total specific force (see :mod:`poise.measure.dual_accel` to remove the rotational
    part with two accelerometers).
    """
    b, single = as_batch(acc, "acc", (3,))
    check_nonzero(b, "acc", "the gravity direction (roll, pitch)")
    out, locked = _roll_pitch_impl(b, up_sign(frame), GIMBAL_TOL)
    if locked.any():
        idx = np.flatnonzero(locked)
        warnings.warn(
            f"acc is along the body x axis (pitch ±90°) in {idx.size} sample(s), first at "
            f"index {idx[0]}: roll is undefined there and set to 0",
            GimbalLockWarning,
            stacklevel=2,
        )
    return restore(out, single)
