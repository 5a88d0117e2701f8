"""Ingest ROS 2 laser-scan logs (MCAP) into one Parquet table of scans paired with commands.

A log can be far larger than memory, so ``ingest_scans`` streams it: messages come in log-time
order from ``mcap_stream`` (index or linear scan), each scan is decoded straight from its CDR
bytes (``laserscan_cdr``), paired with the latest command/odometry (``mcap_pairing``), and
written row group by row group; at most one row group and the latest command and odometry are
held. The table goes through ``atomic_path``, so a failed ingest leaves no file (and keeps a
previous one). Invalid readings are counted per scan as REP 117 defines them (+inf no return,
-inf too close, NaN invalid, finite but outside [range_min, range_max]) and left in the ranges.

Scans are skipped, with a warning naming file, topic and sequence, and listed in the report,
when they do not decode, when their ranges do not fit their angles, and when their beam count
differs from the log's first scan (the table has one fixed beam count; one odd scan should not
cost the whole log).
"""

from __future__ import annotations

import logging
import math
import tempfile
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from mcap.records import Channel, Schema
from tqdm import tqdm

from pipeline.io.artifacts import atomic_path
from pipeline.io.laserscan_cdr import LaserScan, decode_laserscan, laserscan_geometry_problem
from pipeline.io.mcap_pairing import (
    CommandPairer,
    command_from_ros,
    decode_odometry,
    decode_twist,
    decode_twist_stamped,
    odometry_from_ros,
)
from pipeline.io.mcap_stream import McapLog, McapLogError, open_mcap

__all__ = ["McapLogError", "ingest_scans", "inspect_mcap", "open_mcap", "read_scan_table"]

log = logging.getLogger(__name__)

#: The schemas that make a topic the scan, command or odometry topic.
ROLE_SCHEMAS: dict[str, tuple[str, ...]] = {
    "scan": ("sensor_msgs/msg/LaserScan",),
    "cmd": ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped"),
    "odom": ("nav_msgs/msg/Odometry",),
}
MAX_LISTED_SKIPS = 50
_F32, _F64, _I32, _I64 = pa.float32(), pa.float64(), pa.int32(), pa.int64()
_SCALARS = [("log_time_ns", _I64), ("stamp_ns", _I64), ("sequence", _I64),
            ("frame_id", pa.string()), ("angle_min", _F32), ("angle_max", _F32),
            ("angle_increment", _F32), ("range_min", _F32), ("range_max", _F32), ("v", _F64),
            ("omega", _F64), ("cmd_source", pa.string()), ("x", _F64), ("y", _F64),
            ("theta", _F64)]
_COUNTS = ["n_pos_inf", "n_neg_inf", "n_nan", "n_out_of_range"]
_ORDER = ["log_time_ns", "stamp_ns", "t", "sequence", "frame_id", "angle_min", "angle_max",
          "angle_increment", "range_min", "range_max", "ranges", *_COUNTS, "v", "omega",
          "cmd_source", "x", "y", "theta"]


def scan_table_schema(n_beams: int) -> pa.Schema:
    types = dict(_SCALARS) | {"t": _F64, "ranges": pa.list_(_F32, n_beams)}
    types |= dict.fromkeys(_COUNTS, _I32)
    return pa.schema([(name, types[name]) for name in _ORDER])


