"""The direct LaserScan CDR decoder against the generic ``mcap_ros2`` decoder and ``rosbags``.

The real leg_tracker log is the reference data: every one of its 1265 scans must decode to the
same bits as the generic decoder gives (the +inf / NaN beams included).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.typesys import Stores, get_typestore

from pipeline.io.laserscan_cdr import (
    CdrError,
    LaserScan,
    decode_laserscan,
    decode_laserscans,
    encode_laserscan,
    laserscan_geometry_ok,
    laserscan_geometry_problem,
)

REAL = Path(__file__).resolve().parents[2] / "logs" / "mcap" / "leg_tracker_demo_stationary.mcap"
SCALARS = ("angle_min", "angle_max", "angle_increment", "time_increment", "scan_time",
           "range_min", "range_max")


def bits(values) -> np.ndarray:
    """float32 values as their bit patterns, so NaN == NaN and -0.0 != 0.0."""
    return np.asarray(values, dtype=np.float32).view(np.uint32)


@pytest.fixture(scope="module")
def real_messages() -> list[tuple[bytes, object]]:
    with REAL.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(m.message.data, m.decoded_message) for m in reader.iter_decoded_messages()]


def test_every_real_scan_matches_the_generic_decoder(real_messages):
    assert len(real_messages) == 1265
    n_inf = n_nan = 0
    for data, ref in real_messages:
        scan = decode_laserscan(data)
        assert (scan.stamp_sec, scan.stamp_nanosec) == (ref.header.stamp.sec,
                                                        ref.header.stamp.nanosec)
        assert scan.frame_id == ref.header.frame_id == "laser"
        for name in SCALARS:
            assert getattr(scan, name) == getattr(ref, name), name
        assert scan.ranges.dtype == np.float32 and len(scan.ranges) == 512
        np.testing.assert_array_equal(bits(scan.ranges), bits(ref.ranges))
        np.testing.assert_array_equal(bits(scan.intensities), bits(ref.intensities))
        assert laserscan_geometry_problem(scan) is None
        n_inf += int(np.isposinf(scan.ranges).sum())
        n_nan += int(np.isnan(scan.ranges).sum())
    assert round(100 * n_inf / (1265 * 512), 1) == 65.8  # the data README's figures
    assert round(100 * n_nan / (1265 * 512), 2) == 0.68


def test_ranges_are_a_view_of_the_message_bytes(real_messages):
    data = real_messages[0][0]
    scan = decode_laserscan(data)
    assert not scan.ranges.flags.owndata and not scan.ranges.flags.writeable
    assert np.shares_memory(scan.ranges, np.frombuffer(data, dtype=np.uint8))
    assert scan.ranges.flags.aligned


def test_an_unaligned_memoryview_decodes_to_an_aligned_copy(real_messages):
    data = real_messages[7][0]
    buffer = bytearray(1) + data
    scan = decode_laserscan(memoryview(buffer)[1:])
    assert scan.ranges.flags.aligned
    np.testing.assert_array_equal(bits(scan.ranges), bits(decode_laserscan(data).ranges))


def _rosbags_scan(typestore):
    types = typestore.types
    ranges = np.array([1.5, np.inf, -np.inf, np.nan, 0.01, 30.0, 2.25], dtype=np.float32)
    return types["sensor_msgs/msg/LaserScan"](
        header=types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=1_700_000_123, nanosec=456_789),
            frame_id="base_laser_front"),
        angle_min=-0.75, angle_max=0.75, angle_increment=0.25, time_increment=1e-4,
        scan_time=0.05, range_min=0.05, range_max=20.0, ranges=ranges,
        intensities=np.array([10.0, 0.0, 0.0, 0.0, 3.0, 1.0, 99.5], dtype=np.float32))


@pytest.mark.parametrize("little_endian", [False, True], ids=["big-endian", "little-endian"])
def test_both_byte_orders_decode_equal_to_what_rosbags_encoded(little_endian):
    typestore = get_typestore(Stores.ROS2_HUMBLE)
    msg = _rosbags_scan(typestore)
    data = bytes(typestore.serialize_cdr(msg, "sensor_msgs/msg/LaserScan",
                                         little_endian=little_endian))
    assert data[1] == int(little_endian)
    scan = decode_laserscan(data)
    assert scan.ranges.dtype == np.dtype("<f4" if little_endian else ">f4")
    assert (scan.stamp_sec, scan.stamp_nanosec, scan.frame_id) == (1_700_000_123, 456_789,
                                                                   "base_laser_front")
    for name in SCALARS:
        assert scan.__getattribute__(name) == np.float32(getattr(msg, name)), name
    np.testing.assert_array_equal(bits(scan.ranges), bits(msg.ranges))
    np.testing.assert_array_equal(bits(scan.intensities), bits(msg.intensities))
    # Our encoder (used to write test and benchmark logs) produces rosbags' bytes exactly.
    assert encode_laserscan(scan, big_endian=not little_endian) == data


def test_truncated_bytes_raise_with_the_offset(real_messages):
    data = real_messages[0][0]
    for cut in range(len(data)):
        with pytest.raises(CdrError, match=r"byte \d+"):
            decode_laserscan(data[:cut])
    # header 4 + stamp 8 + frame_id length 4 + "laser\0" 6 -> 22, aligned to 24; 7 float32
    # and the ranges count end at byte 56, where the 512 ranges start.
    with pytest.raises(CdrError, match=r"ranges \(512 float32\): 2048 bytes at byte 56 run "
                                       r"past the end of the 1000-byte message"):
        decode_laserscan(data[:1000])


def test_a_corrupt_length_runs_past_the_end(real_messages):
    data = bytearray(real_messages[0][0])
    data[52:56] = (10**6).to_bytes(4, "little")  # the ranges count
    with pytest.raises(CdrError, match=r"ranges \(1000000 float32\).*byte 56"):
        decode_laserscan(bytes(data))
    data = bytearray(real_messages[0][0])
    data[12:16] = (5000).to_bytes(4, "little")  # the frame_id length
    with pytest.raises(CdrError, match=r"frame_id \(5000 bytes\).*byte 16"):
        decode_laserscan(bytes(data))


@pytest.mark.parametrize("header", [b"\x01\x00\x00\x00", b"\x00\x03\x00\x00", b"\x00\x07\x00\x00"])
def test_a_bad_encapsulation_header_is_rejected(real_messages, header):
    data = header + real_messages[0][0][4:]
    with pytest.raises(CdrError, match="unsupported CDR encapsulation .* at byte 0"):
        decode_laserscan(data)


def test_too_short_for_a_header():
    with pytest.raises(CdrError, match="too short .* header"):
        decode_laserscan(b"\x00\x01\x00")


def _scan(n: int, angle_min: float, angle_max: float, increment: float) -> LaserScan:
    return LaserScan(0, 0, "laser", angle_min, angle_max, increment, 0.0, 0.1, 0.1, 10.0,
                     np.ones(n, np.float32), np.zeros(0, np.float32))


def test_geometry_accepts_the_drivers_conventions():
    inc = float(np.float32(math.radians(0.25)))
    # angle_max = last beam (ROS docs, urg, sick, Gazebo): n = span / inc + 1
    assert laserscan_geometry_problem(_scan(1081, -135 * math.pi / 180,
                                            135 * math.pi / 180, inc)) is None
    # full circle stopping one increment short: n = span / inc
    full = float(np.float32(2 * math.pi / 360))
    assert laserscan_geometry_problem(_scan(360, -math.pi, math.pi, full)) is None
    # beam count rounded up from a fractional span
    assert laserscan_geometry_problem(_scan(11, 0.0, 1.05, 0.1)) is None
    # float32 rounding of the stored angles (as in the real log: 510.99999719 increments)
    f = np.float32
    assert laserscan_geometry_problem(_scan(512, float(f(-1.5707964)), float(f(1.5646604)),
                                            float(f(0.0061359233)))) is None


def test_geometry_catches_a_real_mismatch():
    problem = laserscan_geometry_problem(
        _scan(512, -math.pi / 2, math.pi / 2, math.pi / 719))  # a 720-beam geometry
    assert problem is not None and "512 ranges" in problem and "expected 720" in problem
    assert laserscan_geometry_problem(_scan(12, 0.0, 1.0, 0.1)) is not None  # n = span + 2
    assert laserscan_geometry_problem(_scan(9, 0.0, 1.0, 0.1)) is not None  # one short
    assert "no ranges" in laserscan_geometry_problem(_scan(0, 0.0, 1.0, 0.1))
    assert "unusable" in laserscan_geometry_problem(_scan(10, 0.0, 1.0, 0.0))
    assert "unusable" in laserscan_geometry_problem(_scan(10, math.nan, 1.0, 0.1))
    assert laserscan_geometry_problem(_scan(10, 1.0, 0.0, 0.1)) is not None  # reversed span


# ---- many scans at once -----------------------------------------------------------------

def _pack(messages: list[bytes], gap: bytes = b"\x05" * 31) -> tuple[bytes, np.ndarray,
                                                                    np.ndarray]:
    """The messages in one buffer, each after ``gap`` (as in an MCAP chunk): (data, starts,
    ends)."""
    data = b"".join(gap + m for m in messages)
    ends = np.cumsum([len(gap) + len(m) for m in messages])
    return data, ends - np.array([len(m) for m in messages]), ends


def _assert_batch_is(batch, scans: list[LaserScan]) -> None:
    assert len(batch) == len(scans) and batch.frame_id == scans[0].frame_id
    np.testing.assert_array_equal(batch.stamp_ns, [s.stamp_ns for s in scans])
    for name in SCALARS:
        np.testing.assert_array_equal(bits(getattr(batch, name)),
                                      bits([getattr(s, name) for s in scans]), err_msg=name)
    np.testing.assert_array_equal(bits(batch.ranges), bits([s.ranges for s in scans]))
    first = batch.scan(0)
    assert (first.stamp_ns, first.frame_id, first.angle_min) == (
        scans[0].stamp_ns, scans[0].frame_id, scans[0].angle_min)


@pytest.mark.parametrize("gap", [31, 32, 33], ids=["odd", "aligned", "unaligned"])
def test_the_real_scans_decoded_at_once_equal_decoded_one_by_one(real_messages, gap):
    messages = [data for data, _ in real_messages]
    data, starts, ends = _pack(messages, b"\x05" * gap)
    batch = decode_laserscans(data, starts, ends)
    _assert_batch_is(batch, [decode_laserscan(m) for m in messages])
    assert laserscan_geometry_ok(batch).all()


@pytest.mark.parametrize("little_endian", [False, True], ids=["big-endian", "little-endian"])
def test_scans_decoded_at_once_in_both_byte_orders(little_endian):
    typestore = get_typestore(Stores.ROS2_HUMBLE)
    msg = _rosbags_scan(typestore)
    messages = []
    for k in range(5):
        msg.header.stamp.sec, msg.ranges[0] = 1_700_000_000 + k, float(k)
        messages.append(bytes(typestore.serialize_cdr(msg, "sensor_msgs/msg/LaserScan",
                                                      little_endian=little_endian)))
    data, starts, ends = _pack(messages)
    _assert_batch_is(decode_laserscans(data, starts, ends),
                     [decode_laserscan(m) for m in messages])


def test_scans_that_differ_or_do_not_decode_are_left_to_decode_laserscan(real_messages):
    good = [data for data, _ in real_messages[:6]]
    other_frame = decode_laserscan(good[0])
    other_frame.frame_id = "lazer"
    fewer = decode_laserscan(good[0])
    fewer.ranges, fewer.intensities = fewer.ranges[:-1], np.ones(1, np.float32)  # same size
    corrupt = bytearray(good[0])
    corrupt[-4:] = (10**6).to_bytes(4, "little")  # the intensities count
    with pytest.raises(CdrError, match="intensities"):
        decode_laserscan(bytes(corrupt))
    for odd in (encode_laserscan(other_frame), encode_laserscan(fewer), bytes(corrupt),
                b"\x00\x00" + good[0][2:], b"\x00\x03" + good[0][2:], good[0][:-4]):
        data, starts, ends = _pack(good[:3] + [odd] + good[3:])
        assert decode_laserscans(data, starts, ends) is None
    assert decode_laserscans(*_pack([])) is None


def test_geometry_at_once_agrees_with_laserscan_geometry_problem():
    f = np.float32
    geometries = [(512, f(-1.5707964), f(1.5646604), f(0.0061359233)),
                  (512, -math.pi / 2, math.pi / 2, math.pi / 719), (512, 0.0, 1.0, 0.0),
                  (512, math.nan, 1.0, 0.1), (512, 1.0, 0.0, 0.1), (512, -math.inf, 1.0, 0.1),
                  (512, -math.pi, math.pi, 2 * math.pi / 512), (512, 0.0, 51.2, 0.1),
                  (512, 0.0, 51.3, 0.1), (512, 0.0, 51.0, 0.1), (512, 0.0, 51.1, 0.1)]
    messages = [encode_laserscan(_scan(n, a, b, inc)) for n, a, b, inc in geometries]
    batch = decode_laserscans(*_pack(messages))
    expected = [laserscan_geometry_problem(decode_laserscan(m)) is None for m in messages]
    assert laserscan_geometry_ok(batch).tolist() == expected
    assert True in expected and False in expected
