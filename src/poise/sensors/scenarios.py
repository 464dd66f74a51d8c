"""Calibration scenarios: rigid-body motions with exact truth for the calibration procedures.

Every motion is built from rotations about a body-fixed axis, whose body rate and angular
acceleration are exact: rest in a pose, a smooth (cycloidal) turn between poses, a slow
constant-rate tumble through all six faces, and a sinusoidal oscillation (the thesis's
recordings for the sharpness model, 5.2–5.3). The reference point does not accelerate.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.rotation.axis_angle import quaternion_from_rotvec, rotvec_from_quaternion
from poise.rotation.frames import Frame
from poise.rotation.quaternion import quat_conjugate, quat_multiply, quat_normalize
from poise.sensors.motion import RigidBodyMotion

__all__ = [
    "concatenate_motions",
    "smooth_turn",
    "constant_rate_turn",
    "static_poses",
    "six_face_rotation",
    "sphere_tumble",
    "oscillation",
]

Array = NDArray[np.float64]


def _about_axis(
    q0: ArrayLike, axis: ArrayLike, theta: Array, dtheta: Array, ddtheta: Array, t: Array
) -> RigidBodyMotion:
    u = np.asarray(axis, dtype=np.float64).reshape(3)
    u = u / np.linalg.norm(u)
    q0 = quat_normalize(np.asarray(q0, dtype=np.float64))
    q = quat_multiply(np.broadcast_to(q0, (len(t), 4)), quaternion_from_rotvec(theta[:, None] * u))
    z = np.zeros((len(t), 3))
    return RigidBodyMotion(
        t, quat_normalize(q), dtheta[:, None] * u, ddtheta[:, None] * u, z, Frame.ENU
    )


def concatenate_motions(parts: Sequence[RigidBodyMotion], rate_hz: float) -> RigidBodyMotion:
    """Join motions end to end on one time base ``k / rate_hz``.

    Parameters
    ----------
    parts : sequence of RigidBodyMotion
        The motions in order; each part's own ``t`` is ignored, and the result takes the
        first part's ``frame``.
    rate_hz : float
        Sample rate of the joined motion in Hz.

    Returns
    -------
    RigidBodyMotion

    Raises
    ------
    ValueError
        ``parts`` is empty.
    """
    if not parts:
        raise ValueError("need at least one motion")
    q = np.vstack([p.q for p in parts])
    n = len(q)
    cat = {k: np.vstack([getattr(p, k) for p in parts]) for k in ("gyr", "gyr_dot", "acc_ref")}
    return RigidBodyMotion(np.arange(n) / rate_hz, q, frame=parts[0].frame, **cat)


def smooth_turn(
    q0: ArrayLike, axis: ArrayLike, angle: float, duration: float, rate_hz: float
) -> RigidBodyMotion:
    """Turn from rest to rest about a body axis through ``angle`` rad in ``duration`` s.

    Cycloidal profile ``θ(t) = A (t/T − sin(2πt/T)/(2π))``: rate and angular acceleration
    vanish at both ends.

    Parameters
    ----------
    q0 : array_like, shape (4,)
        Initial orientation body → ENU, ``[w, x, y, z]``.
    axis : array_like, shape (3,)
        Rotation axis in the body frame (normalised here; must not be zero).
    angle : float
        Turn angle ``A`` in rad.
    duration : float
        Length ``T`` in s; ``round(T · rate_hz)`` samples (at least 2).
    rate_hz : float
        Sample rate in Hz.

    Returns
    -------
    RigidBodyMotion
    """
    n = int(round(duration * rate_hz))
    t = np.arange(n) / rate_hz
    s = 2 * np.pi * t / duration
    th = angle * (t / duration - np.sin(s) / (2 * np.pi))
    dth = angle / duration * (1 - np.cos(s))
    ddth = angle / duration * (2 * np.pi / duration) * np.sin(s)
    return _about_axis(q0, axis, th, dth, ddth, t)


def constant_rate_turn(
    q0: ArrayLike, axis: ArrayLike, rate: float, duration: float, rate_hz: float
) -> RigidBodyMotion:
    """Rotation at a constant rate about a body axis.

    Parameters
    ----------
    q0 : array_like, shape (4,)
        Initial orientation body → ENU, ``[w, x, y, z]``.
    axis : array_like, shape (3,)
        Rotation axis in the body frame (normalised here; must not be zero).
    rate : float
        Angular rate in rad/s (signed, about ``axis``).
    duration : float
        Length in s; ``round(duration · rate_hz)`` samples (at least 2).
    rate_hz : float
        Sample rate in Hz.

    Returns
    -------
    RigidBodyMotion
    """
    n = int(round(duration * rate_hz))
    t = np.arange(n) / rate_hz
    return _about_axis(q0, axis, rate * t, np.full(n, rate), np.zeros(n), t)


def static_poses(
    poses: ArrayLike, hold_s: float, turn_s: float, rate_hz: float
) -> tuple[RigidBodyMotion, list[tuple[int, int]]]:
    """Hold each pose ``hold_s`` s, with smooth ``turn_s`` s turns between them.

    Parameters
    ----------
    poses : array_like, shape (M, 4)
        Orientations (body → ENU).
    hold_s, turn_s : float
        Rest and transition durations in s.
    rate_hz : float

    Returns
    -------
    motion : RigidBodyMotion
    holds : list of (start, stop)
        Sample ranges of the rests.
    """
    qs = quat_normalize(np.asarray(poses, dtype=np.float64).reshape(-1, 4))
    parts: list[RigidBodyMotion] = []
    holds = []
    k = 0
    for i, q in enumerate(qs):
        rest = RigidBodyMotion.static(q, hold_s, rate_hz)
        holds.append((k, k + len(rest.t)))
        parts.append(rest)
        k += len(rest.t)
        if i + 1 < len(qs):
            rv = rotvec_from_quaternion(quat_multiply(quat_conjugate(q), qs[i + 1]))
            ang = float(np.linalg.norm(rv))
            axis = rv / ang if ang > 1e-12 else np.array([1.0, 0.0, 0.0])
            turn = smooth_turn(q, axis, ang, turn_s, rate_hz)
            parts.append(turn)
            k += len(turn.t)
    return concatenate_motions(parts, rate_hz), holds


def six_face_rotation(rate_hz: float = 100.0, speed: float = np.deg2rad(20.0)) -> RigidBodyMotion:
    """A slow tumble in which every body axis points straight up and straight down.

    One full turn about x (y and z pass through up and down), then one about y (x and z) at
    the constant ``speed`` rad/s — the thesis's slow rotation for the min/max method. The
    rate switches from x to y between two samples halfway (no angular acceleration is
    modelled for that step). Gravity sweeps two great circles only: enough for min/max, not
    for an ellipsoid fit (use :func:`sphere_tumble`).

    Parameters
    ----------
    rate_hz : float, default 100
        Sample rate in Hz.
    speed : float, default 20°/s (in rad/s)
        Rotation rate in rad/s; the motion lasts ``2 · 2π / speed`` s.

    Returns
    -------
    RigidBodyMotion
    """
    d = 2 * np.pi / speed
    a = constant_rate_turn([1.0, 0, 0, 0], [1, 0, 0], speed, d, rate_hz)
    b = constant_rate_turn([1.0, 0, 0, 0], [0, 1, 0], speed, d, rate_hz)
    return concatenate_motions([a, b], rate_hz)


def sphere_tumble(
    duration: float = 120.0,
    rate_hz: float = 100.0,
    rates: tuple[float, float] = (np.deg2rad(7.0), np.deg2rad(19.0)),
) -> RigidBodyMotion:
    r"""A tumble whose gravity and field directions sweep the whole sphere (ellipsoid fits).

    :math:`q(t) = q_x(ω_1 t) ⊗ q_y(ω_2 t)`: a turn about the Earth's x (east) axis composed with
    a turn about the body's y axis, at incommensurate rates, so gravity in the body,
    :math:`R_y(θ_2)^\top (0, \sin θ_1, \cos θ_1)`, covers every direction. Exact body rate
    :math:`ω = (ω_1 \cos θ_2,\ ω_2,\ ω_1 \sin θ_2)` and angular acceleration
    :math:`\dot ω = ω_1 ω_2 (−\sin θ_2, 0, \cos θ_2)`.

    Parameters
    ----------
    duration : float, default 120
        Length in s (two rates of 7 and 19 °/s cover the sphere densely in ~60 s).
    rate_hz : float, default 100
    rates : (float, float)
        ``(ω_1, ω_2)`` in rad/s.
    """
    n = int(round(duration * rate_hz))
    t = np.arange(n) / rate_hz
    w1, w2 = rates
    th1, th2 = w1 * t, w2 * t
    qx = quaternion_from_rotvec(th1[:, None] * np.array([1.0, 0.0, 0.0]))
    qy = quaternion_from_rotvec(th2[:, None] * np.array([0.0, 1.0, 0.0]))
    gyr = np.column_stack([w1 * np.cos(th2), np.full(n, w2), w1 * np.sin(th2)])
    gyr_dot = w1 * w2 * np.column_stack([-np.sin(th2), np.zeros(n), np.cos(th2)])
    z = np.zeros((n, 3))
    return RigidBodyMotion(t, quat_normalize(quat_multiply(qx, qy)), gyr, gyr_dot, z, Frame.ENU)


def oscillation(
    q0: ArrayLike,
    axis: ArrayLike,
    amplitude: float,
    frequency_hz: float,
    duration: float,
    rate_hz: float,
) -> RigidBodyMotion:
    """Sinusoidal oscillation ``θ = A sin(2πft)`` about a body axis from pose ``q0``.

    Parameters
    ----------
    q0 : array_like, shape (4,)
        Centre orientation body → ENU, ``[w, x, y, z]``.
    axis : array_like, shape (3,)
        Rotation axis in the body frame (normalised here; must not be zero).
    amplitude : float
        ``A`` in rad.
    frequency_hz : float
        ``f`` in Hz.
    duration : float
        Length in s; ``round(duration · rate_hz)`` samples (at least 2).
    rate_hz : float
        Sample rate in Hz.

    Returns
    -------
    RigidBodyMotion
        Exact rate ``A ω cos ωt`` and angular acceleration ``−A ω² sin ωt`` (ω = 2πf).
    """
    n = int(round(duration * rate_hz))
    t = np.arange(n) / rate_hz
    w = 2 * np.pi * frequency_hz
    return _about_axis(
        q0,
        axis,
        amplitude * np.sin(w * t),
        amplitude * w * np.cos(w * t),
        -amplitude * w * w * np.sin(w * t),
        t,
    )