class _Topics:
    """Which topic is the scan / command / odometry topic: named, or found by schema."""

    def __init__(self, mlog: McapLog, requested: dict[str, str | None]):
        self.mlog, self.requested = mlog, requested
        self.topic: dict[str, str] = {}  # role -> topic
        self.role_of: dict[int, str] = {}  # channel id -> role

    def select(self, channel: Channel, schema: Schema | None) -> bool:
        schema_name = schema.name if schema is not None else ""
        for role, names in ROLE_SCHEMAS.items():
            wanted = self.requested[role]
            if wanted and channel.topic != wanted:
                continue
            if not wanted and (schema_name not in names
                               or channel.topic in self.requested.values()):
                continue  # (a topic named for another role is that role's, whatever it is)
            if schema_name not in names:
                raise McapLogError(f"{self.mlog.path}: topic {channel.topic} has schema "
                                   f"{schema_name or '(none)'}; {role}_topic needs "
                                   f"{' or '.join(names)}")
            if self.topic.get(role, channel.topic) != channel.topic:
                raise McapLogError(f"{self.mlog.path}: several {' / '.join(names)} topics "
                                   f"({self.topic[role]}, {channel.topic}); choose one with "
                                   f"{role}_topic=")
            if channel.message_encoding != "cdr":
                raise McapLogError(f"{self.mlog.path}: topic {channel.topic} is encoded as "
                                   f"{channel.message_encoding!r}; only ROS 2 'cdr' is read")
            self.topic[role] = channel.topic
            self.role_of[channel.id] = role
            return True
        return False

    def available(self) -> str:
        topics = {c.topic: _schema_name(self.mlog, c) for c in self.mlog.channels.values()}
        return ", ".join(f"{t} ({s})" for t, s in sorted(topics.items())) or "none"

    def check(self, require_scan: bool) -> None:
        """Named topics must exist, and (unless inspecting) a scan topic."""
        cut = self.mlog.truncated
        lost = f" (the file is cut off at byte {cut['at_byte']})" if cut else ""
        for role, wanted in self.requested.items():
            if wanted and role not in self.topic:
                raise McapLogError(f"{self.mlog.path}: no topic {wanted!r} ({role}_topic) in the "
                                   f"log{lost}; topics: {self.available()}")
        if require_scan and "scan" not in self.topic:
            raise McapLogError(f"{self.mlog.path}: no {ROLE_SCHEMAS['scan'][0]} topic{lost}; "
                               f"topics: {self.available()}")


def _schema_name(mlog: McapLog, channel: Channel) -> str:
    schema = mlog.schemas.get(channel.schema_id)
    return schema.name if schema is not None else "(no schema)"


def _scan_from_ros(msg: Any) -> LaserScan:
    stamp = msg.header.stamp
    return LaserScan(stamp.sec, stamp.nanosec, msg.header.frame_id, msg.angle_min, msg.angle_max,
                     msg.angle_increment, msg.time_increment, msg.scan_time, msg.range_min,
                     msg.range_max, np.asarray(msg.ranges, dtype=np.float32),
                     np.asarray(msg.intensities, dtype=np.float32))


def _make_decoder(role: str, schema: Schema, mode: str, factory: Any) -> Callable[[bytes], Any]:
    """bytes -> LaserScan (scan), (v, omega) (cmd) or Odometry (odom)."""
    if mode == "fast":
        if role == "scan":
            return decode_laserscan
        if role == "odom":
            return decode_odometry
        return decode_twist_stamped if schema.name.endswith("TwistStamped") else decode_twist
    generic = factory.decoder_for("cdr", schema)
    if generic is None:
        raise McapLogError(f"mcap_ros2 cannot decode schema {schema.name} ({schema.encoding})")
    convert = {"scan": _scan_from_ros, "cmd": command_from_ros, "odom": odometry_from_ros}[role]
    return lambda data: convert(generic(data))


