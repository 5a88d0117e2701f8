"""convert_bag: ROS 1 bags and ROS 2 bags to ROS 2 MCAP, checked against independent readers."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from pipeline.io.bags import BagReadError, bag_kind, convert_bag
from pipeline.io.convert import import_log
from pipeline.io.errors import EmptyImportError

ROOT = Path(__file__).resolve().parents[2]
STATIONARY = ROOT / "logs/ros/leg_tracker_demo_stationary.bag"
EXTRACTED = ROOT / "logs/ros/leg_tracker_positive_1_extracted.bag"
CURATED = (Path(__file__).resolve().parents[2] / "logs" / "mcap"
    / "leg_tracker_demo_stationary.mcap")
SCAN_FIELDS = ("angle_min", "angle_max", "angle_increment", "time_increment", "scan_time",
               "range_min", "range_max")


def decoded(path: Path, topic: str | None = None) -> list[tuple]:
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(c.topic, m.log_time, msg) for _, c, m, msg in
                reader.iter_decoded_messages(topics=[topic] if topic else None)]


def source_messages(path: Path, topic: str) -> list[tuple[int, object]]:
    with AnyReader([path]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [(t, reader.deserialize(raw, c.msgtype))
                for c, t, raw in reader.messages(connections=conns)]


def assert_same_scan(a: object, b: object) -> None:
    assert (a.header.stamp.sec, a.header.stamp.nanosec, a.header.frame_id) == (
        b.header.stamp.sec, b.header.stamp.nanosec, b.header.frame_id)
    for name in SCAN_FIELDS:
        assert getattr(a, name) == getattr(b, name), name
    np.testing.assert_array_equal(np.asarray(a.ranges, np.float32),
                                  np.asarray(b.ranges, np.float32))  # NaN == NaN here
    np.testing.assert_array_equal(np.asarray(a.intensities, np.float32),
                                  np.asarray(b.intensities, np.float32))


def test_stationary_bag_matches_the_curators_conversion(tmp_path: Path) -> None:
    dst = tmp_path / "stationary.mcap"
    report = import_log(STATIONARY, dst, progress=False)
    assert report["kind"] == "ros1" and report["skipped"] == {}
    assert report["topics"] == {"/scan": {"type": "sensor_msgs/msg/LaserScan", "count": 1265,
                                          "source_type": "sensor_msgs/msg/LaserScan",
                                          "migrated": False}}
    assert report["duration_s"] == pytest.approx(125.989, abs=1e-3)
    mine, theirs = decoded(dst), decoded(CURATED)
    assert len(mine) == len(theirs) == 1265
    for (topic, t1, a), (_, t2, b) in zip(mine, theirs, strict=True):
        assert (topic, t1) == ("/scan", t2)
        assert_same_scan(a, b)
    ranges = np.concatenate([np.asarray(m.ranges, np.float32) for _, _, m in mine])
    assert np.isposinf(ranges).mean() == pytest.approx(0.658, abs=1e-3)  # as the README says
    assert np.isnan(ranges).mean() == pytest.approx(0.0068, abs=1e-4)
    assert raw_messages(dst) == raw_messages(CURATED)  # even the CDR bytes are the same


def raw_messages(path: Path) -> list[tuple[str, int, bytes]]:
    with open(path, "rb") as f:
        return [(c.topic, m.log_time, m.data) for _, c, m in make_reader(f).iter_messages()]


def test_extracted_bag_converts_every_topic(tmp_path: Path) -> None:
    dst = tmp_path / "extracted.mcap"
    report = convert_bag(EXTRACTED, dst, progress=False)
    assert {t: (v["type"], v["count"]) for t, v in report["topics"].items()} == {
        "/training_scan": ("sensor_msgs/msg/LaserScan", 197),
        "/leg_cluster_positions": ("geometry_msgs/msg/PoseArray", 197),
        "/visualization_marker_array": ("visualization_msgs/msg/MarkerArray", 197)}
    assert report["skipped"] == {}
    assert report["topics"]["/visualization_marker_array"]["migrated"]  # Humble added fields
    assert report["duration_s"] == pytest.approx(0.48, abs=0.01)

    out = decoded(dst, "/training_scan")
    src = source_messages(EXTRACTED, "/training_scan")
    for (_, t1, a), (t2, b) in zip(out, src, strict=True):
        assert t1 == t2
        assert_same_scan(a, b)
        assert len(a.ranges) == 768
    ranges = np.concatenate([np.asarray(m.ranges, np.float32) for _, _, m in out])
    assert np.isneginf(ranges).sum() == 145 and (ranges == 0).mean() == pytest.approx(0.112, 1e-2)

    out = decoded(dst, "/leg_cluster_positions")
    src = source_messages(EXTRACTED, "/leg_cluster_positions")
    assert len(out) == len(src) == 197
    for (_, t1, a), (t2, b) in zip(out, src, strict=True):
        assert t1 == t2 and a.header.frame_id == b.header.frame_id
        assert a.header.stamp.sec == b.header.stamp.sec == 0  # the odd stamps are kept as is
        assert [(p.position.x, p.position.y, p.orientation.w) for p in a.poses] == [
            (p.position.x, p.position.y, p.orientation.w) for p in b.poses]

    out = decoded(dst, "/visualization_marker_array")
    src = source_messages(EXTRACTED, "/visualization_marker_array")
    for (_, _, a), (_, b) in zip(out, src, strict=True):
        assert len(a.markers) == len(b.markers)
        for ma, mb in zip(a.markers, b.markers, strict=True):
            assert (ma.ns, ma.id, ma.type, ma.pose.position.x, ma.scale.x, ma.color.r,
                    ma.lifetime.nanosec, ma.text) == (
                mb.ns, mb.id, mb.type, mb.pose.position.x, mb.scale.x, mb.color.r,
                mb.lifetime.nanosec, mb.text)
            assert ma.texture_resource == "" and ma.uv_coordinates == []  # new in ROS 2


CUSTOM = "int32 count\nstring label\nfloat64[] values\ngeometry_msgs/Point where\n"


def make_ros2_bag(path: Path) -> None:
    """A rosbag2 folder (sqlite3): LaserScan, a custom type, and a type left undefined."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    store.register(get_types_from_msg(CUSTOM, "my_pkg/msg/Custom"))
    store.register(get_types_from_msg("int32 a\n", "other_pkg/msg/Thing"))
    t = store.types
    with Writer2(path, version=9, storage_plugin=StoragePlugin.SQLITE3) as writer:
        scan = writer.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=store)
        custom = writer.add_connection("/custom", "my_pkg/msg/Custom", typestore=store)
        thing = writer.add_connection("/thing", "other_pkg/msg/Thing", typestore=store)
        for i in range(4):
            msg = t["sensor_msgs/msg/LaserScan"](
                t["std_msgs/msg/Header"](t["builtin_interfaces/msg/Time"](i, 5), "laser"),
                -1.0, 1.0, 0.5, 0.0, 0.1, 0.0, 10.0,
                np.array([1.0, np.inf, np.nan, i], np.float32), np.zeros(0, np.float32))
            writer.write(scan, 1_000 + i, store.serialize_cdr(msg, "sensor_msgs/msg/LaserScan"))
            msg = t["my_pkg/msg/Custom"](i, f"n{i}", np.array([0.5, i]),
                                         t["geometry_msgs/msg/Point"](1.0, 2.0, 3.0))
            writer.write(custom, 1_000 + i, store.serialize_cdr(msg, "my_pkg/msg/Custom"))
            writer.write(thing, 1_000 + i,
                         store.serialize_cdr(t["other_pkg/msg/Thing"](7), "other_pkg/msg/Thing"))
    # As if recorded without the definition of other_pkg/msg/Thing (ROS 2 before Iron).
    with sqlite3.connect(path / f"{path.name}.db3") as db:
        db.execute("DELETE FROM message_definitions WHERE topic_type = 'other_pkg/msg/Thing'")


