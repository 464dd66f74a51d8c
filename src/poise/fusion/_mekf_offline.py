r"""Zero-phase tilt of the MEKF smoother (private numba kernel of
:class:`poise.fusion.mekf.MekfSmoother`, ``MekfParams.smooth_tilt``).

The RTS pass (:mod:`poise.fusion._mekf_rts`) takes the forward filter's tilt measurement — the
accelerometer low-passed causally over ``acc_tau`` in the frame the gyro integrates — as white
noise at the sample it was computed on. It is neither: it lags and is correlated over
``acc_tau``, so the smoother cannot undo the lag (BROAD, 8 trials, 6-D: 0.780° mean inclination
RMSE against 0.820° forward, while VQF's offline filter has 0.572°). Offline, the lag can be
removed at its source, as VQF's offline variant does (Laidig & Seel 2023): filter the same
specific force forward and backward (zero phase).

:func:`zero_phase_tilt_impl`, per stretch between forward restarts and gaps:

1. **Gyro frame** I: :math:`q^I_k = q^I_{k-1} \otimes d_k \otimes \exp(-(b^s_{k-1} - \hat
   b_{k-1}) h_k)` with :math:`d_k = \hat q_{k-1}^{*} \otimes \hat q^-_k` the forward filter's
   own propagation step (which holds the gyro over dropouts exactly as the filter did) and the
   second factor the smoothed bias's correction of it; :math:`q^I` starts at the smoothed
   orientation of the stretch's first sample.
2. :math:`f^I_k = R(q^I_k)\,a_k` (an invalid accelerometer sample holds the last valid one),
   filtered by the forward filter's second-order Butterworth low-pass (``acc_tau``, nominal
   period) forward, starting in steady state on the mean of the first ``acc_tau`` s, then
   backward, starting in steady state on the forward pass's last output.
3. **Tilt**: :math:`q^6_k = c_k \otimes q^I_k`, :math:`c_k` the smallest rotation taking the
   filtered direction onto up. **Heading**: that of the smoothed estimate :math:`q^s_k`,
   :math:`q_k = t_k \otimes q^6_k` with :math:`t_k` the twist about up of
   :math:`q^s_k \otimes q^{6*}_k`: the output differs from :math:`q^s_k` by a rotation about a
   horizontal axis only (its tilt from the zero-phase low-pass, its heading the RTS's).

With ``smooth_tilt=2`` (:meth:`poise.fusion.mekf.MekfSmoother._second_pass`) the filtered
force, brought back to the body frame (:math:`R(q^I_k)^T f^I_k`), is instead the
accelerometer of a second 6-D forward filter and RTS pass (on the gyro less the smoothed bias,
taken as known), whose tilt replaces :math:`q^6_k` (:func:`transfer_heading_impl`): the
measurement no longer lags, so the Kalman gain can average it further where the gyro is
better than a 3 s low-pass (rests, slow motion).

Stretches end at forward restarts, gaps and the start and end of gyro dropouts.
Where the filtered norm differs from ``gravity`` by more than ``acc_reject`` (a sustained
acceleration the low-pass kept, as the forward filter's ``acc_rejected``) or a stretch has no
valid accelerometer sample, the output is the RTS estimate.
"""

from __future__ import annotations

import math

from poise._jit import njit
from poise.fusion._mekf_math import butter2_coefficients
from poise.rotation.kernels import qexp_rotvec, qmul, qnormalize

__all__ = ["transfer_heading_impl", "zero_phase_tilt_impl"]


@njit(cache=True)
def _lowpass_pass(x, i0, i1, step, b0, b1, a1, a2, x0, y0, z0):  # noqa: ANN001, ANN202, PLR0913
    """Second-order direct form II (transposed), in place over the rows ``x[i0],
    x[i0+step], …`` (``i1`` excluded), from steady state on ``(x0, y0, z0)``."""
    sx1, sy1, sz1 = (1.0 - b0) * x0, (1.0 - b0) * y0, (1.0 - b0) * z0
    sx2, sy2, sz2 = (b0 - a2) * x0, (b0 - a2) * y0, (b0 - a2) * z0
    k = i0
    while k != i1:
        vx, vy, vz = x[k, 0], x[k, 1], x[k, 2]
        ox, oy, oz = b0 * vx + sx1, b0 * vy + sy1, b0 * vz + sz1
        sx1, sy1, sz1 = b1 * vx - a1 * ox + sx2, b1 * vy - a1 * oy + sy2, b1 * vz - a1 * oz + sz2
        sx2, sy2, sz2 = b0 * vx - a2 * ox, b0 * vy - a2 * oy, b0 * vz - a2 * oz
        x[k, 0], x[k, 1], x[k, 2] = ox, oy, oz
        k += step


