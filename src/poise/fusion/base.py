"""The one interface every 3-D attitude estimator in poise follows.

An estimator is built from a params dataclass (units and defaults in its docstring) and the
sample period; it keeps its state in a state dataclass that can be saved and restored:

>>> f = Mahony(MahonyParams(kp=1.0), dt=0.01)          # doctest: +SKIP
>>> f.update(gyr, acc, mag)                              # one sample   # doctest: +SKIP
>>> res = f.run(gyr_n, acc_n, mag_n)                     # a batch      # doctest: +SKIP
>>> s = f.get_state(); f2 = Mahony(p, dt); f2.set_state(s)  # hand over  # doctest: +SKIP

Two half runs with the state handed over equal one full run (tests check this for every
filter). Conventions are poise's: quaternions ``[w, x, y, z]``, body → Earth, Earth frame ENU
internally; ``frame`` converts only the output.

**Time steps.** ``dt`` given to the constructor is the nominal sample period. A log with
per-sample timestamps passes the periods to :meth:`AttitudeFilter.run` (``dt=`` an (N,) array,
``dt[k] = t[k] - t[k-1]``, the time over which sample ``k``'s rate acts; see
:func:`sample_periods`) or to :meth:`AttitudeFilter.update` (``dt=`` a float); without it the
constructor's period is used for every sample (at unchanged speed). Every period must be
finite and > 0 s. Over a **gap**, a period longer than ``max_gap`` (default
:data:`DEFAULT_GAP_PERIODS` nominal periods), the gyro sample still gives the rate at its end
but not the rotation over the whole gap: the filters integrate it (and any rate-like
correction) over ``max_gap`` only and flag the sample ``gap``; time-based quantities that
stay bounded for any step (the MEKF's process noise, the complementary filter's correction
fraction) use the full period, so the covariance grows over the gap and the next corrections
pull harder.

**Gyroscope dropouts.** A gyro sample with a NaN/Inf component is flagged ``invalid_gyr``;
the filters then keep predicting with the last valid rate (bias-corrected with the current
bias estimate) as long as the time since that valid sample is at most ``gyr_hold_max``
(default 0.1 s), and hold the attitude after that. The last valid rate and its age are part
of the saved state.

**Impossible samples.** A finite sample no sensor can produce is corrupt data (a bit flip, a
wrong column, an uninitialised buffer), not a measurement: a gyro component beyond
:data:`MAX_GYR_RATE`, an accelerometer component beyond :data:`MAX_SPECIFIC_FORCE` or a
magnetometer component beyond :data:`MAX_MAG_FIELD`. The filters treat such a sample exactly
as a NaN one (flag ``invalid_gyr``, ``invalid_acc`` or ``invalid_mag``, and the same bridging
or skipping; their kernels test ``|x| ≤ bound``, which NaN and Inf fail too, in place of a
finiteness test, at no cost); the bounds are far above every real sensor and far below where
the filters' products would overflow. Periods have no upper bound: a huge one is a gap, and
the filters keep their state finite over it.

**Never NaN.** Whatever the input, the filters report finite unit quaternions: a kernel whose
state became non-finite (or a non-unit quaternion, e.g. from a corrupted saved state) holds
the last valid orientation on that sample, flags it ``reset`` and starts over as a fresh
filter, initialising from the next valid samples.
"""

from __future__ import annotations

import copy
import warnings
from abc import ABC, abstractmethod
from typing import Any, ClassVar, Generic, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._gyro_units import GYRO_PEAK_LIMIT, gyro_unit_evidence
from poise.errors import InputShapeError, NonFiniteInputError, PoiseError, UnitsWarning
from poise.fusion.result import FilterResult  # re-exported: its home until this split
from poise.rotation.frames import Frame, convert_orientation

__all__ = [
    "AttitudeFilter",
    "FLAG_NAMES",
    "DEFAULT_GAP_PERIODS",
    "DEFAULT_GYR_HOLD_MAX",
    "MAX_GYR_RATE",
    "MAX_SPECIFIC_FORCE",
    "MAX_MAG_FIELD",
    "sample_periods",
    "warn_if_degrees",
]

Array = NDArray[np.float64]
P = TypeVar("P")
S = TypeVar("S")

