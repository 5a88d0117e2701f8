"""RosMcapWriter: definition texts, byte-exact CDR, generic read-back, atomic writes."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from pipeline.io import mcap_writer as mw
from pipeline.io.mcap_writer import RosMcapWriter
from pipeline.io.ros_messages import (
    MSGDEF_SEPARATOR,
    STANDARD_TYPES,
    message_definition,
    ros2_typestore,
)

SHARED_MCAP = (Path(__file__).resolve().parents[2] / "logs" / "mcap"
    / "leg_tracker_demo_stationary.mcap")


def decoded(path: Path) -> list[tuple]:
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return list(reader.iter_decoded_messages(log_time_order=False))


# --- definition texts ---------------------------------------------------------------------------

NESTED = {
    "sensor_msgs/msg/LaserScan": {"std_msgs/Header", "builtin_interfaces/Time"},
    "geometry_msgs/msg/Twist": {"geometry_msgs/Vector3"},
    "geometry_msgs/msg/TwistStamped": {"std_msgs/Header", "builtin_interfaces/Time",
                                       "geometry_msgs/Twist", "geometry_msgs/Vector3"},
    "nav_msgs/msg/Odometry": {
        "std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/PoseWithCovariance",
        "geometry_msgs/Pose", "geometry_msgs/Point", "geometry_msgs/Quaternion",
        "geometry_msgs/TwistWithCovariance", "geometry_msgs/Twist", "geometry_msgs/Vector3"},
    "geometry_msgs/msg/PoseArray": {"std_msgs/Header", "builtin_interfaces/Time",
                                    "geometry_msgs/Pose", "geometry_msgs/Point",
                                    "geometry_msgs/Quaternion"},
}


@pytest.mark.parametrize("msgtype", STANDARD_TYPES)
def test_definition_text_has_the_ros2msg_layout(msgtype: str) -> None:
    text = message_definition(msgtype)
    sections = text.split("\n" + MSGDEF_SEPARATOR + "\n")
    assert "MSG:" not in sections[0] and sections[0].strip()
    headers = [s.split("\n", 1)[0] for s in sections[1:]]
    assert all(h.startswith("MSG: ") for h in headers)
    assert {h[len("MSG: "):] for h in headers} == NESTED[msgtype]
    assert all(line == MSGDEF_SEPARATOR for line in text.splitlines() if line.startswith("="))
    assert message_definition(msgtype) is text  # cached


def test_laserscan_definition_matches_the_curators_mcap() -> None:
    with open(SHARED_MCAP, "rb") as f:
        schemas = make_reader(f).get_summary().schemas
    (schema,) = schemas.values()
    assert schema.encoding == "ros2msg"
    assert schema.data.decode() == message_definition("sensor_msgs/msg/LaserScan")


# --- CDR encoders are byte-exact against rosbags' serialiser ---------------------------------

def rosbags_cdr(msgtype: str, msg: object) -> bytes:
    return bytes(ros2_typestore().serialize_cdr(msg, msgtype, little_endian=True))


def header(stamp_ns: int, frame_id: str) -> object:
    t = ros2_typestore().types
    sec, nanosec = divmod(stamp_ns, 10**9)
    return t["std_msgs/msg/Header"](t["builtin_interfaces/msg/Time"](sec, nanosec), frame_id)


@pytest.mark.parametrize("frame_id", ["", "l", "la", "las", "laser", "base_laser_link"])
def test_scan_bytes_match_rosbags(frame_id: str) -> None:
    ranges = np.array([0.5, np.inf, np.nan, -np.inf, 81.83], dtype=np.float32)
    mine = mw.encode_scan(stamp_ns=1_403_201_183_698_857_000, frame_id=frame_id,
                          angle_min=-1.5, angle_max=1.5, angle_increment=0.01,
                          time_increment=1e-4, scan_time=0.1, range_min=0.02, range_max=5.6,
                          ranges=ranges.astype(np.float64), intensities=[1.0, 2.0])
    scan = ros2_typestore().types["sensor_msgs/msg/LaserScan"](
        header(1_403_201_183_698_857_000, frame_id), -1.5, 1.5, 0.01, 1e-4, 0.1, 0.02, 5.6,
        ranges, np.array([1.0, 2.0], dtype=np.float32))
    assert mine == rosbags_cdr("sensor_msgs/msg/LaserScan", scan)


@pytest.mark.parametrize("frame_id", ["", "o", "odom", "odom_frame"])
@pytest.mark.parametrize("child", ["", "b", "base_link"])
def test_odometry_and_twist_bytes_match_rosbags(frame_id: str, child: str) -> None:
    t = ros2_typestore().types
    vec, quat = t["geometry_msgs/msg/Vector3"], t["geometry_msgs/msg/Quaternion"]
    twist = t["geometry_msgs/msg/Twist"](vec(0.3, 0.0, 0.0), vec(0.0, 0.0, -0.2))
    theta = 2.5
    pose = t["geometry_msgs/msg/Pose"](t["geometry_msgs/msg/Point"](1.0, -2.0, 0.0),
                                       quat(0.0, 0.0, math.sin(theta / 2), math.cos(theta / 2)))
    cov = np.arange(36, dtype=np.float64)
    odom = t["nav_msgs/msg/Odometry"](
        header(42_000_000_123, frame_id), child,
        t["geometry_msgs/msg/PoseWithCovariance"](pose, cov),
        t["geometry_msgs/msg/TwistWithCovariance"](twist, np.zeros(36)))
    mine = mw.encode_odometry(stamp_ns=42_000_000_123, frame_id=frame_id, child_frame_id=child,
                              x=1.0, y=-2.0, theta=theta, v=0.3, omega=-0.2,
                              pose_covariance=cov)
    assert mine == rosbags_cdr("nav_msgs/msg/Odometry", odom)
    assert mw.encode_twist(0.3, -0.2) == rosbags_cdr("geometry_msgs/msg/Twist", twist)
    stamped = t["geometry_msgs/msg/TwistStamped"](header(7, frame_id), twist)
    assert (mw.encode_twist_stamped(7, frame_id, 0.3, -0.2)
            == rosbags_cdr("geometry_msgs/msg/TwistStamped", stamped))


# --- writing and reading back -------------------------------------------------------------------

def write_sample(path: Path, **options) -> None:
    with RosMcapWriter(path, **options) as w:
        for i in range(3):
            w.write_scan("/scan", 1_000 + i, stamp_ns=5_000_000_000 + i, frame_id="laser",
                         angle_min=-math.pi / 2, angle_max=math.pi / 2,
                         angle_increment=math.pi / 4, time_increment=0.0, scan_time=0.1,
                         range_min=0.0, range_max=50.0,
                         ranges=np.array([1.0, np.inf, np.nan, 2.5 + i, 0.0]))
            w.write_twist("/cmd_vel", 1_000 + i, 0.5, -0.25 * i)
        w.write_twist("/cmd_vel_stamped", 2_000, 0.1, 0.2, stamped=True, frame_id="base_link")
        w.write_odometry("/odom", 1_500, stamp_ns=1_500, frame_id="odom",
                         child_frame_id="base_link", x=1.0, y=2.0, theta=-3.0, v=0.4, omega=0.1)


def test_generic_decoder_reads_back_exactly_what_was_written(tmp_path: Path) -> None:
    path = tmp_path / "sample.mcap"
    write_sample(path)
    with open(path, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
    assert {c.topic: c.message_encoding for c in summary.channels.values()} == {
        "/scan": "cdr", "/cmd_vel": "cdr", "/cmd_vel_stamped": "cdr", "/odom": "cdr"}
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert summary.statistics.message_count == 8

    messages = decoded(path)
    scans = [(m, msg) for s, c, m, msg in messages if c.topic == "/scan"]
    assert [m.sequence for m, _ in scans] == [0, 1, 2]
    for i, (m, msg) in enumerate(scans):
        assert (m.log_time, m.publish_time) == (1_000 + i, 1_000 + i)
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (5, i)
        assert msg.header.frame_id == "laser"
        assert msg.angle_increment == np.float32(math.pi / 4)
        assert (msg.range_min, msg.range_max, msg.scan_time) == (0.0, 50.0, np.float32(0.1))
        np.testing.assert_array_equal(msg.ranges, [1.0, np.inf, np.nan, 2.5 + i, 0.0])
        assert list(msg.intensities) == []
    twists = [msg for s, c, m, msg in messages if c.topic == "/cmd_vel"]
    assert [(t.linear.x, t.angular.z) for t in twists] == [(0.5, 0.0), (0.5, -0.25), (0.5, -0.5)]
    (stamped,) = [msg for s, c, m, msg in messages if c.topic == "/cmd_vel_stamped"]
    assert (stamped.header.stamp.nanosec, stamped.header.frame_id) == (2_000, "base_link")
    assert (stamped.twist.linear.x, stamped.twist.angular.z) == (0.1, 0.2)
    (odom,) = [msg for s, c, m, msg in messages if c.topic == "/odom"]
    q = odom.pose.pose.orientation
    assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_link")
    assert (odom.pose.pose.position.x, odom.pose.pose.position.y) == (1.0, 2.0)
    assert math.atan2(2 * q.w * q.z, 1 - 2 * q.z**2) == pytest.approx(-3.0, abs=1e-12)
    assert (q.x, q.y) == (0.0, 0.0) and q.w**2 + q.z**2 == pytest.approx(1.0)
    assert (odom.twist.twist.linear.x, odom.twist.twist.angular.z) == (0.4, 0.1)
    assert list(odom.pose.covariance) == [0.0] * 36


def test_rosbags_reads_the_bare_mcap_file(tmp_path: Path) -> None:
    path = tmp_path / "sample.mcap"
    write_sample(path)
    with AnyReader([path]) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == {
            "/scan": 3, "/cmd_vel": 3, "/cmd_vel_stamped": 1, "/odom": 1}
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/odom":
                assert msg.twist.twist.linear.x == 0.4


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none", None])
def test_compressions_and_chunk_sizes(tmp_path: Path, compression: str | None) -> None:
    path = tmp_path / "c.mcap"
    write_sample(path, compression=compression, chunk_size=64)
    assert len(decoded(path)) == 8
    with open(path, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert len(chunks) > 1
    assert {c.compression for c in chunks} == {"" if compression in ("none", None)
                                               else compression}
    with pytest.raises(ValueError, match="compression"):
        RosMcapWriter(path, compression="gzip")


def test_counts_and_time_span(tmp_path: Path) -> None:
    with RosMcapWriter(tmp_path / "s.mcap") as w:
        w.write_twist("/a", 30, 0.0, 0.0)
        w.write_twist("/a", 10, 0.0, 0.0)  # out of order is allowed
        w.write_twist("/b", 20, 0.0, 0.0)
    assert w.counts == {"/a": 2, "/b": 1}
    assert (w.start_ns, w.end_ns) == (10, 30)


def test_write_raw_with_own_definition_and_schema_conflicts(tmp_path: Path) -> None:
    path = tmp_path / "raw.mcap"
    with RosMcapWriter(path) as w:
        w.write_raw("/n", "my_pkg/msg/Count", 1, b"\x00\x01\x00\x00\x07\x00\x00\x00",
                    definition="int32 count\n")
        with pytest.raises(ValueError, match="already carries"):
            w.write_twist("/n", 2, 0.0, 0.0)
        with pytest.raises(ValueError, match="uint64"):
            w.write_twist("/t", -1, 0.0, 0.0)
    ((schema, _, _, msg),) = decoded(path)
    assert (schema.name, msg.count) == ("my_pkg/msg/Count", 7)
    with pytest.raises(RuntimeError, match="not open"):
        w.write_twist("/t", 1, 0.0, 0.0)


def test_failure_leaves_nothing_and_keeps_an_existing_file(tmp_path: Path) -> None:
    path = tmp_path / "out.mcap"
    with pytest.raises(RuntimeError, match="boom"), RosMcapWriter(path) as w:
        w.write_twist("/t", 1, 0.0, 0.0)
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []

    write_sample(path)
    before = path.read_bytes()
    with pytest.raises(ValueError, match="one-dimensional"), RosMcapWriter(path) as w:
        w.write_twist("/t", 1, 0.0, 0.0)
        w.write_scan("/scan", 1, stamp_ns=1, frame_id="", angle_min=0, angle_max=0,
                     angle_increment=0, time_increment=0, scan_time=0, range_min=0,
                     range_max=1, ranges=np.zeros((2, 2)))
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["out.mcap"]
