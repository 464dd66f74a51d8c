"""ROS 1 / ROS 2 bags: round trip, magnetometer alignment, topics, time base, bad bags, fuse."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import poise.io.rosbag as rosbag_mod
from poise.io._timing import TimestampGapWarning
from poise.io.read import detect_format, read_imu
from poise.io.rosbag import RosbagError, RosbagWarning, align_latest, read_rosbag
from tests.io._bags import Topic, storage_file, write_bag

T0_NS = 1_700_000_000_123_456_789  # an epoch time: t must stay exact relative to it
PERIOD_NS = 10_000_000  # 100 Hz
N = 200
MAG_OFFSET_NS = 3_000_000  # mag stamps 3 ms after every 4th IMU sample (25 Hz)


@pytest.fixture(scope="module")
def data() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(20261217)
    stamp = T0_NS + PERIOD_NS * np.arange(N, dtype=np.int64)
    mag_stamp = stamp[::4] + MAG_OFFSET_NS
    gyr = rng.normal(0, 1.0, (N, 3))
    acc = rng.normal(0, 3.0, (N, 3)) + [0, 0, 9.81]
    field = rng.normal(0, 30e-6, (len(mag_stamp), 3))  # T
    q = rng.normal(size=(N, 4))
    return {
        "stamp": stamp,
        "mag_stamp": mag_stamp,
        "gyr": gyr,
        "acc": acc,
        "field": field,
        "quat": q / np.linalg.norm(q, axis=1, keepdims=True),
    }


def _topics(d: dict[str, np.ndarray], **imu_kw: object) -> dict[str, Topic]:
    return {
        "/imu/data": Topic("imu", d["stamp"], gyr=d["gyr"], acc=d["acc"], **imu_kw),
        "/imu/mag": Topic("mag", d["mag_stamp"], field_t=d["field"]),
        "/chatter": Topic("string", d["stamp"][:5]),
    }


def _bag(tmp_path: Path, kind: str, topics: dict[str, Topic]) -> Path:
    """A bag of ``kind``: ros1 file, ros2 sqlite3/mcap directory, or lone .db3/.mcap file."""
    if kind == "ros1":
        return write_bag(tmp_path / "b.bag", topics, version=1)
    storage = "mcap" if "mcap" in kind else "sqlite3"
    bag = write_bag(tmp_path / "b2", topics, version=2, storage=storage)
    return storage_file(bag) if kind.endswith("-file") else bag


KINDS = ["ros1", "ros2-sqlite3", "ros2-mcap", "ros2-sqlite3-file", "ros2-mcap-file"]


# -- round trip ------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", KINDS)
def test_round_trip(tmp_path: Path, data: dict, kind: str) -> None:
    path = _bag(tmp_path, kind, _topics(data))
    assert detect_format(path) == "rosbag"
    rec = read_rosbag(path)
    np.testing.assert_array_equal(rec.gyr, data["gyr"])
    np.testing.assert_array_equal(rec.acc, data["acc"])
    np.testing.assert_array_equal(rec.t, np.arange(N) / 100.0)  # exact from integer ns
    assert rec.rate_hz == pytest.approx(100.0, rel=1e-9)
    # each mag message once, at the first IMU sample at/after its stamp (3 ms later → next)
    have = ~np.isnan(rec.mag[:, 0])
    np.testing.assert_array_equal(np.flatnonzero(have), np.arange(0, N, 4) + 1)
    np.testing.assert_allclose(rec.mag[have], data["field"] * 1e6, rtol=1e-15)
    assert np.isnan(rec.mag[~have]).all()
    s = rec.source
    assert s["format"] == "rosbag" and s["path"] == str(path)
    assert s["ros_version"] == (1 if kind == "ros1" else 2)
    assert (s["imu_topic"], s["mag_topic"]) == ("/imu/data", "/imu/mag")
    assert s["time_source"] == "header" and s["mag_time_source"] == "header"
    assert s["t0_ns"] == T0_NS and s["t0_epoch_s"] == pytest.approx(T0_NS / 1e9, abs=1e-6)
    assert s["timestamps"] is True and s["gaps"] == [] and s["jitter"] < 1e-6
    assert s["messages"] == {"/imu/data": N, "/imu/mag": N // 4}
    assert s["topics"]["/chatter"] == "std_msgs/msg/String"
    assert s["out_of_order"] == {"/imu/data": 0, "/imu/mag": 0}
    assert s["mag_alignment"] == {"used": N // 4, "superseded": 0, "outside": 0}
    assert s["frame_id"] == "imu_link"
    assert rec.units == {"gyr": "rad_s", "acc": "m_s2", "mag": "uT", "t": "s"}
    assert "ros_orientation" not in rec.extra and rec.ref_quat is None


def test_read_imu_reads_a_bag_with_topics(tmp_path: Path, data: dict) -> None:
    path = _bag(tmp_path, "ros2-sqlite3", _topics(data))
    rec = read_imu(path, imu_topic="/imu/data", mag_topic="/imu/mag")
    np.testing.assert_array_equal(rec.gyr, data["gyr"])
    assert rec.mag is not None and rec.periods is not None


@pytest.mark.parametrize("kind", ["ros1", "ros2-mcap"])
def test_orientation_kept_as_extra_not_reference(tmp_path: Path, data: dict, kind: str) -> None:
    path = _bag(tmp_path, kind, _topics(data, quat=data["quat"]))
    rec = read_rosbag(path)
    np.testing.assert_array_equal(rec.extra["ros_orientation"], data["quat"])  # [w, x, y, z]
    assert rec.ref_quat is None


def test_nan_samples_are_kept(tmp_path: Path, data: dict) -> None:
    gyr = data["gyr"].copy()
    gyr[[3, 50], 1] = np.nan
    topics = _topics(data)
    topics["/imu/data"].gyr = gyr
    rec = read_rosbag(_bag(tmp_path, "ros2-sqlite3", topics))
    np.testing.assert_array_equal(rec.gyr, gyr)  # NaN where written


def test_direct_decoding_matches_the_deserialiser(
    tmp_path: Path, data: dict, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Batch boundaries, and every message through ``rosbags`` (direct decoding refused)."""
    for kind in ("ros1", "ros2-mcap"):
        path = _bag(tmp_path / kind, kind, _topics(data, quat=data["quat"]))
        fast = read_rosbag(path)
        monkeypatch.setattr(rosbag_mod.TopicBuffer, "BATCH", 7)
        small = read_rosbag(path)
        monkeypatch.setattr(rosbag_mod.TopicBuffer, "_decode", lambda *a: None)
        slow = read_rosbag(path)
        monkeypatch.undo()
        for rec in (small, slow):
            for name in ("t", "gyr", "acc", "mag"):
                np.testing.assert_array_equal(getattr(rec, name), getattr(fast, name))
            np.testing.assert_array_equal(
                rec.extra["ros_orientation"], fast.extra["ros_orientation"]
            )
            assert rec.source["frame_id"] == "imu_link"


