r"""Quaternion complementary filter: gyro prediction, tilt correction from the accelerometer,
heading-only correction from the magnetometer (6-D and 9-D).

The 3-D counterpart of the thesis's complementary filter (3.37–3.40; see
:mod:`poise.fusion.complementary1d`): each correction moves the gyro prediction a fraction
:math:`1 - c = \Delta t / (\tau + \Delta t)` of the way towards the measurement, with the time
constant :math:`\tau` in s, so the accelerometer and magnetometer are low-passed and the
gyroscope high-passed with crossover :math:`1 / (2\pi\tau)` Hz. The corrections are rotations
in the Earth frame (ENU) applied on the left, each about the axis that changes only what its
sensor observes:

1. prediction :math:`q^- = q \otimes \exp(\omega\,\Delta t / 2)` (exact for a constant rate);
2. tilt: with :math:`a_E = R(q^-)\,\hat a`, the smallest rotation taking :math:`a_E` onto
   :math:`e_{up}` has the horizontal axis :math:`a_E \times e_{up}` and angle
   :math:`\theta = \operatorname{atan2}(|a_E \times e_{up}|, a_{E,z})`;
   :math:`q \leftarrow \exp(k_a\,\theta\,\hat n / 2) \otimes q^-` with
   :math:`k_a = \Delta t / (\tau_a + \Delta t)`. A horizontal axis leaves the heading alone;
3. heading: with :math:`h = R(q)\,m`, the rotation about :math:`e_{up}` by
   :math:`\gamma = \operatorname{atan2}(h_x, h_y)` turns the field's horizontal part onto north;
   :math:`q \leftarrow \exp(k_m\,\gamma\,e_{up} / 2) \otimes q` with
   :math:`k_m = \Delta t / (\tau_m + \Delta t)`. Only the horizontal part of the field is used,
   so its dip and any vertical disturbance do not tilt the estimate.

``tau = 0`` trusts the measurement fully each sample; ``tau = inf`` switches that correction
off. Bad input, initialisation and 6-D steps follow :mod:`poise.fusion._ahrs_common`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from poise._jit import njit
from poise.fusion._ahrs_common import (
    _INVALID_MAG,
    _RESET,
    DEFAULT_ACC_MAX,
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
from poise.rotation.kernels import qexp_rotvec, qmul, qnormalize, qrot

__all__ = ["ComplementaryParams", "ComplementaryState", "Complementary3D", "correction_fraction"]


@dataclass(frozen=True)
class ComplementaryParams:
    """Tuning of :class:`Complementary3D`.

    Attributes
    ----------
    tau_acc : float
        Time constant of the tilt correction in s (default 3.0); ``inf`` disables it.
    tau_mag : float
        Time constant of the heading correction in s (default 9.0); ``inf`` disables it.

    The defaults are VQF's published time constants for its accelerometer and magnetometer
    corrections (``tauAcc`` 3 s, ``tauMag`` 9 s): long enough that the dynamic accelerations
    of handheld motion and short magnetic disturbances average out, short enough that a gyro
    with ~1 °/s of bias drifts by under ~3° in tilt (the steady-state error is about
    :math:`\tau b`, as in the 1-D filter). Heading is corrected more slowly than tilt
    because indoor magnetic fields are disturbed more often than gravity is masked.
    acc_max : float
        Accelerometer norm in m/s² above which a sample counts as saturated (default 4 g).
    acc_reject : float
        Largest ``| |a| - g |`` in m/s² for which the tilt correction is used (default
        ``inf``: never rejected).
    """

    tau_acc: float = 3.0
    tau_mag: float = 9.0
    acc_max: float = DEFAULT_ACC_MAX
    acc_reject: float = math.inf

    def __post_init__(self) -> None:
        check_gain(self.tau_acc, "tau_acc", "s", allow_inf=True)
        check_gain(self.tau_mag, "tau_mag", "s", allow_inf=True)
        check_gain(self.acc_max, "acc_max", "m/s²", allow_inf=True)
        check_gain(self.acc_reject, "acc_reject", "m/s²", allow_inf=True)


@dataclass
class ComplementaryState(AhrsState):
    """State of :class:`Complementary3D` (``bias`` stays zero: no bias estimation)."""


def correction_fraction(tau: float, dt: float) -> float:
    """Fraction ``1 - c = dt / (tau + dt)`` of the innovation applied per sample (thesis 3.40).

    Parameters
    ----------
    tau : float
        Time constant in s (``inf`` → 0).
    dt : float
        Sample period in s.
    """
    return 0.0 if math.isinf(tau) else dt / (tau + dt)


_fraction = njit(cache=True, inline="always")(correction_fraction)


@njit(cache=True)
def _complementary_impl(  # noqa: ANN201
    gyr,
    acc,
    mag,
    dts,
    s,
    tau_a,
    tau_m,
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
    dt_k = dt  # the fractions' period
    ka = _fraction(tau_a, dt)
    km = _fraction(tau_m, dt)
    for i in range(n):
        dt, h, fl = step_length(dts, i, dt, max_gap)
        if dt != dt_k:
            dt_k = dt
            ka = _fraction(tau_a, dt)
            km = _fraction(tau_m, dt)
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
            if use:
                dw, dx, dy, dz = qexp_rotvec(gx * h, gy * h, gz * h)
                w, x, y, z = qmul(w, x, y, z, dw, dx, dy, dz)
                w, x, y, z = qnormalize(w, x, y, z)
            if ast == 0 and ka > 0.0:
                ex, ey, ez = qrot(w, x, y, z, ax / an, ay / an, az / an)
                # axis a_E × up = (ey, -ex, 0), |.| = horizontal norm
                sn = math.sqrt(ex * ex + ey * ey)
                if sn > 1e-12:
                    k = ka * math.atan2(sn, ez) / sn
                    rx, ry = k * ey, -k * ex
                elif ez < 0.0:
                    rx, ry = ka * math.pi, 0.0  # upside down: any horizontal axis
                else:
                    rx, ry = 0.0, 0.0
                cw, cx, cy, cz = qexp_rotvec(rx, ry, 0.0)
                w, x, y, z = qmul(cw, cx, cy, cz, w, x, y, z)
                w, x, y, z = qnormalize(w, x, y, z)
            if mok:
                frac = km if hinit else 1.0
                ok, w, x, y, z = heading_rotate(w, x, y, z, mx, my, mz, frac)
                if ok:
                    hinit = True
                else:
                    fl |= _INVALID_MAG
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


@register("complementary")
class Complementary3D(KernelFilter):
    """Quaternion complementary filter with tilt and heading-only corrections.

    Parameters
    ----------
    params : ComplementaryParams, optional
        Time constants and input thresholds (defaults documented there).
    dt : float
        Sample period in s.
    frame : Frame, default Frame.ENU
        Earth frame of the reported orientation (the filter runs in ENU).

    Notes
    -----
    ``run`` returns ``bias=None`` and the flags ``invalid_gyr``, ``invalid_acc``,
    ``invalid_mag``, ``acc_rejected``, ``gap``, ``reset``. With per-sample periods the correction
    fractions follow each period (:func:`correction_fraction`).
    """

    params_type = ComplementaryParams
    state_type = ComplementaryState
    has_bias = False
    params: ComplementaryParams

    def _kernel(self, gyr, acc, mag, dt, s, q, b, f) -> None:  # noqa: ANN001
        p = self.params
        _complementary_impl(
            gyr, acc, mag, dt, s, p.tau_acc, p.tau_mag, p.acc_max, p.acc_reject,
            self.max_gap, self.gyr_hold_max, q, b, f,
        )  # fmt: skip
