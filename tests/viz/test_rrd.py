"""rerun recordings of closed-loop runs round-trip through rerun's own reader."""

from __future__ import annotations

import numpy as np
from rerun.chunk import RrdReader

from pipeline.viz.rrd import write_runs_rrd


def test_recording_holds_the_map_paths_and_every_step(tmp_path):
    t = np.arange(40) / 9
    paths = [np.column_stack([np.linspace(0, 1, 40), np.full(40, y)]) for y in (0.5, 1.0, 1.5)]
    segments = np.array([[0, 0, 2, 0], [2, 0, 2, 2]], dtype=float)
    path = write_runs_rrd(tmp_path / "runs.rrd", "test", segments, t, paths,
                          [True, False, True], radius=0.29)
    store = RrdReader(path).stream().collect()
    rows: dict[str, int] = {}
    for chunk in store.stream():
        rows[str(chunk.entity_path)] = rows.get(str(chunk.entity_path), 0) + chunk.num_rows
    assert {"/world/map", "/world/paths", "/world/robots"} <= set(rows)
    assert rows["/world/robots"] == 40  # one row per step