def test_big_endian_cdr_goes_through_the_deserialiser(tmp_path: Path, data: dict) -> None:
    topics = _topics(data)
    topics["/imu/data"].big_endian = True
    rec = read_rosbag(_bag(tmp_path, "ros2-sqlite3", topics))
    np.testing.assert_array_equal(rec.gyr, data["gyr"])
    np.testing.assert_array_equal(rec.t, np.arange(N) / 100.0)


# -- magnetometer alignment ------------------------------------------------------------------
def test_align_latest_rules() -> None:
    t = np.array([100, 110, 120, 130, 140])
    t_mag = np.array([85, 95, 100, 111, 112, 119, 141])
    vals = np.arange(len(t_mag), dtype=float)[:, None]
    out, counts = align_latest(t, t_mag, vals)
    # 85: over a period before t[0] → outside; 95 and 100 → sample 0, 100 (the later) wins;
    # 111, 112, 119 → sample 2, 119 wins; 141: after the last sample → outside
    np.testing.assert_array_equal(out[:, 0], [2, np.nan, 5, np.nan, np.nan])
    assert counts == {"used": 2, "superseded": 3, "outside": 2}


def test_faster_magnetometer_keeps_the_latest(tmp_path: Path, data: dict) -> None:
    mag_stamp = T0_NS + 5_000_000 * np.arange(2 * N - 1)  # 200 Hz, every 5 ms
    field = np.arange(3 * len(mag_stamp), dtype=float).reshape(-1, 3) * 1e-9
    topics = _topics(data)
    topics["/imu/mag"] = Topic("mag", mag_stamp, field_t=field)
    rec = read_rosbag(_bag(tmp_path, "ros2-sqlite3", topics))
    # sample k gets the message at exactly t[k] (the one 5 ms earlier is superseded)
    np.testing.assert_allclose(rec.mag, field[::2] * 1e6, rtol=1e-15)
    assert rec.source["mag_alignment"] == {"used": N, "superseded": N - 1, "outside": 0}