@pytest.mark.parametrize("as_file", [False, True], ids=["folder", "db3"])
def test_ros2_bag_round_trip(tmp_path: Path, as_file: bool) -> None:
    bag = tmp_path / "bag2"
    make_ros2_bag(bag)
    src = bag / "bag2.db3" if as_file else bag
    assert bag_kind(src) == "ros2"
    with pytest.warns(UserWarning, match=r"skipping topic /thing \(other_pkg/msg/Thing"):
        report = import_log(src, tmp_path / "out.mcap", progress=False)
    assert report["skipped"]["/thing"]["count"] == 4
    assert {t: v["count"] for t, v in report["topics"].items()} == {"/scan": 4, "/custom": 4}
    out = decoded(tmp_path / "out.mcap")
    scans = [(t, m) for topic, t, m in out if topic == "/scan"]
    assert [t for t, _ in scans] == [1_000, 1_001, 1_002, 1_003]
    for i, (_, m) in enumerate(scans):
        assert (m.header.stamp.sec, m.header.frame_id, m.range_max) == (i, "laser", 10.0)
        np.testing.assert_array_equal(m.ranges, [1.0, np.inf, np.nan, i])
    customs = [m for topic, _, m in out if topic == "/custom"]
    assert [(m.count, m.label, list(m.values), m.where.z) for m in customs] == [
        (i, f"n{i}", [0.5, float(i)], 3.0) for i in range(4)]


