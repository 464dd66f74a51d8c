"""The generic CSV IMU log: reader and writer (format documented in ``docs/imu-csv.md``).

A header row names the columns with their units, e.g.::

    t_s,gyr_x_deg_s,gyr_y_deg_s,gyr_z_deg_s,acc_x_g,acc_y_g,acc_z_g,mag_x_uT,mag_y_uT,mag_z_uT

Columns are ``<sensor>_<axis>_<unit>`` with sensor ``gyr``, ``acc``, ``mag`` (and ``gyr2``,
``acc2``, ``mag2`` for a second IMU), axis ``x``/``y``/``z``, and a time column ``t_<unit>``.
Accepted units (case-insensitive, converted to SI on reading): time ``s``, ``ms``, ``us``,
``ns`` (optional; without it the rate must be given); gyroscope ``rad_s`` or ``deg_s``;
accelerometer ``m_s2``, ``g`` (standard gravity, 9.80665 m/s²) or ``mg``; magnetometer ``uT``,
``nT``, ``T``, ``gauss`` or ``mgauss``, read as µT. Lines starting with ``#`` and blank lines are
skipped; other columns are ignored (and listed in the metadata); empty and ``nan`` cells become
NaN (the filters flag those samples; a missing magnetometer sample is an empty cell).
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import tempfile
import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise.conventions import GRAVITY
from poise.errors import InputShapeError, PoiseError

__all__ = [
    "ImuLog",
    "ImuCsvError",
    "TimestampGapWarning",
    "read_imu_csv",
    "write_imu_csv",
    "SENSORS",
    "GYR_UNITS",
    "ACC_UNITS",
    "MAG_UNITS",
    "TIME_UNITS",
    "STANDARD_GRAVITY",
]

Array = NDArray[np.float64]

#: Standard gravity in m/s², used to convert accelerometers logged in g.
STANDARD_GRAVITY = GRAVITY

#: Sensor names of a log (``2``: a second IMU), in column order.
SENSORS = ("gyr", "acc", "mag", "gyr2", "acc2", "mag2")

#: Column unit suffix (lower case) → factor to SI (rad/s, m/s², µT, s).
GYR_UNITS: dict[str, float] = {"rad_s": 1.0, "deg_s": math.pi / 180.0}
ACC_UNITS: dict[str, float] = {"m_s2": 1.0, "g": STANDARD_GRAVITY, "mg": 1e-3 * STANDARD_GRAVITY}
MAG_UNITS: dict[str, float] = {"ut": 1.0, "nt": 1e-3, "t": 1e6, "gauss": 100.0, "mgauss": 0.1}
TIME_UNITS: dict[str, float] = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
_UNITS = {"gyr": GYR_UNITS, "acc": ACC_UNITS, "mag": MAG_UNITS}
_SI_SUFFIX = {"gyr": "rad_s", "acc": "m_s2", "mag": "uT"}
_UNIT_SPELLING = {"ut": "uT", "nt": "nT", "t": "T"}  # how the writer spells units
_SENSOR_RE = re.compile(r"^((?:gyr|acc|mag)2?)_([xyz])_([a-z0-9_]+)$")
_TIME_RE = re.compile(r"^t_([a-z]+)$")
_NAN_CELLS = frozenset({"", "nan", "+nan", "-nan"})
#: Relative spread (std/median) of the sample periods above which a log "jitters" (a warning).
JITTER_WARN = 0.1


class ImuCsvError(PoiseError):
    """A CSV IMU log cannot be read: bad header, corrupt row, or timestamps that go back."""


class TimestampGapWarning(UserWarning):
    """The timestamps of a log have gaps (a period far above the median) or jitter strongly."""


@dataclass(frozen=True)
class ImuLog:
    """An IMU log in SI units.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times in s (as logged, or ``k / rate_hz`` without a time column).
    gyr : ndarray, shape (N, 3) or None
        Angular rate in rad/s, body frame (NaN where a cell was missing); None if absent.
    acc : ndarray, shape (N, 3) or None
        Specific force in m/s²; None if absent.
    mag : ndarray, shape (N, 3) or None
        Magnetic field in µT; None when the log has no magnetometer columns.
    rate_hz : float
        Nominal sample rate in Hz (``1 / median(dt)`` from the timestamps, or the given rate).
    gyr2, acc2, mag2 : ndarray, shape (N, 3) or None
        A second IMU's sensors (same units), None if absent.
    source : dict
        Metadata: ``path``, ``format``, ``columns`` (name → unit), ``ignored_columns``,
        ``skipped_lines`` (line numbers of skipped corrupt rows), ``gaps`` (sample indices
        ``k`` where ``t[k] - t[k-1]`` exceeds the gap threshold), ``jitter`` (robust std / median of
        the periods), ``timestamps`` (bool), ``line_numbers`` (file line of each sample).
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

    @property
    def sensors(self) -> dict[str, Array]:
        """The present sensors, name → (N, 3) array, in :data:`SENSORS` order."""
        return {s: a for s in SENSORS if (a := getattr(self, s)) is not None}

    def get(self, name: str) -> Array:
        """Sensor ``name``'s samples (N, 3), with a clear error if the log has none.

        Parameters
        ----------
        name : str
            One of :data:`SENSORS` (``"gyr"``, ``"acc"``, ``"mag"``, ``"gyr2"``, ``"acc2"``,
            ``"mag2"``).

        Returns
        -------
        ndarray, shape (N, 3)
            The samples in SI (rad/s, m/s², µT); the stored array, not a copy.

        Raises
        ------
        ValueError
            ``name`` is not in :data:`SENSORS`.
        InputShapeError
            The log has no ``name`` columns (the message lists the sensors it has).
        """
        if name not in SENSORS:
            raise ValueError(f"unknown sensor {name!r}; use one of {', '.join(SENSORS)}")
        a = getattr(self, name)
        if a is None:
            have = ", ".join(self.sensors) or "none"
            raise InputShapeError(
                f"the log has no {name} columns ({name}_x_<unit>, …); it has: {have}"
            )
        return a

    @property
    def dt(self) -> Array:
        """Per-sample period in s, shape (N,): ``dt[k] = t[k] - t[k-1]``, ``dt[0]`` = median."""
        if len(self.t) < 2:
            return np.full(len(self.t), 1.0 / self.rate_hz)
        d = np.diff(self.t)
        return np.concatenate(([float(np.median(d))], d))

    @property
    def median_dt(self) -> float:
        """Median sample period in s."""
        return float(np.median(np.diff(self.t))) if len(self.t) > 1 else 1.0 / self.rate_hz

    def __len__(self) -> int:
        return len(self.t)