def test_magnetometer_on_another_clock_warns(tmp_path: Path, data: dict) -> None:
    topics = _topics(data)
    topics["/imu/mag"] = Topic("mag", data["mag_stamp"] - T0_NS, field_t=data["field"])
    with pytest.warns(RosbagWarning, match="different clocks"):
        rec = read_rosbag(_bag(tmp_path, "ros2-sqlite3", topics))
    assert np.isnan(rec.mag).all()


# -- topics ----------------------------------------------------------------------------------
def test_topic_selection(tmp_path: Path, data: dict) -> None:
    topics = _topics(data)
    topics["/imu2"] = Topic("imu", data["stamp"], gyr=-data["gyr"], acc=data["acc"])
    path = _bag(tmp_path, "ros2-sqlite3", topics)
    with pytest.raises(RosbagError, match=r"2 sensor_msgs/msg/Imu topics \(/imu/data, /imu2\)"):
        read_rosbag(path)
    with pytest.raises(RosbagError, match="--imu-topic"):
        read_imu(path)
    rec = read_rosbag(path, imu_topic="/imu2")
    np.testing.assert_array_equal(rec.gyr, -data["gyr"])
    assert rec.source["imu_topic"] == "/imu2"
    with pytest.raises(RosbagError, match="no topic '/nope'.*/chatter"):
        read_rosbag(path, imu_topic="/nope")
    with pytest.raises(RosbagError, match="'/chatter' is std_msgs/msg/String"):
        read_rosbag(path, imu_topic="/chatter")
    with pytest.raises(RosbagError, match="not sensor_msgs/msg/MagneticField"):
        read_rosbag(path, imu_topic="/imu2", mag_topic="/imu/data")


def test_no_imu_topic_lists_the_topics(tmp_path: Path, data: dict) -> None:
    topics = _topics(data)
    del topics["/imu/data"]
    path = _bag(tmp_path, "ros1", topics)
    with pytest.raises(RosbagError, match=r"no sensor_msgs/Imu topic.*/chatter \(std_msgs/msg/"):
        read_rosbag(path)


def test_magnetometer_topics(tmp_path: Path, data: dict) -> None:
    topics = _topics(data)
    del topics["/imu/mag"]
    assert read_rosbag(_bag(tmp_path / "a", "ros2-sqlite3", topics)).mag is None
    topics = _topics(data)
    topics["/mag2"] = Topic("mag", data["stamp"], field_t=np.ones((N, 3)))
    path = _bag(tmp_path / "b", "ros2-sqlite3", topics)
    with pytest.raises(RosbagError, match="--mag-topic"):
        read_rosbag(path)
    rec = read_rosbag(path, mag_topic="/mag2")
    np.testing.assert_array_equal(rec.mag, np.full((N, 3), 1e6))
    assert rec.source["mag_topic"] == "/mag2"


def test_empty_topics(tmp_path: Path, data: dict) -> None:
    none = np.zeros(0, dtype=np.int64)
    topics = _topics(data)
    topics["/imu/mag"] = Topic("mag", none, field_t=np.zeros((0, 3)))
    with pytest.warns(RosbagWarning, match="no messages"):
        assert read_rosbag(_bag(tmp_path / "a", "ros2-sqlite3", topics)).mag is None
    topics["/imu/data"] = Topic("imu", none)
    with pytest.raises(RosbagError, match="'/imu/data' has no messages"):
        read_rosbag(_bag(tmp_path / "b", "ros2-sqlite3", topics))


