"""Benchmark: MCAP laser-scan ingest speed against the generic ROS 2 decoder, and its memory.

1. ``mcap_laserscan_ingest_vs_generic_decoder``: 20,000 360-beam scans at 20 Hz plus cmd_vel at
   10 Hz (zstd chunks, as rosbag2 writes them). Ours: the whole ``ingest_scans(decoder="fast")``
   (read, decode, pair, count invalid readings, write Parquet). Reference: only
   ``mcap_ros2``'s generic decoder iterating the scans of the same file
   (``make_reader(...).iter_decoded_messages(topics=["/scan"])``), nothing written. So the ratio
   understates the gain over a generic pipeline, which would also have to build the table.
2. ``mcap_ingest_1gb_peak_memory``: a ~1 GB uncompressed chunked log ingested in a child
   process; peak RSS against a 500 MB budget (ratio = budget / peak: >= 1 means within budget),
   showing that memory does not grow with the log.

The logs are written with ``mcap.writer.Writer`` from one encoded scan whose stamp and ranges
bytes are patched per message, so a gigabyte takes seconds to generate.
"""

from __future__ import annotations

import json
import resource
import shutil
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
from mcap_ros2.decoder import DecoderFactory
from rosbags.typesys import Stores, get_typestore

from pipeline.io.laserscan_cdr import LaserScan, encode_laserscan
from pipeline.io.mcap_reader import ingest_scans

N_BEAMS = 360
SCAN_HZ, CMD_HZ = 20, 10
BUDGET_MB = 500.0
BIG_BYTES = 1_000_000_000
T0 = 1_700_000_000 * 10**9


def _msgdef(name: str) -> bytes:
    text, _ = get_typestore(Stores.ROS2_HUMBLE).generate_msgdef(name, ros_version=2)
    return text.encode()