def test_ros1_custom_type_is_registered_from_the_bags_definition(tmp_path: Path) -> None:
    store = get_typestore(Stores.ROS1_NOETIC)
    store.register(get_types_from_msg("Header header\nfloat64 x\nfloat32[] probs\n"
                                      "string[] tags\nduration age\n", "leg_pkg/msg/Leg"))
    t = store.types
    path = tmp_path / "custom.bag"
    with Writer1(path) as writer:
        conn = writer.add_connection("/legs", "leg_pkg/msg/Leg", typestore=store)
        for i in range(3):
            msg = t["leg_pkg/msg/Leg"](
                t["std_msgs/msg/Header"](i, t["builtin_interfaces/msg/Time"](10 + i, 0), "map"),
                0.5 * i, np.array([0.25, 0.75], np.float32), ["a", "b"],
                t["builtin_interfaces/msg/Duration"](1, 2))
            writer.write(conn, 5_000 + i, store.serialize_ros1(msg, "leg_pkg/msg/Leg"))
    with pytest.warns(UserWarning, match="no sensor_msgs/msg/LaserScan topic"):
        report = convert_bag(path, tmp_path / "custom.mcap", progress=False)
    assert report["topics"]["/legs"] == {"type": "leg_pkg/msg/Leg", "count": 3,
                                         "source_type": "leg_pkg/msg/Leg", "migrated": False}
    out = decoded(tmp_path / "custom.mcap")
    assert [(time, m.header.stamp.sec, m.header.frame_id, m.x, list(m.probs), m.tags,
             m.age.nanosec) for _, time, m in out] == [
        (5_000 + i, 10 + i, "map", 0.5 * i, [0.25, 0.75], ["a", "b"], 2) for i in range(3)]
    assert not hasattr(out[0][2].header, "seq")  # ROS 2 header


def test_unreadable_and_unknown_sources(tmp_path: Path) -> None:
    bad = tmp_path / "broken.bag"
    bad.write_bytes(b"#ROSBAG V2.0\nnot a bag")
    with pytest.raises(ValueError, match="broken.bag: cannot read ros1 bag"):
        convert_bag(bad, tmp_path / "x.mcap", progress=False)
    assert not (tmp_path / "x.mcap").exists()
    (tmp_path / "folder").mkdir()
    with pytest.raises(ValueError, match="folder: not a ROS bag"):
        convert_bag(tmp_path / "folder", tmp_path / "x.mcap")
    other = tmp_path / "scan.csv"
    other.write_text("1,2\n")
    with pytest.raises(ValueError, match=r"scan.csv: unknown log type; supported: ROS 1 \.bag"):
        import_log(other, tmp_path / "x.mcap")
    with pytest.raises(FileNotFoundError, match="missing.bag"):
        import_log(tmp_path / "missing.bag", tmp_path / "x.mcap")


# --- bags that cannot be read, or would import nothing ------------------------------------------

def _rejected(src: Path, dst: Path, match: str) -> BagReadError:
    with pytest.raises(BagReadError, match=match) as info:
        import_log(src, dst, progress=False)
    assert not dst.exists() and not list(dst.parent.glob(f".{dst.name}*"))
    return info.value


