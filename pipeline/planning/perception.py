"""What the wayfinding robot makes of its scans at run time: the danger state of each side
(the stored per-side trees, fused by the worse side) and whether each side's obstacle moves
(the stored forest on odometry-compensated scan differences), batched over robots.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from typing import Any

import numpy as np

from pipeline.features.danger import (
    DangerParams,
    _nearest,
    _part_distances,
    _row_percentile,
    classify_nearest,
)
from pipeline.features.scan_motion import motion_features, side_feature_names
from pipeline.models.tree_json import TreeTable
from pipeline.planning.scan_table import danger_side_features

SIDES = ("left", "right")


def danger_feature_arrays(ranges: np.ndarray, angles: np.ndarray,
                          params: DangerParams) -> dict[str, np.ndarray]:
    """:func:`~pipeline.features.danger.danger_features` of front-laser scans as plain
    arrays: the same numbers without building a DataFrame (3 ms a call, the loop's largest
    cost for a few robots)."""
    parts, _ = _part_distances(ranges, float(angles[0]), float(angles[1] - angles[0]), 0.12,
                               3.5, params, 0.0)
    view, out = params.view_limit_m, {}
    for part, Dp in parts.items():
        out[f"{part}_nearest"] = np.minimum(_nearest(Dp), view)
        out[f"{part}_p{params.percentile:g}"] = _row_percentile(np.minimum(Dp, view),
                                                               params.percentile, view)
        out[f"{part}_n_close"] = (Dp < params.close_m).sum(axis=1).astype(np.float64)
    return out


def true_side_states(ranges: np.ndarray, angles: np.ndarray,
                     params: DangerParams) -> np.ndarray:
    """(N, 2) left/right danger states of front-laser scans, as
    :func:`~pipeline.features.danger.danger_labels` gives them, without a DataFrame."""
    parts, _ = _part_distances(ranges, float(angles[0]), float(angles[1] - angles[0]), 0.12,
                               3.5, params, 0.0)
    state = {p: classify_nearest(_nearest(D), p.split("_")[1], params) for p, D in parts.items()}
    return np.column_stack([np.maximum(state[f"{side}_inner"], state[f"{side}_outer"])
                            for side in SIDES]).astype(np.int64)


class SimCamera:
    """The point-of-view camera (``pipeline/sim/camera.py``) of every robot of a running
    :class:`~pipeline.sim.batch.BatchSim`, featurised per image half as the classifiers stage
    featurised its lanes (``pipeline/features/camera_image.py``): :meth:`features` reads the
    simulator's state of this step (call it after ``sim.sense()``, before ``sim.step``)."""

    def __init__(self, sim, scene, width: int = 64, height: int = 32, blocks: int = 4,
                 rows: int = 8) -> None:
        from pipeline.sim.camera import ColumnCamera

        self.sim, self.scene = sim, scene
        self.view = ColumnCamera(width=width, height=height)
        self.blocks, self.rows = blocks, rows

    def features(self) -> dict[str, np.ndarray]:
        from pipeline.features.camera_image import half_features, halves

        sim = self.sim
        movers = None
        if sim.movers.count:
            pos = sim.movers.positions[sim.world_of]                  # (N, K, 2)
            radii = np.broadcast_to(sim.movers.radii, pos.shape[:2])[..., None]
            movers = np.concatenate([pos, radii], axis=-1)
        dist, ids = self.view.cast_many(self.scene, sim.poses, movers, sim.movers.colours)
        images = self.view.render(dist, self.view.colours(ids))
        return {side: half_features(half, self.blocks, self.rows)
                for side, half in halves(images).items()}


class Perception:
    """``update(ranges, poses)`` once per step; returns side states (N, 2) and side moving
    flags (N, 2) (False until ``max(lags)`` earlier scans exist). With ``camera`` (a
    :class:`~pipeline.models.camera_danger.CameraDanger`) and ``camera_source`` (a
    :class:`SimCamera`), the side states are the stored laser + camera fusion's."""

    def __init__(self, models: Mapping[str, Any], lags: tuple[int, ...], angles: np.ndarray,
                 danger: DangerParams | None = None, camera=None,
                 camera_source: SimCamera | None = None) -> None:
        self.danger = {side: TreeTable(models["danger"][side]) for side in SIDES}
        self.kind = TreeTable(models["kind"])
        cut = models["kind"].get("moving_cut")
        self.moving_cut = None if cut is None else float(cut)
        self.lags, self.angles = tuple(lags), np.asarray(angles)
        self.params = DangerParams() if danger is None else danger
        self.history: deque = deque(maxlen=max(self.lags) + 1)
        self.camera, self.camera_source = camera, camera_source
        if (camera is None) != (camera_source is None):
            raise ValueError("the fused perception needs both camera models and a camera")

    def reset(self) -> None:
        self.history.clear()

    def side_states(self, ranges: np.ndarray) -> np.ndarray:
        feats = danger_feature_arrays(ranges, self.angles, self.params)
        if self.camera is not None:
            image = self.camera_source.features()
            return np.column_stack([
                self.camera.predict(side, np.column_stack([feats[n] for n in
                                                           danger_side_features(side)]),
                                    image[side])
                for side in SIDES]).astype(np.int64)
        return np.column_stack([
            self.danger[side].predict(np.column_stack([feats[n] for n in
                                                       danger_side_features(side)]))
            for side in SIDES]).astype(np.int64)

    def side_moving(self, ranges: np.ndarray, poses: np.ndarray) -> np.ndarray:
        self.history.append((ranges, poses.copy()))
        if len(self.history) <= max(self.lags):
            return np.zeros((len(ranges), 2), dtype=bool)
        earlier = {lag: self.history[-1 - lag] for lag in self.lags}
        feats = motion_features(ranges, poses, earlier, self.angles, self.params.view_limit_m)
        return np.column_stack([
            self._moving(np.column_stack([feats[n] for n in side_feature_names(side,
                                                                              self.lags)]))
            for side in SIDES]).astype(bool)

    def _moving(self, X: np.ndarray) -> np.ndarray:
        """Moving where P(moving) reaches the stored cut (``moving_cut``, chosen on inner
        folds by the classifiers stage; a table without one: the forest's vote)."""
        if self.moving_cut is None:
            return self.kind.predict(X).astype(bool)
        classes = list(self.kind.classes_)
        if 1 not in classes:
            return np.zeros(len(X), dtype=bool)
        return self.kind.predict_proba(X)[:, classes.index(1)] >= self.moving_cut

    def update(self, ranges: np.ndarray, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ranges = np.asarray(ranges, dtype=np.float64)
        return self.side_states(ranges), self.side_moving(ranges, poses)
