"""A rerun recording (.rrd) of one Bayesian-map run: the robot in its world, and the maps'
variables over time — Dir and Prox (BM_prox's most probable location), Lum (BM_light), the
recognised environment type with its probability, the behaviour driving and the probability of
the action it drew. rerun is imported inside the function (it is heavy and only needed here).
"""

from __future__ import annotations

import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np


def bayesmap_run_rrd(name: str, segments: np.ndarray, lamps: np.ndarray, poses: np.ndarray,
                     dt: float, series: Mapping[str, np.ndarray],
                     labels: Mapping[str, Sequence[str]] | None = None) -> bytes:
    """The recording's bytes. ``poses`` (T, 3); ``series`` name → (T,) values (NaN = not
    observed at that step); ``labels`` name → the text of each integer value (e.g. Env types),
    logged as a text line whenever the value changes."""
    import rerun as rr

    labels = labels or {}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "run.rrd"
        rec = rr.RecordingStream("robot-behaviour-pipeline", recording_id=name)
        rec.save(str(path))
        walls = np.asarray(segments, dtype=np.float64).reshape(-1, 2, 2)
        rec.log("world/map", rr.LineStrips2D(walls, colors=(90, 90, 90)), static=True)
        rec.log("world/lamps", rr.Points2D(np.asarray(lamps).reshape(-1, 2), radii=0.08,
                                           colors=(250, 200, 40)), static=True)
        rec.log("world/path", rr.LineStrips2D([poses[:, :2]], colors=(40, 120, 200),
                                              radii=0.005), static=True)
        last: dict[str, float] = {}
        for k in range(len(poses)):
            rec.set_time("step", sequence=k)
            rec.set_time("sim_time", duration=k * dt)
            x, y, th = poses[k]
            rec.log("world/robot", rr.Points2D([[x, y]], radii=0.16, colors=(40, 160, 40)))
            rec.log("world/heading", rr.Arrows2D(origins=[[x, y]],
                                                 vectors=[[0.25 * np.cos(th), 0.25 * np.sin(th)]]))
            for key, values in series.items():
                v = float(values[k])
                if np.isfinite(v):
                    rec.log(f"maps/{key}", rr.Scalars(v))
                    if key in labels and last.get(key) != v:
                        rec.log(f"maps/{key}_label", rr.TextLog(labels[key][int(v)]))
                    last[key] = v
        rec.flush()
        rec.disconnect()
        return path.read_bytes()
