"""What the wayfinding robot makes of its scans at run time: the danger state of each side
(the stored per-side trees, fused by the worse side) and whether each side's obstacle moves
(the stored forest on odometry-compensated scan differences), batched over robots.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from typing import Any

import numpy as np

from pipeline.features.danger import DangerParams, danger_features
from pipeline.features.scan_motion import motion_features, side_feature_names
from pipeline.models.tree_json import TreeTable
from pipeline.planning.scan_table import danger_side_features

SIDES = ("left", "right")


class Perception:
    """``update(ranges, poses)`` once per step; returns side states (N, 2) and side moving
    flags (N, 2) (False until ``max(lags)`` earlier scans exist)."""

    def __init__(self, models: Mapping[str, Any], lags: tuple[int, ...], angles: np.ndarray,
                 danger: DangerParams | None = None) -> None:
        self.danger = {side: TreeTable(models["danger"][side]) for side in SIDES}
        self.kind = TreeTable(models["kind"])
        self.lags, self.angles = tuple(lags), np.asarray(angles)
        self.params = DangerParams() if danger is None else danger
        self.history: deque = deque(maxlen=max(self.lags) + 1)

    def reset(self) -> None:
        self.history.clear()

    def side_states(self, ranges: np.ndarray) -> np.ndarray:
        inc = float(self.angles[1] - self.angles[0])
        feats = danger_features(ranges, float(self.angles[0]), inc, 0.12, 3.5, self.params)
        return np.column_stack([
            self.danger[side].predict(feats[danger_side_features(side)].to_numpy(np.float64))
            for side in SIDES]).astype(np.int64)

    def side_moving(self, ranges: np.ndarray, poses: np.ndarray) -> np.ndarray:
        self.history.append((ranges, poses.copy()))
        if len(self.history) <= max(self.lags):
            return np.zeros((len(ranges), 2), dtype=bool)
        earlier = {lag: self.history[-1 - lag] for lag in self.lags}
        feats = motion_features(ranges, poses, earlier, self.angles, self.params.view_limit_m)
        return np.column_stack([
            self.kind.predict(np.column_stack([feats[n] for n in side_feature_names(side,
                                                                                   self.lags)]))
            for side in SIDES]).astype(bool)

    def update(self, ranges: np.ndarray, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ranges = np.asarray(ranges, dtype=np.float64)
        return self.side_states(ranges), self.side_moving(ranges, poses)
