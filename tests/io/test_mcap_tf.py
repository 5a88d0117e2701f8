"""/tf_static: our TFMessage and PoseStamped bytes against rosbags', chains composed, the scan
table's laser pose columns."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from pipeline.io.mcap_reader import ingest_scans, read_scan_table
from pipeline.io.mcap_tf import read_static_transforms
from pipeline.io.mcap_writer import RosMcapWriter, encode_pose_stamped, encode_tf_message

STORE = get_typestore(Stores.ROS2_HUMBLE)
T = STORE.types


def _header(ns: int, frame: str):
    return T["std_msgs/msg/Header"](T["builtin_interfaces/msg/Time"](ns // 10**9, ns % 10**9),
                                    frame)


def _q(yaw: float):
    return T["geometry_msgs/msg/Quaternion"](0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


@pytest.mark.parametrize("frames", [("base_link", "laser"), ("b", "rear_laser_12")])
def test_tf_and_pose_bytes_match_rosbags(frames: tuple[str, str]) -> None:
    ns, (parent, child) = 1_234_567_890_123, frames
    transforms = [T["geometry_msgs/msg/TransformStamped"](
        _header(ns, parent), name, T["geometry_msgs/msg/Transform"](
            T["geometry_msgs/msg/Vector3"](x, -0.5, 0.0), _q(yaw)))
        for name, x, yaw in ((child, 0.12, 0.05), (child + "2", -0.2, math.pi))]
    theirs = STORE.serialize_cdr(T["tf2_msgs/msg/TFMessage"](transforms), "tf2_msgs/msg/TFMessage")
    ours = encode_tf_message(ns, [(parent, child, 0.12, -0.5, 0.05),
                                  (parent, child + "2", -0.2, -0.5, math.pi)])
    assert ours == bytes(theirs)
    pose = T["geometry_msgs/msg/PoseStamped"](_header(ns, parent), T["geometry_msgs/msg/Pose"](
        T["geometry_msgs/msg/Point"](1.5, 2.5, 0.0), _q(0.25)))
    assert encode_pose_stamped(ns, parent, 1.5, 2.5, 0.25) == bytes(
        STORE.serialize_cdr(pose, "geometry_msgs/msg/PoseStamped"))


def _log(path: Path, transforms: list[tuple[str, str, float, float, float]] | None,
         frame: str = "laser") -> Path:
    with RosMcapWriter(path) as writer:
        if transforms is not None:
            writer.write_static_transforms("/tf_static", 10**9, transforms)
        for i in range(3):
            writer.write_scan("/scan", 10**9 + i, stamp_ns=10**9 + i, frame_id=frame,
                              angle_min=-1.0, angle_max=1.0, angle_increment=1.0,
                              time_increment=0.0, scan_time=0.0, range_min=0.0, range_max=5.0,
                              ranges=[1.0, 2.0, 3.0])
    return path


def test_chains_are_composed_to_the_root(tmp_path: Path) -> None:
    log = _log(tmp_path / "chain.mcap", [("base_link", "mount", 0.2, 0.0, math.pi / 2),
                                         ("mount", "laser", 0.1, 0.0, math.pi / 4)])
    poses = read_static_transforms(log)
    assert poses["laser"]["parent"] == "base_link" and not poses["laser"]["tilted"]
    assert (poses["laser"]["x"], poses["laser"]["y"], poses["laser"]["yaw"]) == pytest.approx(
        (0.2, 0.1, 3 * math.pi / 4))
    report = ingest_scans(log, tmp_path / "chain.parquet", progress=False)
    scalars, _ = read_scan_table(tmp_path / "chain.parquet")
    np.testing.assert_allclose(scalars[["laser_x", "laser_y", "laser_yaw"]].to_numpy(),
                               [[0.2, 0.1, 3 * math.pi / 4]] * 3, atol=1e-12)
    assert report["laser_poses"]["laser"]["parent"] == "base_link"


@pytest.mark.parametrize("transforms", [None, [("base_link", "camera", 0.0, 0.0, 0.0)]])
def test_a_scan_frame_without_a_transform_has_nan_pose_columns(tmp_path: Path,
                                                               transforms) -> None:
    log = _log(tmp_path / "bare.mcap", transforms)
    report = ingest_scans(log, tmp_path / "bare.parquet", progress=False)
    scalars, _ = read_scan_table(tmp_path / "bare.parquet")
    assert scalars[["laser_x", "laser_y", "laser_yaw"]].isna().all().all()
    assert report["laser_poses"] == {} and report["n_scans"] == 3
