"""Decision trees and forests as JSON tables, predicted with numpy alone.

Why: models are stored without pickle, and the wayfinding loop classifies every robot's scan
at every step; a compiled walk down the node arrays takes microseconds per scan, far below
scikit-learn's per-call overhead.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numba import njit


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


@njit(cache=True)
def _walk(X, left, right, feature, threshold, roots, leaf_of):  # pragma: no cover - compiled
    n, t = X.shape[0], roots.shape[0]
    for i in range(n):
        for k in range(t):
            node = roots[k]
            while left[node] >= 0:
                node = left[node] if X[i, feature[node]] <= threshold[node] else right[node]
            leaf_of[i, k] = node


class TreeTable:
    """Predicts from :func:`forest_to_dict` output: mean of the trees' leaf probabilities.
    The trees' nodes are concatenated (children renumbered) and walked by a compiled loop."""

    def __init__(self, table: Mapping[str, Any]) -> None:
        self.classes_ = np.asarray(table["classes"])
        self.feature_names = list(table["feature_names"])
        parts: dict[str, list] = {k: [] for k in ("left", "right", "feature", "threshold",
                                                  "proba")}
        roots, offset = [], 0
        for t in table["trees"]:
            left, right = np.asarray(t["left"], np.int64), np.asarray(t["right"], np.int64)
            parts["left"].append(np.where(left >= 0, left + offset, -1))
            parts["right"].append(np.where(right >= 0, right + offset, -1))
            parts["feature"].append(np.maximum(np.asarray(t["feature"], np.int64), 0))
            parts["threshold"].append(np.asarray(t["threshold"], np.float64))
            parts["proba"].append(np.asarray(t["proba"], np.float64))
            roots.append(offset)
            offset += len(left)
        self._nodes = {k: np.ascontiguousarray(np.concatenate(v)) for k, v in parts.items()}
        self._roots = np.asarray(roots, dtype=np.int64)

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        X = np.ascontiguousarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != len(self.feature_names):
            raise ValueError(f"expected (n, {len(self.feature_names)}) inputs in the order "
                             f"{self.feature_names}, got shape {X.shape}")
        nodes = self._nodes
        leaf_of = np.empty((len(X), len(self._roots)), dtype=np.int64)
        _walk(X, nodes["left"], nodes["right"], nodes["feature"], nodes["threshold"],
              self._roots, leaf_of)
        return nodes["proba"][leaf_of].mean(axis=1)

    def predict(self, X: np.ndarray) -> np.ndarray:
        return self.classes_[np.argmax(self.predict_proba(X), axis=1)]
