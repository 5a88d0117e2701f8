"""`python -m pipeline inspect LOG`: what a user checks first in any supported log.

MCAP logs are inspected directly; bags and CARMEN logs are first converted (to a temporary
MCAP, exactly as `import` would) so the numbers are those the pipeline will see, and the
summary's ``import`` section states what the import read and skipped (lines or messages per
kind, with the reason) and the ``problem`` that would make `import` fail. A log that can be read
is inspected (exit 0) even then; nothing is written outside a temporary folder. UCI logs get
their own summary.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path
from typing import Any

from pipeline.features.danger import DangerParams, danger_labels, label_frequencies
from pipeline.io.convert import import_log, log_kind
from pipeline.io.mcap_reader import ingest_scans, inspect_mcap, read_scan_table
from pipeline.io.uci import ACTIONS, read_uci


def _is_uci(path: Path) -> bool:
    return path.suffix == ".data" or path.name.startswith("sensor_readings_")


def inspect_log(path: str | Path, danger: DangerParams | None = None) -> dict[str, Any]:
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such log")
    if _is_uci(path):
        result = read_uci(path)
        table = result.table
        counts = table["action"].value_counts()
        return {"file": str(path), "format": "UCI wall-following", "rows": len(table),
                "sensors": result.n_sensors, "had_header": result.had_header,
                "duration_s": float(table["t"].iloc[-1]),
                "action_counts": {a: int(counts.get(a, 0)) for a in ACTIONS}}
    with tempfile.TemporaryDirectory(prefix="inspect.") as tmp:
        mcap = path
        converted = None
        if path.suffix != ".mcap":
            if log_kind(path) is None:
                raise ValueError(f"{path}: not a log the pipeline reads (MCAP, ROS 1 .bag, "
                                 "ROS 2 .db3, CARMEN .clf/.log (.bz2, .gz), UCI .data)")
            mcap = Path(tmp) / "converted.mcap"
            converted = import_log(path, mcap, progress=False, on_empty="report")
        summary = inspect_mcap(mcap)
        summary["file"] = str(path)
        if converted is not None:
            summary["converted_from"] = converted.get("kind", log_kind(path))
            summary["import"] = {k: converted[k] for k in IMPORT_FACTS if k in converted}
        summary["danger_states"] = (
            _danger_frequencies(mcap, Path(tmp), danger or DangerParams())
            if summary["scan"]["n_scans"] else "no scans")
    return summary


#: What an import report says that a user checks before importing.
IMPORT_FACTS = ("problem", "lines", "skipped", "topics", "messages", "laser_topics",
                "laser_poses", "odometry_from", "velocity_source", "configs", "no_return",
                "range_max")


def _danger_frequencies(mcap: Path, tmp: Path, params: DangerParams) -> dict | str:
    table = tmp / "scans.parquet"
    ingest_scans(mcap, table, progress=False)
    scalars, ranges = read_scan_table(table)
    if len(scalars) == 0:
        return "no scans"
    first = scalars.iloc[0]
    try:
        labels = danger_labels(ranges, float(first.angle_min), float(first.angle_increment),
                               float(first.range_min), float(first.range_max), params)
    except ValueError as err:  # e.g. a scanner that does not cover the front 180 degrees
        return f"not labelled: {err}"
    return {which: {name: f"{f['count']} ({100 * f['share']:.1f} %)"
                    for name, f in label_frequencies(labels[column]).items()}
            for which, column in (("scan", "state"), ("left", "left_state"),
                                  ("right", "right_state"))}


def format_summary(summary: dict[str, Any], indent: int = 0) -> str:
    """Indented plain-text rendering of the nested summary."""
    lines = []
    pad = "  " * indent
    for key, value in summary.items():
        if isinstance(value, dict) and value:
            lines.append(f"{pad}{key}:")
            lines.append(format_summary(value, indent + 1))
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            lines.append(f"{pad}{key}: {len(value)} entries")
            lines.extend(f"{pad}  - {item}" for item in value[:10])
        else:
            if isinstance(value, float):
                value = "nan" if math.isnan(value) else f"{value:.6g}"
            lines.append(f"{pad}{key}: {value}")
    return "\n".join(lines)
