"""Batch decoding of ``sensor_msgs/Imu`` and ``MagneticField`` messages (poise.io.rosbag)."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["TopicBuffer"]

Array = NDArray[np.float64]


class TopicBuffer:
    """One topic's stamps, receive times and float fields, decoded in batches of messages.

    The messages are kept raw in batches of :attr:`BATCH`; a batch is decoded with numpy,
    the messages of one length and header size at once, from the standard layouts: ROS 1
    (``seq``, ``sec``, ``nsec``, ``frame_id`` length and bytes, then the float64 fields)
    and little-endian CDR (4-byte encapsulation ``00 01``, ``sec``, ``nanosec``,
    ``frame_id`` length and bytes with its NUL, then the float64 fields aligned to 8 from
    byte 4). A message that does not fit (e.g. big-endian CDR) goes through the ``rosbags``
    deserialiser, and so does the whole topic when the direct decoding of its first message
    disagrees with the deserialiser.

    Parameters
    ----------
    kind : str
        ``"imu"`` (``sensor_msgs/Imu``) or ``"mag"`` (``MagneticField``).
    ros1 : bool
        ROS 1 serialisation (else CDR, ROS 2).
    deserialize : callable
        ``deserialize(raw)`` → the message object (the ``rosbags`` typestore's).
    """

    BATCH = 4096

    def __init__(self, kind: str, ros1: bool, deserialize: Callable[[Any], Any]) -> None:
        self.kind = kind
        self.ros1 = ros1
        self.deserialize = deserialize
        self.pending: list[bytes | memoryview] = []
        self.pending_recv: list[int] = []
        self.chunks: list[tuple[NDArray[np.int64], NDArray[np.int64], Array]] = []
        self.fast: bool | None = None if sys.byteorder == "little" else False
        self.frame_id: str | None = None
        # float64 columns kept, of the fields after the header: Imu orientation x y z w,
        # orientation_covariance[0], angular_velocity, linear_acceleration (37 in all);
        # MagneticField magnetic_field (12 in all)
        self.cols = [0, 1, 2, 3, 4, 13, 14, 15, 25, 26, 27] if kind == "imu" else [0, 1, 2]
        self.size = 8 * (37 if kind == "imu" else 12)

    def add(self, raw: bytes | memoryview, recv_ns: int) -> None:
        """Queue one serialised message (decoded in :meth:`flush`).

        Parameters
        ----------
        raw : bytes or memoryview
            The serialised message.
        recv_ns : int
            The bag's receive time in ns.
        """
        self.pending.append(raw)
        self.pending_recv.append(recv_ns)
        if len(self.pending) >= self.BATCH:
            self.flush()

    def flush(self) -> None:
        """Decode the queued messages into one chunk."""
        raws, m = self.pending, len(self.pending)
        if not m:
            return
        recv = np.array(self.pending_recv, dtype=np.int64)
        self.pending, self.pending_recv = [], []
        if self.fast is None:
            self._verify(raws[0])
        stamps = np.zeros(m, dtype=np.int64)
        vals = np.empty((m, len(self.cols)))
        todo = np.ones(m, dtype=bool)
        if self.fast:
            lens = np.fromiter(map(len, raws), dtype=np.int64, count=m)
            for n_bytes in np.unique(lens):
                idx = np.flatnonzero(lens == n_bytes)
                self._decode(raws, idx, int(n_bytes), stamps, vals, todo)
        for i in np.flatnonzero(todo):
            stamps[i], vals[i], frame_id = self._generic(raws[i])
            if self.frame_id is None:
                self.frame_id = frame_id
        self.chunks.append((stamps, recv, vals))

    def _decode(
        self,
        raws: list[bytes | memoryview],
        idx: NDArray[np.intp],
        n_bytes: int,
        stamps: NDArray[np.int64],
        vals: Array,
        todo: NDArray[np.bool_],
    ) -> None:
        """Decode messages ``idx`` (all ``n_bytes`` long) of the standard layout, in place."""
        buf = np.frombuffer(b"".join([raws[i] for i in idx]), dtype=np.uint8)
        buf = buf.reshape(len(idx), n_bytes)
        if n_bytes < 16:
            return
        word = lambda a: np.ascontiguousarray(buf[:, a : a + 4]).view("<u4")[:, 0]  # noqa: E731
        if self.ros1:
            sec, nsec, slen = word(4).astype(np.int64), word(8), word(12).astype(np.int64)
            off = 16 + slen
            ok = off + self.size == n_bytes
        else:
            sec = word(4).view("<i4").astype(np.int64)
            nsec, slen = word(8), word(12).astype(np.int64)
            off = 4 + ((12 + slen + 7) & ~7)
            pad = n_bytes - (off + self.size)  # CDR may pad the end to 4 or 8 bytes
            ok = (buf[:, 0] == 0) & (buf[:, 1] == 1) & (pad >= 0) & (pad < 8)
        for o in np.unique(off[ok]):
            rows = np.flatnonzero(ok & (off == o))
            block = np.ascontiguousarray(buf[rows, o : o + self.size]).view("<f8")
            stamps[idx[rows]] = sec[rows] * 1_000_000_000 + nsec[rows]
            vals[idx[rows]] = block[:, self.cols]
            todo[idx[rows]] = False

    def _generic(self, raw: bytes | memoryview) -> tuple[int, tuple[float, ...], str]:
        """(stamp ns, float fields, frame_id) through the ``rosbags`` deserialiser."""
        m = self.deserialize(raw)
        st = m.header.stamp
        if self.kind == "imu":
            o, w, a = m.orientation, m.angular_velocity, m.linear_acceleration
            vals = (o.x, o.y, o.z, o.w, float(m.orientation_covariance[0]))
            vals += (w.x, w.y, w.z, a.x, a.y, a.z)
        else:
            f = m.magnetic_field
            vals = (f.x, f.y, f.z)
        return int(st.sec) * 1_000_000_000 + int(st.nanosec), vals, m.header.frame_id

    def _verify(self, raw: bytes | memoryview) -> None:
        """Decode one message both ways; keep the direct decoding only if they agree."""
        g_stamp, g_vals, self.frame_id = self._generic(raw)
        stamps, vals, todo = np.zeros(1, np.int64), np.empty((1, len(self.cols))), np.ones(1, bool)
        self._decode([raw], np.zeros(1, np.intp), len(raw), stamps, vals, todo)
        if todo[0]:  # not the standard layout (e.g. big-endian): undecided, all generic
            return
        self.fast = int(stamps[0]) == g_stamp and np.array_equal(
            vals[0], np.asarray(g_vals, dtype=np.float64), equal_nan=True
        )

    def columns(self) -> tuple[NDArray[np.int64], NDArray[np.int64], Array]:
        """(stamps ns (M,), receive ns (M,), fields (M, width)) of all messages."""
        self.flush()
        if not self.chunks:
            return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, len(self.cols)))
        st, rc, v = (np.concatenate(c) for c in zip(*self.chunks, strict=True))
        self.chunks = []
        return st, rc, v
