r"""Mahony's explicit complementary filter with an integral (gyro-bias) term, 6-D and 9-D.

Mahony, Hamel and Pflimlin, "Nonlinear complementary filters on the special orthogonal group",
IEEE TAC 53(5), 2008 (the explicit complementary filter with bias, eq. 32/48), in poise's
conventions: ``q`` maps body to ENU, the accelerometer reads ``+g`` up at rest.

Per sample, with unit measurements :math:`\hat a = a/|a|`, :math:`\hat m = m/|m|` and the
current estimate :math:`q`:

.. math::

    v_a = R(q)^T e_{up}, \qquad
    h = R(q)\,\hat m, \quad b = (0,\ \sqrt{h_x^2 + h_y^2},\ h_z), \quad v_m = R(q)^T b,

    e = \hat a \times v_a + k_m\,\hat m \times v_m, \qquad
    \xi \leftarrow \xi + k_I\,e\,\Delta t, \qquad
    \omega = \omega_{gyr} + k_P\,e + \xi, \qquad
    q \leftarrow q \otimes \exp(\omega\,\Delta t / 2).

The reference field :math:`b` is estimated online from the measurement itself (its horizontal
part turned to north, its vertical part kept), as in Madgwick's report, adapted to ENU (north
is +y). The gyro-bias estimate is :math:`\hat b_\omega = -\xi`. The attitude is propagated
with the exact exponential of the corrected rate (a constant rate over the sample); peers
(e.g. ``ahrs``) use the first-order step ``q + ½ q ⊗ ω Δt``, which differs by
:math:`O(|\omega\Delta t|^3)` per sample.

Bad input, initialisation and 6-D steps follow :mod:`poise.fusion._ahrs_common`: each of the
two error terms enters only when its vector passes the checks; an invalid gyroscope sample is
not integrated into :math:`\xi`; it is propagated with the last valid rate for up to
``gyr_hold_max`` s (then the gyro term is dropped), and the proportional correction still acts.
Over a gap the corrected rate :math:`\omega` is integrated over ``max_gap`` only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from poise._jit import njit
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
from poise.rotation.kernels import qexp_rotvec, qmul, qnormalize, qrot, qrot_inv

__all__ = ["MahonyParams", "MahonyState", "Mahony"]


@dataclass(frozen=True)
class MahonyParams:
    """Tuning of :class:`Mahony`.

    Attributes
    ----------
    kp : float
        Proportional gain in 1/s (default 0.6): the attitude error (rad, small angles) decays
        at about this rate; the accelerometer/gyro crossover is near ``kp / 2π`` Hz.
    ki : float
        Integral gain in 1/s² (default 0.005); 0 disables bias estimation. The bias loop's
        natural frequency is about ``√ki`` rad/s.
    mag_weight : float
        Weight of the magnetometer error relative to the accelerometer's (default 0.6).
    acc_max : float
        Accelerometer norm in m/s² above which a sample is treated as saturated and its
        correction skipped (default 4 g = 39.2 m/s²).
    acc_reject : float
        Largest ``| |a| - g |`` in m/s² for which the accelerometer correction is used;
        beyond it the sample is flagged ``acc_rejected`` (default ``inf``: never).
    """

    kp: float = 0.6
    ki: float = 0.005
    mag_weight: float = 0.6
    acc_max: float = DEFAULT_ACC_MAX
    acc_reject: float = math.inf

    def __post_init__(self) -> None:
        check_gain(self.kp, "kp", "1/s")
        check_gain(self.ki, "ki", "1/s²")
        check_gain(self.mag_weight, "mag_weight", "dimensionless")
        check_gain(self.acc_max, "acc_max", "m/s²", allow_inf=True)
        check_gain(self.acc_reject, "acc_reject", "m/s²", allow_inf=True)


@dataclass
class MahonyState(AhrsState):
    """State of :class:`Mahony`; ``bias`` is minus the integral term ξ (rad/s)."""


@njit(cache=True)
def _mahony_impl(  # noqa: ANN201
    gyr,
    acc,
    mag,
    dts,
    s,
    kp,
    ki,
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
    ix, iy, iz = -s[4], -s[5], -s[6]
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
            ex, ey, ez = 0.0, 0.0, 0.0
            if ast == 0:
                ux, uy, uz = ax / an, ay / an, az / an
                vx, vy, vz = qrot_inv(w, x, y, z, 0.0, 0.0, 1.0)
                ex += uy * vz - uz * vy
                ey += uz * vx - ux * vz
                ez += ux * vy - uy * vx
            if mok:
                hx, hy, hz = qrot(w, x, y, z, mx, my, mz)
                bh = math.sqrt(hx * hx + hy * hy)
                if bh > MAG_MIN_HORIZONTAL:
                    vx, vy, vz = qrot_inv(w, x, y, z, 0.0, bh, hz)
                    ex += kmag * (my * vz - mz * vy)
                    ey += kmag * (mz * vx - mx * vz)
                    ez += kmag * (mx * vy - my * vx)
                else:
                    fl |= _INVALID_MAG
            if gfl == 0 and ki > 0.0:
                ix += ki * ex * h
                iy += ki * ey * h
                iz += ki * ez * h
            if use:
                wx = gx + kp * ex + ix
                wy = gy + kp * ey + iy
                wz = gz + kp * ez + iz
            else:
                wx, wy, wz = kp * ex, kp * ey, kp * ez
            dw, dx, dy, dz = qexp_rotvec(wx * h, wy * h, wz * h)
            w, x, y, z = qmul(w, x, y, z, dw, dx, dy, dz)
            w, x, y, z = qnormalize(w, x, y, z)
        if not (unit_quat_ok(w, x, y, z) and math.isfinite(ix + iy + iz)):
            # never NaN: hold the last orientation, start over (module _ahrs_common)
            fl |= _RESET
            if i > 0:
                w, x, y, z = out_q[i - 1, 0], out_q[i - 1, 1], out_q[i - 1, 2], out_q[i - 1, 3]
            else:
                w, x, y, z = held_quat(s[0], s[1], s[2], s[3])
            init, hinit = False, False
            lx, ly, lz, age = 0.0, 0.0, 0.0, math.inf
            ix, iy, iz = 0.0, 0.0, 0.0
        out_q[i, 0], out_q[i, 1], out_q[i, 2], out_q[i, 3] = w, x, y, z
        out_b[i, 0], out_b[i, 1], out_b[i, 2] = -ix, -iy, -iz
        out_f[i] = fl
    s[0], s[1], s[2], s[3] = w, x, y, z
    s[4], s[5], s[6] = -ix, -iy, -iz
    s[7] = 1.0 if init else 0.0
    s[8] = 1.0 if hinit else 0.0
    s[9], s[10], s[11], s[12] = lx, ly, lz, age


@register("mahony")
class Mahony(KernelFilter):
    """Mahony's explicit complementary filter with gyro-bias integral (6-D and 9-D).

    Parameters
    ----------
    params : MahonyParams, optional
        Gains and input thresholds (defaults documented there).
    dt : float
        Sample period in s.
    frame : Frame, default Frame.ENU
        Earth frame of the reported orientation (the filter runs in ENU).

    Notes
    -----
    ``run`` returns ``bias`` (N, 3): the gyro-bias estimate ``-ξ`` in rad/s after each sample,
    and flags ``invalid_gyr``, ``invalid_acc``, ``invalid_mag``, ``acc_rejected``, ``gap``,
    ``reset``.
    """

    params_type = MahonyParams
    state_type = MahonyState
    has_bias = True
    params: MahonyParams

    def _kernel(self, gyr, acc, mag, dt, s, q, b, f) -> None:  # noqa: ANN001
        p = self.params
        _mahony_impl(
            gyr, acc, mag, dt, s, p.kp, p.ki, p.mag_weight, p.acc_max, p.acc_reject,
            self.max_gap, self.gyr_hold_max, q, b, f,
        )  # fmt: skip
