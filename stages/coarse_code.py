"""Stage coarse_code: 24 sonar readings -> simplified distances (minimum over arcs).

Also checks the result against the published 4- and 2-sensor files, row by row, so a change of
arcs that no longer reproduces them is visible in the report.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from pipeline.features.coarse_coding import UCI_ARCS, arc_minima, validate_arcs
from pipeline.io.uci import sensor_matrix
from pipeline.stage import Stage

log = logging.getLogger("pipeline")


@dataclass(frozen=True)
class Params:
    # arc name -> 1-based sensor numbers; the defaults reproduce the published 4-sensor file
    arcs: dict[str, list[int]] = field(default_factory=lambda: dict(UCI_ARCS))

    def __post_init__(self) -> None:
        validate_arcs(self.arcs, 24)


def compare_with_published(coarse: np.ndarray, names: list[str], published) -> dict:
    """Row-by-row comparison of coarse-coded columns with a published table's same columns."""
    X, _ = sensor_matrix(published)
    shared = [c for c in X.columns if c in names]
    if len(published) != len(coarse) or not shared:
        return {"rows": len(published), "columns": shared, "identical": False,
                "reason": "row counts or columns differ"}
    ours = coarse[:, [names.index(c) for c in shared]]
    diff = np.abs(ours - X[shared].to_numpy())
    bad = np.flatnonzero(diff.max(axis=1) > 0)
    return {
        "rows": len(published),
        "columns": shared,
        "rows_identical": int(len(published) - len(bad)),
        "identical": bool(len(bad) == 0),
        "max_abs_diff": float(diff.max()),
        "first_mismatch_sample": int(bad[0]) if len(bad) else None,
    }


def run(inputs: dict, params: Params) -> dict:
    readings = inputs["uci_readings_24"]
    X, _ = sensor_matrix(readings)
    names = list(params.arcs)
    coarse = arc_minima(X.to_numpy(), params.arcs)
    table = readings[["sample", "t"]].copy()
    for j, name in enumerate(names):
        table[name] = coarse[:, j]
    table["action"] = readings["action"]
    check = {"arcs": {k: list(v) for k, v in params.arcs.items()}}
    for n in (4, 2):
        check[f"published_{n}"] = compare_with_published(coarse, names, inputs[f"uci_readings_{n}"])
        if not check[f"published_{n}"]["identical"]:
            log.warning("coarse_code: arcs do not reproduce the published %d-sensor file", n)
    return {"uci_coarse": table, "uci_coarse_check": check}


STAGE = Stage(
    name="coarse_code",
    run=run,
    inputs=("uci_readings_24", "uci_readings_4", "uci_readings_2"),
    outputs=("uci_coarse", "uci_coarse_check"),
    params_type=Params,
    description="minimum over sonar arcs; checked against the published simplified distances",
)
