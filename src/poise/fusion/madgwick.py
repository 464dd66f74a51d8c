r"""Madgwick's gradient-descent orientation filter, 6-D (IMU) and 9-D (MARG).

S. O. H. Madgwick, "An efficient orientation filter for inertial and inertial/magnetic sensor
arrays", report, 2010 (eqs. 12, 13, 20–34, 42–46), in poise's conventions: ``q`` maps body to
ENU (Madgwick's :math:`{}^S_E\hat q` is numerically the same quaternion, his Earth frame has x
north and z up; here north is +y), the accelerometer reads ``+g`` up at rest.

For an Earth reference direction :math:`d` and its unit measurement :math:`s` in the body,
the objective is :math:`f(q) = R(q)^T d - s` written as the quadratic polynomial of the report
(eq. 20, with :math:`R(q)` in its unit-norm form :math:`1 - 2(y^2 + z^2)` etc.), and the
descent direction its gradient :math:`\nabla = J^T f` (the gradient of :math:`\tfrac12|f|^2`,
eqs. 21–22) — :func:`madgwick_gradient`. Per sample:

.. math::

    \nabla = \nabla_g + k_m \nabla_m,\qquad
    \dot q = \tfrac12\, q \otimes (0, \omega) - \beta\,\frac{\nabla}{|\nabla|},\qquad
    q \leftarrow \frac{q + \dot q\,\Delta t}{|q + \dot q\,\Delta t|}   \quad (33, 13)

with :math:`d_g = e_{up} = (0, 0, 1)`, :math:`s_g = a/|a|`, and the magnetic reference
estimated online from the measurement (eqs. 45–46): :math:`h = R(q)\,\hat m`, the field's
horizontal part turned to north, :math:`s_m = \hat m`.

Frame of the objective. The polynomial form is not a function of the rotation alone: off the
unit sphere, :math:`1 - 2(y^2 + z^2)` differs from :math:`w^2 + x^2 - y^2 - z^2` by
:math:`1 - |q|^2`, so :math:`f = R_h(q)^T d - s + (1 - |q|^2)\,d` and its gradient carries a
radial term :math:`-2q\,(d \cdot f)` that pairs an Earth vector with a body vector — it
depends on the Earth frame the objective is written in. The gravity term is the same in any
z-up frame (:math:`d_g = e_z`), but the magnetic one is not, and the radial term changes
:math:`|\nabla|` and hence the normalised step. To be the report's filter (and to agree with
its ports) whatever the output frame, the magnetic term is evaluated in the report's Earth
frame, x north, z up (NWU): with :math:`q_N = q_z(-90°) \otimes q` and
:math:`d_m = (\sqrt{h_x^2 + h_y^2},\ 0,\ h_z)` there, and its gradient mapped back by
:math:`\nabla_m = q_z(+90°) \otimes \nabla_N` (the chain rule for a left multiplication).
The result equals ``ahrs.filters.Madgwick`` (a correct port, NWU) to rounding, sample by
sample.

The factor-of-2 slip of common ports. Madgwick's C code (``MadgwickAHRS.c``) and many ports
copy it: they write the objective as ``_2bx * (0.5 - q2q2 - q3q3) + _2bz * (q1q3 - q0q2) - mx``
(so ``_2bx`` must be :math:`2 b_x`) and use ``_4bx = 2 * _2bx`` in the Jacobian, but set
``_2bx = sqrt(hx * hx + hy * hy)`` and ``_2bz = hz`` — i.e. :math:`b_x` and :math:`b_z`
themselves. Their reference field is then half the (unit) measured field: the magnetometer
residual no longer vanishes at the true attitude (it becomes :math:`-\tfrac12 \hat m`), and the
tangential (attitude-changing) part of its gradient is halved, which silently re-weights the
magnetometer against the accelerometer. Here the reference has the measurement's unit norm;
``tests/fusion/test_madgwick.py`` checks the gradient against a finite-difference gradient of
the objective and shows that the ported form does not match it.

Bad input, initialisation and 6-D steps follow :mod:`poise.fusion._ahrs_common`. An invalid
gyroscope sample contributes the last valid rate for up to ``gyr_hold_max`` s, then no rate
(the attitude is held); the gradient step still acts. Over a gap, :math:`\dot q` is integrated
over ``max_gap`` only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._jit import njit
from poise.errors import InputShapeError
from poise.fusion._ahrs_common import (
    _INVALID_MAG,
    _RESET,
    DEFAULT_ACC_MAX,
    MAG_MIN_HORIZONTAL,
    AhrsState,
    KernelFilter,
    check_gain,
    first_attitude,
    heading_rotate,
    held_quat,
    read_acc,
    read_gyr,
    read_mag,
    step_length,
    unit_quat_ok,
)
from poise.fusion.registry import register
from poise.rotation.kernels import qmul, qnormalize, qrot

__all__ = ["MadgwickParams", "MadgwickState", "Madgwick", "madgwick_gradient"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class MadgwickParams:
    """Tuning of :class:`Madgwick`.

    Attributes
    ----------
    beta : float
        Gradient-step magnitude in rad/s (default 0.04): the rate at which the correction
        turns the estimate (the quaternion-derivative norm is ``β``, i.e. an attitude rate of
        ``2β``); Madgwick sets ``β = √(3/4) ω_β`` for a gyro error ``ω_β``.
    mag_weight : float
        Weight of the magnetometer gradient relative to the accelerometer's (default 1).
    acc_max : float
        Accelerometer norm in m/s² above which a sample counts as saturated (default 4 g).
    acc_reject : float
        Largest ``| |a| - g |`` in m/s² for which the accelerometer gradient is used
        (default ``inf``: never rejected).
    """

    beta: float = 0.04
    mag_weight: float = 1.0
    acc_max: float = DEFAULT_ACC_MAX
    acc_reject: float = math.inf

    def __post_init__(self) -> None:
        check_gain(self.beta, "beta", "rad/s")
        check_gain(self.mag_weight, "mag_weight", "dimensionless")
        check_gain(self.acc_max, "acc_max", "m/s²", allow_inf=True)
        check_gain(self.acc_reject, "acc_reject", "m/s²", allow_inf=True)


@dataclass
class MadgwickState(AhrsState):
    """State of :class:`Madgwick` (``bias`` stays zero: no bias estimation)."""


#: cos 45° = sin 45°: the quaternion of a ±90° turn about z is (C45, 0, 0, ±C45).
_C45 = math.sqrt(0.5)


# ------------------------------------------------------------------------------- kernels
@njit(cache=True, inline="always")
def _gradient(w, x, y, z, dx, dy, dz, sx, sy, sz):  # noqa: ANN001, ANN201
    """``J^T f`` of ``f(q) = R(q)^T d - s`` (report eqs. 20–22 for a general ``d``)."""
    f0 = dx * (1.0 - 2.0 * (y * y + z * z)) + 2.0 * dy * (x * y + w * z)
    f0 += 2.0 * dz * (x * z - w * y) - sx
    f1 = 2.0 * dx * (x * y - w * z) + dy * (1.0 - 2.0 * (x * x + z * z))
    f1 += 2.0 * dz * (y * z + w * x) - sy
    f2 = 2.0 * dx * (x * z + w * y) + 2.0 * dy * (y * z - w * x)
    f2 += dz * (1.0 - 2.0 * (x * x + y * y)) - sz
    gw = 2.0 * ((dy * z - dz * y) * f0 + (dz * x - dx * z) * f1 + (dx * y - dy * x) * f2)
    gx = 2.0 * (
        (dy * y + dz * z) * f0
        + (dx * y - 2.0 * dy * x + dz * w) * f1
        + (dx * z - dy * w - 2.0 * dz * x) * f2
    )
    gy = 2.0 * (
        (dy * x - 2.0 * dx * y - dz * w) * f0
        + (dx * x + dz * z) * f1
        + (dx * w + dy * z - 2.0 * dz * y) * f2
    )
    gz = 2.0 * (
        (dy * w - 2.0 * dx * z + dz * x) * f0
        + (dz * y - dx * w - 2.0 * dy * z) * f1
        + (dx * x + dy * y) * f2
    )
    return gw, gx, gy, gz


@njit(cache=True)
def _gradient_impl(q, d, s, out):  # noqa: ANN001, ANN201
    for i in range(q.shape[0]):
        g = _gradient(
            q[i, 0], q[i, 1], q[i, 2], q[i, 3], d[i, 0], d[i, 1], d[i, 2], s[i, 0], s[i, 1], s[i, 2]
        )
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = g


@njit(cache=True)
def _madgwick_impl(  # noqa: ANN201
    gyr,
    acc,
    mag,
    dts,
    s,
    beta,
    kmag,
    acc_max,
    acc_reject,
    max_gap,
    hold_max,
    out_q,
    out_b,
    out_f,  # noqa: ANN001
):
    n = gyr.shape[0]
    has_mag = mag.shape[0] > 0
    w, x, y, z = s[0], s[1], s[2], s[3]
    init = s[7] != 0.0
    hinit = s[8] != 0.0
    lx, ly, lz, age = s[9], s[10], s[11], s[12]
    if not unit_quat_ok(w, x, y, z):
        w = math.nan  # a corrupted state: the guard restarts on the first sample
    dt = dts[0]
    for i in range(n):
        dt, h, fl = step_length(dts, i, dt, max_gap)
        gfl, use, gx, gy, gz, lx, ly, lz, age = read_gyr(gyr, i, lx, ly, lz, age, dt, hold_max)
        ax, ay, az, ast, an = read_acc(acc, i, acc_max, acc_reject)
        fl |= gfl | ast
        mok, mx, my, mz, mfl = read_mag(mag, i, has_mag)
        fl |= mfl
        if not init:
            ok, hset, w, x, y, z, ifl = first_attitude(ast, ax, ay, az, mx, my, mz, mok, w, x, y, z)
            fl |= ifl
            if ok:
                init, hinit = True, hset
        else:
            if mok and not hinit:
                ok, w, x, y, z = heading_rotate(w, x, y, z, mx, my, mz, 1.0)
                hinit = ok
            if use:
                qw, qx, qy, qz = qmul(w, x, y, z, 0.0, 0.5 * gx, 0.5 * gy, 0.5 * gz)
            else:
                qw, qx, qy, qz = 0.0, 0.0, 0.0, 0.0
            sw, sx, sy, sz = 0.0, 0.0, 0.0, 0.0
            if ast == 0:
                sw, sx, sy, sz = _gradient(w, x, y, z, 0.0, 0.0, 1.0, ax / an, ay / an, az / an)
            if mok:
                hx, hy, hz = qrot(w, x, y, z, mx, my, mz)
                bh = math.sqrt(hx * hx + hy * hy)
                if bh > MAG_MIN_HORIZONTAL:
                    # the report's objective in its own Earth frame (x north): q_N = q_z(-90°) q
                    nw, nx, ny, nz = qmul(_C45, 0.0, 0.0, -_C45, w, x, y, z)
                    mw, mx2, my2, mz2 = _gradient(nw, nx, ny, nz, bh, 0.0, hz, mx, my, mz)
                    # and its gradient back to the ENU quaternion: q_z(+90°) ⊗ ∇
                    mw, mx2, my2, mz2 = qmul(_C45, 0.0, 0.0, _C45, mw, mx2, my2, mz2)
                    sw += kmag * mw
                    sx += kmag * mx2
                    sy += kmag * my2
                    sz += kmag * mz2
                else:
                    fl |= _INVALID_MAG
            gn = math.sqrt(sw * sw + sx * sx + sy * sy + sz * sz)
            if gn > 0.0:
                k = beta / gn
                qw -= k * sw
                qx -= k * sx
                qy -= k * sy
                qz -= k * sz
            w, x, y, z = qnormalize(w + qw * h, x + qx * h, y + qy * h, z + qz * h)
        if not (unit_quat_ok(w, x, y, z)):
            # never NaN: hold the last orientation, start over (module _ahrs_common)
            fl |= _RESET
            if i > 0:
                w, x, y, z = out_q[i - 1, 0], out_q[i - 1, 1], out_q[i - 1, 2], out_q[i - 1, 3]
            else:
                w, x, y, z = held_quat(s[0], s[1], s[2], s[3])
            init, hinit = False, False
            lx, ly, lz, age = 0.0, 0.0, 0.0, math.inf
        out_q[i, 0], out_q[i, 1], out_q[i, 2], out_q[i, 3] = w, x, y, z
        out_b[i, 0], out_b[i, 1], out_b[i, 2] = 0.0, 0.0, 0.0
        out_f[i] = fl
    s[0], s[1], s[2], s[3] = w, x, y, z
    s[7] = 1.0 if init else 0.0
    s[8] = 1.0 if hinit else 0.0
    s[9], s[10], s[11], s[12] = lx, ly, lz, age


# ------------------------------------------------------------------------------ public API
def madgwick_gradient(q: ArrayLike, d: ArrayLike, s: ArrayLike) -> Array:
    r"""Gradient :math:`J^T f` of Madgwick's objective :math:`f(q) = R(q)^T d - s` (eq. 20–22).

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Quaternion(s) ``[w, x, y, z]`` (the objective is the report's polynomial, defined for
        any ``q``; filters use unit ones).
    d : array_like, shape (3,) or (N, 3)
        Earth-frame reference direction(s), e.g. ``(0, 0, 1)`` for gravity (up).
    s : array_like, shape (3,) or (N, 3)
        Measured direction(s) in the body frame.

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
        The gradient of :math:`\tfrac12 |f|^2` with respect to ``(w, x, y, z)``.
    """
    arrs = []
    for arr, name, k in ((q, "q", 4), (d, "d", 3), (s, "s", 3)):
        a = np.asarray(arr, dtype=np.float64)
        if a.shape[-1:] != (k,) or a.ndim > 2:
            raise InputShapeError(f"{name} must have shape ({k},) or (N, {k}); got {a.shape}")
        arrs.append(np.atleast_2d(a))
    try:
        n = np.broadcast_shapes(*(a.shape[:1] for a in arrs))[0]
    except ValueError as exc:
        raise InputShapeError(f"q, d, s have different lengths: {exc}") from None
    qq, dd, ss = (np.ascontiguousarray(np.broadcast_to(a, (n, a.shape[1]))) for a in arrs)
    out = np.empty((n, 4))
    _gradient_impl(qq, dd, ss, out)
    single = all(np.ndim(a) == 1 for a in (q, d, s))
    return out[0] if single else out


@register("madgwick")
class Madgwick(KernelFilter):
    """Madgwick's gradient-descent filter (6-D and 9-D), magnetometer slip corrected.

    Parameters
    ----------
    params : MadgwickParams, optional
        Gain and input thresholds (defaults documented there).
    dt : float
        Sample period in s.
    frame : Frame, default Frame.ENU
        Earth frame of the reported orientation (the filter runs in ENU).

    Notes
    -----
    ``run`` returns ``bias=None`` (no bias estimation) and the flags ``invalid_gyr``,
    ``invalid_acc``, ``invalid_mag``, ``acc_rejected``, ``gap``, ``reset``.
    """

    params_type = MadgwickParams
    state_type = MadgwickState
    has_bias = False
    params: MadgwickParams

    def _kernel(self, gyr, acc, mag, dt, s, q, b, f) -> None:  # noqa: ANN001
        p = self.params
        _madgwick_impl(
            gyr, acc, mag, dt, s, p.beta, p.mag_weight, p.acc_max, p.acc_reject,
            self.max_gap, self.gyr_hold_max, q, b, f,
        )  # fmt: skip