#: Per-sample flags an estimator may report (each a bool array of shape (N,)); new names are
#: appended, so the kernels' bit positions (1, 2, 4, ... in this order) stay unchanged.
FLAG_NAMES = (
    "invalid_gyr",  # gyroscope sample NaN/Inf: predicted with the last valid rate for up to
    # gyr_hold_max s, held after that; corrections still apply
    "invalid_acc",  # accelerometer sample NaN/Inf/zero/saturated: correction skipped
    "invalid_mag",  # magnetometer missing/NaN/zero: heading correction skipped
    "acc_rejected",  # accelerometer judged dynamic (|a| far from g): correction reduced/skipped
    "mag_disturbed",  # magnetic disturbance detected (field norm or dip off): heading held
    "rest",  # rest detected (bias estimation active where the filter has it)
    "gap",  # period longer than max_gap: the rate was integrated over max_gap only
    "reset",  # the state had become non-finite: last valid orientation held, filter restarted
)

#: Default ``max_gap`` in nominal sample periods: a longer step is a gap.
DEFAULT_GAP_PERIODS = 5.0
#: Default ``gyr_hold_max`` in s: how long a gyro dropout is bridged with the last valid rate.
DEFAULT_GYR_HOLD_MAX = 0.1

#: Largest gyro component in rad/s accepted as a measurement; a larger finite one is an invalid
#: sample, like NaN. 10⁴ rad/s ≈ 1,600 rev/s (95,000 rpm) is over 100 times the largest MEMS
#: range (±4000 °/s ≈ 70 rad/s) and above the spin of any vehicle or projectile an attitude
#: filter tracks, yet far from overflow: its square, times any capped step, stays below 1e30.
MAX_GYR_RATE = 1e4
#: Largest accelerometer component in m/s² accepted as a measurement (≈ 10,000 g); beyond it a
#: finite sample is invalid, like NaN. MEMS accelerometers' full scales reach ±400 g
#: (≈ 4·10³ m/s²), and a reading far above its sensor's range is corrupt data; squares stay
#: ≈ 1e10, far from overflow.
MAX_SPECIFIC_FORCE = 1e5
#: Largest magnetometer component accepted as a measurement, in the sample's own unit (the
#: interface accepts any consistent unit). 10¹² is 1,000 T in nT (the finest unit in use: the
#: Earth's field is 25,000–65,000 nT; the strongest magnets reach a few T), so no real sample in
#: nT, µT, mG, G, T or raw counts comes near it, while the MEKF's hard-iron fit, which sums
#: ‖m‖⁴ (≤ 1e49), stays far from overflow. Beyond it a finite sample is invalid, like NaN.
MAX_MAG_FIELD = 1e12


