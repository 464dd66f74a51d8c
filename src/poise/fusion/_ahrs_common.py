r"""Shared pieces of the 3-D complementary, Mahony and Madgwick filters.

All three run in ENU internally (x East, y North, z Up; the accelerometer reads ``+g`` on the
up axis at rest) and share:

- **input checks inside the kernels** (one rule for all three, see :func:`acc_status`):

  - gyroscope sample with a NaN/Inf component → flag ``invalid_gyr``; the prediction uses the
    last valid rate while the time since that sample is at most ``gyr_hold_max`` (s), after
    that the attitude is held (no propagation); corrections still apply (see
    :func:`gyro_rate`);
  - accelerometer sample NaN/Inf, with norm below :data:`ACC_MIN_NORM` (zero, free fall) or
    above the filter's ``acc_max`` (saturation) → no accelerometer correction, flag
    ``invalid_acc``;
  - accelerometer sample with :math:`\bigl|\,|a| - g\,\bigr| >` ``acc_reject`` (dynamic
    acceleration; ``inf`` disables) → no accelerometer correction, flag ``acc_rejected``;
  - magnetometer sample NaN/Inf, zero, or (nearly) vertical in the current estimate (horizontal
    part below :data:`MAG_MIN_HORIZONTAL` of its norm) → a 6-D step, flag ``invalid_mag``;
  - a finite component beyond the physical bounds of :mod:`poise.fusion.base`
    (:data:`~poise.fusion.base.MAX_GYR_RATE`, :data:`~poise.fusion.base.MAX_SPECIFIC_FORCE`,
    :data:`~poise.fusion.base.MAX_MAG_FIELD`) makes its sample invalid exactly as a NaN one
    (one comparison per component, :func:`bounded3`, in place of the finiteness test: NaN and
    Inf fail it too).

- **a guard on the state** after every sample (:func:`unit_quat_ok`): should the attitude
  (or Mahony's integral term) ever be non-finite or not of unit norm — input the interface
  did not check, or a corrupted saved state — the sample reports the last valid orientation
  and the flag ``reset``, and the filter starts over uninitialised (bias, last gyro sample
  forgotten), holding that orientation until the next valid accelerometer sample initialises
  it again. No kernel ever writes a NaN or non-unit quaternion.

- **initialisation from the first valid sample**: nothing is propagated until an accelerometer
  sample passes the checks; then the attitude is set from it — TRIAD with the magnetometer when
  that sample's magnetometer is valid (9-D), otherwise from the accelerometer alone with zero
  Z-Y-X yaw (6-D). In 9-D mode, if the heading could not be set at initialisation (no valid
  magnetometer sample yet), the first valid magnetometer sample later sets it in full by a
  rotation about the vertical; after that the filters' own gains take over. The initialising
  sample only initialises (no propagation, no correction). Until then the output is the
  identity.

- **time steps**: the kernels take an array of periods, one (the fixed ``dt``, used for every
  sample at no extra cost) or one per sample. A period above ``max_gap`` is a gap (flag
  ``gap``): the gyro rate, and the rate-like corrections of Mahony and Madgwick, are
  integrated over ``max_gap`` only (:func:`step_length`); the complementary filter's
  correction fraction :math:`\Delta t / (\tau + \Delta t)` uses the full period (it stays
  below 1 for any step, so the first correction after a gap pulls harder).

- **state** (:class:`AhrsState`) packed into one float64 vector for the kernels,
  ``[w, x, y, z, b_x, b_y, b_z, initialised, heading_initialised, g_x, g_y, g_z, age]``
  (``g``: last valid gyro sample, rad/s; ``age``: time since it in s, ``inf`` before the
  first), so a state handed over between two runs reproduces one full run bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from poise._jit import njit
from poise.conventions import GRAVITY
from poise.fusion.base import (
    MAX_GYR_RATE,
    MAX_MAG_FIELD,
    MAX_SPECIFIC_FORCE,
    AttitudeFilter,
    FilterResult,
)
from poise.rotation.kernels import qmul, qnormalize, qrot, quat_from_matrix_rows

__all__ = [
    "AhrsState",
    "KernelFilter",
    "ACC_MIN_NORM",
    "MAG_MIN_HORIZONTAL",
    "DEFAULT_ACC_MAX",
    "FLAG_BITS",
    "flags_from_bits",
    "check_gain",
    "step_length",
    "gyro_rate",
    "unit_quat_ok",
    "bounded3",
    "held_quat",
]

Array = NDArray[np.float64]

#: Accelerometer norm (m/s²) below which the sample is treated as zero / free fall (invalid).
ACC_MIN_NORM = 0.05 * GRAVITY
#: Default accelerometer norm (m/s²) above which the sample is treated as saturated: 4 g.
DEFAULT_ACC_MAX = 4.0 * GRAVITY
#: Smallest horizontal fraction ``|m_h| / |m|`` of the field (in the current Earth-frame
#: estimate) for a usable heading (0.01 ⇔ a dip steeper than 89.4°).
MAG_MIN_HORIZONTAL = 0.01

#: Bits of the per-sample flag word written by the kernels (``gap`` has the MEKF's bit).
FLAG_BITS = {
    "invalid_gyr": 1,
    "invalid_acc": 2,
    "invalid_mag": 4,
    "acc_rejected": 8,
    "gap": 64,
    "reset": 128,
}
_INVALID_GYR = 1
_INVALID_ACC = 2
_INVALID_MAG = 4
_ACC_REJECTED = 8
_GAP = 64
_RESET = 128
_STATE_LEN = 13


# ------------------------------------------------------------------------------- kernels
@njit(cache=True, inline="always")
def finite3(x, y, z):  # noqa: ANN001, ANN201
    """True when all three components are finite."""
    return math.isfinite(x) and math.isfinite(y) and math.isfinite(z)


@njit(cache=True, inline="always")
def bounded3(x, y, z, bound):  # noqa: ANN001, ANN201
    """True when all three components are within ``[-bound, bound]`` (False for NaN/Inf):
    a sample a sensor can produce.

    Parameters
    ----------
    x, y, z : float
        The sample's components.
    bound : float
        The largest magnitude a component may have (the sample's unit).

    Returns
    -------
    bool
    """
    return abs(x) <= bound and abs(y) <= bound and abs(z) <= bound


@njit(cache=True, inline="always")
def unit_quat_ok(w, x, y, z):  # noqa: ANN001, ANN201
    """True when ``(w, x, y, z)`` is a finite unit quaternion (``|q|²`` within 1e-6 of 1;
    False for any NaN/Inf component).

    Parameters
    ----------
    w, x, y, z : float
        The quaternion, scalar first.

    Returns
    -------
    bool
    """
    return abs(w * w + x * x + y * y + z * z - 1.0) < 1e-6


@njit(cache=True, inline="always")
def held_quat(w, x, y, z):  # noqa: ANN001, ANN201
    """The orientation a reset holds: ``(w, x, y, z)`` when a finite unit quaternion, else the
    identity.

    Parameters
    ----------
    w, x, y, z : float
        The orientation before the reset, scalar first.

    Returns
    -------
    tuple of 4 float
    """
    if unit_quat_ok(w, x, y, z):
        return w, x, y, z
    return 1.0, 0.0, 0.0, 0.0


@njit(cache=True, inline="always")
def step_length(dts, i, dt, max_gap):  # noqa: ANN001, ANN201
    """(period, integration step, gap bit) of sample ``i``: ``dts`` holds one period (fixed,
    then ``dt`` is returned unchanged) or one per sample; the step is capped at ``max_gap``.

    Parameters
    ----------
    dts : ndarray, shape (1,) or (N,)
        Sample periods, s.
    i : int
        The sample's index.
    dt : float
        The fixed period in s (used when ``dts`` holds one).
    max_gap : float
        The longest step integrated, s.

    Returns
    -------
    tuple of (float, float, int)
    """
    if dts.shape[0] > 1:
        dt = dts[i]
    if dt > max_gap:
        return dt, max_gap, _GAP
    return dt, dt, 0


@njit(cache=True, inline="always")
def gyro_rate(gx, gy, gz, lx, ly, lz, age, dt, hold_max):  # noqa: ANN001, ANN201
    """Rate to predict with and the updated last-valid memory of a gyro sample.

    Returns ``(ok, use, rx, ry, rz, lx, ly, lz, age)``: ``ok`` the sample is valid (finite,
    within :data:`~poise.fusion.base.MAX_GYR_RATE`); ``use`` a rate is available — the sample
    itself, or (dropout) the last valid one ``l`` while the time ``age`` since it, advanced by
    this sample's period ``dt``, is at most ``hold_max``.

    Parameters
    ----------
    gx, gy, gz : float
        The gyro sample, rad/s.
    lx, ly, lz : float
        The last valid gyro sample, rad/s.
    age : float
        Time since the last valid sample, s.
    dt : float
        This sample's period, s.
    hold_max : float
        The longest time the last valid sample stands in for invalid ones, s.
    """
    if bounded3(gx, gy, gz, MAX_GYR_RATE):
        return True, True, gx, gy, gz, gx, gy, gz, 0.0
    age += dt
    return False, age <= hold_max, lx, ly, lz, lx, ly, lz, age


@njit(cache=True, inline="always")
def acc_status(ax, ay, az, acc_max, acc_reject):  # noqa: ANN001, ANN201
    """(flag bits, norm) of one accelerometer sample: 0 usable, else an ``_INVALID_ACC`` or
    ``_ACC_REJECTED`` bit (see the module docstring for the rule)."""
    if not bounded3(ax, ay, az, MAX_SPECIFIC_FORCE):
        return _INVALID_ACC, 0.0
    n = math.sqrt(ax * ax + ay * ay + az * az)
    if n < ACC_MIN_NORM or n > acc_max:
        return _INVALID_ACC, n
    if abs(n - GRAVITY) > acc_reject:
        return _ACC_REJECTED, n
    return 0, n


@njit(cache=True, inline="always")
def mag_norm(mx, my, mz):  # noqa: ANN001, ANN201
    """Norm of a magnetometer sample, 0.0 when it is non-finite, beyond
    :data:`~poise.fusion.base.MAX_MAG_FIELD` or zero."""
    if not bounded3(mx, my, mz, MAX_MAG_FIELD):
        return 0.0
    return math.sqrt(mx * mx + my * my + mz * mz)


@njit(cache=True, inline="always")
def tilt_quat(ax, ay, az):  # noqa: ANN001, ANN201
    """Z-Y-X orientation with zero yaw whose up axis matches specific force ``a`` (ENU)."""
    roll = math.atan2(ay, az)
    pitch = math.atan2(-ax, math.sqrt(ay * ay + az * az))
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    # q_y(pitch) ⊗ q_x(roll)
    return cp * cr, cp * sr, sp * cr, -sp * sr


@njit(cache=True, inline="always")
def triad_quat(ax, ay, az, mx, my, mz):  # noqa: ANN001, ANN201
    """TRIAD orientation (body → ENU) from specific force and field; (ok, w, x, y, z).

    ``ok`` is False when the field is (nearly) parallel to gravity; then the caller falls back
    to :func:`tilt_quat`.
    """
    na = math.sqrt(ax * ax + ay * ay + az * az)
    ux, uy, uz = ax / na, ay / na, az / na
    ex = my * uz - mz * uy
    ey = mz * ux - mx * uz
    ez = mx * uy - my * ux
    ne = math.sqrt(ex * ex + ey * ey + ez * ez)
    nm = math.sqrt(mx * mx + my * my + mz * mz)
    if not ne > MAG_MIN_HORIZONTAL * nm:
        return False, 1.0, 0.0, 0.0, 0.0
    ex, ey, ez = ex / ne, ey / ne, ez / ne
    nx = uy * ez - uz * ey
    ny = uz * ex - ux * ez
    nz = ux * ey - uy * ex
    # rows of R are the Earth axes in body coordinates
    w, x, y, z = quat_from_matrix_rows(ex, ey, ez, nx, ny, nz, ux, uy, uz)
    return True, w, x, y, z


@njit(cache=True, inline="always")
def heading_rotate(w, x, y, z, mx, my, mz, fraction):  # noqa: ANN001, ANN201
    """Rotate ``q`` about the ENU up axis by ``fraction`` of the angle that turns the
    horizontal part of the field (body ``m`` seen through ``q``) onto north; (ok, q).

    ``ok`` is False (q unchanged) when the field's horizontal part is below
    :data:`MAG_MIN_HORIZONTAL` of its norm.
    """
    hx, hy, hz = qrot(w, x, y, z, mx, my, mz)
    hh = math.sqrt(hx * hx + hy * hy)
    if not hh > MAG_MIN_HORIZONTAL * math.sqrt(hx * hx + hy * hy + hz * hz):
        return False, w, x, y, z
    gam = fraction * math.atan2(hx, hy)  # angle from the field's heading to north, about +z
    c, s = math.cos(0.5 * gam), math.sin(0.5 * gam)
    w2, x2, y2, z2 = qmul(c, 0.0, 0.0, s, w, x, y, z)
    w2, x2, y2, z2 = qnormalize(w2, x2, y2, z2)
    return True, w2, x2, y2, z2


@njit(cache=True, inline="always")
def initialise(ax, ay, az, mx, my, mz, use_mag):  # noqa: ANN001, ANN201
    """Initial attitude from one valid accelerometer sample (and field if ``use_mag``);
    returns (heading_set, w, x, y, z)."""
    if use_mag:
        ok, w, x, y, z = triad_quat(ax, ay, az, mx, my, mz)
        if ok:
            return True, w, x, y, z
    w, x, y, z = tilt_quat(ax, ay, az)
    return False, w, x, y, z


# ------------------------------------------------------------------------------ Python side
@njit(cache=True, inline="always")
def read_gyr(gyr, i, lx, ly, lz, age, dt, hold_max):  # noqa: ANN001, ANN201
    """``(flag, use, rx, ry, rz, lx, ly, lz, age)`` of gyro sample ``i``: :func:`gyro_rate`
    with its failure as the ``_INVALID_GYR`` bit."""
    ok, use, rx, ry, rz, lx, ly, lz, age = gyro_rate(
        gyr[i, 0], gyr[i, 1], gyr[i, 2], lx, ly, lz, age, dt, hold_max
    )
    return (0 if ok else _INVALID_GYR), use, rx, ry, rz, lx, ly, lz, age


@njit(cache=True, inline="always")
def read_acc(acc, i, acc_max, acc_reject):  # noqa: ANN001, ANN201
    """``(ax, ay, az, flag, norm)`` of accelerometer sample ``i`` (:func:`acc_status`)."""
    ax, ay, az = acc[i, 0], acc[i, 1], acc[i, 2]
    ast, an = acc_status(ax, ay, az, acc_max, acc_reject)
    return ax, ay, az, ast, an


@njit(cache=True, inline="always")
def read_mag(mag, i, has_mag):  # noqa: ANN001, ANN201
    """``(ok, mx, my, mz, flag)``: magnetometer sample ``i`` normalised, or not usable (missing,
    NaN/Inf, beyond the bound or zero: flag ``_INVALID_MAG``; 6-D mode: no flag) with zeros."""
    if not has_mag:
        return False, 0.0, 0.0, 0.0, 0
    mx, my, mz = mag[i, 0], mag[i, 1], mag[i, 2]
    mn = mag_norm(mx, my, mz)
    if mn > 0.0:
        return True, mx / mn, my / mn, mz / mn, 0
    return False, 0.0, 0.0, 0.0, _INVALID_MAG


@njit(cache=True, inline="always")
def first_attitude(ast, ax, ay, az, mx, my, mz, mok, w, x, y, z):  # noqa: ANN001, ANN201, PLR0913
    """``(initialised, heading_set, w, x, y, z, flag)`` before initialisation: the attitude of a
    valid accelerometer sample (with the heading when ``mok``; ``_INVALID_MAG`` when the field
    gave none), else the unchanged ``(w, x, y, z)`` and not initialised."""
    if (ast & _INVALID_ACC) != 0:
        return False, False, w, x, y, z, 0
    hset, w, x, y, z = initialise(ax, ay, az, mx, my, mz, mok)
    return True, hset, w, x, y, z, _INVALID_MAG if (mok and not hset) else 0


@dataclass
class AhrsState:
    """State of a 3-D complementary / Mahony / Madgwick filter.

    Attributes
    ----------
    quat : ndarray, shape (4,)
        Orientation body → ENU ``[w, x, y, z]`` (identity before initialisation).
    bias : ndarray, shape (3,)
        Gyroscope bias estimate in rad/s, body frame (Mahony: minus its integral term; zero for
        filters without bias estimation).
    initialised : bool
        True once a valid accelerometer sample has set the attitude.
    heading_initialised : bool
        True once a valid magnetometer sample has set the heading (9-D).
    last_gyr : ndarray, shape (3,)
        Last valid gyroscope sample in rad/s (raw; bridges dropouts).
    gyr_age : float
        Time in s since that sample (``inf`` before the first valid one).
    n_samples : int
        Samples processed so far.
    """

    quat: Array = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    bias: Array = field(default_factory=lambda: np.zeros(3))
    initialised: bool = False
    heading_initialised: bool = False
    last_gyr: Array = field(default_factory=lambda: np.zeros(3))
    gyr_age: float = math.inf
    n_samples: int = 0

    def pack(self) -> Array:
        """The kernels' state vector (13,)."""
        s = np.empty(_STATE_LEN)
        s[0:4] = self.quat
        s[4:7] = self.bias
        s[7] = 1.0 if self.initialised else 0.0
        s[8] = 1.0 if self.heading_initialised else 0.0
        s[9:12] = self.last_gyr
        s[12] = self.gyr_age
        return s

    def unpack(self, s: Array, n_new: int) -> None:
        """Write a kernel state vector back; ``n_new`` samples were processed.

        Parameters
        ----------
        s : ndarray, shape (13,)
            Kernel state vector, laid out as :meth:`pack` writes it; copied.
        n_new : int
            Samples the kernel processed since :meth:`pack`; added to ``n_samples``.
        """
        self.quat = s[0:4].copy()
        self.bias = s[4:7].copy()
        self.initialised = bool(s[7] != 0.0)
        self.heading_initialised = bool(s[8] != 0.0)
        self.last_gyr = s[9:12].copy()
        self.gyr_age = float(s[12])
        self.n_samples += int(n_new)


def flags_from_bits(bits: NDArray[np.uint8]) -> dict[str, NDArray[np.bool_]]:
    """Per-sample flag word → the interface's dict of bool arrays.

    Parameters
    ----------
    bits : ndarray of uint8, shape (N,)
        Flag words written by the kernels, bits as in :data:`FLAG_BITS`.

    Returns
    -------
    dict of str to ndarray of bool, shape (N,)
        One entry per name in :data:`FLAG_BITS`.
    """
    return {name: (bits & b) != 0 for name, b in FLAG_BITS.items()}


def check_gain(value: float, name: str, unit: str, *, allow_inf: bool = False) -> None:
    """Raise ValueError unless ``value`` is a non-negative number (finite unless allowed).

    Parameters
    ----------
    value : float
        The gain or limit to check (anything ``float()`` accepts).
    name : str
        Parameter name used in the error message.
    unit : str
        Its unit, for the error message (e.g. ``"rad/s"``).
    allow_inf : bool, default False
        Accept ``inf`` (a disabled limit, e.g. ``acc_reject``).

    Raises
    ------
    ValueError
        If ``value`` is negative or NaN, or infinite while ``allow_inf`` is False.
    """
    v = float(value)
    if not (v >= 0.0 and (allow_inf or math.isfinite(v))):
        lim = "≥ 0" if allow_inf else "finite and ≥ 0"
        raise ValueError(f"{name} must be {lim} (in {unit}); got {value!r}")


_NO_MAG = np.empty((0, 3))


class KernelFilter(AttitudeFilter):
    """Common driver of the numba-kernel filters: state packing, flags, one-sample update.

    Subclasses set ``params_type``, ``state_type`` and ``has_bias`` and implement
    :meth:`_kernel` (one call of their batch kernel).
    """

    state_type: type[AhrsState] = AhrsState
    has_bias: bool = False

    def _kernel(
        self,
        gyr: Array,
        acc: Array,
        mag: Array,
        dt: Array,
        s: Array,
        q: Array,
        b: Array,
        f: NDArray,
    ) -> None:  # pragma: no cover - abstract
        """One kernel call; ``dt`` holds one period (fixed) or one per sample."""
        raise NotImplementedError

    def _initial_state(self) -> AhrsState:
        return self.state_type()

    @property
    def quat_enu(self) -> Array:
        """Current orientation, body → ENU, shape (4,)."""
        return self._state.quat.copy()

    @property
    def bias(self) -> Array:
        """Current gyroscope bias estimate in rad/s, body frame, shape (3,)."""
        return self._state.bias.copy()

    @property
    def last_flags(self) -> dict[str, bool]:
        """Flags of the most recent sample (all False before any sample)."""
        return dict(getattr(self, "_last_flags", dict.fromkeys(FLAG_BITS, False)))

    def _call(
        self, gyr: Array, acc: Array, mag: Array | None, dt: Array
    ) -> tuple[Array, Array, NDArray]:
        n = len(gyr)
        q = np.empty((n, 4))
        b = np.empty((n, 3))
        f = np.zeros(n, dtype=np.uint8)
        s = self._state.pack()
        m = _NO_MAG if mag is None else mag
        self._kernel(gyr, acc, m, dt, s, q, b, f)
        self._state.unpack(s, n)
        if n:
            self._last_flags = {k: bool(v[-1]) for k, v in flags_from_bits(f[-1:]).items()}
        return q, b, f

    def _update_one(self, gyr: Array, acc: Array, mag: Array | None, dt: float) -> None:
        g = np.ascontiguousarray(gyr, dtype=np.float64).reshape(1, 3)
        a = np.ascontiguousarray(acc, dtype=np.float64).reshape(1, 3)
        m = None if mag is None else np.ascontiguousarray(mag, dtype=np.float64).reshape(1, 3)
        self._call(g, a, m, np.array([dt]))

    def _run_batch(self, gyr: Array, acc: Array, mag: Array | None, dt: Array) -> FilterResult:
        q, b, f = self._call(gyr, acc, mag, dt)
        return FilterResult(quat=q, bias=b if self.has_bias else None, flags=flags_from_bits(f))
