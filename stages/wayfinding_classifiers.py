"""Stage wayfinding_classifiers: the danger models and the static/moving classifier of the
wayfinding robot, trained on scans the simulator records in encounter lanes.

Recording: ``n_batches`` × ``lanes`` robots (one run each) drive corridor lanes with a static
obstacle, a person walking towards them, or both (kinds, speeds, angles, sides and offsets
drawn from the seed), turning at random; 1° front laser, noise 1 cm.
Models, validated on blocked folds by run (GroupKFold: no run in both train and test):

* danger: one decision tree per side on that side's danger features (nearest, 10th
  percentile, close beams per inner/outer part), fused by the worse side (fit_danger's
  "fused" variant), balanced classes;
* kind: is what makes a side unsafe (side state avoidance needed or dangerous) a person or
  static? A random forest on the odometry-compensated scan differences
  (``pipeline/features/scan_motion.py``), both sides pooled (mirror-named features).

The final models (trained on every run) are stored as JSON tree tables
(``pipeline/models/tree_json.py``).

Camera (artifact ``wayfinding_camera``): the point-of-view image (``pipeline/sim/camera.py``,
54° field of view) of every ``camera_every``-th step of the same runs, split into left and
right halves; per half a random forest on image features only
(``pipeline/features/camera_image.py``: pooled pixels, floor-line edges, hue shares), against
the laser trees and fused with them by averaging, accuracy weighting and stacking, on the same
blocked folds (``pipeline/evaluation/camera_danger.py``). The final camera models (every camera
row) are stored in the same artifact as JSON tables (``models``: per side the laser tree, the
image forest and their fusion, ``pipeline/models/camera_danger.py``); the loop reads them when
``[wayfinding_closed_loop] perception = "fused"``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pipeline.params import check_full_sizes
from pipeline.stage import Stage

log = logging.getLogger("pipeline")
STATE_NAMES = ("not_in_view", "in_view_safe", "avoidance_needed", "dangerous", "terminal")


@dataclass(frozen=True)
class Params:
    seed: int = 0
    n_batches: int = 2
    lanes: int = 40
    duration_s: float = 8.0
    dt: float = 0.1
    wiggle: float = 0.6
    lags: list[int] = field(default_factory=lambda: [1, 3])
    n_folds: int = 5
    n_estimators: int = 20
    min_samples_leaf: int = 3
    camera_width: int = 64
    camera_height: int = 32
    camera_blocks: int = 4
    camera_rows: int = 8
    camera_every: int = 2
    camera_estimators: int = 20
    inner_folds: int = 3
    camera_fusion: str = "stacked"  # the stored camera models' fusion for the loop
    kind_threshold: str = "inner"  # "inner": P(moving) cut chosen on inner folds; "half": 0.5
    full: dict[str, Any] = field(default_factory=dict)  # the sizes of `pipeline full`

    def __post_init__(self) -> None:
        check_full_sizes(self, "wayfinding_classifiers")
        if min(self.n_batches, self.lanes, self.n_folds, self.n_estimators, self.camera_every,
               self.camera_estimators) < 1:
            raise ValueError("n_batches, lanes, n_folds, n_estimators, camera_every and "
                             "camera_estimators must be >= 1")
        if self.inner_folds < 2:
            raise ValueError(f"inner_folds must be >= 2, got {self.inner_folds}")
        if self.camera_width % (2 * self.camera_blocks) or \
                self.camera_height % (2 * self.camera_rows):
            raise ValueError(
                f"camera_width {self.camera_width} must split into 2 halves of camera_blocks "
                f"{self.camera_blocks} strips, camera_height {self.camera_height} into "
                f"2 x camera_rows {self.camera_rows} bands")
        if self.camera_fusion not in ("average", "weighted", "stacked"):
            raise ValueError(f"camera_fusion must be average, weighted or stacked, got "
                             f"{self.camera_fusion!r}")
        if self.kind_threshold not in ("inner", "half"):
            raise ValueError(f"kind_threshold must be 'inner' or 'half', got "
                             f"{self.kind_threshold!r}")
        if not self.lags or min(self.lags) < 1:
            raise ValueError(f"lags must be positive step counts, got {self.lags}")


def record_table(params: Params):
    """The training table: one row per scan of every recorded run."""
    return record(params, camera=False)[0]


def record(params: Params, camera: bool = True):
    """The training table and, with ``camera``, the camera features of its rows
    (``pipeline.planning.lane_camera.lane_camera_features`` keys, one row per table row)."""
    import pandas as pd

    from pipeline.features.danger import DangerParams
    from pipeline.planning.encounter_runs import drive_lanes
    from pipeline.planning.encounters import random_encounters
    from pipeline.planning.lane_camera import lane_camera_features
    from pipeline.planning.scan_table import recording_table
    from pipeline.sim.camera import ColumnCamera

    rng = np.random.default_rng(params.seed)
    view = ColumnCamera(width=params.camera_width, height=params.camera_height)
    tables, features = [], []
    for b in range(params.n_batches):
        rec = drive_lanes(random_encounters(rng, params.lanes), params.duration_s, params.dt,
                          rng, wiggle=params.wiggle)
        tables.append(recording_table(rec, tuple(params.lags), DangerParams(),
                                      run_offset=b * params.lanes))
        if camera:
            features.append(lane_camera_features(rec, view, params.duration_s, max(params.lags),
                                                 params.camera_blocks, params.camera_rows))
    table = pd.concat(tables, ignore_index=True)
    if not camera:
        return table, None
    return table, {k: np.vstack([f[k] for f in features]) for k in features[0]}


def camera_study(table, camera: dict, params: Params) -> dict:
    """Camera against laser per side and their fusions (``pipeline/evaluation/
    camera_danger.py``), on every ``camera_every``-th step's rows."""
    from sklearn.ensemble import RandomForestClassifier
    from sklearn.tree import DecisionTreeClassifier

    from pipeline.evaluation.camera_danger import class_scores, compare
    from pipeline.features.camera_image import depth_feature_names, image_feature_names
    from pipeline.features.danger import classify_nearest
    from pipeline.planning.scan_table import danger_side_features

    step = np.rint(table["t"].to_numpy() / params.dt).astype(int)
    rows = np.flatnonzero(step % params.camera_every == 0)
    sub = table.iloc[rows]
    scores = compare(
        laser_X={s: sub[danger_side_features(s)].to_numpy() for s in ("left", "right")},
        image_X={s: camera[f"{s}_image"][rows] for s in ("left", "right")},
        depth_X={s: camera[f"{s}_depth"][rows] for s in ("left", "right")},
        side_y={s: sub[f"{s}_state"].to_numpy() for s in ("left", "right")},
        scan_y=sub["state"].to_numpy(), runs=sub["run"].to_numpy(), n_folds=params.n_folds,
        inner_folds=params.inner_folds,
        laser_model=lambda: DecisionTreeClassifier(class_weight="balanced",
                                                   random_state=params.seed),
        camera_model=lambda: RandomForestClassifier(
            params.camera_estimators, min_samples_leaf=params.min_samples_leaf,
            class_weight="balanced", random_state=params.seed, n_jobs=1),
        seed=params.seed)
    # what the camera's 54 degrees can tell at best: the inner part's thresholds on the exact
    # nearest distance within the view (the depth features' half minimum; no model)
    view = {s: classify_nearest(camera[f"{s}_depth"][rows, -2], "inner").astype(int)
            for s in ("left", "right")}
    scores["sides"] = {s: {**scores["sides"][s], "view_state": class_scores(
        sub[f"{s}_state"].to_numpy(), view[s])} for s in ("left", "right")}
    scores["scan"]["view_state"] = class_scores(sub["state"].to_numpy(),
                                                np.maximum(view["left"], view["right"]))
    models = camera_models(sub, camera, rows, params)
    return {**scores, "models": models, "n_rows": len(rows), "every": params.camera_every,
            "image": [params.camera_width, params.camera_height], "fov_deg": 54.0,
            "n_image_features": len(image_feature_names(params.camera_blocks,
                                                        params.camera_rows)),
            "depth_features": depth_feature_names(params.camera_blocks)}


