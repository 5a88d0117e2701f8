"""Stage ingest_uci: the three published UCI logs -> canonical Parquet tables."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from pipeline.io.uci import ACTIONS, read_uci
from pipeline.stage import Stage

log = logging.getLogger("pipeline")
SENSOR_COUNTS = (24, 4, 2)


@dataclass(frozen=True)
class Params:
    skip_bad_rows: bool = False  # False: a malformed row stops the stage, nothing is written


def run(inputs: dict, params: Params) -> dict:
    outputs: dict = {}
    report: dict = {}
    for n in SENSOR_COUNTS:
        result = read_uci(inputs[f"uci_log_{n}"], n_sensors=n, skip_bad_rows=params.skip_bad_rows)
        for problem in result.skipped:
            log.warning("ingest_uci: skipped %s", problem)
        table = result.table
        outputs[f"uci_readings_{n}"] = table
        counts = table["action"].value_counts()
        report[str(n)] = {
            "file": str(result.path.name),
            "rows": len(table),
            "had_header": result.had_header,
            "skipped_rows": len(result.skipped),
            "skipped": result.skipped[:50],
            "duration_s": float(table["t"].iloc[-1]),
            "action_counts": {a: int(counts.get(a, 0)) for a in ACTIONS},
            "readings_min": float(np.min(table.iloc[:, 2:-1].to_numpy())),
            "readings_max": float(np.max(table.iloc[:, 2:-1].to_numpy())),
        }
    outputs["uci_ingest_report"] = report
    return outputs


STAGE = Stage(
    name="ingest_uci",
    run=run,
    inputs=tuple(f"uci_log_{n}" for n in SENSOR_COUNTS),
    outputs=(*(f"uci_readings_{n}" for n in SENSOR_COUNTS), "uci_ingest_report"),
    params_type=Params,
    description="parse the 24-, 4- and 2-sensor UCI logs into canonical tables",
)
