"""A recording of encounter lanes as one row per scan: danger features and states per side,
motion features per side, and the kind ground truth (is the nearest thing on a side a person?).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.features.danger import DangerParams, danger_features, danger_labels
from pipeline.features.scan_motion import motion_features, nearest_is_mover
from pipeline.planning.encounter_runs import LaneRecording
from pipeline.planning.encounters import PERSON_COLOUR
from pipeline.sim.geometry import COLOUR_IDS

PART_FEATURES = ("nearest", "p10", "n_close")


def danger_side_features(side: str) -> list[str]:
    return [f"{side}_{part}_{f}" for part in ("inner", "outer") for f in PART_FEATURES]


def scan_rows(ranges: np.ndarray, angles: np.ndarray, danger: DangerParams) -> pd.DataFrame:
    """Danger features and states of scans (M, B) from the front laser."""
    inc = float(angles[1] - angles[0])
    args = (float(angles[0]), inc, 0.12, 3.5, danger)
    feats = danger_features(ranges, *args)
    labels = danger_labels(ranges, *args)
    return pd.concat([feats.astype(np.float64),
                      labels[["left_state", "right_state", "state"]]], axis=1)


def recording_table(rec: LaneRecording, lags: tuple[int, ...], danger: DangerParams,
                    run_offset: int = 0) -> pd.DataFrame:
    """Rows for every robot and every step from the largest lag on."""
    T, N, B = rec.ranges.shape
    first = max(lags)
    now = rec.ranges[first:].reshape(-1, B).astype(np.float64)
    pose_now = rec.poses[first:].reshape(-1, 3)
    earlier = {lag: (rec.ranges[first - lag:T - lag].reshape(-1, B).astype(np.float64),
                     rec.poses[first - lag:T - lag].reshape(-1, 3)) for lag in lags}
    table = scan_rows(now, rec.angles, danger)
    for name, col in motion_features(now, pose_now, earlier, rec.angles,
                                     danger.view_limit_m).items():
        table[f"m_{name}"] = col
    truth = nearest_is_mover(now, rec.colours[first:].reshape(-1, B).astype(np.int64),
                             rec.angles, np.array([COLOUR_IDS[PERSON_COLOUR]]))
    for side, moving in truth.items():
        table[f"{side}_moving"] = moving
    table["run"] = np.tile(np.arange(N), T - first) + run_offset
    table["t"] = np.repeat(rec.t[first:], N)
    table["trajectory"] = np.tile([e.trajectory for e in rec.encounters], T - first)
    return table
