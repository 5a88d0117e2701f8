"""rerun recording of Boolean-network runs: the robots in the arena, their IR readings, the
network state as a raster over time (one row per node), wheels, step fitness, and the fitness
of every adaptation test. rerun is imported here only (its API changes between releases)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np


def write_boolnet_rrd(path: str | Path, name: str, segments: np.ndarray, trace: dict,
                      labels: Sequence[str], test_fitness: Sequence[Sequence[float]],
                      radius: float = 0.085036758) -> Path:
    import rerun as rr

    path = Path(path)
    rec = rr.RecordingStream("robot-behaviour-pipeline", recording_id=name)
    rec.save(str(path))
    walls = np.asarray(segments, dtype=np.float64).reshape(-1, 2, 2)
    rec.log("world/map", rr.LineStrips2D(walls, colors=(90, 90, 90)), static=True)
    t = trace["t"]
    steps = np.arange(len(t))
    for p, label in enumerate(labels):
        base = f"robots/{p}_{label}"
        rec.log(f"{base}/path", rr.LineStrips2D([trace["poses"][:, p, :2]], radii=0.005),
                static=True)
        n = int(trace["n_nodes"][p])
        # Nodes × time, 0/255: the whole run at once as one image.
        raster = (trace["states"][:, p, :n].T * 255).astype(np.uint8)
        rec.log(f"{base}/network_state", rr.Image(raster), static=True)
        tests = np.arange(len(test_fitness[p]))
        rec.send_columns(f"{base}/test_fitness", indexes=[rr.TimeColumn("test", sequence=tests)],
                         columns=rr.Scalars.columns(scalars=np.asarray(test_fitness[p])))
        timeline = [rr.TimeColumn("step", sequence=steps), rr.TimeColumn("sim_time",
                                                                          duration=t)]
        rec.send_columns(f"{base}/step_fitness", indexes=timeline,
                         columns=rr.Scalars.columns(scalars=trace["step_fitness"][:, p]))
        rec.send_columns(f"{base}/ir_max", indexes=timeline,
                         columns=rr.Scalars.columns(scalars=trace["readings"][:, p].max(axis=1)))
        rec.send_columns(f"{base}/world", indexes=timeline,
                         columns=rr.Points2D.columns(positions=trace["poses"][:, p, :2],
                                                     radii=np.full(len(t), radius)))
    rec.flush()
    rec.disconnect()
    return path
