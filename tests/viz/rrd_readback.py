"""Read a recording back with rerun's own reader: rows per entity, one component's values."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rerun.chunk import RrdReader


def rows_per_entity(path: str | Path) -> dict[str, int]:
    rows: dict[str, int] = {}
    for chunk in RrdReader(path).stream().collect().stream():
        rows[str(chunk.entity_path)] = rows.get(str(chunk.entity_path), 0) + chunk.num_rows
    return rows


def column(path: str | Path, entity: str, component: str, index: str) -> tuple[np.ndarray, list]:
    """(index values, component values) of every row of ``entity`` that has ``index``, in
    index order; ``component`` e.g. "Points2D:positions"."""
    times, values = [], []
    for chunk in RrdReader(path).stream().collect().stream():
        if str(chunk.entity_path) != entity:
            continue
        batch = chunk.to_record_batch()
        if index not in batch.schema.names or component not in batch.schema.names:
            continue
        times.append(batch.column(index).to_numpy(zero_copy_only=False))
        values.extend(batch.column(component).to_pylist())
    if not times:
        return np.zeros(0), []
    t = np.concatenate(times)
    order = np.argsort(t, kind="stable")
    return t[order], [values[i] for i in order]


def contents(path: str | Path) -> dict[str, list]:
    """Every entity's rows (without rerun's row ids, which are new on every write), sorted."""
    out: dict[str, list] = {}
    for chunk in RrdReader(path).stream().collect().stream():
        batch = chunk.to_record_batch()
        keep = [n for n in batch.schema.names if n != "rerun.controls.RowId"]
        rows = batch.select(keep).to_pylist()
        out.setdefault(str(chunk.entity_path), []).extend(rows)
    return {k: sorted(v, key=repr) for k, v in out.items()}