def test_an_old_rosrecord_bag_is_named_with_what_to_do(tmp_path: Path) -> None:
    old = tmp_path / "old.bag"
    old.write_bytes(b"#ROSRECORD V1.2\n" + bytes(200))
    err = _rejected(old, tmp_path / "x.mcap", r"old.bag: a ROS 1 bag in the '#ROSRECORD V1.2' "
                                              r"format; rosbags reads only '#ROSBAG V2.0'")
    assert "rosbag fix" in str(err) and "rosbag reindex" in str(err)


@pytest.mark.parametrize(("start", "what"), [
    (b"\x89MCAP0\r\n", "an MCAP file"), (b"SQLite format 3\x00", "an SQLite database"),
    (b"BZh91AY&SY", "a bzip2-compressed file"), (b"", "empty file"),
    (b"hello world\n", r"not a ROS 1 bag: the first line is b'hello world', where"),
])
def test_other_formats_named_bag_are_recognised_by_their_magic(tmp_path: Path, start: bytes,
                                                               what: str) -> None:
    path = tmp_path / "odd.bag"
    path.write_bytes(start + (bytes(64) if start else b""))
    _rejected(path, tmp_path / "x.mcap", f"odd.bag: .*{what}")


def test_a_damaged_bag_names_the_exception_and_where_reading_stopped(tmp_path: Path) -> None:
    data = EXTRACTED.read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: len(data) // 2])
    _rejected(cut, tmp_path / "x.mcap", r"cut.bag: cannot read ros1 bag: AnyReaderError: Bag "
                                        r"index looks damaged: .*Header could not be read.* "
                                        r"\(stopped while opening it: its index should start at "
                                        rf"byte \d+, but the file ends at byte {len(data) // 2} "
                                        r"\(cut off.*\).*rosbag reindex")
    unindexed = bytearray(data)
    at = unindexed.find(b"index_pos=") + len(b"index_pos=")
    unindexed[at:at + 8] = bytes(8)  # as a recorder killed before writing the index leaves it
    path = tmp_path / "unindexed.bag"
    path.write_bytes(bytes(unindexed))
    err = _rejected(path, tmp_path / "x.mcap", r"unindexed.bag: .*AnyReaderError: Bag is not "
                                               r"indexed, reindex before reading.*the bag "
                                               r"header says it has no index")
    assert "rosbag reindex" in str(err)


def test_a_bag_with_nothing_to_convert_fails_and_one_without_scans_converts(
        tmp_path: Path) -> None:
    store = get_typestore(Stores.ROS2_HUMBLE)
    store.register(get_types_from_msg("int32 a\n", "other_pkg/msg/Thing"))
    bag = tmp_path / "things"
    with Writer2(bag, version=9, storage_plugin=StoragePlugin.SQLITE3) as writer:
        conn = writer.add_connection("/thing", "other_pkg/msg/Thing", typestore=store)
        for i in range(3):
            writer.write(conn, 10 + i, store.serialize_cdr(
                store.types["other_pkg/msg/Thing"](i), "other_pkg/msg/Thing"))
    with sqlite3.connect(bag / "things.db3") as db:
        db.execute("DELETE FROM message_definitions")
    dst = tmp_path / "things.mcap"
    with pytest.warns(UserWarning, match="skipping topic /thing"), \
            pytest.raises(EmptyImportError, match=r"things: nothing to import: no message "
                                                  r"written; skipped topics: /thing "
                                                  r"\(other_pkg/msg/Thing, 3 messages\)"):
        import_log(bag, dst, progress=False)
    assert not dst.exists()

    path = tmp_path / "poses.bag"
    ros1 = get_typestore(Stores.ROS1_NOETIC)
    with Writer1(path) as writer:
        conn = writer.add_connection("/pose", "geometry_msgs/msg/Point", typestore=ros1)
        writer.write(conn, 7, ros1.serialize_ros1(ros1.types["geometry_msgs/msg/Point"](
            1.0, 2.0, 3.0), "geometry_msgs/msg/Point"))
    with pytest.warns(UserWarning, match=r"poses.bag: no sensor_msgs/msg/LaserScan topic: "
                                         r"converted /pose \(geometry_msgs/msg/Point\)"):
        report = import_log(path, tmp_path / "poses.mcap", progress=False)
    assert report["messages"] == 1 and report["problem"] is None
