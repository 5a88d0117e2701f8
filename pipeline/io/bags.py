"""Convert ROS 1 bags and ROS 2 bags (folders or .db3 files) to the pipeline's ROS 2 MCAP.

The rest of the pipeline reads one format: ROS 2 MCAP with CDR messages. Recorded logs arrive as
ROS 1 bags (the leg_tracker scans) or ROS 2 bags in sqlite3 storage, so every connection is
re-encoded: deserialised with the bag's own message definitions, then serialised as the ROS 2
Humble type of the same name (ROS 1's ``Header.seq`` dropped; fields a ROS 2 type added, such as
``visualization_msgs/Marker``'s texture fields, zeroed). A type ROS 2 does not know is registered
from the bag's definition; one that cannot be expressed is skipped with a warning and counted in
the report, so a bag with one odd topic still converts. Log times are the bag's record times.

A file rosbags cannot read is bad input (``BagReadError``): the message names the file, the
exception's type and text, and where reading stopped (opening: header and index; else after how
many messages, at which log time). Before rosbags sees a ``.bag``, its first line is checked:
rosbags reads only the ``#ROSBAG V2.0`` format, so an old ``#ROSRECORD V1.2`` bag, or a file of
another format named ``.bag``, gets a message saying what it is and what to do. A bag without a
LaserScan topic still converts (``import`` is a general converter), with a warning; one that
would give no message at all is an ``EmptyImportError`` and leaves no output.
"""

from __future__ import annotations

import struct
import time
import warnings
from contextlib import closing
from pathlib import Path
from typing import Any, Literal

from rosbags.highlevel import AnyReader
from tqdm import tqdm

from pipeline.io.errors import BadLogError, EmptyImportError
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


class BagReadError(BadLogError):
    """A bag that cannot be read; the message names the file and where reading stopped."""


_ROS1_CONVERT = ("convert it in a ROS 1 install: `rosbag fix OLD.bag NEW.bag` reads it and "
                 "writes NEW.bag as V2.0 (if that stops on a missing index, run `rosbag reindex "
                 "OLD.bag` first), then import NEW.bag")
_ROS1_REINDEX = ("in a ROS 1 install, `rosbag reindex FILE.bag` rebuilds the index (keeping the "
                 "messages before a cut), then import it again")
#: First bytes of formats mistaken for ROS 1 bags, and what they are.
_MAGIC = ((b"\x89MCAP", "an MCAP file (ingest or inspect it directly; rename it .mcap)"),
          (b"SQLite format 3\x00", "an SQLite database (a ROS 2 bag? name it .db3)"),
          (b"BZh", "a bzip2-compressed file (decompress it first)"),
          (b"\x1f\x8b", "a gzip-compressed file (decompress it first)"),
          (b"PK\x03\x04", "a zip archive (extract it first)"))


def check_ros1_magic(path: Path) -> None:
    """Raise ``BagReadError`` unless ``path`` starts like a ``#ROSBAG V2.0`` bag."""
    with open(path, "rb") as f:
        start = f.read(64)
    first = start.split(b"\n", 1)[0]
    if first == b"#ROSBAG V2.0":
        return
    if not start:
        raise BagReadError(f"{path}: empty file (0 bytes), not a ROS bag")
    shown = first[:32].decode("latin-1")
    if first.startswith((b"#ROSRECORD", b"#ROSBAG")):
        raise BagReadError(f"{path}: a ROS 1 bag in the {shown!r} format; rosbags reads only "
                           f"'#ROSBAG V2.0' bags: {_ROS1_CONVERT}")
    for magic, what in _MAGIC:
        if start.startswith(magic):
            raise BagReadError(f"{path}: not a ROS 1 bag but {what} (first bytes {start[:8]!r})")
    raise BagReadError(f"{path}: not a ROS 1 bag: the first line is {first[:40]!r}, where a bag "
                       "rosbags reads starts with '#ROSBAG V2.0'")


def _ros1_index_problem(path: Path) -> str | None:
    """Where a V2.0 bag's index should be, if the bag header says something is wrong with it
    (the header is the record after the magic line: uint32 length, then ``name=value`` fields,
    each with a uint32 length; ``index_pos`` is a uint64)."""
    size = path.stat().st_size
    with open(path, "rb") as f:
        f.readline()
        head = f.read(4)
        if len(head) < 4:
            return f"the bag header record is cut off at byte {f.tell()} of {size}"
        (length,) = struct.unpack("<I", head)
        body = f.read(length)
    if len(body) < length:
        return f"the bag header record is cut off ({len(body)} of {length} bytes)"
    fields, at = {}, 0
    while at + 4 <= len(body):
        (n,) = struct.unpack_from("<I", body, at)
        name, _, value = body[at + 4:at + 4 + n].partition(b"=")
        fields[name], at = value, at + 4 + n
    raw = fields.get(b"index_pos", b"")
    if len(raw) != 8:
        return "the bag header has no index_pos field"
    (index_pos,) = struct.unpack("<Q", raw)
    if index_pos == 0:
        return "the bag header says it has no index (index_pos 0: recording not closed)"
    if index_pos >= size:
        return (f"its index should start at byte {index_pos}, but the file ends at byte {size} "
                "(cut off: an interrupted copy or recording)")
    return f"its index starts at byte {index_pos} of {size}"