@njit(cache=True)
def _stretch(q_post, q_prior, b_post, b_s, h_steps, acc, acc_ok, q_s, i0, i1, coef, m_avg,
             g0, acc_reject, q3, f_i, out_q):  # noqa: ANN001, ANN202, PLR0913  # fmt: skip
    """One stretch ``[i0, i1)`` of :func:`zero_phase_tilt_impl` (arguments there)."""
    b0, b1, a1, a2 = coef
    # 1. the gyro frame, and the specific force in it (invalid samples hold the last valid)
    qw, qx, qy, qz = q_s[i0, 0], q_s[i0, 1], q_s[i0, 2], q_s[i0, 3]
    first = -1
    for k in range(i0, i1):
        if k > i0:
            p = q_post[k - 1]
            pr = q_prior[k]
            dw, dx, dy, dz = qmul(p[0], -p[1], -p[2], -p[3], pr[0], pr[1], pr[2], pr[3])
            h = h_steps[k]
            ew, ex, ey, ez = qexp_rotvec(
                -(b_s[k - 1, 0] - b_post[k - 1, 0]) * h,
                -(b_s[k - 1, 1] - b_post[k - 1, 1]) * h,
                -(b_s[k - 1, 2] - b_post[k - 1, 2]) * h,
            )
            dw, dx, dy, dz = qmul(dw, dx, dy, dz, ew, ex, ey, ez)
            qw, qx, qy, qz = qmul(qw, qx, qy, qz, dw, dx, dy, dz)
            qw, qx, qy, qz = qnormalize(qw, qx, qy, qz)
        q3[k, 0], q3[k, 1], q3[k, 2], q3[k, 3] = qw, qx, qy, qz
        if acc_ok[k]:
            ax, ay, az = acc[k, 0], acc[k, 1], acc[k, 2]
            # R(q) a
            tx = 2.0 * (qy * az - qz * ay)
            ty = 2.0 * (qz * ax - qx * az)
            tz = 2.0 * (qx * ay - qy * ax)
            f_i[k, 0] = ax + qw * tx + qy * tz - qz * ty
            f_i[k, 1] = ay + qw * ty + qz * tx - qx * tz
            f_i[k, 2] = az + qw * tz + qx * ty - qy * tx
            if first < 0:
                first = k
        elif first >= 0:
            f_i[k, 0], f_i[k, 1], f_i[k, 2] = f_i[k - 1, 0], f_i[k - 1, 1], f_i[k - 1, 2]
    if first < 0:  # no valid accelerometer sample: the RTS estimate
        for k in range(i0, i1):
            for j in range(4):
                out_q[k, j] = q_s[k, j]
        return
    for k in range(i0, first):  # (before the first valid sample: that sample)
        f_i[k, 0], f_i[k, 1], f_i[k, 2] = f_i[first, 0], f_i[first, 1], f_i[first, 2]
    # 2. zero-phase low-pass: forward from the first acc_tau s's mean, backward from its end
    m = min(m_avg, i1 - i0)
    mx = my = mz = 0.0
    for k in range(i0, i0 + m):
        mx += f_i[k, 0]
        my += f_i[k, 1]
        mz += f_i[k, 2]
    _lowpass_pass(f_i, i0, i1, 1, b0, b1, a1, a2, mx / m, my / m, mz / m)
    e = i1 - 1
    _lowpass_pass(f_i, e, i0 - 1, -1, b0, b1, a1, a2, f_i[e, 0], f_i[e, 1], f_i[e, 2])
    # 3. tilt from the filtered direction, heading from the smoothed estimate
    for k in range(i0, i1):
        fx, fy, fz = f_i[k, 0], f_i[k, 1], f_i[k, 2]
        fn = math.sqrt(fx * fx + fy * fy + fz * fz)
        sw, sx, sy, sz = q_s[k, 0], q_s[k, 1], q_s[k, 2], q_s[k, 3]
        ok = fn > 0.0 and abs(fn - g0) <= acc_reject
        w6 = x6 = y6 = z6 = ew = ez = en = 0.0
        if ok:
            ux, uy, uz = fx / fn, fy / fn, fz / fn
            cw = math.sqrt(max(0.5 * (uz + 1.0), 0.0))
            if cw > 1e-6:  # the smallest rotation taking u onto e_z: axis u × e_z
                cx, cy = 0.5 * uy / cw, -0.5 * ux / cw
            else:
                cw, cx, cy = 0.0, 1.0, 0.0
            w6, x6, y6, z6 = qmul(cw, cx, cy, 0.0, q3[k, 0], q3[k, 1], q3[k, 2], q3[k, 3])
            # twist about up of q_s ⊗ q6*: its w and z components
            ew, _, _, ez = qmul(sw, sx, sy, sz, w6, -x6, -y6, -z6)
            en = math.sqrt(ew * ew + ez * ez)
            ok = en > 1e-9
        if ok:
            w, x, y, z = qmul(ew / en, 0.0, 0.0, ez / en, w6, x6, y6, z6)
            w, x, y, z = qnormalize(w, x, y, z)
            if w * sw + x * sx + y * sy + z * sz < 0.0:  # the smoothed estimate's sign
                w, x, y, z = -w, -x, -y, -z
            out_q[k, 0], out_q[k, 1], out_q[k, 2], out_q[k, 3] = w, x, y, z
        else:
            out_q[k, 0], out_q[k, 1], out_q[k, 2], out_q[k, 3] = sw, sx, sy, sz


