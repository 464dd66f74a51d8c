"""Write small ROS 1 / ROS 2 bags from arrays, for the rosbag reader's tests (``rosbags``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

IMU = "sensor_msgs/msg/Imu"
MAG = "sensor_msgs/msg/MagneticField"
STRING = "std_msgs/msg/String"


@dataclass
class Topic:
    """One topic's messages.

    Attributes
    ----------
    kind : str
        ``"imu"``, ``"mag"`` or ``"string"`` (a topic of another type).
    stamp_ns : ndarray of int, shape (N,)
        ``header.stamp`` of each message in ns (the string topic ignores it).
    recv_ns : ndarray of int, shape (N,), optional
        The bag's receive time of each message in ns; default ``stamp_ns`` + 1 ms.
    gyr, acc : ndarray, shape (N, 3), optional
        Imu ``angular_velocity`` (rad/s) and ``linear_acceleration`` (m/s²); default zero.
    quat : ndarray, shape (N, 4), optional
        Imu ``orientation`` as ``[w, x, y, z]``; None writes the identity with
        ``orientation_covariance[0] = -1`` (no orientation).
    field_t : ndarray, shape (N, 3), optional
        MagneticField ``magnetic_field`` in T.
    frame_id : str
        ``header.frame_id``.
    big_endian : bool
        Serialise ROS 2 messages big-endian (CDR_BE).
    """

    kind: str
    stamp_ns: NDArray[np.int64]
    recv_ns: NDArray[np.int64] | None = None
    gyr: NDArray[np.float64] | None = None
    acc: NDArray[np.float64] | None = None
    quat: NDArray[np.float64] | None = None
    field_t: NDArray[np.float64] | None = None
    frame_id: str = "imu_link"
    big_endian: bool = False


def _messages(ts, name: str, top: Topic):  # noqa: ANN001, ANN202
    """(receive ns, message) of a topic, in the order given."""
    T = ts.types
    n = len(top.stamp_ns)
    recv = top.recv_ns if top.recv_ns is not None else np.asarray(top.stamp_ns) + 1_000_000
    ros1 = "seq" in T["std_msgs/msg/Header"].__dataclass_fields__
    for k in range(n):
        ns = int(top.stamp_ns[k])
        stamp = T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
        hdr = dict(stamp=stamp, frame_id=top.frame_id)
        if ros1:
            hdr["seq"] = k
        header = T["std_msgs/msg/Header"](**hdr)
        v3 = T["geometry_msgs/msg/Vector3"]
        zero9 = np.zeros(9)
        if top.kind == "imu":
            g = top.gyr[k] if top.gyr is not None else np.zeros(3)
            a = top.acc[k] if top.acc is not None else np.zeros(3)
            if top.quat is None:
                qw, qx, qy, qz, cov = 1.0, 0.0, 0.0, 0.0, np.r_[-1.0, np.zeros(8)]
            else:
                qw, qx, qy, qz = map(float, top.quat[k])
                cov = np.full(9, 0.01)
            msg = T[IMU](
                header=header,
                orientation=T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
                orientation_covariance=cov,
                angular_velocity=v3(x=float(g[0]), y=float(g[1]), z=float(g[2])),
                angular_velocity_covariance=zero9,
                linear_acceleration=v3(x=float(a[0]), y=float(a[1]), z=float(a[2])),
                linear_acceleration_covariance=zero9,
            )
        elif top.kind == "mag":
            b = top.field_t[k]
            msg = T[MAG](
                header=header,
                magnetic_field=v3(x=float(b[0]), y=float(b[1]), z=float(b[2])),
                magnetic_field_covariance=zero9,
            )
        else:
            msg = T[STRING](data=f"message {k} on {name}")
        yield int(recv[k]), msg


def _msgtype(top: Topic) -> str:
    return {"imu": IMU, "mag": MAG, "string": STRING}[top.kind]


def write_bag(
    path: Path, topics: dict[str, Topic], *, version: int = 2, storage: str = "sqlite3"
) -> Path:
    """Write ``topics`` into a new bag at ``path``, messages in receive-time order.

    Parameters
    ----------
    path : Path
        A ``.bag`` file (``version=1``) or a ROS 2 bag directory (created).
    topics : dict of str to Topic
        Topic name → messages.
    version : {1, 2}
        ROS version.
    storage : {"sqlite3", "mcap"}
        ROS 2 storage plugin.

    Returns
    -------
    Path
        ``path``.
    """
    ts = get_typestore(Stores.ROS1_NOETIC if version == 1 else Stores.LATEST)
    msgs = []
    path.parent.mkdir(parents=True, exist_ok=True)
    if version == 1:
        writer = Writer1(path)
    else:
        plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[storage]
        writer = Writer2(path, version=9, storage_plugin=plugin)
    with writer:
        for name, top in topics.items():
            conn = writer.add_connection(name, _msgtype(top), typestore=ts)
            for recv, msg in _messages(ts, name, top):
                msgs.append((recv, len(msgs), conn, msg, top))
        for recv, _, conn, msg, top in sorted(msgs, key=lambda m: (m[0], m[1])):
            if version == 1:
                raw = ts.serialize_ros1(msg, conn.msgtype)
            else:
                raw = ts.serialize_cdr(msg, conn.msgtype, little_endian=not top.big_endian)
            writer.write(conn, recv, raw)
    return path


def storage_file(bag_dir: Path) -> Path:
    """The one storage file (``.db3`` or ``.mcap``) of a ROS 2 bag directory."""
    (f,) = [p for p in bag_dir.iterdir() if p.suffix in (".db3", ".mcap")]
    return f