def _parse_header(cells: list[str], line_no: int, name: str) -> tuple[dict[str, Any], list[str]]:
    """Map the header to column indices and unit factors; returns (layout, ignored names)."""
    layout: dict[str, Any] = {"time": None, "units": {}, **{s: {} for s in SENSORS}}
    ignored: list[str] = []
    seen: set[str] = set()
    for i, raw in enumerate(cells):
        col = raw.strip()
        key = col.lower()
        if key in seen:
            raise ImuCsvError(f"{name} line {line_no}: column {col!r} appears twice")
        seen.add(key)
        m = _SENSOR_RE.match(key)
        if m:
            sensor, axis, unit = m.groups()
            units = _UNITS[sensor.rstrip("2")]
            if unit not in units:
                raise ImuCsvError(
                    f"{name} line {line_no}: column {col!r} has unknown unit {unit!r} for "
                    f"{sensor}; use one of {', '.join(_UNIT_SPELLING.get(u, u) for u in units)}"
                )
            layout[sensor]["xyz".index(axis)] = (i, units[unit], unit)
            layout["units"][col] = unit
            continue
        m = _TIME_RE.match(key)
        if m:
            unit = m.group(1)
            if unit not in TIME_UNITS:
                raise ImuCsvError(
                    f"{name} line {line_no}: time column {col!r} has unknown unit {unit!r}; "
                    f"use one of {', '.join('t_' + u for u in TIME_UNITS)}"
                )
            if layout["time"] is not None:
                raise ImuCsvError(f"{name} line {line_no}: more than one time column")
            layout["time"] = (i, TIME_UNITS[unit])
            layout["units"][col] = unit
            continue
        ignored.append(col)
    for sensor in SENSORS:
        got = layout[sensor]
        if not got:
            layout[sensor] = None
            continue
        missing = [f"{sensor}_{'xyz'[a]}" for a in range(3) if a not in got]
        if missing:
            raise ImuCsvError(
                f"{name} line {line_no}: header has {sensor} columns but lacks "
                f"{', '.join(missing)} (columns like {sensor}_x_{_SI_SUFFIX[sensor.rstrip('2')]})"
            )
        units_used = {got[a][2] for a in range(3)}
        if len(units_used) > 1:
            raise ImuCsvError(
                f"{name} line {line_no}: {sensor} axes use different units "
                f"({', '.join(sorted(units_used))})"
            )
    return layout, ignored


