r"""A run file decoded: :func:`read_run` gives the timeline of a recorded device link.

The raw bytes of each direction are fed, in order, through one
:class:`poise.hardware.protocol.FrameDecoder` per direction — host → device as the firmware
parses them (after a bad frame it drops the announced bytes), device → host as the host does
(``rescan=True``: it searches the bytes of a bad frame again) — so frames, corrupt frames and
line noise appear as they did on the link. A frame's time is the host time of the record whose bytes
completed it.

:meth:`Run.to_recording` turns the sensor samples into an :class:`~poise.io.ImuRecording`
(what :func:`poise.io.read_imu` returns for a run file):

* with IMU records (the host had full samples, e.g. the digital twin's raw 3-axis readings of
  both IMUs) those are used: ``gyr``, ``acc``, ``acc2`` … as recorded, times from the samples'
  own clock when every record has one;
* otherwise the SENSOR frames the host sent: ``gyr = [0, ω_y, 0]``, ``acc = [a1x, 0, a1z]``,
  ``acc2 = [a2x, 0, a2z]`` — the frame carries only the pivot-axis rate and the x/z of the two
  accelerometers (calibrated SI values, ``firmware/PROTOCOL.md``); the missing axes are 0,
  which is what an ideal planar rig (rotating about y only) reads, and ``source`` says so
  (``missing_axes``). Time base: sample index × the device's ``dt`` (the last PARAMS reply
  before each sample, else the header's ``params``, else 0.01 s) — the period the firmware's
  filter integrates with, whatever the host's send jitter; the host send times are kept in
  ``extra["host_t_s"]``, the wheel speed in ``extra["wheel_speed_rad_s"]``.
"""

from __future__ import annotations

import math
import struct
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from poise.io._run_format import (
    IMU_SENSORS,
    RawRecord,
    RecordKind,
    RunFileError,
    RunHeader,
    _Tail,
    iter_records,
    read_header,
    unpack_imu,
)

if TYPE_CHECKING:
    from poise.hardware.protocol import DeviceParams, DeviceState, Frame, FrameError
    from poise.io.recording import ImuRecording

__all__ = [
    "Run",
    "LinkEvent",
    "Note",
    "SensorSeries",
    "ImuSeries",
    "StateSeries",
    "RunSummary",
    "read_run",
    "DEFAULT_DT",
    "SENSOR_COLUMNS",
    "STATE_FIELDS",
]

Array = NDArray[np.float64]
#: Sample period assumed when the recording names none, s (the firmware's default).
DEFAULT_DT = 0.01
#: Columns of :attr:`SensorSeries.values` (SENSOR frame order; rad/s, m/s², rad/s).
SENSOR_COLUMNS = ("gyro", "acc1_x", "acc1_z", "acc2_x", "acc2_z", "wheel_speed")
#: Float fields of a STATE reply that a replay compares (rad, rad/s, rad, V).
STATE_FIELDS = ("theta", "bias", "rate", "theta_acc", "u")


@dataclass(frozen=True)
class LinkEvent:
    """One decoded frame (``frame``) or dropped frame (``error``) on the link.

    Attributes
    ----------
    t : float
        Host time in s since the recording started (the record that completed it).
    direction : {"tx", "rx"}
        Host → device or device → host.
    frame : Frame or None
        The frame, when it decoded.
    error : FrameError or None
        Why it was dropped (bad CRC, bad length), when it did not.
    chunk : int
        Index in :attr:`Run.chunks` of the raw record that completed it.
    """

    t: float
    direction: str
    frame: Frame | None = None
    error: FrameError | None = None
    chunk: int = -1


@dataclass(frozen=True)
class Note:
    """A JSON note: host time ``t`` (s), its ``kind`` and the rest of its fields (``data``)."""

    t: float
    kind: str
    data: dict[str, Any]


@dataclass(frozen=True)
class SensorSeries:
    """The SENSOR frames the host sent.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Host send times in s.
    values : ndarray, shape (N, 6)
        Columns :data:`SENSOR_COLUMNS` (rad/s, m/s², rad/s), as float32 on the wire.
    dt : ndarray, shape (N,)
        The device's sample period in effect for each sample, s.
    """

    t: Array
    values: Array
    dt: Array

    def __len__(self) -> int:
        return len(self.t)


