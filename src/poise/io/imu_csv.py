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

import math
import re
import warnings
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poise._gyro_units import warn_gyro_units
from poise.conventions import GRAVITY
from poise.errors import InputShapeError, PoiseError
from poise.io._atomic import atomic_write
from poise.io._csv_parse import HeaderInfo, find_header, read_columns
from poise.io._timing import JITTER_WARN, TimestampGapWarning, resolve_timing
from poise.io.recording import SENSORS, ImuRecording
from poise.io.units import UnitError, parse_unit, unit_names

__all__ = [
    "ImuLog",
    "ImuCsvError",
    "TimestampGapWarning",
    "read_imu_csv",
    "write_imu_csv",
    "warn_units",
    "SENSORS",
    "GYR_UNITS",
    "ACC_UNITS",
    "MAG_UNITS",
    "TIME_UNITS",
    "STANDARD_GRAVITY",
    "JITTER_WARN",
]

Array = NDArray[np.float64]

#: Standard gravity in m/s², used to convert accelerometers logged in g.
STANDARD_GRAVITY = GRAVITY

#: Column unit suffix (lower case) → factor to SI (rad/s, m/s², µT, s), for the writer; the
#: reader takes every spelling of :mod:`poise.io.units`.
GYR_UNITS: dict[str, float] = {"rad_s": 1.0, "deg_s": math.pi / 180.0}
ACC_UNITS: dict[str, float] = {"m_s2": 1.0, "g": STANDARD_GRAVITY, "mg": 1e-3 * STANDARD_GRAVITY}
MAG_UNITS: dict[str, float] = {"ut": 1.0, "nt": 1e-3, "t": 1e6, "gauss": 100.0, "mgauss": 0.1}
TIME_UNITS: dict[str, float] = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
_UNITS = {"gyr": GYR_UNITS, "acc": ACC_UNITS, "mag": MAG_UNITS}
_SI_SUFFIX = {"gyr": "rad_s", "acc": "m_s2", "mag": "uT"}
_UNIT_SPELLING = {"ut": "uT", "nt": "nT", "t": "T"}  # how the writer spells units
_SENSOR_RE = re.compile(r"^((?:gyr|acc|mag)2?)_([xyz])(?:_(.+))?$")
_TIME_RE = re.compile(r"^t_(.+)$")

#: The log type (an alias: every reader returns :class:`~poise.io.recording.ImuRecording`).
ImuLog = ImuRecording


class ImuCsvError(PoiseError):
    """A CSV IMU log cannot be read: bad header, corrupt row, or timestamps that go back."""


def _parse_header(cells: list[str], line_no: int, name: str) -> tuple[dict[str, Any], list[str]]:
    """Map the header to column indices and units; returns (layout, ignored names)."""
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
            sensor, axis, unit_text = m.groups()
            kind = sensor.rstrip("2")
            if unit_text is None:
                raise ImuCsvError(
                    f"{name} line {line_no}: column {col!r} has no unit; name it "
                    f"{col}_{_SI_SUFFIX[kind]} (units: {', '.join(unit_names(kind))}"
                    + (", or arb for arbitrary units" if kind == "mag" else "")
                    + ")"
                )
            try:
                unit = parse_unit(kind, unit_text)
            except UnitError:
                raise ImuCsvError(
                    f"{name} line {line_no}: column {col!r} has unknown unit {unit_text!r} for "
                    f"{sensor}; use one of {', '.join(unit_names(kind))}"
                    + (" (arb: arbitrary units, kept as read)" if kind == "mag" else "")
                ) from None
            layout[sensor]["xyz".index(axis)] = (i, unit.factor, unit.name)
            layout["units"][col] = unit.name
            continue
        m = _TIME_RE.match(key)
        if m:
            try:
                unit = parse_unit("t", m.group(1))
            except UnitError:
                raise ImuCsvError(
                    f"{name} line {line_no}: time column {col!r} has unknown unit "
                    f"{m.group(1)!r}; use one of {', '.join('t_' + u for u in TIME_UNITS)}"
                ) from None
            if layout["time"] is not None:
                raise ImuCsvError(f"{name} line {line_no}: more than one time column")
            layout["time"] = (i, unit.factor)
            layout["units"][col] = unit.name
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