def _parse_row(cells: list[str], ncol: int, line_no: int, name: str) -> list[float]:
    if len(cells) != ncol:
        raise ImuCsvError(f"{name} line {line_no}: {len(cells)} fields, the header has {ncol}")
    out = []
    for j, c in enumerate(cells):
        s = c.strip()
        if s.lower() in _NAN_CELLS:
            out.append(math.nan)
            continue
        try:
            out.append(float(s))
        except ValueError:
            raise ImuCsvError(
                f"{name} line {line_no}: field {j + 1} ({s!r}) is not a number"
            ) from None
    return out


def _parse_rows(
    lines: list[str], line_nos: list[int], ncol: int, name: str, delimiter: str, skip: bool
) -> tuple[Array, list[int], list[int]]:
    """All data rows as (n, ncol); fast path numpy, slow path per row (line numbers, NaN cells)."""
    if not lines:
        return np.empty((0, ncol)), [], []
    try:
        data = np.loadtxt(lines, delimiter=delimiter, ndmin=2, dtype=np.float64, comments=None)
        if data.shape == (len(lines), ncol):
            return data, line_nos, []
    except ValueError:
        pass
    rows: list[list[float]] = []
    kept: list[int] = []
    skipped: list[int] = []
    for line, line_no in zip(lines, line_nos, strict=True):
        try:
            rows.append(_parse_row(line.split(delimiter), ncol, line_no, name))
        except ImuCsvError:
            if not skip:
                raise
            skipped.append(line_no)
            continue
        kept.append(line_no)
    return np.asarray(rows, dtype=np.float64).reshape(-1, ncol), kept, skipped


