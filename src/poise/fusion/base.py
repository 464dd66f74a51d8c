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
"""

from __future__ import annotations

import copy
import warnings
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar, Generic, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.errors import InputShapeError, UnitsWarning
from poise.rotation.frames import Frame, convert_orientation

__all__ = ["FilterResult", "AttitudeFilter", "FLAG_NAMES", "warn_if_degrees"]

Array = NDArray[np.float64]
P = TypeVar("P")
S = TypeVar("S")

#: Per-sample flags an estimator may report (each a bool array of shape (N,)).
FLAG_NAMES = (
    "invalid_gyr",  # gyroscope sample NaN/Inf: propagation skipped (held), flagged
    "invalid_acc",  # accelerometer sample NaN/Inf/zero/saturated: correction skipped
    "invalid_mag",  # magnetometer missing/NaN/zero: heading correction skipped
    "acc_rejected",  # accelerometer judged dynamic (|a| far from g): correction reduced/skipped
    "mag_disturbed",  # magnetic disturbance detected (field norm or dip off): heading held
    "rest",  # rest detected (bias estimation active where the filter has it)
)


@dataclass
class FilterResult:
    """Output of a batch run.

    Attributes
    ----------
    quat : ndarray, shape (N, 4)
        Orientation after each sample, body → ``frame``.
    bias : ndarray, shape (N, 3) or None
        Estimated gyroscope bias in rad/s, body frame, for filters that estimate it.
    flags : dict of str to ndarray of bool, shape (N,)
        Per-sample diagnostics; keys from :data:`FLAG_NAMES`.
    frame : Frame
        Earth frame of ``quat``.
    extra : dict of str to ndarray
        Filter-specific internal signals (e.g. error covariance diagonal), for diagnostics.
    """

    quat: Array
    bias: Array | None = None
    flags: dict[str, NDArray[np.bool_]] = field(default_factory=dict)
    frame: Frame = Frame.ENU
    extra: dict[str, Array] = field(default_factory=dict)


class AttitudeFilter(ABC, Generic[P, S]):
    """Base class of the 3-D estimators.

    Subclasses set :attr:`name`, :attr:`params_type`, implement :meth:`_initial_state`,
    :meth:`_update_one` and (for speed) :meth:`_run_batch`, and keep all mutable state in
    ``self._state`` (a dataclass of numpy arrays and floats).

    Parameters
    ----------
    params : params dataclass, optional
        Tuning; defaults to ``params_type()``.
    dt : float
        Sample period in s, > 0.
    frame : Frame, default Frame.ENU
        Earth frame of the reported orientation.
    """

    name: ClassVar[str] = "filter"
    params_type: ClassVar[type]

    def __init__(self, params: P | None = None, dt: float = 0.01, *, frame: Frame = Frame.ENU):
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
        self.params: P = params
        self.dt = dt
        self.frame = frame
        self._state: S = self._initial_state()

    # -- to implement -------------------------------------------------------------------------
    @abstractmethod
    def _initial_state(self) -> S:
        """A fresh state (not yet initialised from data)."""

    @abstractmethod
    def _update_one(self, gyr: Array, acc: Array, mag: Array | None) -> None:
        """One sample on validated float64 (3,) arrays (NaN allowed: skip that correction)."""

    def _run_batch(self, gyr: Array, acc: Array, mag: Array | None) -> FilterResult:
        """Batch on validated (N, 3) arrays; override with a numba kernel for speed."""
        n = len(gyr)
        q = np.empty((n, 4))
        for k in range(n):
            self._update_one(gyr[k], acc[k], None if mag is None else mag[k])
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

    def update(self, gyr: ArrayLike, acc: ArrayLike, mag: ArrayLike | None = None) -> Array:
        """Process one sample; returns the new orientation (4,) in :attr:`frame`.

        Parameters
        ----------
        gyr : array_like, shape (3,)
            Angular rate in rad/s, body frame.
        acc : array_like, shape (3,)
            Specific force in m/s², body frame.
        mag : array_like, shape (3,), optional
            Magnetic field (any consistent unit, e.g. µT), body frame; None for 6-D.
        """
        g = _one(gyr, "gyr")
        a = _one(acc, "acc")
        m = None if mag is None else _one(mag, "mag")
        self._update_one(g, a, m)
        return self.quat

    def run(self, gyr: ArrayLike, acc: ArrayLike, mag: ArrayLike | None = None) -> FilterResult:
        """Process a batch of samples from the current state; the state advances.

        Parameters
        ----------
        gyr, acc : array_like, shape (N, 3)
            Angular rate (rad/s) and specific force (m/s²), body frame. NaN/Inf samples are
            allowed: they are flagged and that sample's correction (or propagation) skipped.
        mag : array_like, shape (N, 3), optional
            Magnetic field, body frame; None for 6-D; NaN rows mark missing samples.

        Returns
        -------
        FilterResult
        """
        g = _many(gyr, "gyr")
        a = _many(acc, "acc")
        if len(a) != len(g):
            raise InputShapeError(f"gyr and acc lengths differ: {len(g)} and {len(a)}")
        m = None
        if mag is not None:
            m = _many(mag, "mag")
            if len(m) != len(g):
                raise InputShapeError(f"gyr and mag lengths differ: {len(g)} and {len(m)}")
        warn_if_degrees(g)
        res = self._run_batch(g, a, m)
        if self.frame is not Frame.ENU:
            res.quat = convert_orientation(res.quat, Frame.ENU, self.frame)
        res.frame = self.frame
        return res

    def get_state(self) -> S:
        """A deep copy of the state, for :meth:`set_state` on this or another instance."""
        return copy.deepcopy(self._state)

    def set_state(self, state: S) -> None:
        """Restore a state from :meth:`get_state` (deep-copied, so the source stays valid)."""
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

        return {"filter": self.name, "dt": self.dt, "params": asdict(self.params)}  # type: ignore[call-overload]


#: |ω| above this (rad/s, ≈ 2000 °/s, the largest MEMS range) suggests a gyro logged in °/s.
DEGREES_SUSPECT_RATE = 35.0


def warn_if_degrees(gyr: Array, name: str = "gyr") -> bool:
    """Warn (:class:`~poise.errors.UnitsWarning`) when a gyro looks like it is in °/s.

    A rate above :data:`DEGREES_SUSPECT_RATE` rad/s exceeds every MEMS gyro's range, while
    the same numbers read as °/s are ordinary; returns True when it warned.
    """
    finite = np.abs(gyr[np.isfinite(gyr)])
    if finite.size and finite.max() > DEGREES_SUSPECT_RATE:
        warnings.warn(
            f"{name} reaches {finite.max():.1f} rad/s (≈ {np.degrees(finite.max()):.0f} °/s), "
            "beyond any MEMS gyro's range: is it in °/s? poise expects rad/s "
            "(multiply by π/180)",
            UnitsWarning,
            stacklevel=3,
        )
        return True
    return False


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