@dataclass(frozen=True)
class ImuSeries:
    """IMU records: full samples as the host had them.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Host times in s.
    t_sample : ndarray, shape (N,)
        The samples' own times in s (NaN where unknown).
    wheel_speed : ndarray, shape (N,)
        rad/s (NaN where unknown).
    sensors : dict of str to ndarray, shape (N, 3)
        By name (:data:`~poise.io.run_file.IMU_SENSORS`), SI units; NaN rows where a record
        lacks a sensor that others have.
    """

    t: Array
    t_sample: Array
    wheel_speed: Array
    sensors: dict[str, Array]

    def __len__(self) -> int:
        return len(self.t)


@dataclass(frozen=True)
class StateSeries:
    """The STATE replies: host times ``t`` (s) and the decoded :class:`DeviceState` values."""

    t: Array
    states: list[DeviceState]

    def __len__(self) -> int:
        return len(self.t)

    def field(self, name: str) -> NDArray[Any]:
        """One field of every state as an array (e.g. ``"theta"``, ``"armed"``, ``"seq"``).

        Parameters
        ----------
        name : str
            A :class:`~poise.hardware.protocol.DeviceState` attribute.
        """
        return np.array([getattr(s, name) for s in self.states])


@dataclass(frozen=True)
class RunSummary:
    """Counts of a run file.

    Attributes
    ----------
    duration : float
        Host time of the last record in s (the first is near 0).
    records : int
        Records read.
    file_bytes, dropped_bytes : int
        Size of the file; bytes after the last good record (a torn tail after a crash).
    tail_problem : str
        Why reading stopped early: ``"cut short"``, ``"bad length"``, ``"bad CRC"``, or ``""``.
    link_bytes : dict
        Raw bytes per direction (``"tx"``, ``"rx"``).
    frames : dict
        Per direction, the count of each frame type name (``"SENSOR"``, ``"STATE"``, …).
    corrupt : dict
        Dropped frames per direction.
    skipped_bytes, pending_bytes : dict
        Per direction: bytes outside any frame (line noise), bytes of an unfinished frame at
        the end.
    malformed : int
        Replies with a valid CRC whose payload does not decode.
    notes, imu_samples, sensor_samples, states : int
        How many of each.
    """

    duration: float
    records: int
    file_bytes: int
    dropped_bytes: int
    tail_problem: str
    link_bytes: dict[str, int]
    frames: dict[str, dict[str, int]]
    corrupt: dict[str, int]
    skipped_bytes: dict[str, int]
    pending_bytes: dict[str, int]
    malformed: int
    notes: int
    imu_samples: int
    sensor_samples: int
    states: int

    def as_dict(self) -> dict[str, Any]:
        """The summary as a JSON-ready dict."""
        from dataclasses import asdict

        return asdict(self)


