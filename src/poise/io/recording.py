"""The one type every IMU data source is read into: :class:`ImuRecording`.

Whatever the source — a CSV log, a BROAD trial, a ROS bag, a generic delimited file with a
column map, a DataFrame or arrays — :func:`poise.io.read_imu` returns an :class:`ImuRecording`
in SI units (s, rad/s, m/s², µT), and every command and filter takes it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.errors import InputShapeError

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["ImuRecording", "SENSORS"]

Array = NDArray[np.float64]

#: Sensor names of a recording (``2``: a second IMU on the same body), in column order.
SENSORS = ("gyr", "acc", "mag", "gyr2", "acc2", "mag2")


@dataclass(frozen=True, eq=False)
class ImuRecording:
    """IMU samples in SI units, with their timing, units as read and provenance.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times in s: as recorded, or ``k / rate_hz`` when the source has none
        (``timestamps`` False).
    gyr : ndarray, shape (N, 3) or None
        Angular rate in rad/s, body frame; NaN where a sample is missing.
    acc : ndarray, shape (N, 3) or None
        Specific force in m/s² (at rest the up axis reads +9.81).
    mag : ndarray, shape (N, 3) or None
        Magnetic field in µT, or in the source's arbitrary units when ``units["mag"]`` is
        ``"arb"``; NaN between the samples of a slower magnetometer.
    rate_hz : float
        Nominal sample rate in Hz (``1 / median(dt)``, or the rate given).
    gyr2, acc2, mag2 : ndarray, shape (N, 3) or None
        A second IMU on the same body (same units).
    source : dict
        Provenance and reading notes: ``path``, ``format`` (``"imu-csv"``, ``"broad"``,
        ``"rosbag"``, ``"delimited"``, ``"dataframe"``, ``"arrays"``, ``"parquet"``),
        ``timestamps`` (bool: ``t`` comes from the source), ``gaps`` (indices ``k`` where
        ``t[k] - t[k-1]`` is a gap), ``jitter`` (robust std / median of the periods),
        ``columns``, ``ignored_columns``, ``skipped_lines``, and format-specific keys.
    ref_quat : ndarray, shape (N, 4) or None
        A reference orientation, body → ENU, ``[w, x, y, z]`` (e.g. BROAD's optical
        reference); NaN where it is unknown.
    units : dict of str to str
        Unit of each sensor as read (``"deg_s"``, ``"g"``, ``"uT"``, ``"arb"``, ...), by
        sensor name and ``"t"``.
    extra : dict of str to ndarray
        Other per-sample arrays of the source, length N (e.g. BROAD's ``movement`` mask).
    """

    t: Array
    gyr: Array | None
    acc: Array | None
    mag: Array | None = None
    rate_hz: float = math.nan
    gyr2: Array | None = None
    acc2: Array | None = None
    mag2: Array | None = None
    source: dict[str, Any] = field(default_factory=dict)
    ref_quat: Array | None = None
    units: dict[str, str] = field(default_factory=dict)
    extra: dict[str, NDArray[Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.t)
        if np.ndim(self.t) != 1:
            raise InputShapeError(f"t must have shape (N,); got {np.shape(self.t)}")
        for s in SENSORS:
            a = getattr(self, s)
            if a is not None and np.shape(a) != (n, 3):
                raise InputShapeError(f"{s} must have shape ({n}, 3); got {np.shape(a)}")
        if self.ref_quat is not None and np.shape(self.ref_quat) != (n, 4):
            raise InputShapeError(f"ref_quat must have shape ({n}, 4); got {self.ref_quat.shape}")
        for k, v in self.extra.items():
            if len(v) != n:
                raise InputShapeError(f"extra[{k!r}] must have length {n}; got {len(v)}")

    # -- access --------------------------------------------------------------------------
    @property
    def sensors(self) -> dict[str, Array]:
        """The present sensors, name → (N, 3) array, in :data:`SENSORS` order."""
        return {s: a for s in SENSORS if (a := getattr(self, s)) is not None}

    def get(self, name: str) -> Array:
        """Sensor ``name``'s samples (N, 3), with a clear error if the recording has none.

        Parameters
        ----------
        name : str
            One of :data:`SENSORS`.

        Returns
        -------
        ndarray, shape (N, 3)
            The stored array (SI units), not a copy.

        Raises
        ------
        ValueError
            ``name`` is not in :data:`SENSORS`.
        InputShapeError
            The recording has no ``name`` (the message lists the sensors it has).
        """
        if name not in SENSORS:
            raise ValueError(f"unknown sensor {name!r}; use one of {', '.join(SENSORS)}")
        a = getattr(self, name)
        if a is None:
            have = ", ".join(self.sensors) or "none"
            where = self.source.get("path") or self.source.get("format", "the recording")
            raise InputShapeError(
                f"{where}: no {name} columns ({name}_x_<unit>, …) or channel; it has: {have}"
            )
        return a

    @property
    def has_timestamps(self) -> bool:
        """True when ``t`` comes from the source (not made up from the rate)."""
        return bool(self.source.get("timestamps", True))

    @cached_property
    def dt(self) -> Array:
        """Per-sample period in s, shape (N,): ``dt[k] = t[k] - t[k-1]``, ``dt[0]`` = median.

        Computed once (the recording is immutable); treat it as read-only.
        """
        if len(self.t) < 2:
            return np.full(len(self.t), 1.0 / self.rate_hz)
        out = np.empty(len(self.t))
        np.subtract(self.t[1:], self.t[:-1], out=out[1:])
        out[0] = self.median_dt
        return out

    @property
    def periods(self) -> Array | None:
        """Per-sample periods for a filter's ``run(dt=...)``, or None without timestamps."""
        return self.dt if self.has_timestamps else None

    @cached_property
    def median_dt(self) -> float:
        """Median sample period in s (computed once)."""
        if len(self.t) < 2:
            return 1.0 / self.rate_hz
        med = self.source.get("median_dt")  # the reader's timing rules computed it
        return float(med) if med is not None else float(np.median(np.diff(self.t)))

    @property
    def duration(self) -> float:
        """``t[-1] - t[0]`` in s (0 for one sample)."""
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

    def __len__(self) -> int:
        return len(self.t)

    def __repr__(self) -> str:
        have = ", ".join(self.sensors) or "no sensors"
        fmt = self.source.get("format", "?")
        return (
            f"ImuRecording({len(self)} samples, {self.rate_hz:.6g} Hz, {have}; {fmt}"
            + (f" {self.source['path']}" if self.source.get("path") else "")
            + ")"
        )

    # -- derived recordings ------------------------------------------------------------
    def slice(self, start: int | None = None, stop: int | None = None) -> ImuRecording:
        """Samples ``start:stop`` as a new recording (views of the arrays).

        Parameters
        ----------
        start, stop : int, optional
            Python slice bounds on the sample index.

        Returns
        -------
        ImuRecording
        """
        sl = slice(start, stop)
        arrays = {s: None if (a := getattr(self, s)) is None else a[sl] for s in SENSORS}
        lo = range(len(self))[sl]
        gaps = [k - lo.start for k in self.source.get("gaps", []) if k in lo and k != lo.start]
        return replace(
            self,
            t=self.t[sl],
            ref_quat=None if self.ref_quat is None else self.ref_quat[sl],
            extra={k: v[sl] for k, v in self.extra.items()},
            source={**{k: v for k, v in self.source.items() if k != "median_dt"}, "gaps": gaps},
            **arrays,
        )

    def with_arrays(self, **arrays: Array | None) -> ImuRecording:
        """A copy with some sensor arrays replaced (e.g. calibrated), same timing.

        Parameters
        ----------
        **arrays : ndarray, shape (N, 3), or None
            Keyword arguments named after :data:`SENSORS`.

        Returns
        -------
        ImuRecording
        """
        for k in arrays:
            if k not in SENSORS:
                raise ValueError(f"unknown sensor {k!r}; use one of {', '.join(SENSORS)}")
        return replace(self, **arrays)  # type: ignore[arg-type]

    # -- out ---------------------------------------------------------------------------
    def column_names(self, sensor: str) -> list[str]:
        """The x, y, z column names of ``sensor`` with its SI unit (``gyr_x_rad_s``, …).

        Parameters
        ----------
        sensor : str
            One of :data:`SENSORS`.

        Returns
        -------
        list of str
            ``mag`` columns end in ``_uT``, or ``_arb`` when the field is in arbitrary units.
        """
        kind = sensor.rstrip("2")
        unit = {"gyr": "rad_s", "acc": "m_s2", "mag": "uT"}[kind]
        if kind == "mag" and self.units.get(sensor) == "arb":
            unit = "arb"
        return [f"{sensor}_{ax}_{unit}" for ax in "xyz"]

    def to_dict(self) -> dict[str, NDArray[Any]]:
        """Flat columns in SI, named as in a CSV log header (``docs/imu-csv.md``).

        Returns
        -------
        dict of str to ndarray, shape (N,)
            ``t_s``, ``gyr_x_rad_s`` … ``mag_z_uT`` (the present sensors), ``ref_qw`` …
            ``ref_qz`` with a reference, and the extra arrays.
        """
        cols: dict[str, NDArray[Any]] = {"t_s": self.t}
        for s, a in self.sensors.items():
            for i, c in enumerate(self.column_names(s)):
                cols[c] = a[:, i]
        if self.ref_quat is not None:
            for i, c in enumerate("wxyz"):
                cols[f"ref_q{c}"] = self.ref_quat[:, i]
        cols.update(self.extra)
        return cols

    def to_pandas(self) -> pd.DataFrame:
        """The recording as a DataFrame indexed by ``t_s``, one column per axis (SI).

        Returns
        -------
        pandas.DataFrame
            Columns named as in a CSV log header (:meth:`to_dict`), so
            :func:`poise.io.read_imu` reads the frame back; ``attrs`` holds ``units`` and the
            scalar entries of ``source``.
        """
        import pandas as pd

        cols = self.to_dict()
        t = cols.pop("t_s")
        df = pd.DataFrame(cols, index=pd.Index(t, name="t_s"))
        df.attrs["units"] = dict(self.units)
        df.attrs["source"] = {
            k: v for k, v in self.source.items() if isinstance(v, str | int | float | bool)
        }
        return df

    # -- checks ------------------------------------------------------------------------
    def require(self, *names: str) -> ImuRecording:
        """Raise when one of the sensors ``names`` is absent; returns ``self``.

        Parameters
        ----------
        *names : str
            Sensors from :data:`SENSORS`.

        Returns
        -------
        ImuRecording
        """
        for n in names:
            self.get(n)
        return self


def as_array3(x: ArrayLike | None, name: str, n: int | None) -> Array | None:
    """``x`` as a C-contiguous float64 (n, 3) array (None stays None), or a clear error.

    Parameters
    ----------
    x : array_like, shape (N, 3), or None
        The samples.
    name : str
        Name used in the error message.
    n : int or None
        Required length (None: any).

    Returns
    -------
    ndarray, shape (N, 3), or None
    """
    if x is None:
        return None
    try:
        a = np.ascontiguousarray(np.asarray(x, dtype=np.float64))
    except (TypeError, ValueError) as exc:
        raise InputShapeError(f"{name} must be numeric; {exc}") from None
    if a.ndim != 2 or a.shape[1] != 3 or (n is not None and len(a) != n):
        want = f"({n}, 3)" if n is not None else "(N, 3)"
        raise InputShapeError(f"{name} must have shape {want}; got {a.shape}")
    return a