def read_imu_csv(
    path: str | Path,
    *,
    rate_hz: float | None = None,
    require: Iterable[str] = ("gyr", "acc"),
    allow_nonfinite: bool = True,
    skip_bad_rows: bool = False,
    gap_factor: float = 1.5,
    delimiter: str = ",",
) -> ImuLog:
    """Read a CSV IMU log (``docs/imu-csv.md``), converting every column to SI.

    Parameters
    ----------
    path : str or Path
        The CSV file.
    rate_hz : float, optional
        Sample rate in Hz. Required when the log has no time column (``t_s``, ``t_ms``,
        ``t_us``, ``t_ns``); with one, it overrides the nominal rate (the timestamps are kept).
    require : iterable of str, default ("gyr", "acc")
        Sensors that must be present (any of :data:`SENSORS`; ``()`` accepts any subset).
    allow_nonfinite : bool, default True
        Empty/NaN/Inf sensor cells are kept as NaN/Inf (filters flag them); False raises an
        error naming the first such line (for procedures that need every sample).
    skip_bad_rows : bool, default False
        Skip rows with the wrong number of fields or a non-numeric cell (their line numbers
        go to ``source["skipped_lines"]`` and a warning) instead of raising.
    gap_factor : float, default 1.5
        A step ``t[k] - t[k-1]`` above ``gap_factor`` times the median period is a gap (one
        dropped sample is one): :class:`TimestampGapWarning` with their count and first
        positions.
    delimiter : str, default ","
        Field separator.

    Returns
    -------
    ImuLog

    Raises
    ------
    FileNotFoundError
        The file does not exist.
    ImuCsvError
        No header, unknown unit, an incomplete triad or a required sensor missing, a corrupt
        row (naming its line, unless ``skip_bad_rows``), a missing or non-finite timestamp,
        time that does not increase (naming the row), no time column and no ``rate_hz``, or
        no data rows.

    Warns
    -----
    TimestampGapWarning
        Gaps in the timestamps, or periods whose robust spread (1.4826 × median absolute
        deviation) exceeds 10 % of the median.
    UnitsWarning
        A gyroscope labelled rad/s that reads like °/s.
    """
    from poise.fusion.base import warn_if_degrees

    p = Path(path)
    name = p.name
    if not p.is_file():
        raise FileNotFoundError(f"IMU log not found: {p}")
    if rate_hz is not None and not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz must be a positive rate in Hz; got {rate_hz!r}")
    if not gap_factor > 1.0:
        raise ValueError(f"gap_factor must be > 1; got {gap_factor!r}")
    required = list(require)
    for s in required:
        if s not in SENSORS:
            raise ValueError(f"unknown sensor {s!r} in require; use {', '.join(SENSORS)}")
    try:
        text = p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ImuCsvError(f"{name}: not a UTF-8 text file ({exc})") from None

    layout: dict[str, Any] | None = None
    ignored: list[str] = []
    ncol = 0
    lines: list[str] = []
    line_nos: list[int] = []
    for line_no, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        if layout is None:
            cells = s.split(delimiter)
            layout, ignored = _parse_header(cells, line_no, name)
            ncol = len(cells)
            continue
        lines.append(s)
        line_nos.append(line_no)
    if layout is None:
        raise ImuCsvError(f"{name}: no header row (see docs/imu-csv.md)")
    absent = [s for s in required if layout[s] is None]
    if absent:
        have = ", ".join(s for s in SENSORS if layout[s] is not None) or "none"
        raise ImuCsvError(
            f"{name}: the header has no {' / '.join(absent)} columns (e.g. "
            f"{absent[0]}_x_{_SI_SUFFIX[absent[0].rstrip('2')]}); sensors found: {have}"
        )
    data, line_nos, skipped = _parse_rows(lines, line_nos, ncol, name, delimiter, skip_bad_rows)
    if not len(data):
        raise ImuCsvError(f"{name}: no data rows after the header")
    if skipped:
        shown = ", ".join(map(str, skipped[:10])) + (" …" if len(skipped) > 10 else "")
        warnings.warn(
            f"{name}: skipped {len(skipped)} corrupt row(s) at line(s) {shown}",
            UserWarning,
            stacklevel=2,
        )

    sensors: dict[str, Array | None] = {}
    for sensor in SENSORS:
        cols = layout[sensor]
        if cols is None:
            sensors[sensor] = None
            continue
        idx = [cols[a][0] for a in range(3)]
        block = np.ascontiguousarray(data[:, idx] * cols[0][1])
        if not allow_nonfinite:
            bad = np.flatnonzero(~np.all(np.isfinite(block), axis=1))
            if bad.size:
                raise ImuCsvError(
                    f"{name} line {line_nos[bad[0]]}: {sensor} has an empty or non-finite "
                    f"value ({bad.size} such row(s)); this procedure needs every sample"
                )
        sensors[sensor] = block
    n = len(data)
    gaps: list[int] = []
    jitter = 0.0
    if layout["time"] is None:
        if rate_hz is None:
            raise ImuCsvError(
                f"{name}: no time column (t_s, t_ms, t_us or t_ns) and no sample rate given"
                " (--rate HZ)"
            )
        t = np.arange(n) / float(rate_hz)
        nominal = float(rate_hz)
    else:
        col, factor = layout["time"]
        t = np.ascontiguousarray(data[:, col] * factor)
        bad = np.flatnonzero(~np.isfinite(t))
        if bad.size:
            raise ImuCsvError(f"{name} line {line_nos[bad[0]]}: missing or non-finite timestamp")
        d = np.diff(t)
        back = np.flatnonzero(d <= 0.0)
        if back.size:
            k = int(back[0]) + 1
            raise ImuCsvError(
                f"{name} line {line_nos[k]}: time does not increase (t = {t[k]:.9g} s after "
                f"{t[k - 1]:.9g} s on line {line_nos[k - 1]}); {back.size} such step(s) in all"
            )
        if n > 1:
            med = float(np.median(d))
            gap_mask = d > gap_factor * med
            gaps = [int(k) + 1 for k in np.flatnonzero(gap_mask)]
            if gaps:
                shown = ", ".join(
                    f"line {line_nos[k]} (t = {t[k]:.6g} s, {t[k] - t[k - 1]:.4g} s)"
                    for k in gaps[:5]
                )
                warnings.warn(
                    f"{name}: {len(gaps)} timestamp gap(s) longer than {gap_factor:g}× the "
                    f"median period {med * 1e3:.4g} ms, at {shown}"
                    + (" …" if len(gaps) > 5 else ""),
                    TimestampGapWarning,
                    stacklevel=2,
                )
            jitter = float(1.4826 * np.median(np.abs(d - med)) / med)  # robust σ / median
            if jitter > JITTER_WARN:
                warnings.warn(
                    f"{name}: the sample period jitters by {100 * jitter:.3g} % (robust std / "
                    f"median of {med * 1e3:.4g} ms); poise fuse integrates each sample over its "
                    "own period",
                    TimestampGapWarning,
                    stacklevel=2,
                )
            nominal = float(rate_hz) if rate_hz is not None else 1.0 / med
        else:
            if rate_hz is None:
                raise ImuCsvError(f"{name}: one sample only; give the sample rate (--rate HZ)")
            nominal = float(rate_hz)
    for g in ("gyr", "gyr2"):
        if sensors[g] is not None and layout[g][0][2] == "rad_s":
            warn_if_degrees(sensors[g], f"{name}: {g} (labelled rad/s)")
    source = {
        "path": str(p),
        "format": "imu-csv",
        "columns": dict(layout["units"]),
        "ignored_columns": ignored,
        "skipped_lines": skipped,
        "gaps": gaps,
        "jitter": jitter,
        "timestamps": layout["time"] is not None,
        "line_numbers": np.asarray(line_nos, dtype=np.int64),
    }
    return ImuLog(t=t, rate_hz=nominal, source=source, **sensors)