class AttitudeFilter(ABC, Generic[P, S]):
    """Base class of the 3-D estimators.

    Subclasses set :attr:`name`, :attr:`params_type`, implement :meth:`_initial_state`,
    :meth:`_update_one` and (for speed) :meth:`_run_batch`, and keep all mutable state in
    ``self._state`` (a dataclass of numpy arrays and floats). An offline estimator, whose
    batch output uses the whole batch (a smoother: :meth:`run` is not a loop of
    :meth:`update`, and a batch split in two differs from the whole), sets :attr:`offline`.

    Parameters
    ----------
    params : params dataclass, optional
        Tuning; defaults to ``params_type()``.
    dt : float
        Nominal sample period in s, > 0 (used for every sample unless :meth:`run` or
        :meth:`update` is given per-sample periods).
    frame : Frame, default Frame.ENU
        Earth frame of the reported orientation.
    max_gap : float, optional
        Longest period in s over which a gyro sample is integrated; a longer one is a gap
        (flag ``gap``, module docstring). Default :data:`DEFAULT_GAP_PERIODS` × ``dt``.
    gyr_hold_max : float, default :data:`DEFAULT_GYR_HOLD_MAX`
        Longest time in s (since the last valid gyro sample) over which NaN/Inf gyro samples
        are bridged with the last valid rate; 0 holds the attitude at once.
    """

    name: ClassVar[str] = "filter"
    params_type: ClassVar[type]
    #: True for an offline estimator (each output sample of :meth:`run` uses later samples).
    offline: ClassVar[bool] = False

    def __init__(
        self,
        params: P | None = None,
        dt: float = 0.01,
        *,
        frame: Frame = Frame.ENU,
        max_gap: float | None = None,
        gyr_hold_max: float = DEFAULT_GYR_HOLD_MAX,
    ):
        if params is None:
            params = self.params_type()
        if not isinstance(params, self.params_type):
            raise TypeError(
                f"{type(self).__name__} needs {self.params_type.__name__}; got "
                f"{type(params).__name__}"
            )
        dt = float(dt)
        if not (np.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a positive sample period in s; got {dt!r}")
        if not isinstance(frame, Frame):
            raise TypeError(f"frame must be a poise.rotation.Frame; got {frame!r}")
        max_gap = DEFAULT_GAP_PERIODS * dt if max_gap is None else float(max_gap)
        if not (max_gap >= dt and np.isfinite(max_gap)):
            raise ValueError(
                f"max_gap must be a finite time in s, at least the sample period {dt!r}; "
                f"got {max_gap!r}"
            )
        gyr_hold_max = float(gyr_hold_max)
        if not gyr_hold_max >= 0.0:
            raise ValueError(f"gyr_hold_max must be a time in s, ≥ 0; got {gyr_hold_max!r}")
        self.params: P = params
        self.dt = dt
        self.frame = frame
        self.max_gap = max_gap
        self.gyr_hold_max = gyr_hold_max
        self._dt_fixed = np.array([dt])
        self._state: S = self._initial_state()

    # -- to implement -------------------------------------------------------------------------
    @abstractmethod
    def _initial_state(self) -> S:
        """A fresh state (not yet initialised from data)."""

    @abstractmethod
    def _update_one(self, gyr: Array, acc: Array, mag: Array | None, dt: float) -> None:
        """One sample on validated float64 (3,) arrays (NaN allowed: skip that correction)
        with its validated period ``dt`` in s."""

    def _run_batch(self, gyr: Array, acc: Array, mag: Array | None, dt: Array) -> FilterResult:
        """Batch on validated (N, 3) arrays; ``dt`` holds one period (the fixed one, for every
        sample) or N. Override with a numba kernel for speed."""
        n = len(gyr)
        q = np.empty((n, 4))
        for k in range(n):
            self._update_one(gyr[k], acc[k], None if mag is None else mag[k], dt[k % len(dt)])
            q[k] = self.quat_enu
        return FilterResult(q)

    # -- public -------------------------------------------------------------------------------
    @property
    @abstractmethod
    def quat_enu(self) -> Array:
        """Current orientation, body → ENU, shape (4,)."""

    @property
    def quat(self) -> Array:
        """Current orientation, body → :attr:`frame`, shape (4,)."""
        q = self.quat_enu
        return q if self.frame is Frame.ENU else convert_orientation(q, Frame.ENU, self.frame)

    def update(
        self,
        gyr: ArrayLike,
        acc: ArrayLike,
        mag: ArrayLike | None = None,
        *,
        dt: float | None = None,
    ) -> Array:
        """Process one sample; returns the new orientation (4,) in :attr:`frame`.

        Parameters
        ----------
        gyr : array_like, shape (3,)
            Angular rate in rad/s, body frame.
        acc : array_like, shape (3,)
            Specific force in m/s², body frame.
        mag : array_like, shape (3,), optional
            Magnetic field (any consistent unit, e.g. µT), body frame; None for 6-D.
        dt : float, optional
            Time in s since the previous sample (finite, > 0); default the constructor's
            period.

        Returns
        -------
        ndarray, shape (4,)
            The orientation after the sample.

        Notes
        -----
        A sensor's sample with a NaN/Inf component or one beyond its bound
        (:data:`MAX_GYR_RATE`, :data:`MAX_SPECIFIC_FORCE`, :data:`MAX_MAG_FIELD`) is invalid
        (module docstring).
        """
        g = _one(gyr, "gyr")
        a = _one(acc, "acc")
        m = None if mag is None else _one(mag, "mag")
        h = self.dt if dt is None else float(_periods(dt, 1, self.dt)[0])
        self._update_one(g, a, m, h)
        return self.quat

    def run(
        self,
        gyr: Any,
        acc: ArrayLike | None = None,
        mag: ArrayLike | None = None,
        *,
        dt: ArrayLike | None = None,
        check_units: bool = True,
    ) -> FilterResult:
        """Process a batch of samples from the current state; the state advances.

        ``run(recording)`` takes an :class:`~poise.io.recording.ImuRecording` (what
        :func:`poise.io.read_imu` returns): its gyro, accelerometer, magnetometer (if any:
        9-D; ``recording.with_arrays(mag=None)`` for 6-D) and per-sample periods (or its
        fixed rate when it has no timestamps).

        Parameters
        ----------
        gyr : array_like, shape (N, 3), or ImuRecording
            Angular rate in rad/s, body frame; or a recording (then ``acc``, ``mag`` and
            ``dt`` come from it unless given).
        acc : array_like, shape (N, 3)
            Specific force in m/s², body frame (required with arrays). NaN/Inf samples are
            allowed: they are flagged and that sample's correction (or propagation) skipped;
            so are finite impossible ones, beyond :data:`MAX_GYR_RATE` or
            :data:`MAX_SPECIFIC_FORCE` (module docstring).
        mag : array_like, shape (N, 3), optional
            Magnetic field, body frame; None for 6-D; NaN rows mark missing samples, and so
            do rows beyond :data:`MAX_MAG_FIELD`.
        dt : float or array_like, shape (N,), optional
            Sample periods in s, ``dt[k] = t[k] - t[k-1]`` (e.g. from :func:`sample_periods`),
            or one period for all samples; default the constructor's ``dt``. Each must be
            finite and > 0 (:class:`~poise.errors.NonFiniteInputError` or
            :class:`~poise.errors.PoiseError` naming the first bad index); a period above
            :attr:`max_gap` is a gap (module docstring).
        check_units : bool, default True
            Warn when the gyro does not look like rad/s (:func:`warn_if_degrees`; once per
            instance). A recording from :func:`poise.io.read_imu` was checked already.

        Returns
        -------
        FilterResult
        """
        if hasattr(gyr, "sensors") and hasattr(gyr, "periods"):  # an ImuRecording
            rec = gyr
            gyr = rec.get("gyr")
            acc = rec.get("acc") if acc is None else acc
            mag = rec.mag if mag is None else mag
            if dt is None:
                dt = rec.periods if rec.periods is not None else 1.0 / rec.rate_hz
            check_units = check_units and not rec.source.get("units_checked", False)
        if acc is None:
            raise InputShapeError("acc is required: run(gyr, acc, mag=None, dt=None)")
        g = _many(gyr, "gyr")
        a = _many(acc, "acc")
        if len(a) != len(g):
            raise InputShapeError(f"gyr and acc lengths differ: {len(g)} and {len(a)}")
        m = None
        if mag is not None:
            m = _many(mag, "mag")
            if len(m) != len(g):
                raise InputShapeError(f"gyr and mag lengths differ: {len(g)} and {len(m)}")
        d = self._dt_fixed if dt is None else _periods(dt, len(g), self.dt)
        if check_units and not getattr(self, "_units_warned", False):  # once per instance
            self._units_warned = warn_if_degrees(g, a, d)
        res = self._run_batch(g, a, m, d)
        if self.frame is not Frame.ENU:
            res.quat = convert_orientation(res.quat, Frame.ENU, self.frame)
        res.frame = self.frame
        return res

    def get_state(self) -> S:
        """A deep copy of the state, for :meth:`set_state` on this or another instance."""
        return copy.deepcopy(self._state)

    def set_state(self, state: S) -> None:
        """Restore a state from :meth:`get_state` (deep-copied, so the source stays valid).

        Parameters
        ----------
        state : state dataclass
            A state of exactly this filter's state type, e.g. from :meth:`get_state`.

        Raises
        ------
        TypeError
            If ``state`` is of another type.
        """
        if type(state) is not type(self._state):
            raise TypeError(
                f"state must be {type(self._state).__name__}; got {type(state).__name__}"
            )
        self._state = copy.deepcopy(state)

    def reset(self) -> None:
        """Forget everything: back to the state right after construction."""
        self._state = self._initial_state()

    def describe(self) -> dict[str, Any]:
        """Name, sample period and parameters, for logs and reports."""
        from dataclasses import asdict

        return {
            "filter": self.name,
            "dt": self.dt,
            "max_gap": self.max_gap,
            "gyr_hold_max": self.gyr_hold_max,
            "params": asdict(self.params),  # type: ignore[call-overload]
        }


#: |ω| above this (rad/s, ≈ 2000 °/s, the largest MEMS range) suggests a gyro logged in °/s
#: (:data:`poise._gyro_units.GYRO_PEAK_LIMIT`).
DEGREES_SUSPECT_RATE = GYRO_PEAK_LIMIT


def warn_if_degrees(
    gyr: Array, acc: Array | None = None, dt: ArrayLike | None = None, *, name: str = "gyr"
) -> bool:
    """Warn (:class:`~poise.errors.UnitsWarning`) when a gyro does not look like rad/s.

    Delegates to :func:`poise._gyro_units.gyro_unit_evidence`: a peak above
    :data:`DEGREES_SUSPECT_RATE` rad/s (beyond every MEMS range), or — with ``acc`` and
    ``dt`` — the gyro-integrated tilt change over windows of motion against the
    accelerometer's (57× too large: °/s read as rad/s; 57× too small: rad/s converted as if
    °/s). The warning says what was found.

    Parameters
    ----------
    gyr : ndarray, shape (N, 3)
        Gyroscope samples, expected in rad/s; NaN and Inf are ignored.
    acc : ndarray, shape (N, 3), optional
        Specific force of the same samples (m/s²); without it only the peak is judged.
    dt : float or array_like, shape (N,), optional
        Sample period(s) in s; without it only the peak is judged.
    name : str, default "gyr"
        Argument name used in the warning.

    Returns
    -------
    bool
        True when it warned.
    """
    verdict = gyro_unit_evidence(gyr, acc, dt, name=name)
    if verdict.suspect:
        warnings.warn(verdict.message, UnitsWarning, stacklevel=3)
    return verdict.suspect


def sample_periods(t: ArrayLike, first: float | None = None) -> Array:
    """Per-sample periods in s from timestamps, for ``run(..., dt=...)``.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times in s, strictly increasing.
    first : float, optional
        Period of the first sample (its predecessor is unknown); default the median period.

    Returns
    -------
    ndarray, shape (N,)
        ``dt[k] = t[k] - t[k-1]`` for ``k ≥ 1``, ``dt[0] = first``.
    """
    tt = np.asarray(t, dtype=np.float64)
    if tt.ndim != 1 or tt.size < 1:
        raise InputShapeError(f"t must have shape (N,) with N ≥ 1; got {tt.shape}")
    bad = np.flatnonzero(~np.isfinite(tt))
    if bad.size:
        raise NonFiniteInputError(f"t[{bad[0]}] = {float(tt[bad[0]])!r} is not finite")
    d = np.diff(tt)
    back = np.flatnonzero(d <= 0.0)
    if back.size:
        k = int(back[0]) + 1
        raise PoiseError(
            f"timestamps must increase strictly: t[{k}] = {float(tt[k])!r} s after "
            f"t[{k - 1}] = {float(tt[k - 1])!r} s"
        )
    if first is None:
        if d.size == 0:
            raise PoiseError("one timestamp only: give the first sample's period (first=)")
        first = float(np.median(d))
    return np.concatenate(([float(first)], d))


def _periods(dt: ArrayLike, n: int, nominal: float) -> Array:
    """Validated sample periods: an (n,) array, or a 1-element array for one fixed period."""
    arr = np.asarray(dt, dtype=np.float64)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    elif arr.shape != (n,):
        raise InputShapeError(
            f"dt must be one period or one per sample, shape ({n},); got shape {arr.shape}"
        )
    if arr.size == 0:
        return np.array([nominal])
    ok = np.isfinite(arr)
    if not ok.all():
        k = int(np.argmin(ok))
        raise NonFiniteInputError(
            f"dt[{k}] = {float(arr[k])!r}: sample periods must be finite and > 0 s "
            f"({np.count_nonzero(~ok)} non-finite)"
        )
    pos = arr > 0.0
    if not pos.all():
        k = int(np.argmin(pos))
        raise PoiseError(
            f"dt[{k}] = {float(arr[k])!r}: sample periods must be finite and > 0 s "
            f"({np.count_nonzero(~pos)} not > 0; repeated or backward timestamps?)"
        )
    return np.ascontiguousarray(arr)


def _one(x: ArrayLike, name: str) -> Array:
    arr = np.asarray(x, dtype=np.float64)
    if arr.shape != (3,):
        raise InputShapeError(f"{name} must have shape (3,) for one sample; got {arr.shape}")
    return arr


def _many(x: ArrayLike, name: str) -> Array:
    arr = np.ascontiguousarray(np.asarray(x, dtype=np.float64))
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputShapeError(f"{name} must have shape (N, 3); got {arr.shape}")
    return arr
