"""numba kernels of the reaction-wheel pendulum (see :mod:`poise.plants.reaction_wheel`).

The parameters arrive packed in one float64 vector (layout below, built by
``reaction_wheel._pack``) so that the kernels compile once for every preset.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

# Layout of the packed parameter vector read by the kernels.
_J, _IW, _M, _CB, _CW, _FB, _FW, _WC, _KT, _KE, _R, _L, _IMAX, _VMAX, _WMAX, _MODE = range(16)


# ---------------------------------------------------------------- kernels


@numba.njit(cache=True)
def _motor_impl(u: float, wr: float, i_state: float, p: NDArray[np.float64]) -> tuple[float, float]:
    """Motor torque (N·m) and current rate (A/s) after the drive's limits."""
    kt, ke, r, ind = p[_KT], p[_KE], p[_R], p[_L]
    imax, vmax, wmax = p[_IMAX], p[_VMAX], p[_WMAX]
    didt = 0.0
    if p[_MODE] == 0.0:
        i = min(max(u, (-vmax - ke * wr) / r), (vmax - ke * wr) / r)
        i = min(max(i, -imax), imax)
    else:
        v = min(max(u, -vmax), vmax)
        if ind == 0.0:
            i = min(max((v - ke * wr) / r, -imax), imax)
        else:
            i = min(max(i_state, -imax), imax)
            didt = (v - r * i_state - ke * wr) / ind
            if (i_state >= imax and didt > 0.0) or (i_state <= -imax and didt < 0.0):
                didt = 0.0
    tau = kt * i
    if (wr >= wmax and tau > 0.0) or (wr <= -wmax and tau < 0.0):
        tau = 0.0
    return tau, didt


@numba.njit(cache=True)
def _rhs_impl(x: NDArray[np.float64], u: float, p: NDArray[np.float64]) -> NDArray[np.float64]:
    """ẋ of the reaction-wheel pendulum; ``x`` has 3 states, or 4 with the current."""
    th, om, wr = x[0], x[1], x[2]
    i_state = x[3] if x.shape[0] > 3 else 0.0
    tau, didt = _motor_impl(u, wr, i_state, p)
    f_b = p[_CB] * om + p[_FB] * math.tanh(om / p[_WC])
    f_w = p[_CW] * wr + p[_FW] * math.tanh(wr / p[_WC])
    thdd = (p[_M] * math.sin(th) - tau + f_w - f_b) / p[_J]
    out = np.empty_like(x)
    out[0] = om
    out[1] = thdd
    out[2] = (tau - f_w) / p[_IW] - thdd
    if x.shape[0] > 3:
        out[3] = didt
    return out


@numba.njit(cache=True)
def _rk4_impl(
    x: NDArray[np.float64], u: float, p: NDArray[np.float64], dt: float, substeps: int
) -> NDArray[np.float64]:
    """``substeps`` classical RK4 steps of total length ``dt`` with the input held (ZOH)."""
    h = dt / substeps
    y = x.copy()
    for _ in range(substeps):
        k1 = _rhs_impl(y, u, p)
        k2 = _rhs_impl(y + 0.5 * h * k1, u, p)
        k3 = _rhs_impl(y + 0.5 * h * k2, u, p)
        k4 = _rhs_impl(y + h * k3, u, p)
        y = y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return y
