"""Write ROS 2 MCAP files atomically, encoding the pipeline's few message types ourselves.

Every converted log ends up as one MCAP file (profile ``ros2``, messages in ``cdr``, schemas in
``ros2msg``) that any MCAP reader opens: Foxglove, ``ros2 bag``, ``mcap_ros2``'s generic decoder,
``rosbags``. The ``mcap_ros2`` writer encodes from nested dicts and rejects numpy arrays; tens of
thousands of scans are faster packed directly with ``struct`` and ``ndarray.tobytes`` (the layouts
are checked byte for byte against rosbags' serialiser in the tests). Messages that arrive already
encoded (bag conversion) go through ``write_raw``.

The file is written to a temporary path and renamed into place only when the ``with`` block ends
without an exception, so a failed conversion leaves nothing behind and an existing file untouched.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from contextlib import ExitStack
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Self

import numpy as np
from mcap.writer import CompressionType, Writer

from pipeline.io.artifacts import atomic_path
from pipeline.io.ros_messages import message_definition

LIBRARY = "robot-behaviour-pipeline"
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE, None: CompressionType.NONE}
_CDR_LE = b"\x00\x01\x00\x00"  # encapsulation header: CDR, little-endian, no options
_ZERO_COVARIANCE = (0.0,) * 36
_NS = 1_000_000_000

FloatArray = Sequence[float] | np.ndarray


def _cdr_string(text: str) -> bytes:
    data = text.encode("utf-8") + b"\0"
    return struct.pack("<I", len(data)) + data


def _pad(body: bytearray, alignment: int) -> None:
    """Pad to ``alignment``; CDR aligns relative to the body (after the 4-byte header)."""
    body += b"\0" * (-len(body) % alignment)


def _header(stamp_ns: int, frame_id: str) -> bytearray:
    """std_msgs/Header: builtin_interfaces/Time (int32 sec, uint32 nanosec), string frame_id."""
    sec, nanosec = divmod(int(stamp_ns), _NS)
    if not -(2**31) <= sec < 2**31:
        raise ValueError(f"stamp {stamp_ns} ns does not fit builtin_interfaces/Time (int32 s)")
    return bytearray(struct.pack("<iI", sec, nanosec) + _cdr_string(frame_id))


def _float32s(values: FloatArray, name: str) -> bytes:
    array = np.asarray(values, dtype="<f4")
    if array.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {array.shape}")
    return struct.pack("<I", len(array)) + array.tobytes()


def _doubles(values: Sequence[float], count: int, name: str) -> bytes:
    array = np.asarray(values, dtype="<f8").ravel()
    if len(array) != count:
        raise ValueError(f"{name} needs {count} values, got {len(array)}")
    return array.tobytes()


def encode_scan(*, stamp_ns: int, frame_id: str, angle_min: float, angle_max: float,
                angle_increment: float, time_increment: float, scan_time: float,
                range_min: float, range_max: float, ranges: FloatArray,
                intensities: FloatArray = ()) -> bytes:
    """sensor_msgs/msg/LaserScan as CDR: Header, 7 float32, float32[] ranges, intensities."""
    body = _header(stamp_ns, frame_id)
    _pad(body, 4)
    body += struct.pack("<7f", angle_min, angle_max, angle_increment, time_increment,
                        scan_time, range_min, range_max)
    body += _float32s(ranges, "ranges") + _float32s(intensities, "intensities")
    return _CDR_LE + bytes(body)


def encode_twist(v: float, omega: float) -> bytes:
    """geometry_msgs/msg/Twist: linear (v, 0, 0), angular (0, 0, omega), 6 float64."""
    return _CDR_LE + struct.pack("<6d", v, 0.0, 0.0, 0.0, 0.0, omega)


def encode_twist_stamped(stamp_ns: int, frame_id: str, v: float, omega: float) -> bytes:
    body = _header(stamp_ns, frame_id)
    _pad(body, 8)
    body += struct.pack("<6d", v, 0.0, 0.0, 0.0, 0.0, omega)
    return _CDR_LE + bytes(body)


def encode_odometry(*, stamp_ns: int, frame_id: str, child_frame_id: str, x: float, y: float,
                    theta: float, v: float, omega: float,
                    pose_covariance: Sequence[float] = _ZERO_COVARIANCE,
                    twist_covariance: Sequence[float] = _ZERO_COVARIANCE) -> bytes:
    """nav_msgs/msg/Odometry of a planar pose (z = 0, orientation a yaw quaternion) and twist."""
    body = _header(stamp_ns, frame_id)
    _pad(body, 4)
    body += _cdr_string(child_frame_id)
    _pad(body, 8)
    half = 0.5 * theta
    body += struct.pack("<7d", x, y, 0.0, 0.0, 0.0, math.sin(half), math.cos(half))
    body += _doubles(pose_covariance, 36, "pose_covariance")
    body += struct.pack("<6d", v, 0.0, 0.0, 0.0, 0.0, omega)
    body += _doubles(twist_covariance, 36, "twist_covariance")
    return _CDR_LE + bytes(body)


def _yaw_quaternion(theta: float) -> tuple[float, float, float, float]:
    half = 0.5 * theta
    return 0.0, 0.0, math.sin(half), math.cos(half)


def encode_pose_stamped(stamp_ns: int, frame_id: str, x: float, y: float,
                        theta: float) -> bytes:
    """geometry_msgs/msg/PoseStamped of a planar pose (z = 0, a yaw quaternion)."""
    body = _header(stamp_ns, frame_id)
    _pad(body, 8)
    body += struct.pack("<7d", x, y, 0.0, *_yaw_quaternion(theta))
    return _CDR_LE + bytes(body)


def encode_tf_message(stamp_ns: int, transforms: Sequence[tuple[str, str, float, float, float]]
                      ) -> bytes:
    """tf2_msgs/msg/TFMessage of planar transforms (parent, child, x, y, yaw), one stamp."""
    body = bytearray(struct.pack("<I", len(transforms)))
    for parent, child, x, y, yaw in transforms:
        _pad(body, 4)
        body += _header(stamp_ns, parent)
        _pad(body, 4)
        body += _cdr_string(child)
        _pad(body, 8)
        body += struct.pack("<7d", x, y, 0.0, *_yaw_quaternion(yaw))
    return _CDR_LE + bytes(body)


class RosMcapWriter:
    """A ROS 2 MCAP file being written; use as a context manager.

    One channel per topic (a topic keeps its first schema); message ``sequence`` numbers count
    0, 1, 2, ... per channel; ``publish_time`` defaults to the log time. ``counts`` gives the
    messages written per topic, ``start_ns``/``end_ns`` the log time span.
    """

    def __init__(self, path: str | Path, compression: str | None = "zstd",
                 chunk_size: int = 1024 * 1024) -> None:
        if compression not in _COMPRESSION:
            raise ValueError(f"compression must be one of zstd, lz4, none; got {compression!r}")
        self.path = Path(path)
        self._compression = _COMPRESSION[compression]
        self._chunk_size = chunk_size
        self._stack: ExitStack | None = None
        self._writer: Writer | None = None
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, tuple[int, str]] = {}  # topic -> (channel id, schema name)
        self._sequence: dict[int, int] = {}
        self.counts: dict[str, int] = {}
        self.start_ns: int | None = None
        self.end_ns: int | None = None

    def __enter__(self) -> Self:
        stack = ExitStack()
        try:
            tmp = stack.enter_context(atomic_path(self.path, suffix=".mcap"))
            stream: IO[bytes] = stack.enter_context(open(tmp, "wb"))
            self._writer = Writer(stream, chunk_size=self._chunk_size,
                                  compression=self._compression)
            self._writer.start(profile="ros2", library=LIBRARY)
        except BaseException:
            stack.close()
            raise
        self._stack = stack
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        stack, self._stack = self._stack, None
        writer, self._writer = self._writer, None
        if stack is None or writer is None:
            return
        if exc_type is None:
            try:
                writer.finish()
            except BaseException as err:
                if not stack.__exit__(type(err), err, err.__traceback__):
                    raise
                return
        # Closing the file, then atomic_path: renames on success, deletes the temp file if not.
        stack.__exit__(exc_type, exc, tb)

    def _channel(self, topic: str, schema_name: str, definition: str | None) -> int:
        if self._writer is None:
            raise RuntimeError(f"{self.path}: RosMcapWriter is not open (use it in a with block)")
        if topic in self._channels:
            channel_id, have = self._channels[topic]
            if have != schema_name:
                raise ValueError(f"topic {topic} already carries {have}, not {schema_name}")
            return channel_id
        if schema_name not in self._schemas:
            text = definition if definition is not None else message_definition(schema_name)
            self._schemas[schema_name] = self._writer.register_schema(
                name=schema_name, encoding="ros2msg", data=text.encode("utf-8"))
        channel_id = self._writer.register_channel(
            topic=topic, message_encoding="cdr", schema_id=self._schemas[schema_name],
            metadata={"offered_qos_profiles": "[]"})
        self._channels[topic] = (channel_id, schema_name)
        self._sequence[channel_id] = 0
        self.counts[topic] = 0
        return channel_id

    def write_raw(self, topic: str, schema_name: str, log_time_ns: int,
                  cdr_bytes: bytes | memoryview, *, publish_time_ns: int | None = None,
                  definition: str | None = None) -> None:
        """Write an already-encoded CDR message. ``definition`` is the ``ros2msg`` text, needed
        only for types outside ROS 2 Humble (defaults to the Humble definition)."""
        log_time_ns = int(log_time_ns)
        if not 0 <= log_time_ns < 2**64:
            raise ValueError(f"log time {log_time_ns} ns is outside MCAP's uint64 range")
        channel_id = self._channel(topic, schema_name, definition)
        sequence = self._sequence[channel_id]
        self._sequence[channel_id] = sequence + 1
        assert self._writer is not None
        self._writer.add_message(
            channel_id=channel_id, log_time=log_time_ns, data=bytes(cdr_bytes),
            publish_time=log_time_ns if publish_time_ns is None else int(publish_time_ns),
            sequence=sequence % 2**32)
        self.counts[topic] += 1
        self.start_ns = log_time_ns if self.start_ns is None else min(self.start_ns, log_time_ns)
        self.end_ns = log_time_ns if self.end_ns is None else max(self.end_ns, log_time_ns)

    def write_scan(self, topic: str, log_time_ns: int, *, stamp_ns: int, frame_id: str,
                   angle_min: float, angle_max: float, angle_increment: float,
                   time_increment: float, scan_time: float, range_min: float,
                   range_max: float, ranges: FloatArray, intensities: FloatArray = ()) -> None:
        """A sensor_msgs/msg/LaserScan; ``ranges``/``intensities`` as lists or numpy arrays."""
        data = encode_scan(stamp_ns=stamp_ns, frame_id=frame_id, angle_min=angle_min,
                           angle_max=angle_max, angle_increment=angle_increment,
                           time_increment=time_increment, scan_time=scan_time,
                           range_min=range_min, range_max=range_max, ranges=ranges,
                           intensities=intensities)
        self.write_raw(topic, "sensor_msgs/msg/LaserScan", log_time_ns, data)

    def write_twist(self, topic: str, log_time_ns: int, v: float, omega: float,
                    stamped: bool = False, frame_id: str = "") -> None:
        """A planar velocity command: geometry_msgs/msg/Twist, or TwistStamped stamped at the
        log time."""
        if stamped:
            data = encode_twist_stamped(log_time_ns, frame_id, v, omega)
            self.write_raw(topic, "geometry_msgs/msg/TwistStamped", log_time_ns, data)
        else:
            self.write_raw(topic, "geometry_msgs/msg/Twist", log_time_ns, encode_twist(v, omega))

    def write_pose(self, topic: str, log_time_ns: int, *, stamp_ns: int, frame_id: str,
                   x: float, y: float, theta: float) -> None:
        """A geometry_msgs/msg/PoseStamped of a planar pose."""
        self.write_raw(topic, "geometry_msgs/msg/PoseStamped", log_time_ns,
                       encode_pose_stamped(stamp_ns, frame_id, x, y, theta))

    def write_static_transforms(self, topic: str, log_time_ns: int,
                                transforms: Sequence[tuple[str, str, float, float, float]]
                                ) -> None:
        """One tf2_msgs/msg/TFMessage of planar (parent, child, x, y, yaw) transforms, stamped
        at the log time (``/tf_static`` is latched: one message holds them all)."""
        self.write_raw(topic, "tf2_msgs/msg/TFMessage", log_time_ns,
                       encode_tf_message(log_time_ns, transforms))

    def write_odometry(self, topic: str, log_time_ns: int, *, stamp_ns: int, frame_id: str,
                       child_frame_id: str, x: float, y: float, theta: float, v: float,
                       omega: float, **covariances: Any) -> None:
        """A nav_msgs/msg/Odometry: pose (x, y, yaw ``theta``) in ``frame_id``, twist (v, omega)
        in ``child_frame_id``; covariances zero unless ``pose_covariance``/``twist_covariance``."""
        data = encode_odometry(stamp_ns=stamp_ns, frame_id=frame_id,
                               child_frame_id=child_frame_id, x=x, y=y, theta=theta, v=v,
                               omega=omega, **covariances)
        self.write_raw(topic, "nav_msgs/msg/Odometry", log_time_ns, data)
