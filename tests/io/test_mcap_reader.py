"""MCAP ingest on real files: the leg_tracker log, synthetic logs written with ``mcap_ros2``,
re-containered with ``mcap``'s writer, and copies damaged on purpose. No mocks."""

from __future__ import annotations

import io
import logging
import math
import struct
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from mcap.reader import make_reader
from mcap.records import Schema
from mcap.writer import CompressionType, IndexType
from mcap.writer import Writer as McapWriter
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2.writer import Writer
from rosbags.typesys import Stores, get_typestore

from pipeline.io.laserscan_cdr import LaserScan, encode_laserscan
from pipeline.io.mcap_pairing import (
    command_from_ros,
    decode_odometry,
    decode_twist,
    decode_twists,
    odometry_from_ros,
)
from pipeline.io.mcap_reader import (
    McapLogError,
    ingest_scans,
    inspect_mcap,
    open_mcap,
    read_scan_table,
    rep117_counts,
)

REAL = Path(__file__).resolve().parents[2] / "logs" / "mcap" / "leg_tracker_demo_stationary.mcap"
TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)
T0 = 1_700_000_000 * 10**9
SCAN, TWIST, ODOM = "sensor_msgs/msg/LaserScan", "geometry_msgs/msg/Twist", "nav_msgs/msg/Odometry"


# ---- writing logs -------------------------------------------------------------------------

