r"""Physics of the disturbances an IMU meets: magnets, field gradients, taps, vibration, swings.

Every function is a closed form (or, for the damped pendulum, an ODE solved to 1e-10) so the
synthetic trials built on them (:mod:`poise.fusion.synthetic`) have exact truth.

Magnetic fields (µT, moments in A·m², distances in m)
    A point dipole :math:`m` seen from the offset :math:`r` produces

    .. math::
        B(r) = \frac{μ_0}{4π\,|r|^3}\big(3 (m·\hat r)\,\hat r - m\big),
        \qquad \frac{μ_0}{4π} = 10^{-7}\ \mathrm{T\,m/A} = 0.1\ \mathrm{µT\,m^3/(A\,m^2)}

    (:func:`dipole_field`). A magnet on the board (fixed in the body frame) gives a constant
    body-frame offset — hard iron — :func:`body_magnet_offset`; with a steel part it also
    brings a soft-iron matrix, applied by :func:`distorted_body_field` with a presence weight
    from :func:`presence_window`. A magnet in the room (fixed in the Earth frame) gives a field
    that depends on the sensor's position, :func:`earth_dipole_field`. An office's smooth
    inhomogeneity is a linear gradient :math:`B = B_0 + G (p - p_0)` with :math:`G` symmetric
    and traceless (curl- and divergence-free, as a source-free field must be),
    :func:`gradient_field` and :func:`random_gradient`.

Mechanical disturbances (m/s², rad/s)
    A finger tap is a half-sine of width :math:`w` and peak :math:`A` followed by a rebound
    half-sine of width :math:`2w` and peak :math:`-A/2`, so the board's velocity change is zero
    (:func:`tap_pulse`, :func:`tap_signal`). A vibration motor is a sinusoid near 150–250 Hz,
    switched on in bursts (:func:`vibration_signal`); point sampling at :math:`f_s` folds it to
    :func:`aliased_frequency`. A logger that holds each sample for a while is
    :func:`sample_and_hold`.

Pendulum
    A rigid pendulum swinging about a horizontal axis, the IMU at :math:`l` from the pivot
    (:func:`pendulum_motion`); along the rod (towards the pivot) the accelerometer reads
    :math:`g\cos θ + l\dotθ^2`, across it :math:`l\ddotθ + g\sin θ` (zero for a free, undamped
    swing).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._validate import as_batch
from poise.sensors._pendulum import pendulum_motion

__all__ = [
    "MU0_OVER_4PI_UT",
    "dipole_field",
    "body_magnet_offset",
    "earth_dipole_field",
    "presence_window",
    "distorted_body_field",
    "gradient_field",
    "random_gradient",
    "tap_pulse",
    "tap_signal",
    "vibration_signal",
    "aliased_frequency",
    "sample_and_hold",
    "pendulum_motion",
]

Array = NDArray[np.float64]

#: μ0/(4π) in µT·m³/(A·m²): the dipole field in µT is ``0.1 · (3(m·r̂)r̂ − m) / |r|³``.
MU0_OVER_4PI_UT = 1e-7 * 1e6


def _finite(x: ArrayLike, name: str) -> Array:
    a = np.asarray(x, dtype=np.float64)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite; got NaN or Inf")
    return a


def _vec3(x: ArrayLike, name: str) -> Array:
    a = _finite(x, name)
    if a.shape != (3,):
        raise ValueError(f"{name} must have shape (3,); got {a.shape}")
    return a


def _positive(x: float, name: str, unit: str) -> float:
    v = float(x)
    if not np.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a positive finite number of {unit}; got {x}")
    return v


def dipole_field(moment: ArrayLike, offset: ArrayLike) -> Array:
    r"""Field of a point magnetic dipole, :math:`B = μ_0/(4π r^3)\,(3(m·\hat r)\hat r − m)`.

    Parameters
    ----------
    moment : array_like, shape (3,)
        Dipole moment :math:`m` in A·m² (a 5 mm × 2 mm NdFeB disc: ≈ 0.04 A·m²).
    offset : array_like, shape (3,) or (N, 3)
        Position of the field point from the dipole, m, in the frame of ``moment``.

    Returns
    -------
    ndarray, shape (3,) or (N, 3)
        Field in µT, same frame.

    Raises
    ------
    ValueError
        Non-finite input, a wrong shape, or a field point at the dipole (distance 0).
    """
    m = _vec3(moment, "moment")
    r, single = as_batch(_finite(offset, "offset"), "offset", (3,))
    d = np.linalg.norm(r, axis=1)
    if np.any(d <= 0):
        raise ValueError("offset must be non-zero: the dipole field is singular at the dipole")
    rh = r / d[:, None]
    b = MU0_OVER_4PI_UT * (3.0 * (rh @ m)[:, None] * rh - m) / d[:, None] ** 3
    return b[0] if single else b


def body_magnet_offset(moment_body: ArrayLike, direction_body: ArrayLike, distance: float) -> Array:
    """Hard-iron offset of a magnet fixed on the board, constant in the body frame.

    Parameters
    ----------
    moment_body : array_like, shape (3,)
        Magnet's dipole moment in A·m², body frame.
    direction_body : array_like, shape (3,)
        Direction from the magnet to the magnetometer, body frame (normalised here).
    distance : float
        Magnet–magnetometer distance in m (e.g. 0.01–0.05); must be positive.

    Returns
    -------
    ndarray, shape (3,)
        Field added to every magnetometer sample, µT, body frame.

    Raises
    ------
    ValueError
        Non-positive or non-finite distance, a zero direction, non-finite input.
    """
    d = _positive(distance, "distance", "m")
    u = _vec3(direction_body, "direction_body")
    n = float(np.linalg.norm(u))
    if n == 0:
        raise ValueError("direction_body must be non-zero")
    return dipole_field(moment_body, u / n * d)


def earth_dipole_field(
    moment_earth: ArrayLike, magnet_position: ArrayLike, positions: ArrayLike
) -> Array:
    """Field of a magnet fixed in the room, at the sensor's positions (Earth frame).

    Parameters
    ----------
    moment_earth : array_like, shape (3,)
        Dipole moment in A·m², Earth frame (a fridge or speaker magnet: 0.3–3 A·m²).
    magnet_position : array_like, shape (3,)
        Magnet's position in m, Earth frame.
    positions : array_like, shape (N, 3)
        Sensor positions in m, Earth frame.

    Returns
    -------
    ndarray, shape (N, 3)
        Magnet's field at each position, µT, Earth frame (add the Earth's field yourself).

    Raises
    ------
    ValueError
        Non-finite input or a position at the magnet.
    """
    p, _ = as_batch(_finite(positions, "positions"), "positions", (3,))
    return dipole_field(moment_earth, p - _vec3(magnet_position, "magnet_position"))


def presence_window(
    t: ArrayLike, intervals: Sequence[tuple[float, float]], ramp_s: float = 0.3
) -> Array:
    """Weight in [0, 1] that is 1 inside the intervals, with smooth (cosine) ramps.

    Parameters
    ----------
    t : array_like, shape (N,)
        Times in s.
    intervals : sequence of (start, stop)
        Times in s at which the disturbance has fully appeared and starts to disappear
        (``start < stop``); the ramps of ``ramp_s`` lie before ``start`` and after ``stop``.
    ramp_s : float, default 0.3
        Ramp length in s (> 0): the magnet is brought up or taken away in this time.

    Returns
    -------
    ndarray, shape (N,)
        The weight (maximum over the intervals).

    Raises
    ------
    ValueError
        ``ramp_s`` not positive, an interval with ``start >= stop`` or non-finite values.
    """
    tt = _finite(t, "t").reshape(-1)
    ramp = _positive(ramp_s, "ramp_s", "s")
    w = np.zeros_like(tt)
    for a, b in intervals:
        a, b = float(a), float(b)
        if not (np.isfinite(a) and np.isfinite(b) and a < b):
            raise ValueError(f"each interval needs finite start < stop; got ({a}, {b})")
        up = np.clip((tt - (a - ramp)) / ramp, 0.0, 1.0)
        down = np.clip(((b + ramp) - tt) / ramp, 0.0, 1.0)
        s = np.minimum(up, down)
        w = np.maximum(w, 0.5 - 0.5 * np.cos(np.pi * s))
    return w


def distorted_body_field(
    field_body: ArrayLike,
    hard_iron: ArrayLike,
    soft_iron: ArrayLike,
    presence: ArrayLike | float = 1.0,
) -> Array:
    r"""Body-frame field with a (possibly intermittent) hard- and soft-iron distortion.

    :math:`B' = (I + w\,S)\,B + w\,b` with weight :math:`w` (presence), soft-iron
    deviation :math:`S` and hard-iron offset :math:`b`.

    Parameters
    ----------
    field_body : array_like, shape (N, 3)
        Undistorted field in µT, body frame.
    hard_iron : array_like, shape (3,)
        Offset :math:`b` in µT (e.g. :func:`body_magnet_offset`).
    soft_iron : array_like, shape (3, 3)
        Deviation :math:`S` from identity of the soft-iron matrix (dimensionless, a few %).
    presence : float or array_like, shape (N,), default 1
        Weight :math:`w` in [0, 1] (e.g. :func:`presence_window`).

    Returns
    -------
    ndarray, shape (N, 3)
        Distorted field in µT.

    Raises
    ------
    ValueError
        Wrong shapes, non-finite input, or a presence outside [0, 1].
    """
    b, _ = as_batch(_finite(field_body, "field_body"), "field_body", (3,))
    h = _vec3(hard_iron, "hard_iron")
    s = _finite(soft_iron, "soft_iron")
    if s.shape != (3, 3):
        raise ValueError(f"soft_iron must have shape (3, 3); got {s.shape}")
    w = np.broadcast_to(_finite(presence, "presence"), (len(b),))
    if np.any((w < 0) | (w > 1)):
        raise ValueError("presence must lie in [0, 1]")
    return b + w[:, None] * (b @ s.T + h)


def gradient_field(
    positions: ArrayLike, base: ArrayLike, gradient: ArrayLike, origin: ArrayLike = (0, 0, 0)
) -> Array:
    """A uniform field plus a linear gradient, ``B(p) = B0 + G (p − p0)`` (Earth frame).

    Parameters
    ----------
    positions : array_like, shape (N, 3)
        Sensor positions in m, Earth frame.
    base : array_like, shape (3,)
        Field ``B0`` at ``origin`` in µT (e.g. the Earth's field).
    gradient : array_like, shape (3, 3)
        ``G = ∂B/∂p`` in µT/m; must be symmetric and traceless (a source-free field).
    origin : array_like, shape (3,), default (0, 0, 0)
        ``p0`` in m.

    Returns
    -------
    ndarray, shape (N, 3)
        Field in µT, Earth frame.

    Raises
    ------
    ValueError
        Non-finite input, wrong shapes, or a gradient that is not symmetric and traceless
        (to 1e-9 of its size).
    """
    p, _ = as_batch(_finite(positions, "positions"), "positions", (3,))
    g = _finite(gradient, "gradient")
    if g.shape != (3, 3):
        raise ValueError(f"gradient must have shape (3, 3); got {g.shape}")
    tol = 1e-9 * max(1.0, float(np.abs(g).max()))
    if np.abs(g - g.T).max() > tol or abs(np.trace(g)) > tol:
        raise ValueError("gradient must be symmetric and traceless (curl- and divergence-free)")
    return _vec3(base, "base") + (p - _vec3(origin, "origin")) @ g.T


def random_gradient(rng: np.random.Generator, magnitude: float) -> Array:
    """A random symmetric traceless gradient with spectral norm ``magnitude`` µT/m.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of randomness (seed it).
    magnitude : float
        Largest absolute eigenvalue in µT/m (a few µT over a metre: 2–6); must be ≥ 0.

    Returns
    -------
    ndarray, shape (3, 3)
        ``G`` in µT/m.
    """
    if not (np.isfinite(magnitude) and magnitude >= 0):
        raise ValueError(f"magnitude must be a finite number ≥ 0 of µT/m; got {magnitude}")
    a = rng.normal(size=(3, 3))
    g = a + a.T
    g -= np.trace(g) / 3.0 * np.eye(3)
    return g * (magnitude / np.abs(np.linalg.eigvalsh(g)).max())


def tap_pulse(t: ArrayLike, width: float) -> Array:
    """Unit tap shape: a half-sine of ``width`` s and peak 1, then a rebound of ``2·width``, −½.

    Its integral is zero (the board ends at rest); it starts at ``t = 0`` and ends at
    ``3·width``.

    Parameters
    ----------
    t : array_like, shape (N,)
        Time since the tap's start in s.
    width : float
        Width of the main lobe in s (a finger tap: 2–8 ms).

    Returns
    -------
    ndarray, shape (N,)
        Dimensionless pulse.
    """
    w = _positive(width, "width", "s")
    tt = _finite(t, "t")
    main = (tt >= 0) & (tt < w)
    reb = (tt >= w) & (tt < 3 * w)
    out = np.zeros_like(tt, dtype=np.float64)
    out[main] = np.sin(np.pi * tt[main] / w)
    out[reb] = -0.5 * np.sin(np.pi * (tt[reb] - w) / (2 * w))
    return out


def tap_signal(
    t: ArrayLike,
    starts: ArrayLike,
    peaks: ArrayLike,
    widths: ArrayLike,
    directions: ArrayLike,
) -> Array:
    """Sum of taps (:func:`tap_pulse`) along given directions, sampled at ``t``.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample instants in s (point sampling: a tap narrower than a sample period can fall
        between samples, as on a sensor with its low-pass filter off).
    starts : array_like, shape (K,)
        Tap start times in s.
    peaks : array_like, shape (K,)
        Peak of each main lobe in the output unit (m/s² for the accelerometer, rad/s for a
        gyro transient); must be ≥ 0 (the sign is in ``directions``).
    widths : array_like, shape (K,)
        Main-lobe widths in s.
    directions : array_like, shape (K, 3)
        Direction of each tap (normalised here).

    Returns
    -------
    ndarray, shape (N, 3)

    Raises
    ------
    ValueError
        Mismatched lengths, negative peaks, non-positive widths, zero directions, NaN.
    """
    tt = _finite(t, "t").reshape(-1)
    s, p, w = (
        _finite(x, n).reshape(-1)
        for x, n in ((starts, "starts"), (peaks, "peaks"), (widths, "widths"))
    )
    d = _finite(directions, "directions").reshape(-1, 3)
    if not (len(s) == len(p) == len(w) == len(d)):
        raise ValueError("starts, peaks, widths and directions must have the same length K")
    if np.any(p < 0):
        raise ValueError("peaks must be ≥ 0 (put the sign in directions)")
    nrm = np.linalg.norm(d, axis=1)
    if np.any(nrm == 0):
        raise ValueError("directions must be non-zero")
    out = np.zeros((len(tt), 3))
    for sk, pk, wk, dk in zip(s, p, w, d / nrm[:, None], strict=True):
        out += (pk * tap_pulse(tt - sk, wk))[:, None] * dk
    return out


def vibration_signal(
    t: ArrayLike,
    frequency_hz: float,
    amplitude: ArrayLike,
    *,
    phase: float = 0.0,
    on: ArrayLike | None = None,
) -> Array:
    """An eccentric-mass vibration motor: ``a_x cos(2πft + φ), a_y sin(2πft + φ), a_z cos(…)``.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample instants in s.
    frequency_hz : float
        Motor frequency f in Hz (phones: 150–250 Hz).
    amplitude : array_like, shape (3,)
        Amplitude per axis (m/s² or rad/s); the x and y components are in quadrature (a rotating
        force), z in phase with x.
    phase : float, default 0
        Phase φ in rad.
    on : array_like of bool or float, shape (N,), optional
        Motor on/off weight (bursts); always on if None.

    Returns
    -------
    ndarray, shape (N, 3)
    """
    tt = _finite(t, "t").reshape(-1)
    f = _positive(frequency_hz, "frequency_hz", "Hz")
    a = _vec3(amplitude, "amplitude")
    arg = 2 * np.pi * f * tt + float(phase)
    out = np.column_stack([a[0] * np.cos(arg), a[1] * np.sin(arg), a[2] * np.cos(arg)])
    if on is not None:
        w = _finite(np.asarray(on, dtype=np.float64), "on").reshape(-1)
        if w.shape != tt.shape:
            raise ValueError(f"on must have shape {tt.shape}; got {w.shape}")
        out *= w[:, None]
    return out


def aliased_frequency(frequency_hz: float, rate_hz: float) -> float:
    """Apparent frequency of a sinusoid of ``frequency_hz`` point-sampled at ``rate_hz``.

    ``|f − k f_s|`` with ``k = round(f / f_s)``, in [0, f_s/2].

    Parameters
    ----------
    frequency_hz : float
        True frequency in Hz (≥ 0).
    rate_hz : float
        Sample rate in Hz (> 0).

    Returns
    -------
    float
        Aliased frequency in Hz.
    """
    fs = _positive(rate_hz, "rate_hz", "Hz")
    f = float(frequency_hz)
    if not (np.isfinite(f) and f >= 0):
        raise ValueError(f"frequency_hz must be a finite number ≥ 0 of Hz; got {frequency_hz}")
    return abs(f - round(f / fs) * fs)


def sample_and_hold(x: ArrayLike, hold: int, offset: int = 0) -> Array:
    """Repeat every ``hold``-th sample until the next update (a logger with stale samples).

    Parameters
    ----------
    x : array_like, shape (N, ...)
        Samples at the output rate.
    hold : int
        Samples between updates (≥ 1; 1 = unchanged): at 200 Hz a 20 ms hold is 4.
    offset : int, default 0
        Index of the first update, in ``[0, hold)``; earlier samples hold sample 0.

    Returns
    -------
    ndarray, shape (N, ...)
        ``y[k] = x[offset + hold·floor((k − offset)/hold)]`` (``x[0]`` before ``offset``).
    """
    a = np.asarray(x, dtype=np.float64)
    if int(hold) != hold or hold < 1:
        raise ValueError(f"hold must be an integer ≥ 1 of samples; got {hold}")
    if int(offset) != offset or not 0 <= offset < hold:
        raise ValueError(f"offset must be an integer in [0, hold); got {offset}")
    k = np.arange(len(a))
    idx = np.where(k < offset, 0, offset + (k - offset) // int(hold) * int(hold))
    return a[idx]