class _ScanTable:
    """Buffers one row group of scans and writes it to a ``ParquetWriter``."""

    def __init__(self, path: Path, row_group_size: int):
        self.path, self.row_group_size = path, row_group_size
        self.writer: pq.ParquetWriter | None = None
        self.n_beams: int | None = None
        self.first: LaserScan | None = None
        self.t0: int | None = None
        self.last_time: int | None = None
        self.n_rows = self.n_row_groups = 0
        self.totals = dict.fromkeys(_COUNTS, 0)
        self.sources: Counter[str] = Counter()
        self._rows: list[tuple] = []
        self._ranges = np.empty((0, 0), np.float32)

    def add(self, log_time: int, sequence: int, scan: LaserScan, paired: tuple) -> None:
        if self.first is None:
            self.first, self.t0, self.n_beams = scan, log_time, len(scan.ranges)
            # Dictionary-encoding the ranges would cost more than the rest of the ingest, and
            # their min/max statistics are of no use; snappy shrinks real scans ~4x (runs of inf).
            schema = scan_table_schema(self.n_beams)
            self.writer = pq.ParquetWriter(self.path, schema,
                                           use_dictionary=["frame_id", "cmd_source"],
                                           write_statistics=[n for n in schema.names
                                                             if n != "ranges"])
        if not self._rows:
            self._ranges = np.empty((self.row_group_size, self.n_beams), np.float32)
        self._ranges[len(self._rows)] = scan.ranges
        self._rows.append((log_time, scan.stamp_ns, sequence, scan.frame_id, scan.angle_min,
                           scan.angle_max, scan.angle_increment, scan.range_min, scan.range_max,
                           *paired))
        self.last_time = log_time
        if len(self._rows) == self.row_group_size:
            self.flush()

    def flush(self) -> None:
        if not self._rows:
            return
        k = len(self._rows)
        values = dict(zip((name for name, _ in _SCALARS), zip(*self._rows, strict=True),
                          strict=True))
        columns = {name: pa.array(values[name], type_) for name, type_ in _SCALARS}
        self.sources.update(values["cmd_source"])
        ranges = self._ranges[:k]
        r_min = columns["range_min"].to_numpy()[:, None]
        r_max = columns["range_max"].to_numpy()[:, None]
        counts = {"n_pos_inf": np.isposinf(ranges), "n_neg_inf": np.isneginf(ranges),
                  "n_nan": np.isnan(ranges),
                  "n_out_of_range": np.isfinite(ranges) & ((ranges < r_min) | (ranges > r_max))}
        for name, mask in counts.items():
            per_scan = mask.sum(axis=1, dtype=np.int32)
            self.totals[name] += int(per_scan.sum())
            columns[name] = pa.array(per_scan)
        columns["t"] = pa.array((columns["log_time_ns"].to_numpy() - self.t0) / 1e9)
        columns["ranges"] = pa.FixedSizeListArray.from_arrays(pa.array(ranges.ravel()),
                                                              self.n_beams)
        table = pa.table([columns[name] for name in _ORDER], schema=self.writer.schema)
        self.writer.write_table(table, row_group_size=k)
        self.n_rows += k
        self.n_row_groups += 1
        self._rows = []

    def finish(self) -> None:
        self.flush()
        if self.writer is None:  # no scan: an empty table (beam count unknown: 0)
            pq.write_table(scan_table_schema(0).empty_table(), self.path)
        else:
            self.writer.close()

    def abort(self) -> None:
        if self.writer is not None:
            self.writer.close()


def ingest_scans(path: str | Path, out_parquet: str | Path, *, scan_topic: str | None = None,
                 cmd_topic: str | None = None, odom_topic: str | None = None,
                 pair_tolerance_s: float = 0.25, decoder: str = "fast", progress: bool = True,
                 row_group_size: int = 4096) -> dict[str, Any]:
    """Write the scans of an MCAP log, paired with commands and poses, to ``out_parquet``.

    Topics are found by schema (LaserScan; Twist or TwistStamped; Odometry) unless named.
    ``decoder="generic"`` decodes with ``mcap_ros2`` instead (the reference: same table, ~10x
    slower). Returns the report (see ``_report``); a truncated log is ingested up to the cut and
    ``report["truncated"]`` says where. Raises ``McapLogError`` for unreadable logs, missing or
    ambiguous topics; then nothing is written.
    """
    return _ingest(Path(path), Path(out_parquet), {"scan": scan_topic, "cmd": cmd_topic,
                   "odom": odom_topic}, pair_tolerance_s, decoder, progress, row_group_size)


def _ingest(path: Path, out: Path, requested: dict[str, str | None], tolerance_s: float,
            decoder: str, progress: bool, row_group_size: int, inspect: bool = False) -> dict:
    if decoder not in ("fast", "generic"):
        raise ValueError(f"decoder must be 'fast' or 'generic', got {decoder!r}")
    if row_group_size < 1:
        raise ValueError(f"row_group_size must be >= 1, got {row_group_size}")
    pairer = CommandPairer(tolerance_s)
    from mcap_ros2.decoder import DecoderFactory

    factory = DecoderFactory()
    with open_mcap(path) as mlog:
        topics = _Topics(mlog, requested)
        if mlog.summary is not None and mlog.channels:  # the summary lists every channel
            for channel in mlog.channels.values():
                topics.select(channel, mlog.schemas.get(channel.schema_id))
            topics.check(require_scan=not inspect)
        select = (lambda c, s: topics.select(c, s) or True) if inspect else topics.select
        skipped: list[dict] = []
        with (atomic_path(out, suffix=".parquet") as tmp,
              tqdm(total=mlog.size, unit="B", unit_scale=True, desc=path.name, leave=False,
                   disable=None if progress else True) as bar):
            table = _ScanTable(tmp, row_group_size)
            try:
                _consume(mlog, topics, select, pairer, table, skipped, bar,
                         lambda role, schema: _make_decoder(role, schema, decoder, factory))
                topics.check(require_scan=not inspect)
                table.finish()
            except BaseException:
                table.abort()
                raise
            bar.update(max(mlog.size - bar.n, 0))
        if mlog.n_out_of_order:
            log.warning("%s: %d messages came out of log-time order: the linear scan (no usable "
                        "index: %s) cannot reorder a chunk starting before one already read",
                        path, mlog.n_out_of_order, mlog.index_problem)
        if len(skipped) > MAX_LISTED_SKIPS:
            log.warning("%s: skipped %d scans in all (first %d listed in the report)", path,
                        len(skipped), MAX_LISTED_SKIPS)
        return _report(mlog, topics, table, skipped, out, decoder, tolerance_s)