def camera_models(sub, camera: dict, rows: np.ndarray, params: Params) -> dict:
    """The stored camera models: per side the laser tree and the image forest fused
    (:class:`~pipeline.models.source_fusion.SourceFusionClassifier`, inner folds by run), fit
    on every camera row, as JSON tables (:mod:`pipeline.models.camera_danger`)."""
    from sklearn.ensemble import RandomForestClassifier
    from sklearn.tree import DecisionTreeClassifier

    from pipeline.features.camera_image import image_feature_names
    from pipeline.models.camera_danger import fusion_to_dict
    from pipeline.models.source_fusion import SourceFusionClassifier
    from pipeline.planning.scan_table import danger_side_features

    image_names = image_feature_names(params.camera_blocks, params.camera_rows)
    laser_names = [f"f{i}" for i in range(len(danger_side_features("left")))]
    sides = {}
    for side in ("left", "right"):
        laser_X = sub[danger_side_features(side)].to_numpy()
        X = np.hstack([laser_X, camera[f"{side}_image"][rows]])
        n = laser_X.shape[1]
        fused = SourceFusionClassifier(
            [("laser", DecisionTreeClassifier(class_weight="balanced",
                                              random_state=params.seed), range(n)),
             ("camera", RandomForestClassifier(
                 params.camera_estimators, min_samples_leaf=params.min_samples_leaf,
                 class_weight="balanced", random_state=params.seed, n_jobs=1),
              range(n, X.shape[1]))],
            fusion=params.camera_fusion, inner_folds=params.inner_folds,
            random_state=params.seed).fit(X, sub[f"{side}_state"].to_numpy(),
                                          groups=sub["run"].to_numpy())
        sides[side] = fusion_to_dict(fused, laser_names, image_names)
    return {"fusion": params.camera_fusion, "sides": sides,
            "image": [params.camera_width, params.camera_height],
            "blocks": params.camera_blocks, "rows": params.camera_rows,
            "laser_features": danger_side_features("side"),
            "image_features": image_names}


