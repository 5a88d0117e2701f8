"""The wayfinding robot's camera danger models as a stored artifact: per image half a forest on
the image features (``pipeline/features/camera_image.py``) and its fusion with that side's
laser tree (averaging, accuracy weighting, stacking: :mod:`pipeline.models.source_fusion`),
written as plain JSON (forest tables of :mod:`pipeline.models.tree_json`, the stacker's
logistic-regression coefficients, the weights) and read back without scikit-learn's pickles.

:func:`fusion_to_dict` stores a fitted :class:`~pipeline.models.source_fusion.
SourceFusionClassifier` whose sources are ``laser`` (a tree on the side's laser danger
features) and ``camera`` (a forest on the half's image features); :class:`CameraDanger`
predicts from the stored tables: :meth:`CameraDanger.camera_proba` from image features alone,
:meth:`CameraDanger.fused_proba` from laser and image features, with the stored ``fusion``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from pipeline.models.source_fusion import FUSIONS, last_argmax
from pipeline.models.tree_json import TreeTable, forest_to_dict

SIDES = ("left", "right")


def fusion_to_dict(fused: Any, laser_names: list[str], image_names: list[str]) -> dict:
    """JSON-ready tables of a fitted two-source (laser, camera) SourceFusionClassifier."""
    names = [s[0] for s in fused.sources]
    if names != ["laser", "camera"]:
        raise ValueError(f"expected sources ('laser', 'camera'), got {names}")
    laser, camera = fused.models_
    meta = fused.meta_model_
    return {
        "classes": [int(c) for c in fused.classes_],
        "laser": {**forest_to_dict(laser, laser_names),
                  "classes": [int(c) for c in laser.classes_]},
        "camera": {**forest_to_dict(camera, image_names),
                   "classes": [int(c) for c in camera.classes_]},
        "weights": [float(w) for w in fused.weights_],
        "inner_accuracy": {k: float(v) for k, v in fused.inner_accuracy_.items()},
        "stacker": {"coef": np.asarray(meta.coef_).tolist(),
                    "intercept": np.asarray(meta.intercept_).tolist(),
                    "classes": [int(c) for c in meta.classes_]},
    }


class CameraDanger:
    """Per-side camera and fused danger models from their stored tables
    (``{"fusion": name, "sides": {side: fusion_to_dict(...)}, ...}``)."""

    def __init__(self, tables: Mapping[str, Any]) -> None:
        self.fusion = str(tables.get("fusion", "stacked"))
        if self.fusion not in FUSIONS:
            raise ValueError(f"fusion must be one of {FUSIONS}, got {self.fusion!r}")
        self.sides: dict[str, dict[str, Any]] = {}
        for side in SIDES:
            t = tables["sides"][side]
            self.sides[side] = {
                "classes": np.asarray(t["classes"], dtype=np.int64),
                "laser": TreeTable(t["laser"]), "camera": TreeTable(t["camera"]),
                "weights": np.asarray(t["weights"], dtype=np.float64),
                "coef": np.asarray(t["stacker"]["coef"], dtype=np.float64),
                "intercept": np.asarray(t["stacker"]["intercept"], dtype=np.float64),
                "stacker_classes": np.asarray(t["stacker"]["classes"], dtype=np.int64)}

    @staticmethod
    def _over(classes: np.ndarray, model: TreeTable, X: np.ndarray) -> np.ndarray:
        out = np.zeros((len(X), len(classes)))
        out[:, np.searchsorted(classes, model.classes_)] = model.predict_proba(X)
        return out

    def camera_proba(self, side: str, image_X: np.ndarray) -> np.ndarray:
        m = self.sides[side]
        return self._over(m["classes"], m["camera"], image_X)

    def laser_proba(self, side: str, laser_X: np.ndarray) -> np.ndarray:
        m = self.sides[side]
        return self._over(m["classes"], m["laser"], laser_X)

    def fused_proba(self, side: str, laser_X: np.ndarray, image_X: np.ndarray,
                    fusion: str | None = None) -> np.ndarray:
        """(n, classes) probabilities of ``fusion`` (default: the stored one)."""
        m = self.sides[side]
        probas = [self.laser_proba(side, laser_X), self.camera_proba(side, image_X)]
        fusion = fusion or self.fusion
        if fusion == "average":
            return np.mean(probas, axis=0)
        if fusion == "weighted":
            return np.tensordot(m["weights"], np.asarray(probas), axes=1)
        z = np.hstack(probas) @ m["coef"].T + m["intercept"]
        if z.shape[1] == 1:  # a binary stacker
            z = np.hstack([-z, z])
        z = np.exp(z - z.max(axis=1, keepdims=True))
        p = z / z.sum(axis=1, keepdims=True)
        out = np.zeros((len(p), len(m["classes"])))
        out[:, np.searchsorted(m["classes"], m["stacker_classes"])] = p
        return out

    def predict(self, side: str, laser_X: np.ndarray, image_X: np.ndarray,
                fusion: str | None = None) -> np.ndarray:
        """Side states (n,) of the fused models (ties to the more dangerous state)."""
        return self.sides[side]["classes"][last_argmax(
            self.fused_proba(side, laser_X, image_X, fusion))]

    def predict_camera(self, side: str, image_X: np.ndarray) -> np.ndarray:
        return self.sides[side]["classes"][last_argmax(self.camera_proba(side, image_X))]
