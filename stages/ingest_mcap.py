"""Stage ingest_mcap: every MCAP log -> a scan table (ranges, paired command, pose).

Logs are streamed (memory stays bounded however large a file is); each table is written by the
reader straight to a temporary Parquet file and moved into place with the others at the end.
"""

from __future__ import annotations

import logging
import tempfile
from dataclasses import dataclass
from pathlib import Path

import joblib

from pipeline.io.artifacts import to_json
from pipeline.io.mcap_reader import ingest_scans
from pipeline.stage import Stage

log = logging.getLogger("pipeline")


@dataclass(frozen=True)
class Params:
    scan_topic: str = ""  # empty: found by schema (sensor_msgs/msg/LaserScan)
    cmd_topic: str = ""  # empty: Twist or TwistStamped by schema
    odom_topic: str = ""  # empty: nav_msgs/msg/Odometry by schema
    pair_tolerance_s: float = 0.25
    decoder: str = "fast"
    n_jobs: int = 2


def _ingest(src: Path, dst: Path, params: Params) -> dict:
    return ingest_scans(src, dst, scan_topic=params.scan_topic or None,
                        cmd_topic=params.cmd_topic or None, odom_topic=params.odom_topic or None,
                        pair_tolerance_s=params.pair_tolerance_s, decoder=params.decoder,
                        progress=False)


def run(inputs: dict, params: Params) -> dict:
    logs = sorted(p for folder in (inputs["mcap_logs"], inputs["imported_logs"])
                  for p in Path(folder).rglob("*.mcap"))
    names = [p.name[: -len(".mcap")] for p in logs]
    if len(set(names)) != len(names):
        raise ValueError(f"two MCAP logs share a name: {sorted(names)}")
    scratch = Path(tempfile.mkdtemp(prefix="ingest_mcap."))
    targets = [scratch / f"{name}.parquet" for name in names]
    reports = joblib.Parallel(n_jobs=params.n_jobs)(
        joblib.delayed(_ingest)(src, dst, params) for src, dst in zip(logs, targets, strict=True))
    files: dict = {}
    summary: dict = {}
    for name, dst, report in zip(names, targets, reports, strict=True):
        files[dst.name] = dst
        summary[name] = report
        log.info("ingest_mcap: %s: %d scans of %s beams, %d paired with cmd_vel, %d with odometry",
                 name, report["n_scans"], report["n_beams"], report["n_paired_cmd_vel"],
                 report["n_paired_odom"])
        if report.get("truncated"):
            log.warning("ingest_mcap: %s is truncated: %s", name, report["truncated"])
    files["ingest_report.json"] = to_json(summary).encode()
    return {"scan_tables": files}


STAGE = Stage(
    name="ingest_mcap",
    run=run,
    inputs=("mcap_logs", "imported_logs"),
    outputs=("scan_tables",),
    params_type=Params,
    description="stream every MCAP log into a scan table with paired commands and poses",
)