def kind_rows(table, lags: tuple[int, ...]):
    """Pooled side rows whose side state is avoidance needed or dangerous: X, y (moving), run."""
    from pipeline.features.scan_motion import side_feature_names

    xs, ys, groups = [], [], []
    for side in ("left", "right"):
        sel = table[f"{side}_state"].isin([2, 3]).to_numpy()
        xs.append(table.loc[sel, [f"m_{n}" for n in side_feature_names(side, lags)]].to_numpy())
        ys.append(table.loc[sel, f"{side}_moving"].to_numpy())
        groups.append(table.loc[sel, "run"].to_numpy())
    return np.vstack(xs), np.concatenate(ys), np.concatenate(groups)


def kind_cut(make_model, X: np.ndarray, y: np.ndarray, groups: np.ndarray,
             inner_folds: int) -> float:
    """The P(moving) cut that maximises the smaller of the two classes' recalls on inner
    out-of-fold predictions of the training rows (GroupKFold by run): the target is per class,
    and the forest's 0.5 favours the far larger static class. Only training rows are seen."""
    from sklearn.model_selection import GroupKFold

    proba = np.empty(len(y))
    for train, test in GroupKFold(inner_folds).split(X, y, groups):
        proba[test] = _moving_proba(make_model().fit(X[train], y[train]), X[test])
    cuts = np.linspace(0.05, 0.95, 91)
    worst = [min(np.mean(proba[~y] < c), np.mean(proba[y] >= c)) for c in cuts]
    return float(cuts[int(np.argmax(worst))])


def _moving_proba(model, X: np.ndarray) -> np.ndarray:
    classes = list(model.classes_)
    if True not in classes:
        return np.zeros(len(X))
    return model.predict_proba(X)[:, classes.index(True)]


def _recalls(y_true: np.ndarray, y_pred: np.ndarray, names) -> dict:
    return {name: (float(np.mean(y_pred[y_true == k] == k)) if np.any(y_true == k) else None)
            for k, name in enumerate(names)}


