"""Stage import_logs: bundled ROS bags and CARMEN logs -> ROS 2 MCAP, the one log format.

Everything downstream reads MCAP, so classic logs are converted once here (and re-converted
only when a source file or the converter changes).
"""

from __future__ import annotations

import logging
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import joblib

from pipeline.io.artifacts import to_json
from pipeline.io.carmen_lines import CARMEN_SUFFIXES
from pipeline.io.convert import import_log, log_kind
from pipeline.parallel import budgeted
from pipeline.stage import Stage

log = logging.getLogger("pipeline")


@dataclass(frozen=True)
class Params:
    # Sources already bundled as MCAP (logs/mcap/) are not converted a second time.
    skip: list[str] = field(default_factory=lambda: ["leg_tracker_demo_stationary.bag"])
    compression: str = "zstd"
    n_jobs: int = 2


def _stem(path: Path) -> str:
    name = path.name
    for suffix in (*CARMEN_SUFFIXES, ".bag", ".db3"):
        if name.lower().endswith(suffix):
            return name[: -len(suffix)]
    return name


def _convert(src: Path, dst: Path, compression: str) -> dict:
    # Workers are other processes: bring their warnings back to be logged here.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        report = import_log(src, dst, compression=compression, progress=False)
    report["warnings"] = [str(w.message) for w in caught]
    return report


def run(inputs: dict, params: Params) -> dict:
    sources = sorted(
        p for folder in (inputs["ros_bags"], inputs["carmen_logs"])
        for p in Path(folder).iterdir()
        if p.name not in params.skip and log_kind(p) is not None
    )
    scratch = Path(tempfile.mkdtemp(prefix="import_logs."))
    targets = [scratch / f"{_stem(src)}.mcap" for src in sources]
    reports = joblib.Parallel(n_jobs=budgeted(params.n_jobs))(
        joblib.delayed(_convert)(src, dst, params.compression)
        for src, dst in zip(sources, targets, strict=True))
    files: dict = {}
    summary: dict = {}
    for src, dst, report in zip(sources, targets, reports, strict=True):
        files[dst.name] = dst
        # Wall-clock fields would make the report (and so every downstream hash) change.
        summary[dst.name] = {"source": src.name, **{k: v for k, v in report.items()
                                                    if k not in ("src", "dst", "seconds")}}
        for message in report["warnings"]:
            log.warning("import_logs: %s", message)
        counts = ", ".join(f"{t}: {i['count']}" for t, i in report["topics"].items())
        log.info("import_logs: %s -> %s (%s)", src.name, dst.name, counts)
        unit = "lines" if report["kind"] == "carmen" else "messages"
        for name, info in report["skipped"].items():
            log.info("import_logs: %s: skipped %d %s %s: %s", src.name, info["count"], name,
                     unit, info["reason"])
    files["import_report.json"] = to_json(summary).encode()
    return {"imported_logs": files}


STAGE = Stage(
    name="import_logs",
    run=run,
    inputs=("ros_bags", "carmen_logs"),
    outputs=("imported_logs",),
    params_type=Params,
    description="convert ROS 1/2 bags and CARMEN logs to ROS 2 MCAP",
)