def _consume(mlog: McapLog, topics: _Topics, select, pairer: CommandPairer, table: _ScanTable,
             skipped: list[dict], bar: tqdm, make_decoder) -> None:
    decoders: dict[int, tuple[str, Callable[[bytes], Any]]] = {}
    add, pair, geometry_problem = table.add, pairer.pair, laserscan_geometry_problem
    for i, (channel, schema, message) in enumerate(mlog.iter_messages(select)):
        if not i & 1023 and mlog.position > bar.n:
            bar.update(mlog.position - bar.n)
        role, decode = decoders.get(channel.id) or (None, None)
        if role is None:
            role = topics.role_of.get(channel.id)
            if role is None:
                continue  # an ignored topic (inspect counts its messages)
            role, decode = decoders[channel.id] = role, make_decoder(role, schema)
        try:
            value = decode(message.data)
        except Exception as err:  # a malformed message: the log's other messages still count
            value, problem = None, f"undecodable: {type(err).__name__}: {err}"
        if role == "scan":
            if value is not None:
                problem = geometry_problem(value)
                if problem is None and table.n_beams not in (None, len(value.ranges)):
                    problem = f"{len(value.ranges)} beams; the log's first scan has {table.n_beams}"
            if problem is None:
                add(message.log_time, message.sequence, value, pair(message.log_time))
                continue
            if len(skipped) < MAX_LISTED_SKIPS:
                log.warning("%s: topic %s: skipped scan sequence %d (log time %d ns): %s",
                            mlog.path, channel.topic, message.sequence, message.log_time, problem)
            skipped.append({"sequence": message.sequence, "log_time_ns": message.log_time,
                            "reason": problem})
        elif value is None:
            log.warning("%s: topic %s: ignored message sequence %d (log time %d ns): %s",
                        mlog.path, channel.topic, message.sequence, message.log_time, problem)
        elif role == "cmd":
            pairer.add_command(message.log_time, *value)
        else:
            pairer.add_odometry(message.log_time, value)


def _topic_report(mlog: McapLog) -> dict[str, dict]:
    stats = mlog.summary.statistics if mlog.summary is not None else None
    complete = stats is not None and mlog.truncated is None
    out: dict[str, dict] = {}
    for cid, channel in sorted(mlog.channels.items()):
        entry = out.setdefault(channel.topic, {"schema": _schema_name(mlog, channel), "count": 0,
                                               "first_log_time_ns": None,
                                               "last_log_time_ns": None})
        if complete:
            count = stats.channel_message_counts.get(cid, 0)
        else:
            count = mlog.counts.get(cid, 0) if cid in mlog.read_channels else None
        if count is None or entry["count"] is None:  # not read (ignored, index used)
            entry["count"] = None
        else:
            entry["count"] += count
        for key, times, pick in (("first_log_time_ns", mlog.first_time, min),
                                 ("last_log_time_ns", mlog.last_time, max)):
            if cid in times:
                entry[key] = times[cid] if entry[key] is None else pick(entry[key], times[cid])
    for entry in out.values():
        entry.update(_span(entry["first_log_time_ns"], entry["last_log_time_ns"], entry["count"]))
    return out


def _span(first: int | None, last: int | None, count: int | None) -> dict[str, float | None]:
    if first is None or last is None or not count:
        return {"duration_s": None, "rate_hz": None}
    duration = (last - first) / 1e9
    return {"duration_s": duration, "rate_hz": (count - 1) / duration if duration > 0 else None}


