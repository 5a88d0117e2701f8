"""Decision trees and forests as JSON tables, predicted with numpy alone.

Why: models are stored without pickle, and the wayfinding loop classifies every robot's scan
at every step; walking the node arrays for all rows at once (one gather per tree level) takes
microseconds per scan, far below scikit-learn's per-call overhead.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np


def tree_to_dict(tree: Any) -> dict[str, Any]:
    """One fitted scikit-learn tree (``estimator.tree_``) as lists: node arrays and leaf
    class probabilities."""
    t = tree.tree_
    value = t.value[:, 0, :]
    proba = value / np.maximum(value.sum(axis=1, keepdims=True), 1e-300)
    return {"left": t.children_left.tolist(), "right": t.children_right.tolist(),
            "feature": t.feature.tolist(), "threshold": t.threshold.tolist(),
            "proba": np.round(proba, 6).tolist()}


def forest_to_dict(model: Any, feature_names: Sequence[str]) -> dict[str, Any]:
    """A fitted DecisionTreeClassifier or RandomForestClassifier, with its classes and the
    feature order its input columns must have."""
    trees = getattr(model, "estimators_", [model])
    return {"classes": [c.item() if hasattr(c, "item") else c for c in model.classes_],
            "feature_names": list(feature_names), "trees": [tree_to_dict(t) for t in trees]}


class TreeTable:
    """Predicts from :func:`forest_to_dict` output: mean of the trees' leaf probabilities."""

    def __init__(self, table: Mapping[str, Any]) -> None:
        self.classes_ = np.asarray(table["classes"])
        self.feature_names = list(table["feature_names"])
        self.trees = []
        for t in table["trees"]:
            arrays = {k: np.asarray(t[k]) for k in ("left", "right", "feature", "threshold")}
            arrays["proba"] = np.asarray(t["proba"], dtype=np.float64)
            arrays["feature"] = np.maximum(arrays["feature"], 0)  # leaves: -2, never read
            self.trees.append(arrays)

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != len(self.feature_names):
            raise ValueError(f"expected (n, {len(self.feature_names)}) inputs in the order "
                             f"{self.feature_names}, got shape {X.shape}")
        rows = np.arange(len(X))
        out = np.zeros((len(X), len(self.classes_)))
        for t in self.trees:
            node = np.zeros(len(X), dtype=np.int64)
            while True:
                inner = t["left"][node] >= 0
                if not inner.any():
                    break
                go_left = X[rows, t["feature"][node]] <= t["threshold"][node]
                child = np.where(go_left, t["left"][node], t["right"][node])
                node = np.where(inner, child, node)
            out += t["proba"][node]
        return out / len(self.trees)

    def predict(self, X: np.ndarray) -> np.ndarray:
        return self.classes_[np.argmax(self.predict_proba(X), axis=1)]