def run(inputs: dict, params: Params) -> dict:
    from sklearn.ensemble import RandomForestClassifier
    from sklearn.model_selection import GroupKFold
    from sklearn.tree import DecisionTreeClassifier

    from pipeline.features.scan_motion import side_feature_names
    from pipeline.models.danger_fusion import SideFusionClassifier, label_states
    from pipeline.models.tree_json import forest_to_dict
    from pipeline.planning.scan_table import danger_side_features

    lags = tuple(params.lags)
    table, camera = record(params)
    folds = GroupKFold(params.n_folds)

    def danger_model():
        return SideFusionClassifier(
            DecisionTreeClassifier(class_weight="balanced", random_state=params.seed),
            danger_side_features("left"), danger_side_features("right"))

    Y = table[["left_state", "right_state", "state"]].to_numpy()
    predicted = np.empty(len(table), dtype=int)
    for train, test in folds.split(table, groups=table["run"]):
        predicted[test] = danger_model().fit(table.iloc[train], Y[train]).predict(table.iloc[test])

    def kind_model():
        return RandomForestClassifier(params.n_estimators, min_samples_leaf=params.min_samples_leaf,
                                      class_weight="balanced", random_state=params.seed, n_jobs=1)

    X, y, groups = kind_rows(table, lags)
    y = y.astype(bool)
    kind_pred = np.empty_like(y)
    cuts = []
    for train, test in folds.split(X, y, groups):
        cut = (kind_cut(kind_model, X[train], y[train], groups[train], params.inner_folds)
               if params.kind_threshold == "inner" else 0.5)
        cuts.append(cut)
        kind_pred[test] = _moving_proba(kind_model().fit(X[train], y[train]), X[test]) >= cut
    kind_recall = _recalls(y.astype(int), kind_pred.astype(int), ("static", "moving"))

    final_danger = danger_model().fit(table, Y)
    names = [f"f{i}" for i in range(len(danger_side_features("left")))]
    to_states = {"left": final_danger.left_model_, "right": final_danger.right_model_}
    danger_tables = {}
    for side, model in to_states.items():
        entry = forest_to_dict(model, names)
        entry["classes"] = label_states(np.asarray(entry["classes"])).tolist()
        danger_tables[side] = entry
    kind_table = forest_to_dict(kind_model().fit(X, y), side_feature_names("side", lags))
    kind_table["classes"] = [int(c) for c in kind_table["classes"]]
    # the loop's cut on P(moving), chosen on inner folds of all the rows (as in each fold)
    kind_table["moving_cut"] = (kind_cut(kind_model, X, y, groups, params.inner_folds)
                                if params.kind_threshold == "inner" else 0.5)
    counts = np.bincount(Y[:, 2], minlength=5)
    out = {
        "danger": {"per_class_recall": _recalls(Y[:, 2], predicted, STATE_NAMES),
                   "accuracy": float(np.mean(predicted == Y[:, 2])),
                   "state_counts": dict(zip(STATE_NAMES, counts.tolist(), strict=True))},
        "kind": {"per_class_recall": kind_recall, "n_static": int(np.sum(~y)),
                 "threshold": params.kind_threshold, "fold_cuts": [round(c, 4) for c in cuts],
                 "moving_cut": kind_table["moving_cut"],
                 "n_moving": int(np.sum(y)), "accuracy": float(np.mean(kind_pred == y))},
        "n_scans": len(table), "n_runs": int(table["run"].nunique()), "n_folds": params.n_folds,
        "lags": list(lags), "dt": params.dt,
        "models": {"danger": danger_tables, "kind": kind_table,
                   "danger_features": danger_side_features("side")},
    }
    log.info("wayfinding_classifiers: danger recall %s; kind recall %s",
             out["danger"]["per_class_recall"], kind_recall)
    # its own artifact: the loop's stages read the laser models and need not re-run for it
    return {"wayfinding_classifiers": out, "wayfinding_camera": camera_study(table, camera, params)}


STAGE = Stage(
    name="wayfinding_classifiers",
    run=run,
    inputs=(),
    outputs=("wayfinding_classifiers", "wayfinding_camera"),
    params_type=Params,
    description="wayfinding: danger models and static/moving classifier on simulated lanes; "
                "camera models against and fused with the laser",
)

if __name__ == "__main__":  # --full: the sizes of its params.toml [.full] table
    from pipeline.full_size import main

    main(STAGE.name)