def _report(mlog: McapLog, topics: _Topics, table: _ScanTable, skipped: list[dict], out: Path,
            decoder: str, tolerance_s: float) -> dict[str, Any]:
    first = table.first
    used = set(topics.topic.values())
    topic_report = _topic_report(mlog)
    n_readings = table.n_rows * (table.n_beams or 0)
    return {
        "file": str(mlog.path), "bytes": mlog.size, "output": str(out), "decoder": decoder,
        "profile": mlog.header.profile if mlog.header else None,
        "library": mlog.header.library if mlog.header else None,
        "read_mode": "index" if mlog.indexed else "linear", "index_problem": mlog.index_problem,
        "topics": topic_report, "ignored_topics": sorted(set(topic_report) - used),
        "scan_topic": topics.topic.get("scan"), "cmd_topic": topics.topic.get("cmd"),
        "odom_topic": topics.topic.get("odom"),
        "n_scans": table.n_rows, "n_beams": table.n_beams, "row_groups": table.n_row_groups,
        **{key: (float(getattr(first, key)) if first else None) for key in
           ("angle_min", "angle_max", "angle_increment", "range_min", "range_max")},
        "first_log_time_ns": table.t0, "last_log_time_ns": table.last_time,
        **_span(table.t0, table.last_time, table.n_rows),
        "n_readings": n_readings, **table.totals,
        "pair_tolerance_s": tolerance_s, "n_paired_cmd_vel": table.sources["cmd_vel"],
        "n_paired_odom": table.sources["odom"], "n_unpaired": table.sources["none"],
        "n_skipped_scans": len(skipped), "skipped_scans": skipped[:MAX_LISTED_SKIPS],
        "n_out_of_order": mlog.n_out_of_order, "truncated": mlog.truncated,
    }


def read_scan_table(path: str | Path) -> tuple[pd.DataFrame, np.ndarray]:
    """A table written by ``ingest_scans``: the scalar columns, and the ranges (n, n_beams)."""
    table = pq.read_table(path)
    if "ranges" not in table.column_names or not pa.types.is_fixed_size_list(
            table.schema.field("ranges").type):
        raise ValueError(f"{path}: not a scan table (no fixed-size list column 'ranges')")
    column = table.column("ranges")
    n_beams = column.type.list_size
    flat = column.combine_chunks().flatten() if table.num_rows else pa.array([], _F32)
    ranges = flat.to_numpy(zero_copy_only=False).astype(np.float32, copy=False)
    return table.drop_columns(["ranges"]).to_pandas(), ranges.reshape(table.num_rows, n_beams)


def inspect_mcap(path: str | Path, *, scan_topic: str | None = None,
                 cmd_topic: str | None = None, odom_topic: str | None = None,
                 pair_tolerance_s: float = 0.25) -> dict[str, Any]:
    """What to check first in a log: channels (schema, count, span, rate), scan geometry,
    invalid readings, pairing coverage, damage. Runs the ingest (into a temporary file) over
    every topic, so the counts are those the ingest would see."""
    with tempfile.TemporaryDirectory(prefix="inspect_mcap.") as tmp:
        r = _ingest(Path(path), Path(tmp) / "scans.parquet", {"scan": scan_topic,
                    "cmd": cmd_topic, "odom": odom_topic}, pair_tolerance_s, "fast", False,
                    4096, inspect=True)

    def frac(key: str) -> float:
        return r[key] / r["n_readings"] if r["n_readings"] else math.nan

    return {
        **{k: r[k] for k in ("file", "bytes", "profile", "library", "read_mode",
                             "index_problem", "truncated", "ignored_topics")},
        "channels": r["topics"],
        "scan": {k: r[k] for k in ("scan_topic", "n_scans", "n_beams", "angle_min", "angle_max",
                                   "angle_increment", "range_min", "range_max",
                                   "first_log_time_ns", "last_log_time_ns", "duration_s",
                                   "rate_hz", "n_skipped_scans", "skipped_scans")},
        "invalid_readings": {"n_readings": r["n_readings"],
                             **{k: r[k] for k in _COUNTS}, **{f"frac_{k[2:]}": frac(k)
                                                              for k in _COUNTS}},
        "pairing": {k: r[k] for k in ("cmd_topic", "odom_topic", "pair_tolerance_s",
                                      "n_paired_cmd_vel", "n_paired_odom", "n_unpaired")},
    }