def write_log(path: Path, n_scans: int, compression: CompressionType, with_cmd: bool) -> None:
    """``n_scans`` 360-beam scans (ranges cycled from a pool with inf/NaN), cmd_vel at 10 Hz."""
    rng = np.random.default_rng(0)
    pool = rng.uniform(0.2, 11.0, size=(512, N_BEAMS)).astype("<f4")
    pool[rng.random(pool.shape) < 0.3] = np.inf
    pool[rng.random(pool.shape) < 0.01] = np.nan
    template = bytearray(encode_laserscan(LaserScan(
        0, 0, "laser", -np.pi, np.pi - 2 * np.pi / N_BEAMS, 2 * np.pi / N_BEAMS, 0.0,
        1 / SCAN_HZ, 0.1, 10.0, pool[0], np.zeros(0, np.float32))))
    ranges_at = len(template) - 4 - 4 * N_BEAMS  # the ranges end before the intensities length
    stamp = struct.Struct("<iI")
    with path.open("wb") as f:
        w = Writer(f, chunk_size=1 << 20, compression=compression)
        w.start(profile="ros2", library="bench_mcap")
        scan_ch = w.register_channel("/scan", "cdr", w.register_schema(
            "sensor_msgs/msg/LaserScan", "ros2msg", _msgdef("sensor_msgs/msg/LaserScan")))
        cmd_ch = w.register_channel("/cmd_vel", "cdr", w.register_schema(
            "geometry_msgs/msg/Twist", "ros2msg", _msgdef("geometry_msgs/msg/Twist")))
        per_cmd = SCAN_HZ // CMD_HZ
        for i in range(n_scans):
            t = T0 + i * (10**9 // SCAN_HZ)
            if with_cmd and i % per_cmd == 0:
                twist = b"\x00\x01\x00\x00" + struct.pack("<6d", 0.3, 0, 0, 0, 0, 0.1 * (i % 7))
                w.add_message(cmd_ch, log_time=t - 1000, publish_time=t - 1000, data=twist,
                              sequence=i // per_cmd)
            template[4:12] = stamp.pack(t // 10**9, t % 10**9)
            template[ranges_at:ranges_at + 4 * N_BEAMS] = pool[i % len(pool)].tobytes()
            w.add_message(scan_ch, log_time=t, publish_time=t, data=bytes(template), sequence=i)
        w.finish()


def _speed(tmp: Path) -> dict:
    log = tmp / "speed.mcap"
    n = 20_000
    write_log(log, n, CompressionType.ZSTD, with_cmd=True)
    ours, reference = [], []
    for _ in range(3):  # interleaved, best of 3 each: the machine's load changes over a run
        start = time.perf_counter()
        report = ingest_scans(log, tmp / "speed.parquet", progress=False)
        ours.append(time.perf_counter() - start)
        assert report["n_scans"] == n and report["n_paired_cmd_vel"] == n, report
        start = time.perf_counter()
        with log.open("rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            count = sum(1 for _ in reader.iter_decoded_messages(topics=["/scan"]))
        reference.append(time.perf_counter() - start)
        assert count == n
    start = time.perf_counter()
    ingest_scans(log, tmp / "generic.parquet", progress=False, decoder="generic")
    generic_rate = n / (time.perf_counter() - start)
    ours_rate, reference_rate = n / min(ours), n / min(reference)
    return {"name": "mcap_laserscan_ingest_vs_generic_decoder",
            "what": f"{n:,} {N_BEAMS}-beam LaserScans + cmd_vel (zstd MCAP, "
                    f"{log.stat().st_size / 1e6:.0f} MB): ingest_scans(decoder='fast') end to end "
                    "(decode, pair, REP 117 counts, Parquet) vs mcap_ros2 "
                    "iter_decoded_messages only decoding the scans; scans/s, best of 3 each "
                    f"(the same ingest with decoder='generic': {generic_rate:,.0f} scans/s, "
                    f"{ours_rate / generic_rate:.1f}x slower than ours)",
            "ours": ours_rate, "reference": reference_rate, "unit": "scans/s",
            "ratio": ours_rate / reference_rate}


_CHILD = """
import json, resource, sys, time
from pipeline.io.mcap_reader import ingest_scans
start = time.perf_counter()
r = ingest_scans(sys.argv[1], sys.argv[2], progress=False)
print(json.dumps({"n_scans": r["n_scans"], "row_groups": r["row_groups"],
                  "seconds": time.perf_counter() - start,
                  "self_maxrss_kib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}))
"""


def _child_ingest(log: Path, out: Path) -> dict:
    done = subprocess.run([sys.executable, "-c", _CHILD, str(log), str(out)], check=True,
                          capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _memory(tmp: Path, small_log: Path) -> dict | None:
    free = shutil.disk_usage(tmp).free
    if free < 4e9:
        print(f"bench_mcap: skipping the 1 GB memory case: only {free / 1e9:.1f} GB free in {tmp}")
        return None
    log = tmp / "big.mcap"
    n = BIG_BYTES // (4 * N_BEAMS + 100)
    start = time.perf_counter()
    write_log(log, n, CompressionType.NONE, with_cmd=False)
    gen_s = time.perf_counter() - start
    before_kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    big = _child_ingest(log, tmp / "big.parquet")
    children_kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    # RUSAGE_CHILDREN is the largest of all children so far: trust it if this child set it.
    peak_mb = (children_kib if children_kib > before_kib else big["self_maxrss_kib"]) / 1024
    log.unlink()
    small = _child_ingest(small_log, tmp / "small.parquet")
    return {"name": "mcap_ingest_1gb_peak_memory",
            "what": f"peak RSS of a child process ingesting a {BIG_BYTES / 1e9:.2f} GB "
                    f"uncompressed MCAP ({big['n_scans']:,} {N_BEAMS}-beam scans, "
                    f"{big['row_groups']} row groups, {big['seconds']:.0f} s; generated in "
                    f"{gen_s:.0f} s) vs a {BUDGET_MB:.0f} MB budget; ratio = budget / peak, "
                    f">= 1 means within budget. The same child on the "
                    f"{small_log.stat().st_size / 1e6:.0f} MB log above peaks at "
                    f"{small['self_maxrss_kib'] / 1024:.0f} MB (importing numpy/pyarrow/pandas "
                    "alone: ~150 MB): memory does not grow with the log",
            "ours": peak_mb, "reference": BUDGET_MB, "unit": "MB", "ratio": BUDGET_MB / peak_mb}


def run() -> list[dict]:
    tmp = Path(tempfile.mkdtemp(prefix="bench_mcap."))
    try:
        entries = [_speed(tmp)]
        memory = _memory(tmp, tmp / "speed.mcap")
        return entries + ([memory] if memory else [])
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