def _no_sensor_message(name: str, absent: list[str], hdr: HeaderInfo, layout: dict) -> str:
    """Why the header is not a poise CSV log, and the two ways in."""
    have = ", ".join(s for s in SENSORS if layout[s] is not None) or "none"
    shown = ", ".join(repr(c) for c in hdr.cells[:12]) + (" …" if len(hdr.cells) > 12 else "")
    text = (
        f"{name}: the header has no {' / '.join(absent)} columns (e.g. "
        f"{absent[0]}_x_{_SI_SUFFIX[absent[0].rstrip('2')]}); sensors found: {have}. "
        f"Its {len(hdr.cells)} column(s): {shown}."
    )
    if len(hdr.cells) == 1 and any(d in hdr.cells[0] for d in ";\t|,"):
        text += " Is the delimiter right (--delimiter)?"
    return (
        text + " Rename the header (docs/imu-csv.md) or map the columns: --columns "
        "'t=0[s],gyr=1:4[deg/s],acc=4:7[g],mag=7:10[uT]' (0-based field indices or names)"
    )


def read_imu_csv(
    path: str | Path,
    *,
    rate_hz: float | None = None,
    require: Iterable[str] = ("gyr", "acc"),
    allow_nonfinite: bool = True,
    skip_bad_rows: bool = False,
    gap_factor: float = 1.5,
    delimiter: str | None = ",",
    check_units: bool = True,
) -> ImuRecording:
    """Read a CSV IMU log (``docs/imu-csv.md``), converting every column to SI.

    Parameters
    ----------
    path : str or Path
        The CSV file.
    rate_hz : float, optional
        Sample rate in Hz. Required when the log has no time column (``t_s``, ``t_ms``,
        ``t_us``, ``t_ns``); with one, it sets the nominal rate (the timestamps are kept),
        and if the timestamps do not increase (printed with too few digits) the samples are
        put at this rate instead (with a warning).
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
    delimiter : str or None, default ","
        Field separator; None guesses it from the header (``,`` ``;`` TAB ``|``). With a
        separator other than ``,`` a decimal comma is accepted.
    check_units : bool, default True
        Warn when a gyro labelled rad/s reads like °/s (:class:`~poise.errors.UnitsWarning`).

    Returns
    -------
    ImuRecording
        ``source["format"]`` is ``"imu-csv"``.

    Raises
    ------
    FileNotFoundError
        The file does not exist.
    ImuCsvError
        No header, unknown unit or a sensor column without one, an incomplete triad or a
        required sensor missing, a corrupt row (naming its line, unless ``skip_bad_rows``),
        a missing or non-finite timestamp, time that does not increase without
        ``rate_hz`` (naming the row), no time column and no ``rate_hz``, or no data rows.

    Warns
    -----
    TimestampGapWarning
        Gaps in the timestamps, or periods whose robust spread (1.4826 × median absolute
        deviation) exceeds 10 % of the median.
    UnitsWarning
        A gyroscope labelled rad/s that reads like °/s.
    """
    p = Path(path)
    name = p.name
    if p.is_dir():
        raise ImuCsvError(f"{p} is a directory, not a CSV IMU log")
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
        hdr = find_header(p, delimiter, name=name)
    except PoiseError as exc:
        raise ImuCsvError(str(exc)) from None
    if hdr.line_no < 0:
        raise ImuCsvError(f"{name}: no header row (see docs/imu-csv.md)")
    layout, ignored = _parse_header(hdr.cells, hdr.line_no, name)
    absent = [s for s in required if layout[s] is None]
    if absent:
        raise ImuCsvError(_no_sensor_message(name, absent, hdr, layout))
    present = [s for s in SENSORS if layout[s] is not None]
    groups = [[layout[s][a][0] for a in range(3)] for s in present]
    if layout["time"] is not None:
        groups.append([layout["time"][0]])
    ncol = len(hdr.cells) + hdr.trailing
    table = read_columns(
        p, hdr, ncol, groups, skip_bad_rows=skip_bad_rows, name=name, error=ImuCsvError
    )
    if not table.n:
        raise ImuCsvError(f"{name}: no data rows after the header")
    skipped = table.skipped
    if skipped:
        shown = ", ".join(map(str, skipped[:10])) + (" …" if len(skipped) > 10 else "")
        warnings.warn(
            f"{name}: skipped {len(skipped)} corrupt row(s) at line(s) {shown}",
            UserWarning,
            stacklevel=2,
        )
    lines = table.line_numbers
    sensors: dict[str, Array | None] = dict.fromkeys(SENSORS)
    units: dict[str, str] = {}
    for sensor, block in zip(present, table.blocks, strict=False):
        cols = layout[sensor]
        factor = cols[0][1]  # one unit per triad (checked with the header)
        if factor != 1.0:
            block *= factor
        units[sensor] = cols[0][2]
        if not allow_nonfinite:
            bad = np.flatnonzero(~np.all(np.isfinite(block), axis=1))
            if bad.size:
                raise ImuCsvError(
                    f"{name} line {lines[bad[0]]}: {sensor} has an empty or non-finite "
                    f"value ({bad.size} such row(s)); this procedure needs every sample"
                )
        sensors[sensor] = block
    t_raw = None
    if layout["time"] is not None:
        col, factor = layout["time"]
        t_raw = table.blocks[-1][:, 0]
        if factor != 1.0:
            t_raw *= factor
        units["t"] = layout["units"][hdr.cells[col]]
    timing = resolve_timing(
        t_raw,
        table.n,
        rate_hz=rate_hz,
        name=name,
        error=ImuCsvError,
        gap_factor=gap_factor,
        line_of=lambda k: f"line {lines[k]}",
    )
    source = {
        "path": str(p),
        "format": "imu-csv",
        "delimiter": hdr.delimiter,
        "columns": dict(layout["units"]),
        "ignored_columns": ignored,
        "comments": hdr.comments,
        "skipped_lines": skipped,
        "gaps": timing.gaps,
        "jitter": timing.jitter,
        "median_dt": timing.median_dt,
        "timestamps": timing.timestamps,
        "line_numbers": lines,
    }
    rec = ImuRecording(t=timing.t, rate_hz=timing.rate_hz, source=source, units=units, **sensors)
    if check_units:
        warn_units(rec, name)
    return rec


