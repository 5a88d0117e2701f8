"""Convert ROS 1 bags and ROS 2 bags (folders or .db3 files) to the pipeline's ROS 2 MCAP.

The rest of the pipeline reads one format: ROS 2 MCAP with CDR messages. Recorded logs arrive as
ROS 1 bags (the leg_tracker scans) or ROS 2 bags in sqlite3 storage, so every connection is
re-encoded: deserialised with the bag's own message definitions, then serialised as the ROS 2
Humble type of the same name (ROS 1's ``Header.seq`` dropped; fields a ROS 2 type added, such as
``visualization_msgs/Marker``'s texture fields, zeroed). A type ROS 2 does not know is registered
from the bag's definition; one that cannot be expressed is skipped with a warning and counted in
the report, so a bag with one odd topic still converts. Log times are the bag's record times.
"""

from __future__ import annotations

import time
import warnings
from contextlib import closing
from pathlib import Path
from typing import Any

from rosbags.highlevel import AnyReader
from tqdm import tqdm

from pipeline.io.mcap_writer import RosMcapWriter
from pipeline.io.ros_messages import (
    UnsupportedTypeError,
    cdr_converter,
    definition_text,
    new_ros2_typestore,
    ros2_typestore,
)

#: Legacy ROS 1 type names whose ROS 2 successor has the same wire format.
RENAMED_TYPES = {"tf/msg/tfMessage": "tf2_msgs/msg/TFMessage"}


def bag_kind(path: str | Path) -> str | None:
    """'ros1' for a ``.bag`` file, 'ros2' for a ``.db3`` file or a rosbag2 folder, else None."""
    path = Path(path)
    if path.is_dir():
        return "ros2" if (path / "metadata.yaml").is_file() else None
    return {".bag": "ros1", ".db3": "ros2"}.get(path.suffix.lower())


def convert_bag(src: str | Path, dst: str | Path, *, compression: str = "zstd",
                progress: bool = True) -> dict[str, Any]:
    """Convert a ROS 1 ``.bag``, a ROS 2 ``.db3`` or a rosbag2 folder to a ROS 2 MCAP at ``dst``.

    Returns a report: ``src``, ``dst``, ``kind``, ``topics`` {topic: {type, count, source_type,
    migrated}}, ``skipped`` {topic: {type, count, reason}}, ``messages``, ``start_ns``,
    ``end_ns``, ``duration_s`` (log time span written), ``bytes`` and ``seconds``.
    """
    src, dst = Path(src), Path(dst)
    kind = bag_kind(src)
    if kind is None:
        raise ValueError(f"{src}: not a ROS bag (expected a .bag or .db3 file, or a rosbag2 "
                         "folder with metadata.yaml)")
    started = time.perf_counter()
    topics: dict[str, dict[str, Any]] = {}
    skipped: dict[str, dict[str, Any]] = {}
    try:
        reader = AnyReader([src], default_typestore=ros2_typestore())
        reader.open()
    except Exception as err:  # rosbags raises its own error types per bag version
        raise ValueError(f"{src}: cannot read {kind} bag: {err}") from err
    with closing(reader), RosMcapWriter(dst, compression=compression) as writer:
        store = new_ros2_typestore()  # extended with the bag's own types, if any
        plans: dict[tuple[int, int], tuple[str, str, Any, str]] = {}
        for conn in reader.connections:
            dst_type = RENAMED_TYPES.get(conn.msgtype, conn.msgtype)
            try:
                convert, migrated = cdr_converter(reader.typestore, store, conn.msgtype,
                                                  dst_type, ros1=kind == "ros1")
                definition = definition_text(store, dst_type)
            except UnsupportedTypeError as err:
                entry = skipped.setdefault(conn.topic, {"type": conn.msgtype, "count": 0,
                                                        "reason": str(err)})
                entry["count"] += conn.msgcount
                warnings.warn(f"{src}: skipping topic {conn.topic} ({conn.msgtype}, "
                              f"{conn.msgcount} messages): {err}", stacklevel=2)
                continue
            plans[(conn.id, id(conn.owner))] = (conn.topic, dst_type, convert, definition)
            topics.setdefault(conn.topic, {"type": dst_type, "count": 0,
                                           "source_type": conn.msgtype, "migrated": migrated})
        selected = [c for c in reader.connections if (c.id, id(c.owner)) in plans]
        total = sum(c.msgcount for c in selected)
        messages = reader.messages(connections=selected) if selected else iter(())
        for conn, timestamp, raw in tqdm(messages, total=total, unit="msg", disable=not progress,
                                         desc=f"convert {src.name}"):
            topic, dst_type, convert, definition = plans[(conn.id, id(conn.owner))]
            try:
                data = convert(raw)
            except Exception as err:
                raise ValueError(f"{src}: topic {topic} message at {timestamp} ns cannot be "
                                 f"re-encoded as {dst_type}: {err}") from err
            writer.write_raw(topic, dst_type, timestamp, data, definition=definition)
            topics[topic]["count"] += 1
    start, end = writer.start_ns, writer.end_ns
    return {
        "src": str(src), "dst": str(dst), "kind": kind, "topics": topics, "skipped": skipped,
        "messages": sum(t["count"] for t in topics.values()),
        "start_ns": start, "end_ns": end,
        "duration_s": (end - start) / 1e9 if start is not None and end is not None else 0.0,
        "bytes": dst.stat().st_size, "seconds": time.perf_counter() - started,
    }
