"""Ingest ROS 2 laser-scan logs (MCAP) into one Parquet table of scans paired with commands.

A log can be far larger than memory, so ``ingest_scans`` streams it: messages come in log-time
order from ``mcap_stream`` (index or linear scan), each scan is decoded straight from its CDR
bytes (``laserscan_cdr``), paired with the latest command/odometry (``mcap_pairing``), and
written row group by row group; at most one row group, the chunks being merged and the latest
command and odometry are held. The table goes through ``atomic_path``, so a failed ingest
leaves no file (and keeps a previous one).

The fast decoder handles a chunk's messages at once where it can (the normal case: every scan
of the chunk has one layout and fits its angles, every command decodes): the scans are
decoded column-wise with numpy, the pairing is looked up for all of them together, and whole
arrays go into the row-group buffers, with no Python object per message. Any other chunk goes
message by message, which gives the same table (and the same warnings and report), as does
``decoder="generic"`` (``mcap_ros2``: the reference) for every chunk.

Invalid readings are counted per scan as REP 117 defines them (+inf no return, -inf too
close, NaN invalid, finite but outside [range_min, range_max]) and left in the ranges.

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
from pipeline.io.laserscan_cdr import (
    LaserScan,
    LaserScanBatch,
    decode_laserscan,
    decode_laserscans,
    laserscan_geometry_ok,
    laserscan_geometry_problem,
)
from pipeline.io.mcap_pairing import (
    SOURCES,
    CommandPairer,
    command_from_ros,
    decode_odometry,
    decode_twist,
    decode_twist_stamped,
    decode_twists,
    odometry_from_ros,
)
from pipeline.io.mcap_stream import (
    McapLog,
    McapLogError,
    MessageBatch,
    channel_ids,
    open_mcap,
)
from pipeline.io.mcap_tf import TF_STATIC_TOPIC, read_static_transforms

__all__ = ["McapLogError", "ingest_scans", "inspect_mcap", "open_mcap", "read_scan_intensities",
           "read_scan_table"]

log = logging.getLogger(__name__)

#: The schemas that make a topic the scan, command or odometry topic.
ROLE_SCHEMAS: dict[str, tuple[str, ...]] = {
    "scan": ("sensor_msgs/msg/LaserScan",),
    "cmd": ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped"),
    "odom": ("nav_msgs/msg/Odometry",),
}
MAX_LISTED_SKIPS = 50
PREFERRED_SCAN = "/scan"
_F32, _F64, _I32, _I64 = pa.float32(), pa.float64(), pa.int32(), pa.int64()
_SCALARS = [("log_time_ns", _I64), ("stamp_ns", _I64), ("sequence", _I64),
            ("frame_id", pa.string()), ("angle_min", _F32), ("angle_max", _F32),
            ("angle_increment", _F32), ("range_min", _F32), ("range_max", _F32), ("v", _F64),
            ("omega", _F64), ("cmd_source", pa.string()), ("x", _F64), ("y", _F64),
            ("theta", _F64), ("laser_x", _F64), ("laser_y", _F64), ("laser_yaw", _F64)]
_COUNTS = ["n_pos_inf", "n_neg_inf", "n_nan", "n_out_of_range"]
_ORDER = ["log_time_ns", "stamp_ns", "t", "sequence", "frame_id", "angle_min", "angle_max",
          "angle_increment", "range_min", "range_max", "ranges", *_COUNTS, "v", "omega",
          "cmd_source", "x", "y", "theta", "laser_x", "laser_y", "laser_yaw"]
#: The scanner's pose in the robot frame (from ``/tf_static``; NaN where the log has none).
LASER_POSE = ("laser_x", "laser_y", "laser_yaw")


def scan_table_schema(n_beams: int, intensities: bool = False) -> pa.Schema:
    """The scan table's columns; ``intensities`` appends one (after all the others, so the
    tables of logs without intensities keep exactly their columns)."""
    types = dict(_SCALARS) | {"t": _F64, "ranges": pa.list_(_F32, n_beams),
                              "intensities": pa.list_(_F32, n_beams)}
    types |= dict.fromkeys(_COUNTS, _I32)
    names = [*_ORDER, "intensities"] if intensities else _ORDER
    return pa.schema([(name, types[name]) for name in names])


class _Topics:
    """Which topic is the scan / command / odometry topic: named, or found by schema."""

    def __init__(self, mlog: McapLog, requested: dict[str, str | None]):
        self.mlog, self.requested = mlog, requested
        self.topic: dict[str, str] = {}  # role -> topic
        self.role_of: dict[int, str] = {}  # channel id -> role
        self.upfront = False  # selecting from the summary, before any message is read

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
                if wanted or not self._prefer(role, channel):
                    raise McapLogError(f"{self.mlog.path}: several {' / '.join(names)} topics "
                                       f"({self.topic[role]}, {channel.topic}); choose one "
                                       f"with {role}_topic=")
                if role in self.topic:
                    return False  # (the other is kept)
            if channel.message_encoding != "cdr":
                raise McapLogError(f"{self.mlog.path}: topic {channel.topic} is encoded as "
                                   f"{channel.message_encoding!r}; only ROS 2 'cdr' is read")
            self.topic[role] = channel.topic
            self.role_of[channel.id] = role
            return True
        return False

    def _prefer(self, role: str, channel: Channel) -> bool:
        """Of several scan topics, ``/scan`` (the conventional name; CARMEN's front laser):
        True if it settles the choice. It can replace another only before messages are read."""
        have = self.topic[role]
        if role != "scan" or PREFERRED_SCAN not in (have, channel.topic):
            return False
        if channel.topic == PREFERRED_SCAN:
            if not self.upfront:
                return False
            self.role_of = {c: r for c, r in self.role_of.items()
                            if not (r == role and self.mlog.channels[c].topic == have)}
            del self.topic[role]  # (the caller selects this channel)
        log.info("%s: several LaserScan topics; using %s (ignoring %s; choose another with "
                 "scan_topic=)", self.mlog.path, PREFERRED_SCAN,
                 channel.topic if channel.topic != PREFERRED_SCAN else have)
        return True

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
    """Buffers one row group of scans, column by column, and writes it to a ``ParquetWriter``.

    Scans come one at a time (``add``) or as a decoded chunk (``add_batch``) into numpy
    columns allocated once (frame_id and cmd_source as codes); a full row group becomes Arrow
    arrays without per-row Python objects (the ranges zero-copy from the (rows, beams) buffer).
    The REP 117 counts are computed over all the rows added since the last count, each time a
    chunk's scans are added (while they are in the CPU cache) and before writing.
    """

    def __init__(self, path: Path, row_group_size: int,
                 laser_poses: dict[str, dict[str, Any]] | None = None):
        self.path, self.row_group_size = path, row_group_size
        self.laser_poses = laser_poses or {}
        self.writer: pq.ParquetWriter | None = None
        self.n_beams: int | None = None
        # The table has an intensities column when the log's first scan carries one
        # intensity per beam; later scans without them get NaN there.
        self.intensities = False
        self.n_no_intensities = 0  # scans with no (or the wrong number of) intensities
        self.first: LaserScan | None = None
        self.t0: int | None = None
        self.last_time: int | None = None
        self.n_rows = self.n_row_groups = 0
        self.totals = dict.fromkeys(_COUNTS, 0)
        self.sources: Counter[str] = Counter()
        self.frame_ids: dict[str, int] = {}  # frame_id -> code in the frame_id column
        self._k = 0  # rows buffered
        self._counted = 0  # rows whose REP 117 counts are in the buffers
        self._columns: dict[str, np.ndarray] = {}

    def _start(self, log_time: int, scan: LaserScan) -> None:
        self.first, self.t0, self.n_beams = scan, log_time, len(scan.ranges)
        self.intensities = len(scan.intensities) == self.n_beams
        # Dictionary-encoding the ranges would cost more than the rest of the ingest, and
        # their min/max statistics are of no use. Writing them is half the ingest; snappy
        # shrinks real scans ~4x (runs of inf) and is as fast as lz4, zstd 1 or zstd 1 with
        # BYTE_STREAM_SPLIT (measured end to end; zstd is ~20% smaller on the leg_tracker log,
        # not faster); no compression saves ~2 us a scan but makes real tables ~4x larger.
        schema = scan_table_schema(self.n_beams, self.intensities)
        self.writer = pq.ParquetWriter(self.path, schema,
                                       use_dictionary=["frame_id", "cmd_source"],
                                       write_statistics=[n for n in schema.names
                                                         if n not in ("ranges", "intensities")])

    def _buffers(self) -> dict[str, np.ndarray]:
        if not self._columns:
            size = self.row_group_size
            self._columns = {name: np.empty(size, dtype) for name, dtype in _BUFFERS.items()}
            self._columns["ranges"] = np.empty((size, self.n_beams), np.float32)
            if self.intensities:
                self._columns["intensities"] = np.empty((size, self.n_beams), np.float32)
            self._columns |= {name: np.empty(size, np.int32) for name in _COUNTS}
        return self._columns

    def _frame_code(self, frame_id: str) -> int:
        code = self.frame_ids.get(frame_id)
        if code is None:
            code = self.frame_ids[frame_id] = len(self.frame_ids)
        return code

    def add(self, log_time: int, sequence: int, scan: LaserScan, paired: tuple) -> None:
        if self.first is None:
            self._start(log_time, scan)
        c, k = self._buffers(), self._k
        c["ranges"][k] = scan.ranges
        if self.intensities:
            if len(scan.intensities) == self.n_beams:
                c["intensities"][k] = scan.intensities
            else:
                c["intensities"][k] = np.nan
                self.n_no_intensities += 1
        for name, value in zip(_ROW_FIELDS, (
                log_time, scan.stamp_ns, sequence, self._frame_code(scan.frame_id),
                scan.angle_min, scan.angle_max, scan.angle_increment, scan.range_min,
                scan.range_max, paired[0], paired[1], SOURCES.index(paired[2]), *paired[3:]),
                strict=True):
            c[name][k] = value
        self.last_time = log_time
        self._k = k + 1
        if self._k == self.row_group_size:
            self.flush()

    def add_batch(self, log_time: np.ndarray, sequence: np.ndarray, scans: LaserScanBatch,
                  paired: dict[str, np.ndarray]) -> None:
        """Scans in order: arrays of their log times (int64) and sequences, the decoded
        scans, and their pairing (``CommandPairer.pair_many``)."""
        if self.first is None:
            self._start(int(log_time[0]), scans.scan(0))
        values = {"log_time_ns": log_time, "stamp_ns": scans.stamp_ns, "sequence": sequence,
                  "frame_id": self._frame_code(scans.frame_id), "ranges": scans.ranges,
                  "cmd_source": paired["source"],
                  **{name: getattr(scans, name) for name in _SCAN_FIELDS},
                  **{name: paired[name] for name in ("v", "omega", "x", "y", "theta")}}
        done, n = 0, len(log_time)
        while done < n:
            c, k = self._buffers(), self._k
            m = min(n - done, self.row_group_size - k)
            for name, value in values.items():
                c[name][k:k + m] = value if np.ndim(value) == 0 else value[done:done + m]
            if self.intensities:
                if scans.intensities is None:
                    c["intensities"][k:k + m] = np.nan
                    self.n_no_intensities += m
                else:
                    c["intensities"][k:k + m] = scans.intensities[done:done + m]
            self._k, done = k + m, done + m
            self._count()  # (while the new ranges are in the cache)
            if self._k == self.row_group_size:
                self.flush()
        self.last_time = int(log_time[-1])

    def flush(self) -> None:
        k = self._k
        if not k:
            return
        self._count()
        c = {name: column[:k] for name, column in self._buffers().items()}
        columns = {name: pa.array(c[name]) for name in _NUMERIC}
        columns["log_time_ns"] = pa.array(c["log_time_ns"]).cast(_I64)  # (raises if >= 2**63)
        columns["frame_id"] = pa.array(list(self.frame_ids), pa.string()).take(c["frame_id"])
        columns["cmd_source"] = pa.array(SOURCES, pa.string()).take(c["cmd_source"])
        # The pose per frame code (constant per frame: a static transform), NaN if unknown.
        nan = {"x": math.nan, "y": math.nan, "yaw": math.nan}
        poses = [self.laser_poses.get(f, nan) for f in self.frame_ids]
        for name in LASER_POSE:
            key = name.removeprefix("laser_")
            columns[name] = pa.array(np.array([p[key] for p in poses], np.float64)[c["frame_id"]])
        sources = np.bincount(c["cmd_source"], minlength=len(SOURCES))
        self.sources.update({s: int(count) for s, count in zip(SOURCES, sources, strict=True)
                             if count})
        for name in _COUNTS:
            self.totals[name] += int(c[name].sum())
            columns[name] = pa.array(c[name])
        columns["t"] = pa.array((columns["log_time_ns"].to_numpy() - self.t0) / 1e9)
        columns["ranges"] = pa.FixedSizeListArray.from_arrays(pa.array(c["ranges"].ravel()),
                                                              self.n_beams)
        if self.intensities:
            columns["intensities"] = pa.FixedSizeListArray.from_arrays(
                pa.array(c["intensities"].ravel()), self.n_beams)
        table = pa.table([columns[name] for name in self.writer.schema.names],
                         schema=self.writer.schema)
        self.writer.write_table(table, row_group_size=k)
        self.n_rows += k
        self.n_row_groups += 1
        self._k = self._counted = 0  # (the buffers are reused: nothing refers to them now)

    def _count(self) -> None:
        """The REP 117 counts of the buffered rows not counted yet."""
        a, b = self._counted, self._k
        if a < b:
            c = self._columns
            for name, per_scan in zip(_COUNTS, rep117_counts(
                    c["ranges"][a:b], c["range_min"][a:b], c["range_max"][a:b]), strict=True):
                c[name][a:b] = per_scan
            self._counted = b

    def finish(self) -> None:
        self.flush()
        if self.writer is None:  # no scan: an empty table (beam count unknown: 0)
            pq.write_table(scan_table_schema(0).empty_table(), self.path)
        else:
            self.writer.close()

    def abort(self) -> None:
        if self.writer is not None:
            self.writer.close()


_SCAN_FIELDS = ("angle_min", "angle_max", "angle_increment", "range_min", "range_max")
#: The row-group buffers of ``_ScanTable`` (frame_id and cmd_source as codes) ...
_BUFFERS = {"log_time_ns": np.uint64, "stamp_ns": np.int64, "sequence": np.int64,
            "frame_id": np.int32, **dict.fromkeys(_SCAN_FIELDS, np.float32),
            "v": np.float64, "omega": np.float64, "cmd_source": np.uint8, "x": np.float64,
            "y": np.float64, "theta": np.float64}
#: ... in the order ``add`` fills them, and those whose buffer is already the column's type.
_ROW_FIELDS = tuple(_BUFFERS)
_NUMERIC = [name for name in _ROW_FIELDS if name not in ("log_time_ns", "frame_id", "cmd_source")]


def rep117_counts(ranges: np.ndarray, range_min: np.ndarray, range_max: np.ndarray
                  ) -> list[np.ndarray]:
    """Per scan (row): +inf, -inf, NaN, and finite readings outside [range_min, range_max]
    (int32 each), with one pass per comparison over the (rows, beams) float32 array.

    A comparison with +-inf is true only for the infinities: ``r > range_max`` holds for every
    +inf reading unless range_max is +inf or NaN, ``r < range_min`` for every -inf one unless
    range_min is -inf or NaN, and NaN compares false; so the infinities are subtracted from the
    out-of-range count instead of testing every reading for finiteness.
    """
    bits = ranges.view(np.uint32)
    # (A scalar bound, the usual case, compares faster than a column broadcast.)
    r_min = range_min[0] if (range_min == range_min[0]).all() else range_min[:, None]
    r_max = range_max[0] if (range_max == range_max[0]).all() else range_max[:, None]

    def count(mask: np.ndarray) -> np.ndarray:  # (uint8 sums: 8x less to add than int64)
        return mask.view(np.uint8).sum(axis=1, dtype=np.int32)

    pos_inf = count(bits == 0x7F800000)
    neg_inf = count(bits == 0xFF800000)
    nan = count(np.isnan(ranges))
    outside = count((ranges < r_min) | (ranges > r_max))
    outside -= pos_inf * (range_max < np.inf) + neg_inf * (range_min > -np.inf)
    return [pos_inf, neg_inf, nan, outside]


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
        transforms = read_static_transforms(path)
        topics = _Topics(mlog, requested)
        if mlog.summary is not None and mlog.channels:  # the summary lists every channel
            topics.upfront = True
            for channel in mlog.channels.values():
                topics.select(channel, mlog.schemas.get(channel.schema_id))
            topics.upfront = False
            topics.check(require_scan=not inspect)
        select = (lambda c, s: topics.select(c, s) or True) if inspect else topics.select
        skipped: list[dict] = []
        with (atomic_path(out, suffix=".parquet") as tmp,
              tqdm(total=mlog.size, unit="B", unit_scale=True, desc=path.name, leave=False,
                   disable=None if progress else True) as bar):
            table = _ScanTable(tmp, row_group_size, transforms)
            try:
                _Consumer(mlog, topics, pairer, table, skipped,
                          lambda role, schema: _make_decoder(role, schema, decoder, factory),
                          vectorise=decoder == "fast").run(select, bar)
                topics.check(require_scan=not inspect)
                if table.first is None and not inspect:  # an empty table would look like data
                    raise McapLogError(_no_scans(mlog, topics, skipped))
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
        for frame in table.frame_ids:
            if frame not in transforms:
                log.info("%s: no %s transform of scan frame %r: laser pose columns are NaN",
                         path, TF_STATIC_TOPIC, frame)
            elif transforms[frame]["tilted"]:
                log.warning("%s: the %s transform of scan frame %r has roll or pitch; only its "
                            "planar part is used", path, TF_STATIC_TOPIC, frame)
        report = _report(mlog, topics, table, skipped, out, decoder, tolerance_s)
        report["laser_poses"] = {f: transforms[f] for f in table.frame_ids if f in transforms}
        return report


def _no_scans(mlog: McapLog, topics: _Topics, skipped: list[dict]) -> str:
    topic = topics.topic.get("scan")
    ids = [cid for cid, c in mlog.channels.items() if c.topic == topic]
    count = sum(mlog.counts.get(cid, 0) for cid in ids)
    why = Counter(s["reason"].split(":")[0] for s in skipped)
    reasons = "; ".join(f"{n} {r}" for r, n in why.most_common(3))
    return (f"{mlog.path}: no scans to ingest: topic {topic} has {count} messages"
            + (f", all {len(skipped)} skipped ({reasons})" if skipped else "")
            + "; nothing written")


class _Consumer:
    """Feeds the merged messages to the pairer and the table, a batch (chunk) at a time.

    With the fast decoder a batch in the common case is handled at once (``batch``): every
    scan decodes with one layout and fits its angles, every command/odometry message decodes;
    then nothing is logged or skipped, and the result is the one message-by-message handling
    (``message``) gives, which any other batch goes through.
    """

    def __init__(self, mlog: McapLog, topics: _Topics, pairer: CommandPairer,
                 table: _ScanTable, skipped: list[dict], make_decoder, vectorise: bool):
        self.mlog, self.topics, self.pairer, self.table = mlog, topics, pairer, table
        self.skipped, self.make_decoder, self.vectorise = skipped, make_decoder, vectorise
        self.decoders: dict[int, tuple[str, Callable[[bytes], Any]]] = {}

    def run(self, select, bar: tqdm) -> None:
        mlog = self.mlog
        for batch in mlog.iter_batches(select):
            if mlog.position > bar.n:
                bar.update(mlog.position - bar.n)
            if not (self.vectorise and self.batch(batch)):
                data, message = batch.data, self.message
                for channel_id, sequence, log_time, start, end in zip(
                        batch.channel_id.tolist(), batch.sequence.tolist(),
                        batch.log_time.tolist(), batch.start.tolist(), batch.end.tolist(),
                        strict=True):
                    message(channel_id, sequence, log_time, data[start:end])

    def _decoder(self, channel_id: int) -> tuple[str | None, Callable[[bytes], Any] | None]:
        known = self.decoders.get(channel_id)
        if known is not None:
            return known
        role = self.topics.role_of.get(channel_id)
        if role is None:
            return None, None  # an ignored topic (inspect counts its messages)
        channel = self.mlog.channels[channel_id]
        decode = self.make_decoder(role, self.mlog.schemas.get(channel.schema_id))
        self.decoders[channel_id] = role, decode
        return role, decode

    def message(self, channel_id: int, sequence: int, log_time: int, data: bytes) -> None:
        role, decode = self._decoder(channel_id)
        if role is None:
            return
        try:
            value = decode(data)
        except Exception as err:  # a malformed message: the log's other messages still count
            value, problem = None, f"undecodable: {type(err).__name__}: {err}"
        table, topic = self.table, self.mlog.channels[channel_id].topic
        if role == "scan":
            if value is not None:
                problem = laserscan_geometry_problem(value)
                if problem is None and table.n_beams not in (None, len(value.ranges)):
                    problem = f"{len(value.ranges)} beams; the log's first scan has {table.n_beams}"
            if problem is None:
                table.add(log_time, sequence, value, self.pairer.pair(log_time))
                return
            if len(self.skipped) < MAX_LISTED_SKIPS:
                log.warning("%s: topic %s: skipped scan sequence %d (log time %d ns): %s",
                            self.mlog.path, topic, sequence, log_time, problem)
            self.skipped.append({"sequence": sequence, "log_time_ns": log_time,
                                 "reason": problem})
        elif value is None:
            log.warning("%s: topic %s: ignored message sequence %d (log time %d ns): %s",
                        self.mlog.path, topic, sequence, log_time, problem)
        elif role == "cmd":
            self.pairer.add_command(log_time, *value)
        else:
            self.pairer.add_odometry(log_time, value)

    def batch(self, batch: MessageBatch) -> bool:
        """Handle ``batch`` at once if it is the common case (True); else change nothing."""
        pairer, table = self.pairer, self.table
        if int(batch.log_time.max()) >= 1 << 62 or pairer.tolerance_ns >= 1 << 62:
            return False  # (the int64 time arithmetic below could overflow)
        parts: dict[str, list[np.ndarray]] = {"scan": [], "cmd": [], "odom": []}
        twists = True  # every command a Twist (not TwistStamped)?
        ids = channel_ids(batch.channel_id)
        for channel_id in ids:
            role, decode = self._decoder(channel_id)
            if role is not None:
                parts[role].append(np.flatnonzero(batch.channel_id == channel_id)
                                   if len(ids) > 1 else np.arange(len(batch)))
                twists &= role != "cmd" or decode is decode_twist
        # Each role's positions in the batch (the merged order, which the pairing follows).
        at = {role: np.sort(np.concatenate(p)) if p else np.zeros(0, np.int64)
              for role, p in parts.items()}
        data, starts, ends = batch.data, batch.start, batch.end
        scans = None
        if len(at["scan"]):
            scans = decode_laserscans(data, starts[at["scan"]], ends[at["scan"]])
            if (scans is None or table.n_beams not in (None, scans.ranges.shape[1])
                    or not laserscan_geometry_ok(scans).all()):
                return False
        commands = (np.zeros(0), np.zeros(0))
        try:
            if twists and len(at["cmd"]):
                commands = decode_twists(data, starts[at["cmd"]], ends[at["cmd"]])
                if commands is None:
                    return False
            elif len(at["cmd"]):
                values = [self._decoder(c)[1](data[a:b]) for c, a, b in zip(
                    batch.channel_id[at["cmd"]].tolist(), starts[at["cmd"]].tolist(),
                    ends[at["cmd"]].tolist(), strict=True)]
                commands = tuple(np.array(c, np.float64) for c in zip(*values, strict=True))
            odometry = [(t, decode_odometry(data[a:b])) for t, a, b in zip(
                batch.log_time[at["odom"]].tolist(), starts[at["odom"]].tolist(),
                ends[at["odom"]].tolist(), strict=True)]
        except Exception:  # a malformed message: go one by one, which says which
            return False
        pairer.odometry_states(odometry)
        pairer.command_states(batch.log_time[at["cmd"]].astype(np.int64), *commands)
        if scans is not None:
            scan_at = at["scan"]
            log_time = batch.log_time[scan_at].astype(np.int64)
            # The pairing state a scan sees: after the commands / odometry before it.
            paired = pairer.pair_many(log_time, np.searchsorted(at["cmd"], scan_at),
                                      np.searchsorted(at["odom"], scan_at))
            table.add_batch(log_time, batch.sequence[scan_at].astype(np.int64), scans, paired)
        return True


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
        "intensities": table.intensities, "n_scans_without_intensities": table.n_no_intensities,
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
    scalars = table.drop_columns([n for n in ("ranges", "intensities")
                                  if n in table.column_names])
    return scalars.to_pandas(), ranges.reshape(table.num_rows, n_beams)


def read_scan_intensities(path: str | Path) -> np.ndarray | None:
    """The intensities (n, n_beams) float32 of a table written by ``ingest_scans`` (NaN rows:
    scans without them), or None when the log's scans carried none."""
    schema = pq.read_schema(path)
    if "intensities" not in schema.names:
        return None
    column = pq.read_table(path, columns=["intensities"]).column("intensities")
    n_beams = column.type.list_size
    flat = column.combine_chunks().flatten() if len(column) else pa.array([], _F32)
    return flat.to_numpy(zero_copy_only=False).astype(np.float32, copy=False).reshape(
        len(column), n_beams)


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
