r"""Stability and capture analysis of the three-axis controllers (the 3-D :mod:`~.capture`).

**Per-axis loops.** With the PD's gyroscopic compensation and small errors, body axis ``i``
is ``J_s,ii δθ̈ = −K_p δθ − K_d δθ̇ + k_g,i δθ``, where ``k_g`` is the gravity stiffness of the
centre-of-mass offset: the diagonal of ``[M r ×][g_B ×]`` (the ``δθ`` block of the plant's
torque Jacobian, :meth:`~poise.plants.air_bearing.AirBearingPlatform.linearize`). For
``r = (0, 0, r_z)`` at level it is ``k_g = M g r_z`` on x and y: negative (restoring) for a
pendulous platform (``r_z < 0``), positive for a top-heavy one, and then the loop is stable
only if ``K_p > M g r_z``. :func:`axis_loops` gives each axis's loop transfer
``L_i(s) = (K_d s + K_p) / (J_s,ii s² − k_g,i)`` and its margins through python-control
(``control.margin``), and :func:`closed_loop_eigenvalues` the MIMO closed loop on the
linearised plant (the momentum-free reduced state of :mod:`~poise.control.attitude3d`).

**Capture region.** :func:`capture_table`: for each body axis and sign, the largest initial
rate (or attitude error) from which the *saturated* controller on the nonlinear plant brings
the platform back within tolerance, found by bisection (which assumes success is monotone in
the magnitude; a reported value was always simulated). Without gravity, the wheels must take
all of an initial rate's momentum, so the captured rate is at most the momentum envelope
over the inertia, ``h_max(Jê) / |Jê|``, reported alongside as the bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

import control
from poise.control._attitude_kernels import quat_error_impl
from poise.control.attitude3d import QuaternionPD, _reduction
from poise.plants.air_bearing import AirBearingPlatform, skew
from poise.plants.base import ParameterError
from poise.rotation.dcm import matrix_from_quaternion

__all__ = [
    "AxisLoop",
    "gravity_stiffness",
    "axis_loops",
    "closed_loop_eigenvalues",
    "CaptureRow",
    "capture_table",
    "sphere_directions",
]

Array = NDArray[np.float64]


def gravity_stiffness(platform: AirBearingPlatform, q: ArrayLike = (1.0, 0.0, 0.0, 0.0)) -> Array:
    """``k_g`` per body axis in N·m/rad at attitude ``q``: > 0 destabilises (top-heavy).

    The diagonal of ``[M r ×][g_B ×]`` (module notes), ``M r`` the model's unbalance and
    ``g_B`` gravity in the body frame at ``q``.

    Parameters
    ----------
    platform : AirBearingPlatform
        The plant (its unbalance ``M r`` in kg·m and its gravity in m/s² are used).
    q : array_like, shape (4,)
        Attitude, quaternion ``[w, x, y, z]`` (body to Earth; normalised here). Default the
        identity (level).

    Returns
    -------
    ndarray, shape (3,)
        ``k_g`` per body axis (x, y, z) in N·m/rad.
    """
    p = platform.params
    x = platform.initial_state(q)
    g_b = matrix_from_quaternion(x[:4]).T @ np.array([0.0, 0.0, -p.gravity])
    return np.diag(skew(p.unbalance) @ skew(g_b)).copy()


@dataclass(frozen=True)
class AxisLoop:
    """One body axis's loop (SI units).

    Attributes
    ----------
    loop : control.TransferFunction
        ``L(s) = (K_d s + K_p) / (J_s s² − k_g)``.
    gain_margin : float
        Closed form: the factor by which the loop gain may drop before the axis goes unstable
        (``inf`` for a pendulous or neutral axis, whose loop is stable at every positive gain;
        ``k_g / K_p`` < 1 for a top-heavy axis, a conditionally stable loop). The gain may
        rise without bound.
    phase_margin_deg : float
    crossover : float
        Gain crossover in rad/s.
    poles : ndarray
        Closed-loop poles of the axis (1/s).
    stiffness : float
        ``K_p − k_g`` in N·m/rad: > 0 is needed for stability.
    """

    loop: control.TransferFunction
    gain_margin: float
    phase_margin_deg: float
    crossover: float
    poles: NDArray[np.complex128]
    stiffness: float


def axis_loops(
    platform: AirBearingPlatform, pd: QuaternionPD, q: ArrayLike = (1.0, 0.0, 0.0, 0.0)
) -> list[AxisLoop]:
    """Per-axis loop transfers and margins of a :class:`QuaternionPD` (module notes).

    Parameters
    ----------
    platform : AirBearingPlatform
        The plant: its reduced inertia ``J_s`` (kg·m², diagonal used) and its gravity
        stiffness at ``q``.
    pd : QuaternionPD
        The controller; its gains ``kp`` (N·m/rad) and ``kd`` (N·m·s/rad) per axis are used.
    q : array_like, shape (4,)
        Attitude at which the gravity stiffness is evaluated, quaternion ``[w, x, y, z]``
        (body to Earth). Default the identity (level).

    Returns
    -------
    list of AxisLoop
        Three loops, for the body axes x, y and z in order.
    """
    js = np.diag(platform.params.reduced_inertia)
    kg = gravity_stiffness(platform, q)
    out = []
    for i in range(3):
        loop = control.tf([pd.kd[i], pd.kp[i]], [js[i], 0.0, -kg[i]])
        _, pm, _, wcp = control.margin(loop)
        # The closed loop J s² + k K_d s + k K_p − k_g is stable for a loop gain k iff
        # k K_p > k_g: every k > 0 when k_g ≤ 0 (pendulous or neutral: margin ∞), else down to
        # k = k_g / K_p (< 1, the downward gain margin of a conditionally stable loop).
        # python-control's margin() is unreliable here: the open-loop poles of a pendulous
        # axis sit on the imaginary axis.
        gm = math.inf if kg[i] <= 0.0 else float(kg[i] / pd.kp[i])
        cl = control.feedback(loop, 1)
        out.append(AxisLoop(loop, gm, float(pm), float(wcp), cl.poles(), pd.kp[i] - kg[i]))
    return out


def closed_loop_eigenvalues(
    platform: AirBearingPlatform, pd: QuaternionPD, q: ArrayLike = (1.0, 0.0, 0.0, 0.0)
) -> NDArray[np.complex128]:
    """Eigenvalues (1/s) of the linearised MIMO closed loop with the PD, reduced state.

    The PD acts as ``τ_b = −K_p δθ − K_d ω`` (the gyroscopic term vanishes at rest), made by
    the wheels ``τ_m = −A⁺ τ_b``; the plant is ``linearize`` at ``q`` at rest, restricted to
    the momentum-free states ``[δθ, ω, Nᵀ Ω]``. The wheels' friction is linearised without
    the smoothed Coulomb term's slope (``coulomb_slope=False``): at rest that slope would act
    as a strong artificial damper between wheel and body.

    Parameters
    ----------
    platform : AirBearingPlatform
        The plant, linearised at ``q`` at rest (wheels at rest).
    pd : QuaternionPD
        The controller; its gains ``kp`` (N·m/rad), ``kd`` (N·m·s/rad) and its allocation
        ``−A⁺`` are used (the gravity compensation, if any, is not modelled).
    q : array_like, shape (4,)
        Attitude to linearise about, quaternion ``[w, x, y, z]`` (body to Earth). Default the
        identity (level).

    Returns
    -------
    ndarray of complex, shape (3 + n,)
        Closed-loop eigenvalues in 1/s on the reduced state ``[δθ (3), ω (3), Nᵀ Ω (n − 3)]``,
        ``n`` the number of wheels.
    """
    n = platform.n_wheels
    a, b = platform.linearize(platform.initial_state(q), coulomb_slope=False)
    red = _reduction(platform)
    a_z = red.P @ a @ red.E
    b_z = red.P @ b[:, :n] @ pd.alloc  # body-torque input
    k = np.zeros((3, a_z.shape[0]))
    k[:, 0:3] = np.diag(pd.kp)
    k[:, 3:6] = np.diag(pd.kd)
    return control.ss(a_z - b_z @ k, b_z, np.eye(a_z.shape[0]), 0).poles()


@dataclass(frozen=True)
class CaptureRow:
    """Largest captured initial ``kind`` (rate rad/s or angle rad) along one direction.

    Attributes
    ----------
    direction : tuple of float
        Unit direction in the body frame of the initial rate or of the initial rotation's axis.
    kind : str
        ``"rate"`` or ``"angle"``.
    captured : float
        Largest magnitude captured (rad/s or rad).
    bound : float
        For rates, the wheels' momentum bound ``h_max(Jê) / |Jê|`` along the direction (rad/s);
        NaN for angles.
    """

    direction: tuple[float, float, float]
    kind: str
    captured: float
    bound: float

    @property
    def axis(self) -> int:
        """The body axis (0, 1, 2) when the direction is one, else −1."""
        d = np.abs(np.asarray(self.direction))
        i = int(np.argmax(d))
        return i if d[i] > 1.0 - 1e-12 else -1

    @property
    def sign(self) -> float:
        """The sign of the direction along its body axis (NaN off the axes)."""
        i = self.axis
        return math.nan if i < 0 else math.copysign(1.0, self.direction[i])


def sphere_directions(n: int) -> Array:
    """``n`` nearly evenly spread unit directions (a Fibonacci lattice), shape (n, 3).

    Parameters
    ----------
    n : int
        Number of directions (≥ 1).
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ParameterError(f"n must be an integer >= 1; got {n!r}")
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = math.pi * (3.0 - math.sqrt(5.0)) * k
    r = np.sqrt(1.0 - z * z)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def _recovers(
    platform: AirBearingPlatform,
    controller: QuaternionPD,
    x0: Array,
    t_end: float,
    dt: float,
    angle_tol: float,
    rate_tol: float,
) -> bool:
    x = x0
    q_ref = np.array([1.0, 0.0, 0.0, 0.0])
    for _ in range(int(math.ceil(t_end / dt))):
        x = platform.step(x, dt, controller.command(x, q_ref).wheel_torque)
    err = float(np.linalg.norm(quat_error_impl(x[:4], q_ref)))
    return err < angle_tol and float(np.linalg.norm(x[4:7])) < rate_tol


