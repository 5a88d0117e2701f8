"""Stage ingest_narmax_demos: the NARMAX demonstration MCAPs -> scan tables, through the same
``ingest_scans`` as every real log (never the simulator's arrays)."""

from __future__ import annotations

import logging
import tempfile
from dataclasses import dataclass
from pathlib import Path

from pipeline.graph import Stage
from pipeline.io.artifacts import to_json
from pipeline.io.mcap_reader import ingest_scans

log = logging.getLogger("pipeline")


@dataclass(frozen=True)
class Params:
    odom_topic: str = "/odom"  # the demonstrations also carry /ground_truth
    pair_tolerance_s: float = 0.125  # half a 4 Hz period


def run(inputs: dict, params: Params) -> dict:
    folder = Path(inputs["narmax_demo_logs"])
    scratch = Path(tempfile.mkdtemp(prefix="ingest_narmax."))
    files: dict = {}
    summary: dict = {}
    for src in sorted(folder.glob("*.mcap")):
        dst = scratch / f"{src.stem}.parquet"
        report = ingest_scans(src, dst, odom_topic=params.odom_topic,
                              pair_tolerance_s=params.pair_tolerance_s, progress=False)
        files[dst.name] = dst
        summary[src.stem] = {k: report[k] for k in ("n_scans", "n_beams", "n_paired_cmd_vel")}
    files["demos.json"] = (folder / "demos.json").read_bytes()
    files["ingest_report.json"] = to_json(summary).encode()
    log.info("ingest_narmax_demos: %d logs, %d scans", len(summary),
             sum(s["n_scans"] for s in summary.values()))
    return {"narmax_demo_scans": files}


STAGE = Stage(
    name="ingest_narmax_demos",
    run=run,
    inputs=("narmax_demo_logs",),
    outputs=("narmax_demo_scans",),
    params_type=Params,
    description="NARMAX demonstration MCAPs -> scan tables (the real ingest path)",
)