@njit(cache=True)
def zero_phase_tilt_impl(q_post, q_prior, b_post, b_s, h_steps, acc, acc_ok, brk, q_s, tau,
                         dt_nom, g0, acc_reject, q3, f_i, out_q):  # noqa: ANN001, ANN201, PLR0913  # fmt: skip
    r"""The smoother's orientation with the tilt of the zero-phase low-pass (module docstring).

    Parameters
    ----------
    q_post, q_prior : ndarray, shape (N, 4)
        The forward filter's posterior and prior orientations (body → ENU).
    b_post, b_s : ndarray, shape (N, 3)
        The forward filter's and the smoothed gyro bias, rad/s.
    h_steps : ndarray, shape (N,)
        The forward filter's propagation steps in s (:mod:`poise.fusion._mekf_rts`).
    acc : ndarray, shape (N, 3)
        Specific force in m/s².
    acc_ok : ndarray of bool, shape (N,)
        Valid accelerometer samples (not flagged ``invalid_acc``).
    brk : ndarray of bool, shape (N,)
        Samples that start a new stretch (forward restart, gap): nothing is filtered across.
    q_s : ndarray, shape (N, 4)
        The RTS smoother's orientation.
    tau, dt_nom : float
        Low-pass time constant (``acc_tau``) and the nominal period, s.
    g0, acc_reject : float
        Gravity and the rejection threshold on the filtered norm, m/s².
    q3 : ndarray, shape (N, 4)
        Scratch (the gyro frame's orientation).
    f_i : ndarray, shape (N, 3)
        Scratch (the specific force in the gyro frame, then filtered).
    out_q : ndarray, shape (N, 4)
        Output orientation, body → ENU.
    """
    n = q_s.shape[0]
    coef = butter2_coefficients(tau, dt_nom)
    m_avg = max(1, int(round(tau / dt_nom)))
    i0 = 0
    for k in range(1, n + 1):
        if k == n or brk[k]:
            _stretch(q_post, q_prior, b_post, b_s, h_steps, acc, acc_ok, q_s, i0, k, coef,
                     m_avg, g0, acc_reject, q3, f_i, out_q)  # fmt: skip
            i0 = k


@njit(cache=True)
def transfer_heading_impl(q_tilt, q_head, out_q):  # noqa: ANN001, ANN201
    r"""``q_tilt``'s tilt with ``q_head``'s heading: :math:`t_k \otimes q^{tilt}_k`, ``t_k`` the
    twist about up of :math:`q^{head}_k \otimes q^{tilt*}_k` (``out_q`` then differs from
    ``q_head`` by a rotation about a horizontal axis only; ``q_head`` where that twist is
    undefined, a tilt difference of 180°).

    Parameters
    ----------
    q_tilt : ndarray, shape (N, 4)
        Unit quaternions (body → ENU) whose tilt is kept.
    q_head : ndarray, shape (N, 4)
        Unit quaternions (body → ENU) whose heading is kept.
    out_q : ndarray, shape (N, 4)
        Written: the combined orientation (may be ``q_head`` itself).
    """
    for k in range(q_tilt.shape[0]):
        w6, x6, y6, z6 = q_tilt[k, 0], q_tilt[k, 1], q_tilt[k, 2], q_tilt[k, 3]
        sw, sx, sy, sz = q_head[k, 0], q_head[k, 1], q_head[k, 2], q_head[k, 3]
        ew, _, _, ez = qmul(sw, sx, sy, sz, w6, -x6, -y6, -z6)
        en = math.sqrt(ew * ew + ez * ez)
        if en > 1e-9:
            w, x, y, z = qmul(ew / en, 0.0, 0.0, ez / en, w6, x6, y6, z6)
            w, x, y, z = qnormalize(w, x, y, z)
            if w * sw + x * sx + y * sy + z * sz < 0.0:
                w, x, y, z = -w, -x, -y, -z
        else:
            w, x, y, z = sw, sx, sy, sz
        out_q[k, 0], out_q[k, 1], out_q[k, 2], out_q[k, 3] = w, x, y, z
