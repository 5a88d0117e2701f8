"""rerun recordings (.rrd) of closed-loop runs, to scrub through in the rerun viewer.

Kept behind this one module: rerun changes its API between releases (0.41 here).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import rerun as rr

GREEN, RED, GREY = (40, 160, 40), (200, 40, 40), (90, 90, 90)


def write_runs_rrd(path: str | Path, name: str, segments: np.ndarray, t: np.ndarray,
                   paths: Sequence[np.ndarray], success: Sequence[bool], radius: float,
                   every: int = 1) -> Path:
    """The map, every robot's position over time (timelines ``step`` and ``sim_time``), and
    each run's whole path coloured by success. ``paths`` are (T, 2) arrays, one per run."""
    path = Path(path)
    rec = rr.RecordingStream("robot-behaviour-pipeline", recording_id=name)
    rec.save(str(path))
    walls = np.asarray(segments, dtype=np.float64).reshape(-1, 2, 2)
    rec.log("world/map", rr.LineStrips2D(walls, colors=GREY), static=True)
    colours = [GREEN if ok else RED for ok in success]
    rec.log("world/paths", rr.LineStrips2D([np.asarray(p) for p in paths], colors=colours,
                                           radii=0.01), static=True)
    xy = np.stack([np.asarray(p) for p in paths], axis=1)  # (T, N, 2)
    for k in range(0, len(t), every):
        rec.set_time("step", sequence=k)
        rec.set_time("sim_time", duration=float(t[k]))
        rec.log("world/robots", rr.Points2D(xy[k], radii=radius, colors=colours))
    rec.flush()
    rec.disconnect()
    return path