@dataclass(frozen=True, eq=False)
class Run:
    """A decoded run file (:func:`read_run`).

    Attributes
    ----------
    path : Path
    header : RunHeader
        Versions and metadata (``header.meta``).
    chunks : list of RawRecord
        The raw TX and RX records in file order (``kind`` :class:`RecordKind` TX or RX).
    events : list of LinkEvent
        Every frame and dropped frame, both directions, in file order.
    notes : list of Note
    sensor : SensorSeries
    imu : ImuSeries
    states : StateSeries
    params : DeviceParams or None
        The last parameters the device reported (PARAMS reply).
    summary : RunSummary
    """

    path: Path
    header: RunHeader
    chunks: list[RawRecord]
    events: list[LinkEvent]
    notes: list[Note]
    sensor: SensorSeries
    imu: ImuSeries
    states: StateSeries
    params: DeviceParams | None
    summary: RunSummary
    _extra: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def meta(self) -> dict[str, Any]:
        """The header's metadata."""
        return self.header.meta

    def frames(self, direction: str) -> list[LinkEvent]:
        """The decoded frames of one direction, in order.

        Parameters
        ----------
        direction : {"tx", "rx"}
            Host → device or device → host.
        """
        return [e for e in self.events if e.direction == direction and e.frame is not None]

    def corrupt(self, direction: str | None = None) -> list[LinkEvent]:
        """The dropped (corrupt) frames, of one direction or both.

        Parameters
        ----------
        direction : {"tx", "rx"}, optional
            Host → device or device → host (default both).
        """
        return [
            e
            for e in self.events
            if e.error is not None and (direction is None or e.direction == direction)
        ]

    def replies(self) -> list[LinkEvent]:
        """Device → host events (frames and dropped frames) in order: one per request."""
        return [e for e in self.events if e.direction == "rx"]

    def requests(self) -> list[LinkEvent]:
        """Host → device events in order."""
        return [e for e in self.events if e.direction == "tx"]

    def to_recording(self, *, prefer: str = "imu", rate_hz: float | None = None) -> ImuRecording:
        """The sensor samples as an :class:`~poise.io.ImuRecording` (module docstring).

        Parameters
        ----------
        prefer : {"imu", "sensor"}, default "imu"
            Use the IMU records when there are any (``"imu"``), or always the SENSOR frames.
        rate_hz : float, optional
            Override the sample rate (the samples are put at ``k / rate_hz``).

        Returns
        -------
        ImuRecording
            ``source["format"]`` is ``"poise-run"``; ``source["samples"]`` is
            ``"imu-records"`` or ``"sensor-frames"``.

        Raises
        ------
        RunFileError
            The run has no sensor samples.
        """
        from poise.io._run_recording import imu_recording, sensor_recording

        if prefer not in ("imu", "sensor"):
            raise ValueError(f"prefer must be 'imu' or 'sensor'; got {prefer!r}")
        if prefer == "imu" and len(self.imu):
            return imu_recording(self, rate_hz)
        if len(self.sensor):
            return sensor_recording(self, rate_hz)
        raise RunFileError(
            f"{self.path}: the run has no sensor samples (no SENSOR frames sent, no IMU "
            "records); a --poll recording holds device states only"
        )


