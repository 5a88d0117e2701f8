"""``python -m pipeline record LOG.mcap -o OUT.rrd``: the inspection recording of any log.

The log goes through the pipeline's own ingest (``ingest_scans``) and the record stage's
settings (params.toml ``[record]``): scans by danger band, safety states, the occupancy grid
when the log has poses. The file is written beside OUT and renamed into place, so a failure
leaves nothing half-written.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

log = logging.getLogger("pipeline")


def record_log(source: str | Path, output: str | Path, params, *,
               odom_topic: str | None = None) -> dict:
    """Write the recording of ``source`` (MCAP) to ``output``; returns the rows per entity."""
    from pipeline.io.artifacts import atomic_path
    from pipeline.record.options import detail_for, grid_for
    from pipeline.record.sources import read_log
    from pipeline.viz.log_rrd import write_log_rrd

    scan_log = read_log(source, odom_topic=odom_topic, params=params.danger)
    grid = grid_for(scan_log, params)
    with atomic_path(output, suffix=".rrd") as tmp:
        rows = write_log_rrd(tmp, scan_log, grid, detail_for(scan_log, params))
    for line in scan_log.notes:
        log.info("%s: %s", Path(source).name, line)
    return rows


def _cmd_record(args: argparse.Namespace) -> int:
    from pipeline.params import build, read_toml
    from pipeline.record.options import RecordParams

    raw = read_toml(args.params).get("record", {})
    params = build(RecordParams, raw, f"{args.params} [record]")
    rows = record_log(args.log, args.output, params, odom_topic=args.odom_topic)
    log.info("wrote %s: %s", args.output, ", ".join(f"{k} {v}" for k, v in rows.items()))
    return 0


def add_record_parser(sub) -> None:
    p = sub.add_parser("record", help="one MCAP log -> a rerun recording (.rrd) for inspection")
    p.add_argument("log", help="an MCAP log (other formats: `import` it first)")
    p.add_argument("-o", "--output", required=True, help="the .rrd file to write")
    p.add_argument("--odom-topic", help="the Odometry topic of the poses (default: found)")
    p.set_defaults(func=_cmd_record)