def _unit_for(sensor: str, units: Mapping[str, str]) -> tuple[str, float]:
    """(suffix as written, factor SI → written unit) for ``sensor``."""
    kind = sensor.rstrip("2")
    u = units.get(sensor, units.get(kind, _SI_SUFFIX[kind]))
    table = _UNITS[kind]
    if u.lower() not in table:
        raise ValueError(f"unknown {kind} unit {u!r}; use one of {', '.join(table)}")
    return _UNIT_SPELLING.get(u.lower(), u.lower()), 1.0 / table[u.lower()]


def write_imu_csv(
    path: str | Path,
    t: ArrayLike | None,
    *,
    units: Mapping[str, str] | None = None,
    comment: str | None = None,
    precision: int = 9,
    **sensors: ArrayLike | None,
) -> Path:
    """Write a CSV IMU log (``docs/imu-csv.md``) from SI arrays, atomically.

    Parameters
    ----------
    path : str or Path
        Output file (its directory is created); replaced only once complete.
    t : array_like, shape (N,), or None
        Sample times in s; None writes no time column (the reader then needs the rate).
    units : mapping, optional
        Units to write, e.g. ``{"t": "ms", "gyr": "deg_s", "acc": "g"}``; a key is a sensor
        (``gyr2``) or a kind (``gyr`` covers ``gyr2`` too). Default SI: ``t_s``, ``rad_s``,
        ``m_s2``, ``uT``.
    comment : str, optional
        Written first as ``#`` lines.
    precision : int, default 9
        Significant digits of the sensor values (the time column gets at least 12).
    **sensors : array_like, shape (N, 3), or None
        Keyword arguments named after :data:`SENSORS` (``gyr``, ``acc``, ``mag``, ``gyr2``,
        ``acc2``, ``mag2``), in SI (rad/s, m/s², µT); None entries are left out. NaN is
        written as ``nan``. Any other name raises ``ValueError``, even with a None value.

    Returns
    -------
    Path

    Raises
    ------
    InputShapeError
        A sensor that is not (N, 3), or ``t`` not (N,).
    ValueError
        An unknown sensor or unit, or no sensor at all.
    """
    units = dict(units or {})
    for k in sensors:  # before dropping None entries: a misspelt name is an error either way
        if k not in SENSORS:
            raise ValueError(f"unknown sensor {k!r}; use {', '.join(SENSORS)}")
    arrays = {k: v for k, v in sensors.items() if v is not None}
    if not arrays:
        raise ValueError("write_imu_csv needs at least one sensor array")
    n = len(np.asarray(next(iter(arrays.values()))))
    header: list[str] = []
    cols: list[Array] = []
    if t is not None:
        tt = np.asarray(t, dtype=np.float64)
        if tt.ndim != 1:
            raise InputShapeError(f"t must have shape (N,); got {tt.shape}")
        n = len(tt)
        tu = units.get("t", "s")
        if tu not in TIME_UNITS:
            raise ValueError(f"unknown time unit {tu!r}; use one of {', '.join(TIME_UNITS)}")
        header.append(f"t_{tu}")
        cols.append(tt[:, None] / TIME_UNITS[tu])
    fmt = [f"%.{max(int(precision), 12)}g"] if t is not None else []  # time: µs over days
    for s in SENSORS:
        if s not in arrays:
            continue
        a = np.asarray(arrays[s], dtype=np.float64)
        if a.shape != (n, 3):
            raise InputShapeError(f"{s} must have shape ({n}, 3); got {a.shape}")
        suffix, factor = _unit_for(s, units)
        header += [f"{s}_{ax}_{suffix}" for ax in "xyz"]
        cols.append(a * factor)
        fmt += [f"%.{int(precision)}g"] * 3
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    head = "".join(f"# {c}\n" for c in comment.splitlines()) if comment else ""
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        with os.fdopen(fd, "w", newline="") as f:
            f.write(head)
            np.savetxt(
                f,
                np.hstack(cols),
                delimiter=",",
                header=",".join(header),
                comments="",
                fmt=fmt,
            )
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return p
