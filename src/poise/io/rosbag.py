"""Read ``sensor_msgs/Imu`` and ``sensor_msgs/MagneticField`` from ROS 1 and ROS 2 bags.

:func:`read_rosbag` reads a ROS 1 ``.bag`` file, a ROS 2 bag directory (``metadata.yaml``
with ``.db3`` or ``.mcap`` storage) or a lone ``.db3`` / ``.mcap`` storage file with the
pure-Python ``rosbags`` library (no ROS installation), into an
:class:`~poise.io.recording.ImuRecording`. What it decides:

Topics
    The Imu topic is ``imu_topic``, or the bag's only ``sensor_msgs/Imu`` topic; several
    (or none) raise :class:`RosbagError` listing them. The magnetometer is ``mag_topic``,
    or the only ``sensor_msgs/MagneticField`` topic, or none (``mag`` None).
Time base
    ``header.stamp`` (sec + nanosec) of each message; when every stamp of the Imu topic is
    zero (a driver that leaves them unset) the bag's receive time instead, and when only
    some are zero the receive time too, with a warning. ``source["time_source"]`` says
    which (``"header"`` or ``"receive"``). ``t`` is relative to the first Imu sample, in
    s, computed from integer nanoseconds (exact to 1 ns); the first sample's absolute time
    is ``source["t0_epoch_s"]`` (float) and ``source["t0_ns"]`` (int). The magnetometer
    follows the Imu's time base (its own receive time, with a warning, if its stamps are
    all zero; ``source["mag_time_source"]``). Messages whose stamps do not increase in bag
    order are sorted by stamp (``source["out_of_order"]`` counts them per topic); equal
    stamps then follow :func:`poise.io._timing.resolve_timing` (an error, or the samples
    put at ``rate_hz`` when it is given).
Units
    ``angular_velocity`` in rad/s and ``linear_acceleration`` in m/s² are taken as they are
    (REP 145: specific force, at rest the up axis reads +9.81 m/s²); ``magnetic_field`` in T
    becomes µT. NaN in messages is kept (the filters flag it).
Magnetometer alignment
    The magnetometer has its own topic and rate. Each MagneticField message is put at the
    first Imu sample at or after its stamp (:func:`align_latest`): every message appears
    once, the rows in between are NaN ("no new magnetometer sample" to poise's filters),
    and when several fall within one Imu period only the latest is kept. Messages after the
    last Imu sample, or more than one Imu period before the first, are dropped;
    ``source["mag_alignment"]`` counts used, superseded and outside messages.
Orientation
    The Imu ``orientation`` field is the driver's own estimate, in a world frame the driver
    chooses (ENU by ROS convention, but NED, or an arbitrary initial yaw, are common), so it
    is not taken as a reference (``ref_quat`` stays None). When some message has one
    (``orientation_covariance[0] != -1`` and a non-zero quaternion) it is kept in
    ``extra["ros_orientation"]``, shape (N, 4), ``[w, x, y, z]``, NaN rows where a message
    has none.

Reading is one linear pass over the two topics' messages. The standard message layouts
are decoded straight from the serialised bytes (checked against the ``rosbags``
deserialiser on each topic's first message, which takes over when they differ or a message
is unusual, e.g. big-endian CDR): about 10 µs a message, mostly ``rosbags``' own reading
(a million messages in 10-20 s).
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from poise.errors import PoiseError
from poise.io._rosbag_decode import TopicBuffer
from poise.io._timing import resolve_timing
from poise.io.recording import ImuRecording

__all__ = ["read_rosbag", "align_latest", "RosbagError", "RosbagWarning", "IMU_TYPES", "MAG_TYPES"]

Array = NDArray[np.float64]

#: Message types read as IMU samples (``rosbags`` names ROS 1 types the ROS 2 way too).
IMU_TYPES = ("sensor_msgs/msg/Imu", "sensor_msgs/Imu")
#: Message types read as magnetometer samples.
MAG_TYPES = ("sensor_msgs/msg/MagneticField", "sensor_msgs/MagneticField")
_TIME_SOURCES = ("auto", "header", "receive")
_TESLA_TO_UT = 1e6


class RosbagError(PoiseError):
    """A ROS bag cannot be read, or its topics do not say which to read."""


class RosbagWarning(UserWarning):
    """A ROS bag is readable but something in it looks wrong (stamps, clocks, empty topics)."""


def read_rosbag(
    path: str | Path,
    *,
    imu_topic: str | None = None,
    mag_topic: str | None = None,
    rate_hz: float | None = None,
    time_source: str = "auto",
) -> ImuRecording:
    """Read a ROS 1 or ROS 2 bag's Imu (and MagneticField) topic into an ImuRecording.

    Parameters
    ----------
    path : str or Path
        A ROS 1 ``.bag`` file, a ROS 2 bag directory, or a ``.db3`` / ``.mcap`` file.
    imu_topic : str, optional
        The ``sensor_msgs/Imu`` topic; default the bag's only one.
    mag_topic : str, optional
        The ``sensor_msgs/MagneticField`` topic; default the bag's only one (none: no mag).
    rate_hz : float, optional
        Nominal sample rate in Hz (default ``1 / median`` period); with stamps that do not
        increase, the samples are put at this rate (:func:`~poise.io._timing.resolve_timing`).
    time_source : {"auto", "header", "receive"}, default "auto"
        Sample times from ``header.stamp``, from the bag's receive time, or ``"auto"``:
        the stamps unless some are zero (module docstring).

    Returns
    -------
    ImuRecording
        ``t`` (N,) in s from the first sample; ``gyr`` (N, 3) rad/s; ``acc`` (N, 3) m/s²;
        ``mag`` (N, 3) µT with NaN rows between magnetometer messages, or None;
        ``extra["ros_orientation"]`` (N, 4) when the driver filled the orientation;
        ``source`` with ``path``, ``format`` ("rosbag"), ``ros_version`` (1 or 2),
        ``imu_topic``, ``mag_topic``, ``time_source``, ``t0_epoch_s``, ``t0_ns``,
        ``timestamps``, ``gaps``, ``jitter``, ``messages`` (count per topic read),
        ``topics`` (every topic's type), ``out_of_order``, ``frame_id`` and, with a
        magnetometer, ``mag_time_source`` and ``mag_alignment``.

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist.
    RosbagError
        The bag is corrupt or unreadable (the message names the file and the problem);
        ``rosbags`` is not installed; the Imu topic is ambiguous, missing or empty; a topic
        given is not in the bag or has another type; or the timing rules refuse the stamps.
    ValueError
        ``time_source`` or ``rate_hz`` is invalid.

    Warns
    -----
    RosbagWarning
        Some stamps zero, an empty magnetometer topic, or magnetometer stamps outside the
        Imu's time span (different clocks?).
    TimestampGapWarning
        Gaps or strong jitter in the Imu stamps.
    """
    path = Path(path)
    if time_source not in _TIME_SOURCES:
        raise ValueError(
            f"time_source must be one of {', '.join(_TIME_SOURCES)}; got {time_source!r}"
        )
    if rate_hz is not None and not (np.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz must be a positive rate in Hz; got {rate_hz!r}")
    if not path.exists():
        raise FileNotFoundError(f"input not found: {path}")
    try:
        import rosbags.highlevel  # noqa: F401
    except ImportError as exc:
        raise RosbagError(f"{path}: reading ROS bags needs rosbags (pip install rosbags)") from exc
    if path.suffix == ".bag" and path.is_file():
        with path.open("rb") as f:
            magic = f.read(13)
        if not magic.startswith(b"#ROSBAG V"):
            raise RosbagError(f"{path}: not a ROS 1 bag (it does not start with '#ROSBAG V')")
    try:
        raw = _read_messages(path, imu_topic, mag_topic)
    except PoiseError:
        raise
    except Exception as exc:  # rosbags, sqlite3, mcap, struct, zstd: the file is at fault
        detail = str(exc) or type(exc).__name__
        raise RosbagError(f"{path}: cannot read the bag: {detail}") from exc
    return _to_recording(path, raw, rate_hz=rate_hz, time_source=time_source)


# -- reading ---------------------------------------------------------------------------------
def _choose(
    path: Path, topics: dict[str, str | None], types: tuple[str, ...], given: str | None, flag: str
) -> str | None:
    """The topic to read: ``given`` (checked), else the only one of ``types``, else None."""
    listing = ", ".join(f"{n} ({t or 'mixed types'})" for n, t in sorted(topics.items()))
    if given is not None:
        if given not in topics:
            raise RosbagError(f"{path}: no topic {given!r}; the bag has: {listing or 'no topics'}")
        if topics[given] not in types:
            raise RosbagError(
                f"{path}: topic {given!r} is {topics[given] or 'of mixed types'}, not {types[0]}"
            )
        return given
    found = sorted(n for n, t in topics.items() if t in types)
    if len(found) > 1:
        raise RosbagError(
            f"{path}: {len(found)} {types[0]} topics ({', '.join(found)}); choose one with "
            f"{flag} TOPIC ({flag[2:].replace('-', '_')}=)"
        )
    return found[0] if found else None


def _read_messages(path: Path, imu_topic: str | None, mag_topic: str | None) -> dict[str, Any]:
    """Open the bag, choose the topics and decode their messages in one pass."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    # the typestore only serves bags without embedded message definitions
    store = get_typestore(Stores.ROS1_NOETIC if path.suffix == ".bag" else Stores.LATEST)
    with AnyReader([path], default_typestore=store) as reader:
        topics = {name: info.msgtype for name, info in reader.topics.items()}
        imu = _choose(path, topics, IMU_TYPES, imu_topic, "--imu-topic")
        if imu is None:
            listing = ", ".join(f"{n} ({t})" for n, t in sorted(topics.items()))
            raise RosbagError(
                f"{path}: no sensor_msgs/Imu topic; the bag has: {listing or 'no topics'}"
            )
        mag = _choose(path, topics, MAG_TYPES, mag_topic, "--mag-topic")
        ros1 = not reader.is2
        bufs: dict[str, TopicBuffer] = {}
        for name, kind in ((imu, "imu"), (mag, "mag")):
            if name is not None:
                msgtype = str(topics[name])
                des = reader.deserialize
                bufs[name] = TopicBuffer(kind, ros1, lambda r, t=msgtype, d=des: d(r, t))
        conns = [c for c in reader.connections if c.topic in bufs]
        imu_buf, mag_buf = bufs[imu], bufs.get(mag) if mag is not None else None
        for conn, recv_ns, raw in reader.messages(connections=conns):
            (imu_buf if conn.topic == imu else mag_buf).add(raw, recv_ns)  # type: ignore[union-attr]
        for buf in bufs.values():
            buf.flush()  # while the reader's typestore is open
    return {
        "imu": imu,
        "mag": mag,
        "imu_buf": imu_buf,
        "mag_buf": mag_buf,
        "topics": {n: t or "mixed" for n, t in topics.items()},
        "ros_version": 1 if ros1 else 2,
    }


# -- assembling ------------------------------------------------------------------------------
def _times(
    stamps: NDArray[np.int64], recv: NDArray[np.int64], mode: str, what: str
) -> tuple[NDArray[np.int64], str]:
    """The sample times in ns and their source (``"header"``/``"receive"``) under ``mode``."""
    if mode == "header":
        return stamps, "header"
    if mode == "receive":
        return recv, "receive"
    zero = int(np.count_nonzero(stamps == 0))
    if zero == 0:
        return stamps, "header"
    if zero < len(stamps):
        warnings.warn(
            f"{what}: {zero} of {len(stamps)} header stamps are zero; the bag's receive times "
            "are used instead (time_source='header' keeps the stamps)",
            RosbagWarning,
            stacklevel=4,
        )
    return recv, "receive"


def _sorted(ns: NDArray[np.int64], *cols: NDArray[Any]) -> tuple[int, list[NDArray[Any]]]:
    """Count of steps back in time, and ``ns`` and ``cols`` sorted by ``ns`` (stable)."""
    back = int(np.count_nonzero(np.diff(ns) < 0))
    if not back:
        return 0, [ns, *cols]
    order = np.argsort(ns, kind="stable")
    return back, [ns[order], *(c[order] for c in cols)]


def align_latest(
    t: NDArray[Any], t_other: NDArray[Any], values: Array
) -> tuple[Array, dict[str, int]]:
    """Put samples of a slower (or other) stream at the first sample of ``t`` at/after them.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Increasing sample times of the main stream (any unit, e.g. ns).
    t_other : ndarray, shape (M,)
        Non-decreasing times of the other stream, same unit and clock.
    values : ndarray, shape (M, K)
        The other stream's samples.

    Returns
    -------
    aligned : ndarray, shape (N, K)
        ``aligned[k]`` is the latest sample with ``t[k-1] < t_other <= t[k]`` (for ``k = 0``:
        within one median period before ``t[0]``), NaN when there is none.
    counts : dict of str to int
        ``used`` (samples placed), ``superseded`` (a later one in the same period won),
        ``outside`` (after ``t[-1]`` or over a period before ``t[0]``).
    """
    t = np.asarray(t)
    t_other = np.asarray(t_other)
    values = np.asarray(values, dtype=np.float64)
    n = len(t)
    out = np.full((n, values.shape[1]), np.nan)
    if n == 0 or len(t_other) == 0:
        return out, {"used": 0, "superseded": 0, "outside": len(t_other)}
    k = np.searchsorted(t, t_other, side="left")
    period = np.median(np.diff(t)) if n > 1 else 0
    first = (t_other > t[0] - period) if n > 1 else (t_other == t[0])
    inside = (k < n) & ((k > 0) | first)
    ks, vs = k[inside], values[inside]
    last = np.ones(len(ks), dtype=bool)
    last[:-1] = ks[1:] != ks[:-1]  # the latest of each run mapped to one sample
    out[ks[last]] = vs[last]
    used = int(np.count_nonzero(last))
    return out, {
        "used": used,
        "superseded": len(ks) - used,
        "outside": int(np.count_nonzero(~inside)),
    }


def _to_recording(
    path: Path, raw: dict[str, Any], *, rate_hz: float | None, time_source: str
) -> ImuRecording:
    """The ImuRecording of the decoded topics (time base, sorting, alignment, units)."""
    imu, mag = raw["imu"], raw["mag"]
    name = f"{path.name} {imu}"
    stamps, recv, v = raw["imu_buf"].columns()
    n = len(stamps)
    if n == 0:
        raise RosbagError(f"{path}: topic {imu!r} has no messages")
    ns, tsrc = _times(stamps, recv, time_source, name)
    back_imu, (ns, v) = _sorted(ns, v)
    out_of_order = {imu: back_imu}
    ns0 = int(ns[0])
    timing = resolve_timing(
        (ns - ns0).astype(np.float64) / 1e9,
        n,
        rate_hz=rate_hz,
        name=name,
        error=RosbagError,
        line_of=lambda k: f"message {k} (in stamp order)",
    )
    messages = {imu: n}
    source: dict[str, Any] = {
        "path": str(path),
        "format": "rosbag",
        "ros_version": raw["ros_version"],
        "imu_topic": imu,
        "mag_topic": mag,
        "time_source": tsrc,
        "t0_epoch_s": ns0 / 1e9,
        "t0_ns": ns0,
        "timestamps": timing.timestamps,
        "gaps": timing.gaps,
        "jitter": timing.jitter,
        "median_dt": timing.median_dt,
        "messages": messages,
        "topics": raw["topics"],
        "out_of_order": out_of_order,
        "frame_id": raw["imu_buf"].frame_id,
    }
    extra: dict[str, NDArray[Any]] = {}
    q_xyzw, cov0 = v[:, 0:4], v[:, 4]
    has_q = (cov0 != -1.0) & (np.linalg.norm(q_xyzw, axis=1) > 0)
    if has_q.any():
        ros_q = np.full((n, 4), np.nan)
        ros_q[has_q] = q_xyzw[has_q][:, [3, 0, 1, 2]]
        extra["ros_orientation"] = ros_q
    mag_arr = None
    if mag is not None:
        m_stamps, m_recv, m_v = raw["mag_buf"].columns()
        messages[mag] = len(m_stamps)
        if not len(m_stamps):
            warnings.warn(f"{path.name}: topic {mag!r} has no messages; no magnetometer",
                          RosbagWarning, stacklevel=3)  # fmt: skip
        else:
            m_mode = "receive" if tsrc == "receive" else time_source
            m_ns, m_src = _times(m_stamps, m_recv, m_mode, f"{path.name} {mag}")
            if m_src != tsrc:
                warnings.warn(
                    f"{path.name}: the stamps on {mag!r} are zero, so its receive times are "
                    f"aligned with the header stamps of {imu!r} (transport delay included)",
                    RosbagWarning,
                    stacklevel=3,
                )
            back_mag, (m_ns, m_v) = _sorted(m_ns, m_v)
            out_of_order[mag] = back_mag
            mag_arr, counts = align_latest(ns, m_ns, m_v * _TESLA_TO_UT)
            source["mag_time_source"] = m_src
            source["mag_alignment"] = counts
            if counts["used"] == 0:
                warnings.warn(
                    f"{path.name}: none of the {len(m_ns)} messages on {mag!r} falls within the "
                    f"Imu's time span ({m_src} time {m_ns[0] / 1e9:.6f} s … vs Imu {tsrc} time "
                    f"{ns0 / 1e9:.6f} s …): different clocks? The magnetometer is all NaN",
                    RosbagWarning,
                    stacklevel=3,
                )
    return ImuRecording(
        t=timing.t,
        gyr=np.ascontiguousarray(v[:, 5:8]),
        acc=np.ascontiguousarray(v[:, 8:11]),
        mag=mag_arr,
        rate_hz=timing.rate_hz,
        source=source,
        units={"gyr": "rad_s", "acc": "m_s2", "t": "s"}
        | ({"mag": "uT"} if mag_arr is not None else {}),
        extra=extra,
    )