def _reason(err: BaseException) -> str:
    """The exception's type and text, with its causes (rosbags wraps the original error)."""
    parts, seen, texts = [], set(), set()
    while err is not None and id(err) not in seen:
        seen.add(id(err))
        text = str(err)
        if text not in texts or not text:  # (rosbags re-raises the same text as its own type)
            parts.append(f"{type(err).__name__}: {text}" if text else type(err).__name__)
        texts.add(text)
        err = err.__cause__ or err.__context__
    return " <- ".join(parts)


def bag_kind(path: str | Path) -> str | None:
    """'ros1' for a ``.bag`` file, 'ros2' for a ``.db3`` file or a rosbag2 folder, else None."""
    path = Path(path)
    if path.is_dir():
        return "ros2" if (path / "metadata.yaml").is_file() else None
    return {".bag": "ros1", ".db3": "ros2"}.get(path.suffix.lower())


def convert_bag(src: str | Path, dst: str | Path, *, compression: str = "zstd",
                progress: bool = True, on_empty: Literal["raise", "report"] = "raise"
                ) -> dict[str, Any]:
    """Convert a ROS 1 ``.bag``, a ROS 2 ``.db3`` or a rosbag2 folder to a ROS 2 MCAP at ``dst``.

    Returns a report: ``src``, ``dst``, ``kind``, ``topics`` {topic: {type, count, source_type,
    migrated}}, ``skipped`` {topic: {type, count, reason}}, ``messages``, ``start_ns``,
    ``end_ns``, ``duration_s`` (log time span written), ``problem``, ``bytes`` and ``seconds``.
    ``on_empty="report"`` (``inspect``): a bag with nothing to write is reported, not raised.
    """
    src, dst = Path(src), Path(dst)
    kind = bag_kind(src)
    if kind is None:
        raise ValueError(f"{src}: not a ROS bag (expected a .bag or .db3 file, or a rosbag2 "
                         "folder with metadata.yaml)")
    if kind == "ros1":
        check_ros1_magic(src)
    started = time.perf_counter()
    topics: dict[str, dict[str, Any]] = {}
    skipped: dict[str, dict[str, Any]] = {}
    try:
        reader = AnyReader([src], default_typestore=ros2_typestore())
        reader.open()
    except Exception as err:  # rosbags raises its own error types per bag version
        where = "reading its header, connections and index"
        if kind == "ros1":
            where = _ros1_index_problem(src) or where
        hint = f"; {_ROS1_REINDEX}" if kind == "ros1" and "index" in str(err).lower() else ""
        raise BagReadError(f"{src}: cannot read {kind} bag: {_reason(err)} (stopped while opening "
                           f"it: {where}){hint}") from err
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
        n_read, last = 0, None
        try:
            for conn, timestamp, raw in tqdm(messages, total=total, unit="msg",
                                             disable=not progress, desc=f"convert {src.name}"):
                n_read, last = n_read + 1, (conn.topic, timestamp)
                topic, dst_type, convert, definition = plans[(conn.id, id(conn.owner))]
                try:
                    data = convert(raw)
                except Exception as err:
                    raise BagReadError(f"{src}: topic {topic} message at {timestamp} ns cannot "
                                       f"be re-encoded as {dst_type}: {_reason(err)}") from err
                writer.write_raw(topic, dst_type, timestamp, data, definition=definition)
                topics[topic]["count"] += 1
        except BagReadError:
            raise
        except Exception as err:  # a damaged chunk or record part-way through the bag
            where = (f"after message {n_read} of {total} (topic {last[0]}, log time {last[1]} "
                     "ns)" if last else f"before its first message ({total} indexed)")
            raise BagReadError(f"{src}: cannot read {kind} bag: {_reason(err)} (stopped "
                               f"{where})") from err
        problem = _problem(src, topics, skipped)
        if problem and on_empty == "raise":
            raise EmptyImportError(problem)  # (inside the writer: no output file is left)
    if not problem and not any(t["type"] == "sensor_msgs/msg/LaserScan" for t in topics.values()):
        converted = ", ".join(f"{t} ({i['type']})" for t, i in topics.items())
        warnings.warn(f"{src}: no sensor_msgs/msg/LaserScan topic: converted {converted}, which "
                      "`ingest` cannot make a scan table of", stacklevel=2)
    start, end = writer.start_ns, writer.end_ns
    return {
        "src": str(src), "dst": str(dst), "kind": kind, "topics": topics, "skipped": skipped,
        "messages": sum(t["count"] for t in topics.values()), "problem": problem,
        "start_ns": start, "end_ns": end,
        "duration_s": (end - start) / 1e9 if start is not None and end is not None else 0.0,
        "bytes": dst.stat().st_size, "seconds": time.perf_counter() - started,
    }


def _problem(src: Path, topics: dict[str, dict[str, Any]], skipped: dict[str, dict[str, Any]]
             ) -> str | None:
    if any(t["count"] for t in topics.values()):
        return None
    lost = "; ".join(f"{t} ({i['type']}, {i['count']} messages): {i['reason']}"
                     for t, i in skipped.items())
    empty = ", ".join(f"{t} ({i['type']})" for t, i in topics.items())
    return (f"{src}: nothing to import: no message written"
            + (f"; skipped topics: {lost}" if lost else "")
            + (f"; topics without messages: {empty}" if empty else "")
            + ("" if lost or empty else "; the bag has no topics"))