def capture_table(
    platform: AirBearingPlatform,
    controller: QuaternionPD,
    kind: str = "rate",
    search_max: float | None = None,
    t_end: float = 60.0,
    dt: float = 0.05,
    angle_tol: float = math.radians(0.5),
    rate_tol: float = 1e-3,
    resolution: float = 0.02,
    directions: ArrayLike | None = None,
) -> list[CaptureRow]:
    """Largest captured initial rate or attitude error along each direction (bisection).

    Parameters
    ----------
    platform : AirBearingPlatform
        The nonlinear plant simulated (its inertia and wheels' momentum envelope give the rate
        bound).
    controller : QuaternionPD
        The controller closed round it every ``dt``, holding the identity attitude.
    kind : {"rate", "angle"}
        Initial body rate (rad/s) at the identity, or initial rotation (rad) at rest.
    search_max : float, optional
        Upper end of the search. Default: 2 × the momentum bound (rate) or π (angle).
    t_end, dt : float
        Simulated time and control period in s.
    angle_tol, rate_tol : float
        Success at ``t_end``: error below ``angle_tol`` rad and ``|ω|`` below ``rate_tol``.
    resolution : float
        Bisection stops at this fraction of ``search_max``.
    directions : array_like, shape (k, 3), optional
        Body-frame directions to search along (normalised here); default the six body axis
        directions ±x, ±y, ±z. :func:`sphere_directions` spreads ``k`` of them over the sphere
        for the off-axis region.

    Returns
    -------
    list of CaptureRow
        One per direction, in order.
    """
    if kind not in ("rate", "angle"):
        raise ParameterError(f"kind must be 'rate' or 'angle'; got {kind!r}")
    if directions is None:
        dirs = np.array([s * e for e in np.eye(3) for s in (1.0, -1.0)])
    else:
        dirs = np.asarray(directions, dtype=np.float64)
        if dirs.ndim != 2 or dirs.shape[1] != 3 or dirs.shape[0] < 1:
            raise ParameterError(f"directions must have shape (k, 3); got {dirs.shape}")
        norms = np.linalg.norm(dirs, axis=1)
        if not np.all(np.isfinite(dirs)) or np.any(norms == 0.0):
            raise ParameterError("directions must be finite and non-zero")
        dirs = dirs / norms[:, None]
    p = platform.params
    rows = []
    for e in dirs:
        je = p.inertia @ e
        bound = p.wheels.momentum_envelope(je) / float(np.linalg.norm(je))
        hi_max = (
            search_max if search_max is not None else (2 * bound if kind == "rate" else math.pi)
        )

        def trial(mag: float, e: Array = e) -> bool:
            if kind == "rate":
                x0 = platform.initial_state(rate=mag * e)
            else:
                h = 0.5 * mag
                x0 = platform.initial_state(q=np.concatenate([[math.cos(h)], math.sin(h) * e]))
            return _recovers(platform, controller, x0, t_end, dt, angle_tol, rate_tol)

        lo, hi = 0.0, hi_max
        if trial(hi):
            lo = hi
        else:
            while hi - lo > resolution * hi_max:
                mid = 0.5 * (lo + hi)
                if trial(mid):
                    lo = mid
                else:
                    hi = mid
        direction = (float(e[0]), float(e[1]), float(e[2]))
        rows.append(CaptureRow(direction, kind, lo, bound if kind == "rate" else math.nan))
    return rows
