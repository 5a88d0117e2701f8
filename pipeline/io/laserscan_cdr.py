"""Decode ROS 2 ``sensor_msgs/msg/LaserScan`` messages straight from their CDR bytes.

The generic decoder of ``mcap_ros2`` builds a Python float per beam (~190 µs for a 360-beam
scan); here the fixed fields are read with one ``struct`` call and the beam arrays are numpy views
of the message bytes (``np.frombuffer``), so a scan costs a few microseconds and the ranges are
never copied until they land in their output row. Both CDR byte orders are supported; anything
that does not parse is a ``CdrError`` that says which field failed at which byte of the message,
because a silently mis-aligned decode would turn every later beam into plausible-looking garbage.
``decode_laserscans`` decodes many scans of one layout at once (the scans of an MCAP chunk),
column-wise, with the same checks; anything it cannot take whole is left to ``decode_laserscan``.

CDR layout (XCDR1, as rosbag2 writes it): a 4-byte encapsulation header (byte 1: 0 = big-endian,
1 = little-endian), then the body, whose alignment is relative to the body start (byte 4).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import as_strided

HEADER_SIZE = 4  # CDR encapsulation header; alignment is relative to the end of it


class CdrError(ValueError):
    """CDR bytes that cannot be decoded; the message names the field and byte offset."""


@dataclass(slots=True)
class LaserScan:
    """A decoded ``sensor_msgs/msg/LaserScan``; ``ranges``/``intensities`` are float32 arrays
    (views of the message bytes when alignment allows; dtype ``>f4`` for big-endian data)."""

    stamp_sec: int
    stamp_nanosec: int
    frame_id: str
    angle_min: float
    angle_max: float
    angle_increment: float
    time_increment: float
    scan_time: float
    range_min: float
    range_max: float
    ranges: np.ndarray
    intensities: np.ndarray

    @property
    def stamp_ns(self) -> int:
        return self.stamp_sec * 1_000_000_000 + self.stamp_nanosec


class _Layout:
    """The ``struct`` formats and float32 dtype of one byte order."""

    def __init__(self, order: str):
        self.stamp = struct.Struct(order + "iII")  # sec, nanosec, frame_id length
        self.fields = struct.Struct(order + "7fI")  # angle_min .. range_max, ranges length
        self.u32 = struct.Struct(order + "I")
        self.f4 = np.dtype(order + "f4")
        self.empty = np.zeros(0, self.f4)
        self.empty.flags.writeable = False  # shared by every scan without intensities
        self.order = order


_LAYOUTS = {0: _Layout(">"), 1: _Layout("<")}


def cdr_byte_order(data: bytes | memoryview) -> str:
    """``"<"`` or ``">"`` from the encapsulation header; ``CdrError`` if it is not plain CDR."""
    if len(data) < HEADER_SIZE:
        raise CdrError(f"{len(data)} bytes: too short for the 4-byte CDR encapsulation header "
                       "(at byte 0)")
    if data[0] != 0 or data[1] > 1:
        raise CdrError(f"unsupported CDR encapsulation {bytes(data[:2]).hex(' ')} at byte 0 "
                       "(expected 00 00 = big-endian or 00 01 = little-endian plain CDR)")
    return _LAYOUTS[data[1]].order


def align(offset: int, size: int) -> int:
    """Round ``offset`` (an index into the whole message) up to a multiple of ``size`` counted
    from the body start."""
    return HEADER_SIZE + (offset - HEADER_SIZE + size - 1) // size * size


def need(data: bytes | memoryview, offset: int, size: int, what: str) -> None:
    """Raise ``CdrError`` unless ``size`` bytes of ``what`` fit at ``offset``."""
    if offset + size > len(data):
        raise CdrError(f"{what}: {size} bytes at byte {offset} run past the end of the "
                       f"{len(data)}-byte message")


def read_string(data: bytes | memoryview, offset: int, order: str, what: str) -> tuple[str, int]:
    """A CDR string (uint32 length incl. NUL, bytes) at ``offset``; returns (text, next offset).

    Lengths 0 and 1 both mean "" (serializers differ), as in ``mcap_ros2``.
    """
    offset = align(offset, 4)
    need(data, offset, 4, f"{what} length")
    (length,) = struct.unpack_from(order + "I", data, offset)
    offset += 4
    need(data, offset, length, f"{what} ({length} bytes)")
    try:
        text = bytes(data[offset:offset + length - 1]).decode("utf-8") if length > 1 else ""
    except UnicodeDecodeError as err:
        raise CdrError(f"{what} is not UTF-8 at byte {offset + err.start}") from None
    return text, offset + length


def decode_laserscan(data: bytes | memoryview) -> LaserScan:
    """Decode one CDR-encoded ``sensor_msgs/msg/LaserScan`` (the bytes of an MCAP message).

    (Written out flat, with the bounds checks inline: this runs once per scan.)
    """
    n = len(data)
    if n < 16 or data[0] != 0 or data[1] > 1:
        cdr_byte_order(data)  # raises for a bad or short encapsulation header
        need(data, HEADER_SIZE, 12, "header stamp and frame_id length")
    layout = _LAYOUTS[data[1]]
    sec, nanosec, frame_length = layout.stamp.unpack_from(data, HEADER_SIZE)
    offset = 16 + frame_length
    if offset > n:
        need(data, 16, frame_length, f"header.frame_id ({frame_length} bytes)")
    if frame_length > 1:
        try:
            frame_id = bytes(data[16:offset - 1]).decode("utf-8")
        except UnicodeDecodeError as err:
            raise CdrError(f"header.frame_id is not UTF-8 at byte {16 + err.start}") from None
    else:
        frame_id = ""
    offset = (offset + 3) & ~3  # align 4 (the body starts at byte 4: the same multiples)
    if offset + 32 > n:
        need(data, offset, 32, "angle, time and range fields and ranges length")
    a_min, a_max, a_inc, t_inc, scan_time, r_min, r_max, count = layout.fields.unpack_from(
        data, offset)
    offset += 32
    if offset + 4 * count + 4 > n:
        need(data, offset, 4 * count, f"ranges ({count} float32)")
        need(data, offset + 4 * count, 4, "intensities length")
    ranges = np.frombuffer(data, dtype=layout.f4, count=count, offset=offset)
    offset += 4 * count
    (count,) = layout.u32.unpack_from(data, offset)
    offset += 4
    if offset + 4 * count > n:
        need(data, offset, 4 * count, f"intensities ({count} float32)")
    if count:
        intensities = np.frombuffer(data, dtype=layout.f4, count=count, offset=offset)
    else:
        intensities = layout.empty  # most drivers send none: skip a frombuffer call
    if not ranges.flags.aligned:  # an odd memoryview offset: copy rather than unaligned math
        ranges, intensities = ranges.copy(), intensities.copy()
    return LaserScan(sec, nanosec, frame_id, a_min, a_max, a_inc, t_inc, scan_time, r_min,
                     r_max, ranges, intensities)


@dataclass(slots=True)
class LaserScanBatch:
    """Scans decoded together (``decode_laserscans``): one frame_id and beam count; the
    fields are arrays with one entry per scan, ``ranges`` is (n_scans, n_beams) float32
    (a view of a copy of the message bytes, possibly unaligned or byte-swapped)."""

    stamp_sec: np.ndarray  # int32
    stamp_nanosec: np.ndarray  # uint32
    frame_id: str
    angle_min: np.ndarray  # float32, as the other five
    angle_max: np.ndarray
    angle_increment: np.ndarray
    time_increment: np.ndarray
    scan_time: np.ndarray
    range_min: np.ndarray
    range_max: np.ndarray
    ranges: np.ndarray
    # (n_scans, n_beams) float32 when every scan of the batch carries one intensity per beam,
    # None when none carries any (a batch that mixes the two is decoded scan by scan)
    intensities: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.stamp_sec)

    @property
    def stamp_ns(self) -> np.ndarray:
        return self.stamp_sec.astype(np.int64) * 1_000_000_000 + self.stamp_nanosec

    def scan(self, i: int) -> LaserScan:
        """Scan ``i`` as ``decode_laserscan`` gives it (ranges and intensities copied)."""
        intensities = (np.zeros(0, np.float32) if self.intensities is None
                       else np.array(self.intensities[i], np.float32))
        return LaserScan(int(self.stamp_sec[i]), int(self.stamp_nanosec[i]), self.frame_id,
                         *(float(getattr(self, name)[i]) for name in _FLOAT_FIELDS),
                         np.array(self.ranges[i], np.float32), intensities)


_FLOAT_FIELDS = ("angle_min", "angle_max", "angle_increment", "time_increment", "scan_time",
                 "range_min", "range_max")


def _struct_dtype(order: str, fields: list[tuple[str, str]]) -> np.dtype:
    return np.dtype([(name, order + code) for name, code in fields])  # packed


_BATCH_DTYPES = {order: (_struct_dtype(order, [("sec", "i4"), ("nanosec", "u4"),
                                               ("frame_length", "u4")]),
                         _struct_dtype(order, [(name, "f4") for name in _FLOAT_FIELDS]
                                       + [("count", "u4")]))
                 for order in "<>"}


def decode_laserscans(data: bytes, starts: np.ndarray, ends: np.ndarray) -> LaserScanBatch | None:
    """Decode the LaserScans ``data[starts[i]:ends[i]]`` (say, those of one MCAP chunk) at once.

    Only for the common case: every message the same length, byte order, frame_id and beam
    count, and every one decoding (the same checks as ``decode_laserscan``); otherwise None,
    and each must go through ``decode_laserscan`` (which says what is wrong with which).
    The messages are copied out as the rows of one array and the fields read as columns, so a
    scan costs a fraction of a microsecond instead of a Python call.
    """
    k = len(starts)
    if k == 0:
        return None
    size = int(ends[0] - starts[0])
    if size < 16 + 32 + 4 or len(data) < size or (ends - starts != size).any():
        return None
    u8 = np.frombuffer(data, np.uint8)
    rows = as_strided(u8, (len(u8) - size + 1, size), (1, 1), writeable=False)[starts]
    if rows[0, 1] > 1 or (rows[:, 0] != 0).any() or (rows[:, 1] != rows[0, 1]).any():
        return None
    order = _LAYOUTS[int(rows[0, 1])].order
    head_dtype, fields_dtype = _BATCH_DTYPES[order]

    def column(offset: int, dtype: np.dtype, shape: tuple[int, ...] = (),
               strides: tuple[int, ...] = ()) -> np.ndarray:
        return np.ndarray((k, *shape), dtype, rows, offset, (size, *strides))

    head = column(4, head_dtype)
    frame_length = int(head["frame_length"][0])
    offset = 16 + frame_length
    if offset > size or (head["frame_length"] != frame_length).any():
        return None
    frame = rows[:, 16:offset - 1]
    if frame_length > 1 and (frame != frame[0]).any():
        return None
    try:
        frame_id = bytes(frame[0]).decode("utf-8") if frame_length > 1 else ""
    except UnicodeDecodeError:
        return None
    offset = (offset + 3) & ~3
    if offset + 32 > size:
        return None
    fields = column(offset, fields_dtype)
    n_beams = int(fields["count"][0])
    offset += 32
    if offset + 4 * n_beams + 4 > size or (fields["count"] != n_beams).any():
        return None
    ranges = column(offset, np.dtype(order + "f4"), (n_beams,), (4,))
    offset += 4 * n_beams
    n_intensities = column(offset, np.dtype(order + "u4")).astype(np.int64)
    if (offset + 4 + 4 * n_intensities > size).any():
        return None
    intensities = None
    if n_intensities.any():
        if (n_intensities != n_beams).any():
            return None  # (some without, or not one per beam: scan by scan)
        intensities = column(offset + 4, np.dtype(order + "f4"), (n_beams,), (4,))
    return LaserScanBatch(head["sec"].astype(np.int32), head["nanosec"].astype(np.uint32),
                          frame_id, *(fields[name].astype(np.float32) for name in _FLOAT_FIELDS),
                          ranges, intensities)


def laserscan_geometry_ok(scans: LaserScanBatch) -> np.ndarray:
    """Per scan: does ``laserscan_geometry_problem`` find nothing wrong? (The same test in
    float64, so the same answer.)"""
    n = scans.ranges.shape[1]
    if n == 0:
        return np.zeros(len(scans), bool)
    a_min, a_max, inc = (getattr(scans, name).astype(np.float64)
                         for name in ("angle_min", "angle_max", "angle_increment"))
    with np.errstate(all="ignore"):
        usable = np.isfinite(a_min) & np.isfinite(a_max) & np.isfinite(inc) & (inc != 0)
        steps = (a_max - a_min) / inc
    slack = 1e-3 + 1e-5 * n
    return usable & (n - 1 - slack <= steps) & (steps <= n + slack)


def encode_laserscan(scan: LaserScan, big_endian: bool = False) -> bytes:
    """CDR bytes of ``scan`` (for writing test and benchmark logs without a ROS install)."""
    order = ">" if big_endian else "<"
    frame = scan.frame_id.encode("utf-8") + b"\0"
    out = bytearray(b"\x00\x00\x00\x00" if big_endian else b"\x00\x01\x00\x00")
    out += struct.pack(order + "iII", scan.stamp_sec, scan.stamp_nanosec, len(frame)) + frame
    out += b"\0" * (align(len(out), 4) - len(out))
    out += struct.pack(order + "7fI", scan.angle_min, scan.angle_max, scan.angle_increment,
                       scan.time_increment, scan.scan_time, scan.range_min, scan.range_max,
                       len(scan.ranges))  # the 7 float32 fields, then the ranges length
    out += np.asarray(scan.ranges, dtype=order + "f4").tobytes()
    out += struct.pack(order + "I", len(scan.intensities))
    out += np.asarray(scan.intensities, dtype=order + "f4").tobytes()
    return bytes(out)


def laserscan_geometry_problem(scan: LaserScan) -> str | None:
    """Why the number of ranges does not fit the angles, or None if it does.

    ROS documents ``angle_max`` as the angle of the last beam, so n = span / increment + 1
    (hokuyo/urg, sick, Gazebo, the leg_tracker log: 511 increments, 512 beams); full-circle
    drivers often stop one increment short of ``angle_max`` (n = span / increment), so both are
    accepted, with a little slack for float32 rounding, and for drivers that round the
    beam count up (n = ceil(span / increment)).
    """
    n = len(scan.ranges)
    inc = scan.angle_increment
    if n == 0:
        return "no ranges"
    if not (math.isfinite(scan.angle_min) and math.isfinite(scan.angle_max)
            and math.isfinite(inc)) or inc == 0:
        return (f"unusable angles (angle_min {scan.angle_min}, angle_max {scan.angle_max}, "
                f"angle_increment {inc})")
    steps = (scan.angle_max - scan.angle_min) / inc
    slack = 1e-3 + 1e-5 * n  # float32 angles: relative error ~1e-7 per value
    if n - 1 - slack <= steps <= n + slack:
        return None
    expected = max(round(steps), 0)
    return (f"{n} ranges, but the angles span {steps:.2f} increments (angle_min "
            f"{scan.angle_min:.6g}, angle_max {scan.angle_max:.6g}, angle_increment {inc:.6g}): "
            f"expected {expected + 1} (or {expected}) ranges")