def warn_units(rec: ImuRecording, name: str) -> None:
    """Warn when a gyro of ``rec`` does not read like the unit of its label (evidence in the
    message: :func:`poise._gyro_units.gyro_unit_evidence`).

    A gyro labelled rad/s that reads like °/s (a peak beyond 35 rad/s, or a tilt change 57×
    the accelerometer's over windows of motion), or one labelled °/s whose tilt change is 57×
    too small (rad/s labelled °/s).

    Parameters
    ----------
    rec : ImuRecording
        A recording just read.
    name : str
        The source's name, for the message.
    """
    periods = rec.dt if len(rec.t) > 1 else None
    for g, a in (("gyr", "acc"), ("gyr2", "acc2")):
        arr = getattr(rec, g)
        unit = rec.units.get(g, "rad_s")
        if arr is None or unit not in ("rad_s", "deg_s"):
            continue
        label = "rad/s" if unit == "rad_s" else "°/s"
        warn_gyro_units(
            arr,
            getattr(rec, a),
            periods,
            name=f"{name}: {g} (labelled {label})",
            labelled=label,
            stacklevel=3,
        )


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
    with atomic_write(p, "w", newline="") as f:  # mode kept, nothing left on a signal
        f.write(head)
        np.savetxt(f, np.hstack(cols), delimiter=",", header=",".join(header), comments="", fmt=fmt)
    return p