def scan(t: float, ranges, angle_min: float = -0.5, increment: float = 0.01,
         angle_max: float | None = None) -> tuple:
    n = len(ranges)
    stamp = T0 + round(t * 1e9)
    msg = {"header": {"stamp": {"sec": stamp // 10**9, "nanosec": stamp % 10**9},
                      "frame_id": "laser"},
           "angle_min": angle_min, "angle_increment": increment,
           "angle_max": angle_min + (n - 1) * increment if angle_max is None else angle_max,
           "time_increment": 0.0, "scan_time": 0.1, "range_min": 0.1, "range_max": 10.0,
           "ranges": [float(r) for r in ranges], "intensities": []}
    return t, "/scan", SCAN, msg


def twist(v: float, w: float) -> dict:
    return {"linear": {"x": v, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": w}}


def cmd(t: float, v: float, w: float) -> tuple:
    return t, "/cmd_vel", TWIST, twist(v, w)


def odom(t: float, x: float, y: float, theta: float, v: float = 0.0, w: float = 0.0) -> tuple:
    stamp = T0 + round(t * 1e9)
    pose = {"position": {"x": x, "y": y, "z": 0.0},
            "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(theta / 2),
                            "w": math.cos(theta / 2)}}
    msg = {"header": {"stamp": {"sec": stamp // 10**9, "nanosec": stamp % 10**9},
                      "frame_id": "odom"}, "child_frame_id": "base_link",
           "pose": {"pose": pose, "covariance": [0.0] * 36},
           "twist": {"twist": twist(v, w), "covariance": [0.0] * 36}}
    return t, "/odom", ODOM, msg


def write_log(path: Path, events: list[tuple], chunk_size: int = 1 << 20) -> Path:
    """Events (t, topic, schema, message dict) in the order given, sequence = event index."""
    with path.open("wb") as f, Writer(f, chunk_size=chunk_size) as w:
        schemas: dict = {}
        for i, (t, topic, schema, msg) in enumerate(events):
            if schema not in schemas:
                text, _ = TYPESTORE.generate_msgdef(schema, ros_version=2)
                schemas[schema] = w.register_msgdef(schema, text)
            w.write_message(topic, schemas[schema], msg, log_time=T0 + round(t * 1e9),
                            publish_time=T0 + round(t * 1e9), sequence=i)
    return path


NO_SUMMARY = dict(index_types=IndexType.NONE, repeat_channels=False, repeat_schemas=False,
                  use_statistics=False, use_summary_offsets=False)


def rewrite(src: Path, dst: Path, **options) -> Path:
    """The same messages, in file order, in another container layout (``mcap.writer``)."""
    with src.open("rb") as f, dst.open("wb") as out:
        w = McapWriter(out, **options)
        w.start(profile="ros2", library="test")
        schema_ids: dict = {}
        channel_ids: dict = {}
        for schema, channel, m in make_reader(f).iter_messages(log_time_order=False):
            if schema.id not in schema_ids:
                schema_ids[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channel_ids:
                channel_ids[channel.id] = w.register_channel(
                    channel.topic, channel.message_encoding, schema_ids[schema.id])
            w.add_message(channel_ids[channel.id], log_time=m.log_time, data=m.data,
                          publish_time=m.publish_time, sequence=m.sequence)
        w.finish()
    return dst


def ingest(log: Path, out: Path | None = None, **kwargs):
    out = out or log.with_suffix(".parquet")
    report = ingest_scans(log, out, progress=False, **kwargs)
    return report, out


def assert_same_table(a: Path, b: Path, n_rows: int | None = None) -> None:
    """Bit-identical columns (NaN == NaN); ``b`` may be the first ``n_rows`` rows of ``a``."""
    ta, tb = pq.read_table(a), pq.read_table(b)
    assert ta.schema == tb.schema
    if n_rows is not None:
        ta = ta.slice(0, n_rows)
    assert ta.num_rows == tb.num_rows
    for name in ta.column_names:
        ca, cb = ta.column(name).combine_chunks(), tb.column(name).combine_chunks()
        if pa.types.is_fixed_size_list(ca.type):
            ca, cb = ca.flatten(), cb.flatten()
        if pa.types.is_floating(ca.type):
            width = np.uint32 if ca.type == pa.float32() else np.uint64
            np.testing.assert_array_equal(ca.to_numpy().view(width), cb.to_numpy().view(width),
                                          err_msg=name)
        else:
            assert ca.equals(cb), name


@pytest.fixture
def mixed_log(tmp_path: Path) -> Path:
    """300 scans of 100 beams at 10 Hz, cmd_vel at 5 Hz for the first half, odometry at 20 Hz."""
    rng = np.random.default_rng(1)
    events = []
    for k in range(600):
        t = 0.05 * k
        events.append(odom(t + 0.001, 0.1 * t, 0.0, 0.01 * t, v=0.1 if k % 3 else 0.0))
        if k % 4 == 0 and t < 15:
            events.append(cmd(t + 0.002, 0.3 + 0.01 * k, -0.2))
        if k % 2 == 0:
            ranges = rng.uniform(0.2, 9.0, 100)
            ranges[rng.random(100) < 0.3] = np.inf
            ranges[rng.random(100) < 0.02] = np.nan
            events.append(scan(t + 0.003, ranges))
    return write_log(tmp_path / "mixed.mcap", events, chunk_size=32 * 1024)


# ---- pairing --------------------------------------------------------------------------------

def test_pairing_takes_the_latest_cmd_vel_within_tolerance(tmp_path):
    log = write_log(tmp_path / "cmd.mcap", [
        cmd(0.00, 1.0, 0.1), cmd(0.10, 2.0, 0.2), scan(0.15, [1.0] * 5),
        cmd(0.16, 3.0, 0.3),  # after that scan: must not be used for it
        scan(0.30, [1.0] * 5), scan(0.50, [1.0] * 5)])  # 0.34 s after the last command
    report, out = ingest(log)
    df, _ = read_scan_table(out)
    assert list(df["cmd_source"]) == ["cmd_vel", "cmd_vel", "none"]
    np.testing.assert_array_equal(df["v"].to_numpy()[:2], [2.0, 3.0])
    np.testing.assert_array_equal(df["omega"].to_numpy()[:2], [0.2, 0.3])
    assert df[["v", "omega", "x", "y", "theta"]].iloc[2].isna().all()
    assert df[["x", "y", "theta"]].isna().all().all()  # no odometry at all
    assert (report["n_paired_cmd_vel"], report["n_paired_odom"], report["n_unpaired"]) == (2, 0, 1)


def test_pairing_falls_back_to_the_odometry_twist(tmp_path):
    events = [cmd(0.0, 5.0, 0.5)]
    for k in range(20):
        events.append(odom(0.05 * k, 0.2 * 0.05 * k, 1.0, 0.3, v=0.2, w=-0.3))
    events += [scan(0.125, [1.0] * 5), scan(0.525, [1.0] * 5), scan(1.5, [1.0] * 5)]
    report, out = ingest(write_log(tmp_path / "odom.mcap", sorted(events, key=lambda e: e[0])))
    df, _ = read_scan_table(out)
    assert list(df["cmd_source"]) == ["cmd_vel", "odom", "none"]
    assert df["v"].iloc[0] == 5.0
    assert (df["v"].iloc[1], df["omega"].iloc[1]) == (0.2, -0.3)
    assert df["x"].iloc[1] == pytest.approx(0.2 * 0.5) and df["y"].iloc[1] == 1.0
    assert df["theta"].iloc[1] == pytest.approx(0.3)
    assert df[["x", "y", "theta"]].iloc[2].isna().all()  # odometry 0.55 s old: stale
    assert report["n_paired_odom"] == 1 and report["odom_topic"] == "/odom"


def test_pairing_derives_velocity_from_poses_when_the_twist_is_zero(tmp_path):
    v, w, theta0 = 0.5, 0.5, 3.0  # straight for 2 s, then an arc through theta = pi (wraps)
    events = []
    x2, y2 = v * 2 * math.cos(theta0), v * 2 * math.sin(theta0)
    for k in range(80):
        t = 0.05 * k
        if t < 2:
            pose = (v * t * math.cos(theta0), v * t * math.sin(theta0), theta0)
        else:
            th = theta0 + w * (t - 2)
            pose = (x2 + v / w * (math.sin(th) - math.sin(theta0)),
                    y2 - v / w * (math.cos(th) - math.cos(theta0)), math.remainder(th, math.tau))
        events.append(odom(t, *pose))
        if k % 2 == 1:
            events.append(scan(t + 0.02, [1.0] * 5))
    _, out = ingest(write_log(tmp_path / "poses.mcap", events))
    df, _ = read_scan_table(out)
    assert (df["cmd_source"] == "odom").all()
    t = (df["log_time_ns"] - T0) / 1e9
    straight, turning = df[t < 2.0], df[t > 2.0]
    assert len(straight) == len(turning) == 20
    np.testing.assert_allclose(straight["v"], v, rtol=1e-6)
    np.testing.assert_allclose(straight["omega"], 0.0, atol=1e-6)
    np.testing.assert_allclose(turning["v"], v, rtol=1e-4)  # chord vs arc
    np.testing.assert_allclose(turning["omega"], w, rtol=1e-6)
    assert (turning["theta"] < 0).any()  # the heading did wrap past pi


def test_twist_stamped_commands_are_found_by_schema(tmp_path):
    stamped = {"header": {"stamp": {"sec": 1, "nanosec": 2}, "frame_id": "base_link"},
               "twist": twist(0.7, -0.4)}
    log = write_log(tmp_path / "stamped.mcap", [
        (0.0, "/nav/cmd", "geometry_msgs/msg/TwistStamped", stamped), scan(0.1, [1.0] * 5)])
    report, out = ingest(log)
    df, _ = read_scan_table(out)
    assert report["cmd_topic"] == "/nav/cmd"
    assert (df["v"].iloc[0], df["omega"].iloc[0], df["cmd_source"].iloc[0]) == (0.7, -0.4,
                                                                                 "cmd_vel")


def _cdr(schema_name: str, message: dict, little_endian: bool) -> bytes:
    """CDR bytes of a message dict: mcap_ros2 encodes (little-endian), rosbags re-encodes."""
    buffer = io.BytesIO()
    with Writer(buffer) as w:
        text, _ = TYPESTORE.generate_msgdef(schema_name, ros_version=2)
        w.write_message("/x", w.register_msgdef(schema_name, text), message, log_time=1)
    buffer.seek(0)
    data = next(make_reader(buffer).iter_messages())[2].data
    decoded = TYPESTORE.deserialize_cdr(data, schema_name)
    return bytes(TYPESTORE.serialize_cdr(decoded, schema_name, little_endian=little_endian))


def _generic(schema_name: str):
    text, _ = TYPESTORE.generate_msgdef(schema_name, ros_version=2)
    return DecoderFactory().decoder_for("cdr", Schema(id=1, name=schema_name, encoding="ros2msg",
                                                    data=text.encode()))


@pytest.mark.parametrize("little_endian", [True, False], ids=["little-endian", "big-endian"])
def test_odometry_and_twist_decoders_match_the_generic_decoder(little_endian):
    data = _cdr(ODOM, odom(1.25, 3.5, -2.0, 2.5, v=0.4, w=-0.1)[3], little_endian)
    odometry = decode_odometry(data)
    assert odometry == odometry_from_ros(_generic(ODOM)(data))
    assert (odometry.x, odometry.y, odometry.v, odometry.omega) == (3.5, -2.0, 0.4, -0.1)
    assert odometry.theta == pytest.approx(2.5)
    data = _cdr(TWIST, twist(0.4, -0.1), little_endian)
    assert decode_twist(data) == command_from_ros(_generic(TWIST)(data)) == (0.4, -0.1)


# ---- REP 117 and the real log -----------------------------------------------------------

def test_rep117_counts_are_exact(tmp_path):
    ranges = [np.inf, -np.inf, np.nan, 0.05, 20.0, 1.0, 0.1, 10.0, np.nan, np.inf]
    report, out = ingest(write_log(tmp_path / "rep117.mcap", [scan(0.0, ranges),
                                                              scan(0.1, [1.0] * 10)]))
    df, r = read_scan_table(out)
    assert list(df.loc[0, ["n_pos_inf", "n_neg_inf", "n_nan", "n_out_of_range"]]) == [2, 1, 2, 2]
    assert list(df.loc[1, ["n_pos_inf", "n_neg_inf", "n_nan", "n_out_of_range"]]) == [0, 0, 0, 0]
    assert (report["n_pos_inf"], report["n_neg_inf"], report["n_nan"],
            report["n_out_of_range"]) == (2, 1, 2, 2)
    np.testing.assert_array_equal(r[0].view(np.uint32),
                                  np.asarray(ranges, np.float32).view(np.uint32))


def test_real_log_fast_and_generic_decoders_give_identical_tables(tmp_path):
    fast, fast_out = ingest(REAL, tmp_path / "fast.parquet")
    generic, generic_out = ingest(REAL, tmp_path / "generic.parquet", decoder="generic")
    assert_same_table(fast_out, generic_out)
    assert (fast["n_scans"], fast["n_beams"], fast["scan_topic"]) == (1265, 512, "/scan")
    assert round(100 * fast["n_pos_inf"] / fast["n_readings"], 1) == 65.8
    assert round(100 * fast["n_nan"] / fast["n_readings"], 2) == 0.68
    assert fast["n_neg_inf"] == fast["n_out_of_range"] == 0
    assert fast["duration_s"] == pytest.approx(126, abs=0.5)
    assert fast["rate_hz"] == pytest.approx(10, abs=0.1)
    assert fast["read_mode"] == "index" and fast["truncated"] is None
    assert {k: v for k, v in fast.items() if k not in ("decoder", "output")} == \
        {k: v for k, v in generic.items() if k not in ("decoder", "output")}
    df, ranges = read_scan_table(fast_out)
    assert ranges.shape == (1265, 512) and ranges.dtype == np.float32
    assert df["t"].iloc[0] == 0.0 and df["t"].is_monotonic_increasing
    assert (df["angle_min"] == np.float32(-1.5707964)).all() and (df["frame_id"] == "laser").all()


def test_fast_and_generic_agree_with_commands_and_odometry(mixed_log):
    fast, fast_out = ingest(mixed_log, mixed_log.with_suffix(".fast.parquet"))
    generic, generic_out = ingest(mixed_log, mixed_log.with_suffix(".generic.parquet"),
                                  decoder="generic")
    assert_same_table(fast_out, generic_out)
    assert fast["n_paired_cmd_vel"] > 0 and fast["n_paired_odom"] > 0
    assert fast["n_paired_cmd_vel"] + fast["n_paired_odom"] + fast["n_unpaired"] == 300


# ---- containers: chunked/unchunked, compression, no summary, order ------------------------

@pytest.mark.parametrize("options", [
    dict(compression=CompressionType.ZSTD, chunk_size=8192),
    dict(compression=CompressionType.LZ4, chunk_size=8192),
    dict(compression=CompressionType.NONE, chunk_size=8192),
    dict(compression=CompressionType.ZSTD, chunk_size=8192, **NO_SUMMARY),
    dict(compression=CompressionType.NONE, use_chunking=False),
    dict(compression=CompressionType.NONE, use_chunking=False, **NO_SUMMARY),
    dict(compression=CompressionType.LZ4, index_types=IndexType.NONE),  # summary, no index
], ids=["zstd", "lz4", "none", "zstd-no-summary", "unchunked", "unchunked-no-summary",
        "lz4-summary-without-index"])
def test_every_container_layout_ingests_identically(mixed_log, tmp_path, options):
    _, reference = ingest(mixed_log, tmp_path / "reference.parquet")
    variant = rewrite(mixed_log, tmp_path / "variant.mcap", **options)
    report, out = ingest(variant)
    assert_same_table(reference, out)
    summary = "index_types" not in options or options["index_types"] != IndexType.NONE
    assert report["read_mode"] == ("index" if summary and options.get("use_chunking", True)
                                   else "linear")
    assert report["truncated"] is None and report["n_out_of_order"] == 0


def test_a_log_with_the_summary_cut_off_ingests_identically(mixed_log, tmp_path):
    summary_start = _footer_summary_start(mixed_log.read_bytes())
    cut = tmp_path / "no_footer.mcap"
    cut.write_bytes(mixed_log.read_bytes()[:summary_start])
    _, reference = ingest(mixed_log, tmp_path / "reference.parquet")
    report, out = ingest(cut)
    assert_same_table(reference, out)
    assert report["read_mode"] == "linear" and "no footer" in report["index_problem"]
    assert report["truncated"]["at_byte"] == summary_start
    assert report["truncated"]["data_complete"]  # the data section ended with DataEnd


def _footer_summary_start(data: bytes) -> int:
    return int.from_bytes(data[-8 - 20:-8 - 12], "little")  # Footer: summary_start (uint64)


@pytest.mark.parametrize("layout", ["jitter", "swapped-halves"])
def test_message_order_equals_mcaps_own_log_time_order(tmp_path, layout):
    """Chunks overlapping in time (messages written out of log-time order) merge as mcap's
    SeekingReader merges them; a linear scan can only do so for chunks in start-time order."""
    rng = np.random.default_rng(3)
    times = np.sort(rng.uniform(0, 10, 400))
    if layout == "jitter":
        times = times + rng.uniform(-0.5, 0.5, 400)
    else:  # the second half of the recording written first
        times = np.concatenate([times[200:], times[:200]])
    events = [cmd(float(t), 0.1, 0.1) if i % 3 == 0 else scan(float(t), [1.0] * 3)
              for i, t in enumerate(times)]
    source = write_log(tmp_path / "written.mcap", events, chunk_size=2048)
    for options in (dict(chunk_size=2048), dict(chunk_size=2048, **NO_SUMMARY)):
        log = rewrite(source, tmp_path / "variant.mcap", **options)
        with log.open("rb") as f:
            expected = [(m.log_time, c.topic, m.sequence)
                        for _, c, m in make_reader(f).iter_messages(log_time_order=True)]
        with open_mcap(log) as mlog:
            got = [(m.log_time, c.topic, m.sequence)
                   for c, _, m in mlog.iter_messages(lambda c, s: True)]
        assert mlog.indexed == ("index_types" not in options)
        assert sorted(got) == sorted(expected)
        if mlog.indexed or layout == "jitter":
            assert got == expected and mlog.n_out_of_order == 0
        else:
            assert mlog.n_out_of_order == 200  # the half written second, all late


def test_row_groups_bound_memory(mixed_log):
    report, out = ingest(mixed_log, row_group_size=64)
    metadata = pq.ParquetFile(out).metadata
    assert metadata.num_row_groups == report["row_groups"] == 5  # 4 x 64 + 44
    assert [metadata.row_group(i).num_rows for i in range(5)] == [64, 64, 64, 64, 44]


# ---- decoding a chunk at once: the same as one message at a time --------------------------

def _laserscan(n: int = 40, frame: str = "laser", big_endian: bool = False,
               stretch: float = 1.0, stamp: int = 0, seed: int = 0) -> bytes:
    """A LaserScan's CDR bytes; ``stretch`` != 1 makes angle_max disagree with the beams."""
    rng = np.random.default_rng(seed)
    ranges = rng.uniform(0.05, 12.0, n).astype(np.float32)
    ranges[rng.random(n) < 0.2] = np.inf
    ranges[rng.random(n) < 0.05] = np.nan
    ranges[rng.random(n) < 0.05] = -np.inf
    inc = 2.0 / (n - 1)
    return encode_laserscan(LaserScan(stamp // 10**9, stamp % 10**9, frame, -1.0,
                                      -1.0 + stretch * (n - 1) * inc, inc, 0.0, 0.1, 0.5, 9.0,
                                      ranges, np.zeros(0, np.float32)), big_endian=big_endian)


def _twist_cdr(v: float, w: float, big_endian: bool = False) -> bytes:
    order = ">" if big_endian else "<"
    return bytes([0, 0 if big_endian else 1, 0, 0]) + struct.pack(order + "6d", v, 0, 0, 0, 0, w)


def write_raw_log(path: Path, messages: list[tuple[str, int, bytes]], **options) -> Path:
    """(topic, log time, CDR bytes) messages written as they are (``mcap.writer``)."""
    schemas = {"/scan": SCAN, "/cmd_vel": TWIST, "/odom": ODOM}
    with path.open("wb") as f:
        w = McapWriter(f, **options)
        w.start(profile="ros2", library="test")
        channels = {}
        for i, (topic, log_time, data) in enumerate(messages):
            if topic not in channels:
                text, _ = TYPESTORE.generate_msgdef(schemas[topic], ros_version=2)
                channels[topic] = w.register_channel(topic, "cdr", w.register_schema(
                    schemas[topic], "ros2msg", text.encode()))
            w.add_message(channels[topic], log_time=log_time, publish_time=log_time, data=data,
                          sequence=i)
        w.finish()
    return path


@pytest.fixture
def irregular_log(tmp_path: Path) -> Path:
    """3000 scans with, inside chunks: scans of another beam count, of a wrong geometry,
    truncated, with a bad encapsulation, another frame_id, big-endian; an undecodable and
    big-endian commands; odometry instead of commands for a while; equal log times."""
    messages = []
    for i in range(3000):
        t = T0 + i * 10**7
        if i % 4 == 0 and not 2500 <= i < 2700:  # (then the odometry stands in)
            messages.append(("/cmd_vel", t - 5, _twist_cdr(0.01 * i, -0.02 * i,
                                                           big_endian=2100 <= i < 2200)))
        if i == 2000:
            messages.append(("/cmd_vel", t, b"\x00\x01\x00\x00abc"))
        if i == 2575:  # exactly the tolerance before the scan 25 later (log time t - 5)
            messages.append(("/cmd_vel", t - 5, _twist_cdr(9.0, 9.0)))
        if 2500 <= i < 2700 and i % 2:
            odometry = _cdr(ODOM, odom(0.01 * i, 0.001 * i, 0.0, 0.1,
                                       v=0.0 if i % 3 else 0.2)[3], True)
            # (twice at once: no time passed, no velocity from the poses, so no pairing)
            messages += [("/odom", t, odometry)] * (2 if i == 2651 else 1)
        scan_bytes = {700: _laserscan(60), 900: _laserscan(stretch=2.0),
                      1100: _laserscan()[:40], 1500: _laserscan(frame="lazer"),
                      1600: b"\x00\x07" + _laserscan()[2:]}.get(i)
        if scan_bytes is None:
            scan_bytes = _laserscan(frame="laser2" if 1200 <= i < 1300 else "laser",
                                    big_endian=1300 <= i < 1400, stamp=t - 10**6, seed=i)
        messages.append(("/scan", t if i % 5 else t - 5, scan_bytes))
    return write_raw_log(tmp_path / "irregular.mcap", messages, chunk_size=16384,
                         compression=CompressionType.ZSTD)


def one_by_one(monkeypatch: pytest.MonkeyPatch) -> None:
    """Turn the chunk-at-once paths off: records parsed and messages handled one by one."""
    from pipeline.io import mcap_reader, mcap_stream

    def records(self, data, pos, on_channel, wanted, *, strict, framed=True):
        return self._records_one_by_one(data, pos, on_channel, wanted, strict, framed)

    monkeypatch.setattr(mcap_stream.McapLog, "_records", records)
    monkeypatch.setattr(mcap_reader._Consumer, "batch", lambda self, batch: False)


@pytest.mark.parametrize("options", [{}, dict(row_group_size=100), dict(pair_tolerance_s=0.003)])
def test_decoding_chunks_at_once_changes_nothing(irregular_log, tmp_path, caplog, monkeypatch,
                                                 options):
    from pipeline.io import mcap_reader

    at_once = []
    batch = mcap_reader._Consumer.batch
    monkeypatch.setattr(mcap_reader._Consumer, "batch",
                        lambda self, b: at_once.append(batch(self, b)) or at_once[-1])
    with caplog.at_level(logging.WARNING):
        report, out = ingest(irregular_log, tmp_path / "at_once.parquet", **options)
    warnings = [r.getMessage() for r in caplog.records]
    assert sum(at_once) > len(at_once) / 2 and not all(at_once)  # both paths were taken
    one_by_one(monkeypatch)
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        reference, reference_out = ingest(irregular_log, tmp_path / "one_by_one.parquet",
                                          **options)
    assert_same_table(reference_out, out)
    assert [r.getMessage() for r in caplog.records] == warnings
    assert {k: v for k, v in report.items() if k != "output"} == \
        {k: v for k, v in reference.items() if k != "output"}
    assert report["n_scans"] == 2996
    reasons = [s["reason"] for s in report["skipped_scans"]]
    assert len(reasons) == 4 and "60 beams" in reasons[0] and "the angles span" in reasons[1]
    assert all(r.startswith("undecodable: CdrError") for r in reasons[2:])
    assert sum("ignored message" in w for w in warnings) == 1  # the bad command
    df, _ = read_scan_table(out)
    assert set(df["frame_id"]) == {"laser", "laser2", "lazer"}
    assert report["n_paired_cmd_vel"] > 0 and report["n_paired_odom"] > 0
    at = (df["log_time_ns"] - T0 + 10**6) // 10**7  # (the scan index)
    sources = dict(zip(at, df["cmd_source"], strict=True))
    tolerance = options.get("pair_tolerance_s", 0.25)
    assert sources[2600] == ("cmd_vel" if tolerance == 0.25 else "none")  # (odometry: 10 ms)
    assert sources[2651] == "none" and sources[2653] == "odom"


@pytest.mark.parametrize("layout", ["jitter", "swapped-halves"])
def test_decoding_chunks_at_once_keeps_the_merge_order(tmp_path, layout):
    """Overlapping chunks merged by log time (pairing depends on the order) come out the same
    whether or not chunks are decoded at once."""
    rng = np.random.default_rng(4)
    times = np.sort(rng.uniform(0, 20, 3000))
    if layout == "jitter":
        times = times + rng.uniform(-0.3, 0.3, 3000)
    else:
        times = np.concatenate([times[1500:], times[:1500]])
    messages = [("/cmd_vel", T0 + round(t * 1e9), _twist_cdr(t, -t)) if i % 3 == 0 else
                ("/scan", T0 + round(t * 1e9), _laserscan(24, seed=i))
                for i, t in enumerate(times)]
    for options in (dict(chunk_size=4096), dict(chunk_size=4096, **NO_SUMMARY)):
        log = write_raw_log(tmp_path / "overlap.mcap", messages,
                            compression=CompressionType.NONE, **options)
        report, out = ingest(log, tmp_path / "at_once.parquet", pair_tolerance_s=0.02)
        with pytest.MonkeyPatch.context() as mp:
            one_by_one(mp)
            reference, reference_out = ingest(log, tmp_path / "one_by_one.parquet",
                                              pair_tolerance_s=0.02)
        assert_same_table(reference_out, out)
        assert report["n_out_of_order"] == reference["n_out_of_order"]
        assert report["n_paired_cmd_vel"] == reference["n_paired_cmd_vel"] > 0
        assert (report["n_out_of_order"] > 0) == ("index_types" in options
                                                  and layout == "swapped-halves")


@pytest.mark.parametrize("big_endian", [False, True], ids=["little-endian", "big-endian"])
def test_twists_decoded_at_once_match_decode_twist(big_endian):
    values = [(0.25 * i, -1.5 * i) for i in range(7)] + [(math.nan, math.inf)]
    parts = [_twist_cdr(v, w, big_endian) for v, w in values]
    data = b"".join(b"junk" + p for p in parts)
    ends = np.cumsum([4 + len(p) for p in parts])
    starts = ends - np.array([len(p) for p in parts])
    v, w = decode_twists(data, starts, ends)
    expected = np.array([decode_twist(p) for p in parts])
    np.testing.assert_array_equal(v.view(np.uint64), expected[:, 0].view(np.uint64))
    np.testing.assert_array_equal(w.view(np.uint64), expected[:, 1].view(np.uint64))
    mixed = b"".join([_twist_cdr(1.0, 2.0, big_endian), _twist_cdr(1.0, 2.0, not big_endian)])
    assert decode_twists(mixed, np.array([0, 52]), np.array([52, 104])) is None
    assert decode_twists(data[:40], np.array([4]), np.array([40])) is None  # too short


def test_rep117_counts_over_a_row_group_match_the_definition():
    rng = np.random.default_rng(2)
    ranges = rng.uniform(-1.0, 12.0, (300, 64)).astype(np.float32)
    for value, share in ((np.inf, 0.2), (-np.inf, 0.05), (np.nan, 0.05)):
        ranges[rng.random(ranges.shape) < share] = value
    ranges[5] = np.float32(np.frombuffer(b"\x01\x00\xc0\xff", np.float32)[0])  # a -NaN
    r_min = rng.choice(np.array([0.1, 0.0, -np.inf, np.nan, 2.0], np.float32), 300)
    r_max = rng.choice(np.array([10.0, np.inf, np.nan, 1.0], np.float32), 300)
    for lo, hi in ((r_min, r_max), (np.full(300, np.float32(0.1)), np.full(300, np.float32(10)))):
        counts = rep117_counts(ranges, lo, hi)
        expected = [np.isposinf(ranges), np.isneginf(ranges), np.isnan(ranges),
                    np.isfinite(ranges) & ((ranges < lo[:, None]) | (ranges > hi[:, None]))]
        for got, mask in zip(counts, expected, strict=True):
            assert got.dtype == np.int32
            np.testing.assert_array_equal(got, mask.sum(axis=1))


# ---- damaged and wrong inputs ---------------------------------------------------------------

@pytest.mark.parametrize("cut", [500_000, 1_050_000, 1_600_000, 2_722_000, -10])
def test_a_truncated_real_log_ingests_its_readable_prefix(tmp_path, caplog, cut):
    data = REAL.read_bytes()
    log = tmp_path / "cut.mcap"
    log.write_bytes(data[:cut])
    _, full = ingest(REAL, tmp_path / "full.parquet")
    with caplog.at_level(logging.WARNING):
        report, out = ingest(log)
    at = report["truncated"]["at_byte"]
    assert 0 < at <= len(data[:cut]) and report["truncated"]["error"]
    assert any(str(log) in r.message and f"byte {at}" in r.message for r in caplog.records)
    assert 0 < report["n_scans"] <= 1265
    assert_same_table(full, out, n_rows=report["n_scans"])  # a valid Parquet of the prefix
    assert report["truncated"]["data_complete"] == (cut == -10)
    if cut == -10:  # only the summary lost
        assert report["n_scans"] == 1265


def test_a_log_cut_before_any_channel_is_a_clear_error(tmp_path):
    log = tmp_path / "stub.mcap"
    log.write_bytes(REAL.read_bytes()[:30])
    out = tmp_path / "out.parquet"
    with pytest.raises(McapLogError, match=r"no sensor_msgs/msg/LaserScan topic \(the file is "
                                           r"cut off at byte 8\)"):
        ingest(log, out)
    assert list(tmp_path.iterdir()) == [log]


def _flip(path: Path, offset: int) -> None:
    data = bytearray(path.read_bytes())
    data[offset] ^= 0xFF
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("options", [dict(compression=CompressionType.NONE),
                                     dict(compression=CompressionType.ZSTD),
                                     dict(compression=CompressionType.NONE, **NO_SUMMARY)],
                         ids=["uncompressed", "zstd", "no-summary"])
def test_a_flipped_byte_in_a_chunk_is_an_error_naming_file_and_offset(mixed_log, tmp_path,
                                                                        options):
    log = rewrite(mixed_log, tmp_path / "flipped.mcap", chunk_size=16384, **options)
    chunk = _chunk_offsets(log.read_bytes())[0]
    _flip(log, chunk + 200)  # inside the chunk's records
    out = tmp_path / "out.parquet"
    out.write_bytes(b"previous table")
    with pytest.raises(McapLogError, match=rf"{log}: bad Chunk record at byte {chunk}: "
                                           r"(CRCValidationError|ZstdError)"):
        ingest(log, out)
    assert out.read_bytes() == b"previous table"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([log.name, out.name,
                                                                 mixed_log.name])


def _chunk_offsets(data: bytes) -> list[int]:
    offsets, pos = [], 8
    while pos + 9 <= len(data):
        opcode, length = data[pos], int.from_bytes(data[pos + 1:pos + 9], "little")
        if opcode == 0x06:
            offsets.append(pos)
        pos += 9 + length
    return offsets


def test_unknown_schemas_are_ignored_and_reported(tmp_path):
    events = []
    for k in range(10):
        events.append((0.1 * k, "/diagnostics", "std_msgs/msg/String", {"data": f"ok {k}"}))
        events.append(scan(0.1 * k + 0.01, [1.0] * 5))
    report, out = ingest(write_log(tmp_path / "unknown.mcap", events))
    assert report["ignored_topics"] == ["/diagnostics"]
    assert report["topics"]["/diagnostics"] == {**report["topics"]["/diagnostics"],
                                                "schema": "std_msgs/msg/String", "count": 10}
    assert report["n_scans"] == 10
    channels = inspect_mcap(tmp_path / "unknown.mcap")["channels"]
    assert channels["/diagnostics"]["rate_hz"] == pytest.approx(10.0)


@pytest.mark.parametrize("summary", [True, False])
def test_a_named_missing_topic_lists_the_topics_there_are(mixed_log, tmp_path, summary):
    log = mixed_log if summary else rewrite(mixed_log, tmp_path / "bare.mcap", **NO_SUMMARY)
    out = tmp_path / "out.parquet"
    with pytest.raises(McapLogError, match=r"no topic '/front_scan' \(scan_topic\).*topics: "
                                           r"/cmd_vel \(geometry_msgs/msg/Twist\), /odom .*"
                                           r"/scan \(sensor_msgs/msg/LaserScan\)"):
        ingest(log, out, scan_topic="/front_scan")
    assert not out.exists() and not list(tmp_path.glob(".out.parquet*"))


def test_two_scan_topics_need_a_choice(tmp_path):
    events = [(0.0, "/scan_front", *scan(0.0, [1.0] * 5)[2:]),
              (0.05, "/scan_rear", *scan(0.05, [2.0] * 5)[2:])]
    log = write_log(tmp_path / "two.mcap", events)
    with pytest.raises(McapLogError, match=r"several sensor_msgs/msg/LaserScan topics.*scan_topic"):
        ingest(log)
    report, out = ingest(log, scan_topic="/scan_rear")
    assert report["ignored_topics"] == ["/scan_front"] and read_scan_table(out)[1][0, 0] == 2.0


@pytest.mark.parametrize("summary", [True, False], ids=["indexed", "no summary"])
@pytest.mark.parametrize("rear_first", [True, False])
def test_of_several_scan_topics_slash_scan_is_the_default(tmp_path, summary, rear_first):
    """A CARMEN log with a rear laser has /scan and /rear_scan: the front one is ingested."""
    events = [scan(0.1, [1.0] * 5), (0.05, "/rear_scan", *scan(0.05, [2.0] * 5)[2:])]
    log = write_log(tmp_path / "two.mcap", events[::-1] if rear_first else events)
    if not summary:
        log = rewrite(log, tmp_path / "bare.mcap", **NO_SUMMARY)
    if not summary and rear_first:  # read /rear_scan before /scan appeared: no silent switch
        with pytest.raises(McapLogError, match=r"several .* topics \(/rear_scan, /scan\)"):
            ingest(log)
        return
    report, out = ingest(log)
    assert report["scan_topic"] == "/scan" and report["ignored_topics"] == ["/rear_scan"]
    assert read_scan_table(out)[1][:, 0].tolist() == [1.0]


def test_scans_whose_ranges_do_not_fit_their_angles_are_skipped(tmp_path, caplog):
    events = [scan(0.1 * k, [1.0] * 512) for k in range(5)]
    events.append(scan(0.5, [1.0] * 512, angle_min=-math.pi / 2, increment=math.pi / 719,
                       angle_max=math.pi / 2))  # a 720-beam geometry: sequence 5
    events.append(scan(0.6, [1.0] * 256, increment=0.02))  # valid, but 256 beams: sequence 6
    events.append(scan(0.7, [1.0] * 512))
    with caplog.at_level(logging.WARNING):
        report, out = ingest(write_log(tmp_path / "geometry.mcap", events))
    assert report["n_scans"] == 6 and report["n_skipped_scans"] == 2
    assert [s["sequence"] for s in report["skipped_scans"]] == [5, 6]
    assert "512 ranges" in report["skipped_scans"][0]["reason"]
    assert "256 beams" in report["skipped_scans"][1]["reason"]
    assert any("/scan" in r.message and "sequence 5" in r.message and "geometry.mcap" in r.message
               for r in caplog.records)
    assert read_scan_table(out)[1].shape == (6, 512)


@pytest.mark.parametrize("content, match", [
    (b"", "empty file"),
    (b"timestamp,range\n1,2.5\n", r"not an MCAP file \(starts with b'timestamp,range\\n'\)"),
    (b"\x89MCA", "truncated MCAP file"),
], ids=["empty", "text", "magic-cut"])
def test_files_that_are_not_mcap_logs(tmp_path, content, match):
    log = tmp_path / "bad.mcap"
    log.write_bytes(content)
    out = tmp_path / "out.parquet"
    out.write_bytes(b"previous")
    with pytest.raises(McapLogError, match=match):
        ingest(log, out)
    assert out.read_bytes() == b"previous" and len(list(tmp_path.iterdir())) == 2


def test_a_missing_file_and_a_directory(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such file"):
        open_mcap(tmp_path / "nothere.mcap")
    with pytest.raises(McapLogError, match="is a directory"):
        open_mcap(tmp_path)


# ---- reading back and inspecting ------------------------------------------------------------

def test_read_scan_table_flattens_without_copying_rows(tmp_path, mixed_log):
    _, out = ingest(mixed_log, row_group_size=64)
    df, ranges = read_scan_table(out)
    assert ranges.shape == (300, 100) and ranges.dtype == np.float32 and ranges.flags.c_contiguous
    assert "ranges" not in df.columns and len(df) == 300
    assert df["log_time_ns"].dtype == np.int64 and df["n_nan"].dtype == np.int32
    np.testing.assert_array_equal(df["n_nan"].to_numpy(), np.isnan(ranges).sum(axis=1))
    other = tmp_path / "other.parquet"
    pq.write_table(pa.table({"a": [1]}), other)
    with pytest.raises(ValueError, match="not a scan table"):
        read_scan_table(other)


def test_inspect_the_real_log():
    info = inspect_mcap(REAL)
    assert info["channels"]["/scan"]["count"] == 1265
    assert info["channels"]["/scan"]["schema"] == SCAN
    assert info["channels"]["/scan"]["rate_hz"] == pytest.approx(10.0, abs=0.1)
    assert info["scan"]["n_beams"] == 512 and info["scan"]["range_max"] == pytest.approx(5.6)
    assert info["invalid_readings"]["frac_pos_inf"] == pytest.approx(0.658, abs=5e-4)
    assert info["invalid_readings"]["frac_nan"] == pytest.approx(0.0068, abs=5e-5)
    assert info["pairing"]["n_unpaired"] == 1265 and info["truncated"] is None


def test_progress_bar_on_a_non_tty_is_quiet(mixed_log, capsys):
    ingest_scans(mixed_log, mixed_log.with_suffix(".parquet"), progress=True)
    assert capsys.readouterr().err == ""  # tqdm(disable=None) stays off without a terminal


def test_copied_log_keeps_its_licence_and_attribution():
    folder = REAL.parent
    assert (folder / "LICENSE-leg_tracker-BSD-3-Clause.txt").exists()
    readme = (folder / "README.md").read_text()
    assert "angusleigh/leg_tracker" in readme and "BSD 3-Clause" in readme