# -- time ------------------------------------------------------------------------------------
def test_zero_stamps_fall_back_to_receive_time(tmp_path: Path, data: dict) -> None:
    recv = T0_NS + 10_000_000 * np.arange(N)
    topics = _topics(data)
    topics["/imu/data"] = Topic(
        "imu", np.zeros(N, np.int64), recv_ns=recv, gyr=data["gyr"], acc=data["acc"]
    )
    topics["/imu/mag"] = Topic(
        "mag", np.zeros(N // 4, np.int64), recv_ns=recv[::4] + 1, field_t=data["field"]
    )
    rec = read_rosbag(_bag(tmp_path, "ros1", topics))
    assert rec.source["time_source"] == "receive" and rec.source["mag_time_source"] == "receive"
    np.testing.assert_array_equal(rec.t, np.arange(N) / 100.0)
    assert rec.source["t0_ns"] == T0_NS
    np.testing.assert_array_equal(np.flatnonzero(~np.isnan(rec.mag[:, 0])), np.arange(1, N, 4))
    with pytest.raises(RosbagError, match="time does not increase"):
        read_rosbag(_bag(tmp_path / "h", "ros1", topics), time_source="header")


def test_zero_magnetometer_stamps_use_its_receive_time(tmp_path: Path, data: dict) -> None:
    topics = _topics(data)
    topics["/imu/mag"] = Topic(
        "mag", np.zeros(N // 4, np.int64), recv_ns=data["mag_stamp"], field_t=data["field"]
    )
    with pytest.warns(RosbagWarning, match="receive times are aligned with the header stamps"):
        rec = read_rosbag(_bag(tmp_path, "ros2-sqlite3", topics))
    assert rec.source["time_source"] == "header" and rec.source["mag_time_source"] == "receive"
    np.testing.assert_array_equal(np.flatnonzero(~np.isnan(rec.mag[:, 0])), np.arange(1, N, 4))


def test_some_zero_stamps_warn_and_use_receive_time(tmp_path: Path, data: dict) -> None:
    stamp = data["stamp"].copy()
    stamp[:3] = 0
    topics = _topics(data)
    topics["/imu/data"].stamp_ns = stamp
    topics["/imu/data"].recv_ns = data["stamp"] + 2_000_000
    with pytest.warns(RosbagWarning, match="3 of 200 header stamps are zero"):
        rec = read_rosbag(_bag(tmp_path, "ros2-sqlite3", topics))
    assert rec.source["time_source"] == "receive"
    np.testing.assert_array_equal(rec.t, np.arange(N) / 100.0)


def test_out_of_order_messages_are_sorted(tmp_path: Path, data: dict) -> None:
    rng = np.random.default_rng(5)
    order = np.arange(N)
    swap = rng.choice(N - 1, 10, replace=False)
    for k in swap:  # adjacent swaps: the bag (receive) order differs from the stamp order
        order[[k, k + 1]] = order[[k + 1, k]]
    topics = _topics(data)
    topics["/imu/data"] = Topic(
        "imu",
        data["stamp"][order],
        recv_ns=T0_NS + 10_000_000 * np.arange(N) + 1_000_000,
        gyr=data["gyr"][order],
        acc=data["acc"][order],
    )
    rec = read_rosbag(_bag(tmp_path, "ros2-mcap", topics))
    np.testing.assert_array_equal(rec.gyr, data["gyr"])
    np.testing.assert_array_equal(rec.t, np.arange(N) / 100.0)
    back = int(np.count_nonzero(np.diff(data["stamp"][order]) < 0))
    assert rec.source["out_of_order"]["/imu/data"] == back > 0


def test_duplicate_stamps_follow_the_timing_rules(tmp_path: Path, data: dict) -> None:
    stamp = data["stamp"].copy()
    stamp[10] = stamp[9]
    topics = _topics(data)
    topics["/imu/data"].stamp_ns = stamp
    path = _bag(tmp_path, "ros2-sqlite3", topics)
    with pytest.raises(RosbagError, match=r"message 10 \(in stamp order\): time does not"):
        read_rosbag(path)
    with pytest.warns(TimestampGapWarning, match="given rate 100 Hz"):
        rec = read_rosbag(path, rate_hz=100.0)
    assert rec.source["timestamps"] is False and rec.rate_hz == 100.0
    np.testing.assert_allclose(rec.t, np.arange(N) / 100.0, atol=1e-12)


def test_gap_warns(tmp_path: Path, data: dict) -> None:
    stamp = data["stamp"].copy()
    stamp[100:] += 50_000_000  # 50 ms missing
    topics = _topics(data)
    topics["/imu/data"].stamp_ns = stamp
    with pytest.warns(TimestampGapWarning, match="1 timestamp gap"):
        rec = read_rosbag(_bag(tmp_path, "ros2-sqlite3", topics))
    assert rec.source["gaps"] == [100]


def test_bad_arguments(tmp_path: Path, data: dict) -> None:
    path = _bag(tmp_path, "ros2-sqlite3", _topics(data))
    with pytest.raises(ValueError, match="time_source"):
        read_rosbag(path, time_source="stamp")
    with pytest.raises(ValueError, match="rate_hz"):
        read_rosbag(path, rate_hz=0.0)
    with pytest.raises(FileNotFoundError):
        read_rosbag(tmp_path / "missing.bag")


# -- bad bags --------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["junk.bag", "junk.db3", "junk.mcap"])
def test_garbage_file_is_a_rosbag_error(tmp_path: Path, name: str) -> None:
    path = tmp_path / name
    path.write_bytes(np.random.default_rng(3).bytes(5000))
    with pytest.raises(RosbagError, match=f"{name}: (cannot read the bag|not a ROS 1 bag)"):
        read_rosbag(path)
    with pytest.raises(RosbagError, match=name):
        read_imu(path)


@pytest.mark.parametrize("kind", ["ros1", "ros2-mcap-file"])
def test_truncated_bag_is_a_rosbag_error(tmp_path: Path, data: dict, kind: str) -> None:
    path = _bag(tmp_path, kind, _topics(data))
    cut = tmp_path / f"cut{path.suffix}"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(RosbagError, match=f"cut{path.suffix}"):
        read_rosbag(cut)


def test_broken_metadata_is_a_rosbag_error(tmp_path: Path, data: dict) -> None:
    path = _bag(tmp_path, "ros2-sqlite3", _topics(data))
    (path / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n")
    with pytest.raises(RosbagError, match="cannot read the bag"):
        read_imu(path)


# -- end to end ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def motion_bag(tmp_path_factory: pytest.TempPathFactory):  # noqa: ANN201
    """A ROS 2 bag of a synthetic motion (IMU 100 Hz, mag 25 Hz) and its truth."""
    from poise.sensors.motion import MotionSpec, synthetic_motion

    m = synthetic_motion(MotionSpec(duration=20.0, rate_hz=100.0, declination=0.0), seed=7)
    rng = np.random.default_rng(11)
    n = len(m.t)
    stamp = T0_NS + np.round(m.t * 1e9).astype(np.int64)
    topics = {
        "/imu/data_raw": Topic(
            "imu",
            stamp,
            gyr=m.gyr + rng.normal(0, 0.004, (n, 3)),
            acc=m.acc + rng.normal(0, 0.05, (n, 3)),
        ),
        "/imu/mag": Topic(
            "mag", stamp[::4], field_t=(m.mag[::4] + rng.normal(0, 0.4, (n // 4, 3))) * 1e-6
        ),
    }
    path = write_bag(tmp_path_factory.mktemp("motion") / "motion", topics)
    return path, m


def test_fuse_a_bag_with_the_mekf(motion_bag) -> None:  # noqa: ANN001
    from poise.fusion.metrics import broad_rmse
    from poise.fusion.registry import get_filter

    path, m = motion_bag
    rec = read_imu(path)
    assert len(rec) == len(m.t) and np.isnan(rec.mag[1:4]).all()
    cls = get_filter("mekf")
    with warnings.catch_warnings():
        warnings.simplefilter("error", RosbagWarning)
        res = cls(cls.params_type(), 1.0 / rec.rate_hz).run(
            rec.gyr, rec.acc, rec.mag, dt=rec.periods
        )
    err = broad_rmse(res.quat, m.q, m.t >= 3.0)
    assert err.total_rmse_deg < 3.0, err


def test_fuse_cli_reads_a_bag(motion_bag, tmp_path: Path) -> None:  # noqa: ANN001
    from click.testing import CliRunner

    from poise.cli import main
    from poise.fusion.metrics import broad_rmse
    from poise.io.orientation_csv import read_orientation_csv

    path, m = motion_bag
    out = tmp_path / "o.csv"
    r = CliRunner().invoke(main, ["fuse", str(path), "--filter", "mekf", "-o", str(out)])
    assert r.exit_code == 0, r.output
    tab = read_orientation_csv(out)
    assert broad_rmse(tab.quat, m.q, m.t >= 3.0).total_rmse_deg < 3.0