def read_run(path: str | Path) -> Run:
    """Read and decode the run file at ``path``, up to a torn tail.

    Parameters
    ----------
    path : str or Path
        A ``.poiserun`` file written by :class:`~poise.io.run_file.Recorder`.

    Returns
    -------
    Run
        ``summary.dropped_bytes`` counts the bytes after the last good record (0 for a file
        closed cleanly).

    Raises
    ------
    FileNotFoundError
        No such file.
    RunFileError
        Not a run file, or its header is cut short or corrupt (the message names the file).
    """
    from poise.hardware.protocol import (
        DeviceParams,
        DeviceState,
        FrameDecoder,
        FrameError,
        MsgType,
        SensorSample,
        type_name,
    )

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"run file not found: {p}")
    data = p.read_bytes()
    header = read_header(data, p)
    tail = _Tail()
    # TX as the firmware parses it, RX as the host does (it rescans after a bad frame)
    decoders = {"tx": FrameDecoder(), "rx": FrameDecoder(rescan=True)}
    link_bytes = {"tx": 0, "rx": 0}
    chunks: list[RawRecord] = []
    events: list[LinkEvent] = []
    notes: list[Note] = []
    frame_counts: dict[str, Counter[str]] = {"tx": Counter(), "rx": Counter()}
    corrupt = {"tx": 0, "rx": 0}
    s_t: list[float] = []
    s_v: list[tuple[float, ...]] = []
    s_dt: list[float] = []
    st_t: list[float] = []
    states: list[DeviceState] = []
    imu_rows: list[tuple[float, float, float, dict[str, np.ndarray]]] = []
    params: DeviceParams | None = None
    meta_params = header.meta.get("params")
    dt = DEFAULT_DT
    if isinstance(meta_params, dict) and isinstance(meta_params.get("dt"), int | float):
        dt = float(meta_params["dt"]) if meta_params["dt"] > 0 else DEFAULT_DT
    malformed = 0
    n_records = 0
    last_t = 0.0
    for rec in iter_records(data, header.size, tail):
        n_records += 1
        last_t = rec.t
        if rec.kind in (RecordKind.TX, RecordKind.RX):
            d = "tx" if rec.kind == RecordKind.TX else "rx"
            ci = len(chunks)
            chunks.append(rec)
            link_bytes[d] += len(rec.payload)
            for ev in decoders[d].feed(rec.payload):
                if isinstance(ev, FrameError):
                    corrupt[d] += 1
                    events.append(LinkEvent(rec.t, d, error=ev, chunk=ci))
                    continue
                events.append(LinkEvent(rec.t, d, frame=ev, chunk=ci))
                frame_counts[d][type_name(ev.type)] += 1
                try:
                    if d == "tx" and ev.type == MsgType.SENSOR:
                        s = SensorSample.from_payload(ev.payload)
                        s_t.append(rec.t)
                        s_v.append((s.gyro, s.acc1_x, s.acc1_z, s.acc2_x, s.acc2_z, s.wheel_speed))
                        s_dt.append(dt)
                    elif d == "rx" and ev.type == MsgType.STATE:
                        states.append(DeviceState.from_payload(ev.payload))
                        st_t.append(rec.t)
                    elif d == "rx" and ev.type == MsgType.PARAMS:
                        params = DeviceParams.from_payload(ev.payload)
                        if math.isfinite(params.dt) and params.dt > 0:
                            dt = float(params.dt)
                except FrameError:
                    malformed += 1
        elif rec.kind == RecordKind.NOTE:
            notes.append(_note(rec, p))
        elif rec.kind == RecordKind.IMU:
            try:
                t_s, wheel, sensors = unpack_imu(rec.payload)
            except (ValueError, struct.error):
                malformed += 1
                continue
            imu_rows.append((rec.t, t_s, wheel, sensors))
        # unknown kinds: a newer writer's; skipped
    imu = _imu_series(imu_rows)
    summary = RunSummary(
        duration=last_t,
        records=n_records,
        file_bytes=len(data),
        dropped_bytes=tail.dropped,
        tail_problem=tail.problem,
        link_bytes=link_bytes,
        frames={d: dict(c) for d, c in frame_counts.items()},
        corrupt=corrupt,
        skipped_bytes={d: dec.skipped for d, dec in decoders.items()},
        pending_bytes={d: dec.pending for d, dec in decoders.items()},
        malformed=malformed,
        notes=len(notes),
        imu_samples=len(imu),
        sensor_samples=len(s_t),
        states=len(states),
    )
    return Run(
        path=p,
        header=header,
        chunks=chunks,
        events=events,
        notes=notes,
        sensor=SensorSeries(
            np.array(s_t, dtype=np.float64),
            np.array(s_v, dtype=np.float64).reshape(-1, 6),
            np.array(s_dt, dtype=np.float64),
        ),
        imu=imu,
        states=StateSeries(np.array(st_t, dtype=np.float64), states),
        params=params,
        summary=summary,
    )


def _note(rec: RawRecord, path: Path) -> Note:
    import json

    try:
        obj = json.loads(rec.payload.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        return Note(rec.t, "unreadable", {"bytes": len(rec.payload)})
    if not isinstance(obj, dict):
        return Note(rec.t, "unreadable", {"value": obj})
    kind = str(obj.pop("kind", ""))
    return Note(rec.t, kind, obj)


def _imu_series(rows: list[tuple[float, float, float, dict[str, np.ndarray]]]) -> ImuSeries:
    n = len(rows)
    present = [s for s in IMU_SENSORS if any(s in r[3] for r in rows)]
    sensors = {s: np.full((n, 3), np.nan) for s in present}
    for i, (_, _, _, d) in enumerate(rows):
        for s, v in d.items():
            sensors[s][i] = v
    return ImuSeries(
        np.array([r[0] for r in rows], dtype=np.float64),
        np.array([r[1] for r in rows], dtype=np.float64),
        np.array([r[2] for r in rows], dtype=np.float64),
        sensors,
    )
